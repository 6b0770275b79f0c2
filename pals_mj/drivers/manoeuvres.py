"""The named manoeuvres: a :class:`~pals_mj.scenario.Scenario` -> its driver.

=====================  ======================================================
``steady-cornering``   ISO 4138, constant speed: hand-wheel ramp 0 -> ``steering_wheel_angle_deg``
                       (default 60 deg) over ``ramp_s`` (default 400 s), speed held
``step-steer``         ISO 7401: at 1 s, 500 deg/s to ``steering_wheel_angle_deg`` (default
                       :data:`STEP_STEER_SWA_DEG`, calibrated for a_y = 8 m/s^2), speed held
``brake-in-turn``      ISO 7975: radius holder on ``turn_radius_m``, then at ``brake_start_s``
                       the hand wheel fixed and ``decel_m_per_s2`` of braking
=====================  ======================================================

The simulation loop builds no manoeuvre driver itself: :func:`pals_mj.scenario.run_scenario`
calls :func:`manoeuvre_driver` and passes the driver in.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pals_mj.drivers.manoeuvre import (
    BrakeInTurnDriver,
    SteeringTableDriver,
    ramp_table,
    step_steer_table,
)
from pals_mj.drivers.straight import DriverParams
from pals_mj.interface import CommandDriver
from pals_mj.vehicle.params import VehicleParams

if TYPE_CHECKING:
    from pals_mj.scenario import Scenario

__all__ = ["STEP_STEER_SWA_DEG", "STEP_STEER_RATE_DEG_S", "STEP_STEER_START_S",
           "RAMP_FINAL_DEG", "manoeuvre_driver", "manoeuvre_defaults", "DEFAULTS",
           "BRAKE_HOLD_S"]

STEP_STEER_SWA_DEG = 52.2
"""Hand-wheel angle of the ISO 7401 step (deg): where the passive car at M_nom on the
ISO 4138 ramp at 100 km/h (0 -> 60 deg in 400 s) first reaches a_y = 8 m/s^2
(:func:`pals_mj.analysis.handling.steering_angle_for_lateral_acc`: 52.24 deg;
``tools/bench_handling.py`` prints it). a_y(SWA) is flat there (8.09 m/s^2 at 60 deg):
the car is at its adhesion limit, body on the bump stops. docs/handling.md."""
STEP_STEER_RATE_DEG_S = 500.0
"""ISO 7401 steering rate (deg/s), as in the paper."""
STEP_STEER_START_S = 1.0
"""Time of the step after launch (s)."""
RAMP_FINAL_DEG = 60.0
"""Final hand-wheel angle of the ISO 4138 ramp (deg), the paper's."""

#: Per manoeuvre: default speed (km/h) and duration (s) where the user gives none.
DEFAULTS: dict[str, dict[str, float]] = {
    "steady-cornering": {"speed_kmh": 100.0},  # duration: ramp_s
    "step-steer": {"speed_kmh": 100.0, "duration_s": 6.0},
    "brake-in-turn": {"speed_kmh": 80.0},  # duration: brake_start_s + 4 s
}
BRAKE_HOLD_S = 4.0
"""Default time simulated after the brake application (s): 80 km/h at 5 m/s^2 stops in 4.4 s."""


def manoeuvre_defaults(manoeuvre: str, *, ramp_s: float = 400.0,
                       brake_start_s: float = 6.0) -> dict[str, float | str]:
    """Default road ('flat'), speed (km/h) and duration (s) of a named manoeuvre."""
    if manoeuvre == "none":
        return {}
    if manoeuvre not in DEFAULTS:
        raise ValueError(f"manoeuvre = {manoeuvre!r} must be one of none, {', '.join(DEFAULTS)}")
    out: dict[str, float | str] = {"road": "flat", **DEFAULTS[manoeuvre]}
    if manoeuvre == "steady-cornering":
        out["duration_s"] = ramp_s
    elif manoeuvre == "brake-in-turn":
        out["duration_s"] = brake_start_s + BRAKE_HOLD_S
    return out


def manoeuvre_driver(scenario: Scenario, vp: VehicleParams,
                     params: DriverParams | None = None) -> CommandDriver | None:
    """The driver of ``scenario.manoeuvre`` (None for ``"none"``: the straight-line driver)."""
    m = scenario.manoeuvre
    v = scenario.speed_kmh / 3.6
    if m == "none":
        return None
    if m == "steady-cornering":
        final = (scenario.steering_wheel_angle_deg if scenario.steering_wheel_angle_deg
                 is not None else RAMP_FINAL_DEG)
        t, a = ramp_table(final, scenario.ramp_s)
        return SteeringTableDriver(t, a, v, vp, params)
    if m == "step-steer":
        final = (scenario.steering_wheel_angle_deg if scenario.steering_wheel_angle_deg
                 is not None else STEP_STEER_SWA_DEG)
        t, a = step_steer_table(final, STEP_STEER_RATE_DEG_S, STEP_STEER_START_S)
        return SteeringTableDriver(t, a, v, vp, params)
    if m == "brake-in-turn":
        return BrakeInTurnDriver(vp, scenario.turn_radius_m, v, scenario.brake_start_s,
                                 scenario.decel_m_per_s2, params)
    raise ValueError(f"unknown manoeuvre {m!r}")
