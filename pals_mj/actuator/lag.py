"""The PALS actuator chain between a controller's torque demand and the rocker.

Zero d-axis current control makes the low-speed-shaft torque T = K_e*G*i_q; the
closed q-axis current loop is approximated as a first-order lag (25 Hz, from the
paper's draft), followed by the peak torque limit. The rotor inertia is in the
MJCF as rocker armature. The PMSM electrical model and battery power are the
actuator-chain issue; this class is where they plug in.
"""

from __future__ import annotations

import math

import numpy as np

from pals_mj.vehicle.params import ActuatorParams

__all__ = ["RockerActuators"]


class RockerActuators:
    """Four rocker torque loops: first-order lag then saturation."""

    def __init__(self, params: ActuatorParams, dt: float):
        self.p = params
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * params.torque_bandwidth_Hz * dt)
        self.torque = np.zeros(4)
        self.demand = np.zeros(4)

    battery_power_W = np.full(4, np.nan)
    """Not modelled by the lag (NaN): the 'pmsm' drive gives the battery power."""
    needs_rocker_rate = False

    def reset(self) -> None:
        self.torque = np.zeros(4)
        self.demand = np.zeros(4)

    def set_demand(self, demand) -> None:
        lim = self.p.peak_torque_Nm
        self.demand = np.minimum(lim, np.maximum(-lim, np.asarray(demand, dtype=float)))

    def step(self) -> np.ndarray:
        """Advance the lag by one physics step; return delivered torques (N m)."""
        # in place, elementwise t + a (r - t): the same floating-point result as the
        # scalar form, without a Python loop per physics step
        t = self.torque
        t += self.alpha * (self.demand - t)
        return t
