"""Run a state-space controller ``K`` (from synthesis or a controller file) in the car.

The measurement vector is built with the signs and units of the generalized
plant (:data:`pals_mj.controllers.io.MEAS_NAMES`)::

    y = [ e_F = F_RC^(L)* - T_RC/beta   (4, N),
          dl_s                          (4, m, positive in compression),
          zdd_s (m/s^2), thdd, phdd (rad/s^2) ]

with ``T_RC`` the *delivered* rocker torque and ``beta`` the current
conversion, both from :class:`~pals_mj.interface.Measurements`. The
controller's outputs are linear-equivalent force demands ``F_RC`` (N); the
demanded rocker torques are ``T = beta * F_RC``, clipped at
``+-torque_limit_Nm``. Without a reference (PALS-H-inf, PALS-mu) ``F^(L)* = 0``.

A continuous controller is discretized at the control period by the Tustin
(bilinear) map in :meth:`LTIController.reset`, which keeps every stable pole
stable; a discrete one must have the control period as its sample time. The
recursion is ``u_k = C x_k + D y_k``, ``x_{k+1} = A x_k + B y_k``.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from pals_mj.controllers.io import MEAS_NAMES
from pals_mj.controllers.runtime.limits import torque_limit_Nm as torque_limit
from pals_mj.interface import Measurements

__all__ = ["LTIController", "measurement_vector"]


def measurement_vector(meas: Measurements, f_ref: np.ndarray | None = None) -> np.ndarray:
    """The 11 measurements of the generalized plant from the sensor readings.

    Parameters
    ----------
    meas : Measurements
        Sensor readings of this control instant.
    f_ref : ndarray, optional
        Low-frequency force reference F_RC^(L)* (4, N); zero if omitted.
    """
    beta = np.asarray(meas.beta, dtype=float)
    if beta.shape != (4,) or not np.all(beta > 0):
        raise ValueError(f"meas.beta must be 4 positive values (m/rad), got {meas.beta!r}")
    f_del = np.asarray(meas.rocker_torque, dtype=float) / beta
    ref = np.zeros(4) if f_ref is None else np.asarray(f_ref, dtype=float)
    if ref.shape != (4,):
        raise ValueError(f"f_ref must have shape (4,), got {ref.shape}")
    y = np.empty(11)
    y[:4] = ref - f_del
    y[4:8] = meas.susp_defl
    y[8] = meas.heave_acc
    y[9] = meas.pitch_acc
    y[10] = meas.roll_acc
    return y


class LTIController:
    """A :class:`~pals_mj.interface.Controller` that runs a linear controller.

    Parameters
    ----------
    sys : control.StateSpace
        11 inputs in :data:`~pals_mj.controllers.io.MEAS_NAMES` order, 4
        outputs (force demands, N). Continuous, or discrete with the control
        period as sample time.
    name : str, optional
        Controller name.
    torque_limit_Nm : float, optional
        Clip of the torque demands (N m), default the actuator's peak torque.
    """

    def __init__(self, sys: ct.StateSpace, name: str = "lti",
                 torque_limit_Nm: float | None = None):
        if not isinstance(sys, ct.StateSpace):
            raise TypeError(f"sys must be a control.StateSpace, got {type(sys).__name__}")
        if sys.ninputs != len(MEAS_NAMES) or sys.noutputs != 4:
            raise ValueError(
                f"sys must have {len(MEAS_NAMES)} inputs and 4 outputs, "
                f"got {sys.ninputs} and {sys.noutputs}"
            )
        labels = list(sys.input_labels)
        if not all(lab.startswith("u[") for lab in labels) and labels != list(MEAS_NAMES):
            raise ValueError(f"sys inputs must be {list(MEAS_NAMES)}, got {labels}")
        self.sys = sys
        self.name = name
        self.torque_limit_Nm = torque_limit(torque_limit_Nm)
        self._dt: float | None = None
        self._abcd: tuple[np.ndarray, ...] | None = None
        self._x = np.zeros(sys.nstates)

    def reset(self, control_period_s: float) -> None:
        """Discretize (Tustin) at the control period and zero the state."""
        dt = float(control_period_s)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"control_period_s = {control_period_s!r} must be > 0")
        if self._dt != dt:
            if self.sys.isctime():
                sd = ct.c2d(self.sys, dt, method="tustin")
            elif abs(float(self.sys.dt) - dt) <= 1e-12 * dt:
                sd = self.sys
            else:
                raise ValueError(
                    f"control_period_s = {dt} differs from the controller's sample time "
                    f"{self.sys.dt}"
                )
            self._abcd = tuple(np.asarray(m, dtype=float) for m in (sd.A, sd.B, sd.C, sd.D))
            self._dt = dt
        self._x = np.zeros(self.sys.nstates)

    def force_demand(self, meas: Measurements, f_ref: np.ndarray | None = None) -> np.ndarray:
        """Advance one period; the force demands F_RC (N) for this instant."""
        if self._abcd is None:
            raise RuntimeError("call reset(control_period_s) before step()")
        a, b, c, d = self._abcd
        y = measurement_vector(meas, f_ref)
        u = c @ self._x + d @ y
        self._x = a @ self._x + b @ y
        return u

    def step_with_reference(self, meas: Measurements, f_ref: np.ndarray | None) -> np.ndarray:
        """Torque demands (N m) tracking the force reference ``f_ref`` (N)."""
        f = self.force_demand(meas, f_ref)
        t = np.asarray(meas.beta, dtype=float) * f
        return np.clip(t, -self.torque_limit_Nm, self.torque_limit_Nm)

    def step(self, meas: Measurements) -> np.ndarray:
        """Torque demands (N m), no force reference (PALS-H-inf / PALS-mu)."""
        return self.step_with_reference(meas, None)
