"""Start of a run: design pose at x_start, settle at stand-still, launch at speed."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import mujoco
import numpy as np

__all__ = ["settle_and_launch", "place_on_road"]

MIN_ROLLING_RADIUS_M = 0.05
"""Floor of the loaded radius used to set the wheels' launch spin (m)."""


def settle_and_launch(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    x_start_m: float,
    settle_steps: int,
    physics_step: Callable[[], None],
    reset_elements: Callable[[], None],
    road,
    wheel_bodies: Sequence[int],
    wheel_dofs: Sequence[int],
    speed_m_per_s: float,
    physics_steps: Callable[[int], None] | None = None,
) -> None:
    """Reset to the design keyframe at ``x_start_m``, settle, then set the launch speed.

    The chassis gets the forward speed and every wheel spins at its loaded
    radius over the road under it; the force elements' internal states are
    reset again so that the run starts from rest in the tread. ``physics_steps(n)``,
    if given, takes the settling steps at once (the compiled loop's kernel) instead
    of ``physics_step()`` one by one.
    """
    m, d = model, data
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[0] = x_start_m
    place_on_road(m, d, road, wheel_bodies)
    reset_elements()
    if physics_steps is not None:
        physics_steps(settle_steps)
    else:
        for _ in range(settle_steps):
            physics_step()
    v = speed_m_per_s
    d.qvel[:] = 0.0
    d.qvel[0] = v
    for b, dof in zip(wheel_bodies, wheel_dofs, strict=True):
        h = road.height_and_slope(d.xpos[b][0], d.xpos[b][1])[0]
        d.qvel[dof] = v / max(MIN_ROLLING_RADIUS_M, d.xpos[b][2] - h)


def place_on_road(model: mujoco.MjModel, data: mujoco.MjData, road,
                  wheel_bodies: Sequence[int]) -> None:
    """Set the car, at its design pose over flat ground, onto the road under it.

    The chassis is tilted to the least-squares plane through the road heights
    under the four wheels and lifted so that the wheels' mean height above the
    road is the design one; what the plane cannot take (warp) the suspension
    takes while settling. On flat ground (all heights and slopes zero) nothing
    changes. The free joint is assumed first in ``qpos`` (chassis, docs/model.md).
    """
    m, d = model, data
    mujoco.mj_kinematics(m, d)
    design_z = np.array([d.xpos[b][2] for b in wheel_bodies])
    xy = np.array([[d.xpos[b][0], d.xpos[b][1]] for b in wheel_bodies])
    h = np.array([road.height_and_slope(float(x), float(y))[0] for x, y in xy])
    if not np.any(h):
        return
    centre = np.array([d.qpos[0], d.qpos[1]])
    A = np.column_stack([np.ones(len(h)), xy - centre])
    h0, gx, gy = np.linalg.lstsq(A, h, rcond=None)[0]
    normal = np.array([-gx, -gy, 1.0])
    tilt = np.zeros(4)
    mujoco.mju_quatZ2Vec(tilt, normal / np.linalg.norm(normal))
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, tilt, d.qpos[3:7].copy())
    d.qpos[3:7] = q
    d.qpos[2] += h0
    mujoco.mj_kinematics(m, d)
    xy = np.array([[d.xpos[b][0], d.xpos[b][1]] for b in wheel_bodies])
    h = np.array([road.height_and_slope(float(x), float(y))[0] for x, y in xy])
    lift = np.array([d.xpos[b][2] for b in wheel_bodies]) - design_z
    d.qpos[2] += float(np.mean(h - lift))
