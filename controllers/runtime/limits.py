"""The torque limit of the built-in controllers, from the parameter set (one home)."""

from __future__ import annotations

import math

from pals_mj.vehicle.params import ActuatorParams

__all__ = ["torque_limit_Nm"]


def torque_limit_Nm(value: float | None = None) -> float:
    """``value`` checked (finite, > 0), or the actuator's peak torque (Table I) if None."""
    if value is None:
        return float(ActuatorParams().peak_torque_Nm)
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"torque_limit_Nm = {value!r} must be a finite number > 0 (N m)")
    return float(value)
