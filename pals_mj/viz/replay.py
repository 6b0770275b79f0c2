"""Replay of a run's saved poses: the one place that turns ``qpos`` back into a scene.

Used by the renderer (poses at arbitrary frame times) and the rerun recording
(poses at the saved instants). It never re-simulates.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from pals_mj.vehicle import names

__all__ = ["PoseReplay"]


class PoseReplay:
    """Poses of one run: at saved instants, or between them (linear in qpos,
    quaternions renormalised).

    Parameters
    ----------
    model : mujoco.MjModel
        The model the run used (same ``nq``).
    signals : mapping
        The run's signals with ``qpos`` (n_pose, nq) and ``t_pose`` (n_pose,).
    """

    def __init__(self, model: mujoco.MjModel, signals: Mapping[str, np.ndarray]):
        self.model = model
        self.data = mujoco.MjData(model)
        self.t = np.asarray(signals["t_pose"], dtype=float)
        self.q = np.asarray(signals["qpos"], dtype=float)
        if self.q.ndim != 2 or self.q.shape[1] != model.nq:
            raise ValueError(f"run qpos has shape {self.q.shape}; the model has nq = {model.nq}")
        self.quats = []
        for j in range(model.njnt):
            adr = int(model.jnt_qposadr[j])
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                self.quats.append(slice(adr + 3, adr + 7))
            elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
                self.quats.append(slice(adr, adr + 4))
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.CHASSIS)
        self.chassis = cid if cid >= 0 else 1

    def set_index(self, i: int) -> mujoco.MjData:
        """Pose ``i`` exactly as saved: body and site frames (``mj_kinematics``)."""
        d = self.data
        d.qpos[:] = self.q[i]
        mujoco.mj_kinematics(self.model, d)
        return d

    def frames(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World frames at the saved poses ``idx``: body positions (n, nbody, 3), body
        quaternions (w, x, y, z; n, nbody, 4) and site positions (n, nsite, 3).

        One ``mj_kinematics`` a pose, copying whole arrays (the caller picks bodies and
        sites afterwards in one indexing each: picking them per pose and per tendon was
        most of a recording's Python time). MuJoCo has no batched kinematics, and a numpy
        version of its recursion over all poses measured slower than this loop.
        """
        m, d = self.model, self.data
        idx = np.asarray(idx, dtype=int)
        n = len(idx)
        xpos = np.empty((n, m.nbody, 3))
        xquat = np.empty((n, m.nbody, 4))
        site = np.empty((n, m.nsite, 3))
        for k, i in enumerate(idx):
            d.qpos[:] = self.q[i]
            mujoco.mj_kinematics(m, d)
            xpos[k] = d.xpos
            xquat[k] = d.xquat
            site[k] = d.site_xpos
        return xpos, xquat, site

    def set(self, t: float) -> mujoco.MjData:
        """The pose at time ``t`` (interpolated), with frames, CoMs and tendons."""
        i = int(np.clip(np.searchsorted(self.t, t) - 1, 0, len(self.t) - 2)) if len(
            self.t) > 1 else 0
        if len(self.t) > 1:
            w = float(np.clip((t - self.t[i]) / (self.t[i + 1] - self.t[i]), 0.0, 1.0))
            q = (1.0 - w) * self.q[i] + w * self.q[i + 1]
        else:
            q = self.q[0].copy()
        for s in self.quats:
            q[s] /= np.linalg.norm(q[s])
        d = self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_tendon(self.model, d)
        return d
