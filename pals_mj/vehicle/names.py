"""MJCF element names in one place (MuJoCo Playground's *_constants.py style)."""

from __future__ import annotations

from pals_mj.conventions import CORNERS, FORCE_SENSOR_FIELDS

CHASSIS = "chassis"
CHASSIS_JOINT = "chassis_free"
STEERING = "steering"
STEERING_JOINT = "steering_rack"
IMU_SITE = "imu"


def per_corner(suffix: str) -> tuple[str, ...]:
    """``FL_<suffix>, FR_<suffix>, RL_<suffix>, RR_<suffix>``."""
    return tuple(f"{c}_{suffix}" for c in CORNERS)


WHEEL_BODIES = per_corner("wheel")
WHEEL_JOINTS = per_corner("wheel")
LCA_JOINTS = per_corner("lca")
ROCKER_JOINTS = per_corner("rocker")
ROCKER_MOTORS = per_corner("rocker_motor")
DAMPERS = per_corner("damper")
DRIVES = per_corner("drive")
SPRINGS = per_corner("spring")
UBJ_EQUALITIES = per_corner("ubj")
TIEROD_EQUALITIES = per_corner("tierod")
PUSHROD_EQUALITIES = per_corner("pushrod")
#: The force kernel's sensor block, in the layout of pals_mj.conventions.
FORCE_SENSORS = tuple(
    f"{c}_{s}" for c in CORNERS for s in FORCE_SENSOR_FIELDS
) + per_corner("strut_vel")
