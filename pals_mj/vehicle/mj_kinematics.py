"""Suspension ratios measured on the compiled MuJoCo model (constraint Jacobians).

Independent of :mod:`pals_mj.vehicle.kinematics` (which solves the same hardpoints in
closed form): here the one-dimensional null space of a corner's loop-closure
constraint Jacobian gives its motion, with the chassis and steering rack held.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pals_mj.vehicle import names
from pals_mj.vehicle.params import CORNERS

__all__ = ["corner_motion", "corner_ratios"]


def _corner_dofs(m: mujoco.MjModel, corner: str) -> list[int]:
    dofs = []
    for j in ("lca", "upright", "uca", "rocker"):
        jnt = m.joint(f"{corner}_{j}")
        n = 3 if m.jnt_type[jnt.id] == mujoco.mjtJoint.mjJNT_BALL else 1
        dofs.extend(range(int(jnt.dofadr[0]), int(jnt.dofadr[0]) + n))
    return dofs


def corner_motion(m: mujoco.MjModel, d: mujoco.MjData, corner: str) -> np.ndarray:
    """Generalised velocity (nv) of a corner's admissible motion, normalised so the
    wheel centre rises at 1 m/s relative to the chassis (chassis, rack held)."""
    m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    mujoco.mj_forward(m, d)
    eq_ids = [m.equality(f"{corner}_{e}").id for e in ("ubj", "tierod", "pushrod")]
    rows = [
        r for r in range(d.nefc)
        if d.efc_type[r] == mujoco.mjtConstraint.mjCNSTR_EQUALITY and d.efc_id[r] in eq_ids
    ]
    dofs = _corner_dofs(m, corner)
    J = d.efc_J.reshape(d.nefc, m.nv)[np.ix_(rows, dofs)]
    _, sv, vt = np.linalg.svd(J)
    if len(dofs) - np.sum(sv > 1e-9 * sv[0]) != 1:
        raise RuntimeError(f"{corner}: loop closure does not leave exactly one DOF")
    qvel = np.zeros(m.nv)
    qvel[dofs] = vt[-1]
    dz = _wheel_rise(m, d, corner, qvel)
    return qvel / dz


def _wheel_rise(m, d, corner, qvel) -> float:
    site = m.site(f"{corner}_wheel_center").id
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, None, site)
    R = d.xmat[m.body(names.CHASSIS).id].reshape(3, 3)
    return float((R.T @ (jacp @ qvel))[2])


def corner_ratios(m: mujoco.MjModel, d: mujoco.MjData) -> dict[str, dict[str, float]]:
    """Installation ratio and beta of every corner at the current pose.

    ``IR = -dL_spring/ds``, ``beta = -ds/drho`` (rocker angle, extending positive).
    """
    out = {}
    for c in CORNERS:
        qv = corner_motion(m, d, c)
        ten = m.tendon(f"{c}_spring").id
        # Tendon velocity = J_ten . qvel ; evaluate with mj_fwdVelocity on a copy.
        d2 = mujoco.MjData(m)
        d2.qpos[:] = d.qpos
        d2.qvel[:] = qv
        mujoco.mj_forward(m, d2)
        rocker = int(m.joint(f"{c}_rocker").dofadr[0])
        out[c] = {
            "installation_ratio": -float(d2.ten_velocity[ten]),
            "beta": -1.0 / float(qv[rocker]),
        }
    return out
