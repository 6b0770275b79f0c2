"""Start of a run: design pose at x_start, settle at stand-still, launch at speed."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import mujoco

__all__ = ["settle_and_launch"]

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
) -> None:
    """Reset to the design keyframe at ``x_start_m``, settle, then set the launch speed.

    The chassis gets the forward speed and every wheel spins at its loaded
    radius over the road under it; the force elements' internal states are
    reset again so that the run starts from rest in the tread.
    """
    m, d = model, data
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[0] = x_start_m
    reset_elements()
    for _ in range(settle_steps):
        physics_step()
    v = speed_m_per_s
    d.qvel[:] = 0.0
    d.qvel[0] = v
    for b, dof in zip(wheel_bodies, wheel_dofs, strict=True):
        h = road.height_and_slope(d.xpos[b][0], d.xpos[b][1])[0]
        d.qvel[dof] = v / max(MIN_ROLLING_RADIUS_M, d.xpos[b][2] - h)
