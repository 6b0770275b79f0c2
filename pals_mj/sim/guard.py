"""The divergence guard: a run that blows up stops with its time and state."""

from __future__ import annotations

import mujoco
import numpy as np

from pals_mj.conventions import quat_to_rpy

__all__ = ["SimulationDiverged", "ControllerOutputError", "DivergenceGuard"]


class SimulationDiverged(RuntimeError):
    """The state blew up; carries the time and a snapshot of the state."""

    def __init__(self, t: float, reason: str, state: dict):
        self.t, self.reason, self.state = t, reason, state
        detail = ", ".join(f"{k}={v}" for k, v in state.items())
        super().__init__(f"simulation diverged at t = {t:.4f} s: {reason} ({detail})")


class ControllerOutputError(ValueError):
    """A controller returned something other than four finite torques (N m)."""


class DivergenceGuard:
    """Checks MuJoCo warnings, finiteness, |qvel| (wheel spin excluded) and ride height.

    Parameters
    ----------
    model : mujoco.MjModel
    chassis : int
        Body id of the chassis.
    wheel_dofs : sequence of int
        DOF addresses of the wheel spin joints (excluded from the velocity bound).
    max_velocity : float
        Bound on |qvel| (m/s or rad/s).
    max_loop_gap_m : float
        Bound on the largest loop-closure (equality) violation (m).
    tire_load : callable
        Returns the four tire normal forces (N), for the snapshot.
    """

    CHASSIS_Z_RANGE_M = (0.1, 3.0)

    def __init__(self, model: mujoco.MjModel, chassis: int, wheel_dofs, max_velocity: float,
                 tire_load, max_loop_gap_m: float = 1e-4):
        self.model = model
        self.chassis = chassis
        self.wheel_dofs = list(wheel_dofs)
        self.max_velocity = max_velocity
        self.max_loop_gap_m = max_loop_gap_m
        self.tire_load = tire_load

    def check(self, t: float, d: mujoco.MjData) -> None:
        """Raise :class:`SimulationDiverged` if the state at time ``t`` has blown up."""
        counts = d.warning.number
        if counts.any():
            w = int(np.argmax(counts > 0))
            raise SimulationDiverged(t, f"MuJoCo warning {mujoco.mjtWarning(w).name}",
                                     self.snapshot(d))
        v = np.abs(d.qvel)
        v[self.wheel_dofs] = 0.0
        if not np.all(np.isfinite(d.qpos)) or not np.all(np.isfinite(d.qvel)):
            raise SimulationDiverged(t, "non-finite state", self.snapshot(d))
        if v.max() > self.max_velocity:
            j = int(np.argmax(v))
            joint = self.model.joint(int(self.model.dof_jntid[j])).name
            raise SimulationDiverged(
                t, f"|qvel[{j}]| (joint {joint}) = {v[j]:.3g} exceeds {self.max_velocity}",
                self.snapshot(d),
            )
        ne = int(d.ne)
        gap = float(np.max(np.abs(d.efc_pos[:ne]))) if ne else 0.0
        if gap > self.max_loop_gap_m:
            raise SimulationDiverged(
                t, f"loop-closure gap {gap * 1e3:.3f} mm exceeds {self.max_loop_gap_m * 1e3:g} mm: "
                "the suspension left what the model resolves (road too rough for this speed?)",
                self.snapshot(d))
        z = d.xpos[self.chassis][2]
        lo, hi = self.CHASSIS_Z_RANGE_M
        if not (lo < z < hi):
            raise SimulationDiverged(t, f"chassis height {z:.3f} m left ({lo:g}, {hi:g}) m",
                                     self.snapshot(d))

    def snapshot(self, d: mujoco.MjData) -> dict:
        """The state worth printing: pose, velocities, tire loads (plain floats)."""
        roll, pitch, yaw = quat_to_rpy(*(float(q) for q in d.qpos[3:7]))
        return {
            "chassis_pos_m": np.round(d.qpos[0:3], 4).tolist(),
            "roll_pitch_yaw_rad": [round(roll, 4), round(pitch, 4), round(yaw, 4)],
            "chassis_vel": np.round(d.qvel[0:6], 3).tolist(),
            "tire_load_N": [round(float(f), 1) for f in self.tire_load()],
            "max_abs_qvel": float(np.max(np.abs(d.qvel))),
        }
