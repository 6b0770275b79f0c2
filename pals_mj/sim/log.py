"""The run log: preallocated signal rows and poses, and the :class:`RunResult`."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pals_mj.conventions import COLUMNS, CORNER_SIGNALS, CORNERS, N_COLUMNS, SCALAR_SIGNALS

__all__ = ["RunResult", "RunLog", "run_meta"]


@dataclass
class RunResult:
    """Time series of one run plus its metadata (see docs/outputs.md)."""

    signals: dict[str, np.ndarray]
    meta: dict

    def __getitem__(self, key: str) -> np.ndarray:
        return self.signals[key]


class RunLog:
    """Signal rows every ``log_every`` control steps, qpos every ``pose_every`` rows."""

    def __init__(self, n_log: int, n_pose: int, nq: int, pose_every: int):
        self.rows = np.zeros((n_log, N_COLUMNS))
        self.t = np.zeros(n_log)
        self.qpos = np.zeros((n_pose, nq))
        self.t_pose = np.zeros(n_pose)
        self.pose_every = pose_every
        self.n_rows = 0
        self.n_poses = 0

    def append(self, t: float, row: np.ndarray, qpos: np.ndarray) -> None:
        il = self.n_rows
        if il >= len(self.t):
            return
        self.t[il] = t
        self.rows[il] = row
        if il % self.pose_every == 0 and self.n_poses < len(self.t_pose):
            self.qpos[self.n_poses] = qpos
            self.t_pose[self.n_poses] = t
            self.n_poses += 1
        self.n_rows += 1

    def signals(self) -> dict[str, np.ndarray]:
        """The logged signals by name (see :mod:`pals_mj.conventions`)."""
        rows = self.rows
        S = {k: rows[:, COLUMNS[k]] for k in SCALAR_SIGNALS}
        C = {k: rows[:, COLUMNS[k]] for k in CORNER_SIGNALS}
        return {"t": self.t, **S, **C, "qpos": self.qpos, "t_pose": self.t_pose}


_CONFIG_KEYS = ("duration_s", "speed_kmh", "physics_dt_s", "control_dt_s", "log_dt_s",
                "pose_dt_s", "settle_s", "x_start_m")


def run_meta(vp, controller, cfg) -> dict:
    """The metadata of a run (written to run.json)."""
    return {
        "corners": list(CORNERS),
        "sprung_mass_kg": vp.sprung_mass_kg,
        "controller": getattr(controller, "name", type(controller).__name__),
        "config": {k: getattr(cfg, k) for k in _CONFIG_KEYS},
        "mujoco_version": mujoco.__version__,
    }
