"""A user's own controller: skyhook damping through the PALS (docs/controllers.md).

Run it like any built-in scheme::

    pals run --controller examples/skyhook.py:Skyhook --road iso8608

It sees only its :class:`~pals_mj.interface.Measurements` and writes only its
four rocker torques: the force at each corner opposes the vertical velocity
of the body above it, ``F_i = -c_sky (z_s' - x_i theta' + y_i phi')`` (ISO
signs: theta nose down, phi left up; F > 0 extends the suspension), converted
to rocker torque with the measured ``beta`` (``T = beta F``) and clipped at the
actuator's peak torque.
"""

from __future__ import annotations

import numpy as np

from pals_mj.interface import Measurements
from pals_mj.vehicle.params import VehicleParams


class Skyhook:
    """Skyhook damper per corner.

    Parameters
    ----------
    c_sky_Ns_per_m : float
        Skyhook damping per corner (N s/m at the wheel).
    vehicle : VehicleParams, optional
        For the corner positions and the torque limit (default: the paper's car).
    """

    name = "skyhook"

    def __init__(self, c_sky_Ns_per_m: float = 4000.0, vehicle: VehicleParams | None = None):
        if not (np.isfinite(c_sky_Ns_per_m) and c_sky_Ns_per_m >= 0):
            raise ValueError(f"c_sky_Ns_per_m = {c_sky_Ns_per_m!r} must be >= 0")
        vp = vehicle or VehicleParams()
        self.c = float(c_sky_Ns_per_m)
        af, ar = vp.front.cg_to_axle_m, vp.rear.cg_to_axle_m
        tf, tr = vp.front.track_m / 2, vp.rear.track_m / 2
        self.x = np.array([af, af, -ar, -ar])
        self.y = np.array([tf, -tf, tr, -tr])
        self.limit = vp.actuator.peak_torque_Nm

    def reset(self, control_period_s: float) -> None:
        pass

    def step(self, meas: Measurements) -> np.ndarray:
        v = meas.heave_vel - self.x * meas.pitch_rate + self.y * meas.roll_rate
        torque = np.asarray(meas.beta) * (-self.c * v)
        return np.clip(torque, -self.limit, self.limit)
