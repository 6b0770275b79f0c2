"""The compiled loop: whole control periods, physics steps included, in one numba kernel.

The Python loop (:class:`pals_mj.sim.loop.Simulation`) pays for Python at
every step: the ``Measurements`` object, the controller's ``step``, the
driver, the actuator, the log row, the ``mj_step1``/``mj_step2`` calls. For a
run whose parts all have a compiled form -- a controller with a compiled law
(:class:`pals_mj.interface.CompiledController`: every built-in scheme), the
test rig's drivers (straight line and the ISO manoeuvres), the lag or PMSM
actuator, a heightfield or flat road, no sensor noise or delay --
:func:`run_block` does the same work per control period without returning to
Python: sensing, the guard's checks, the log row, the law, the actuator demand,
the driver, and the physics steps, calling
MuJoCo's ``mj_step1``/``mj_step2`` through ctypes on the same ``mjModel`` and
``mjData``. It returns to Python for a progress tick, a full log chunk, or
anything that stops the run, which Python then reports exactly as the Python
loop does (it re-runs the guard, so the errors are the same).

The operations are those of the Python path in the same order, so the two
give the same run (tests/test_compiled_loop.py). Two things are computed
differently, both exactly:

* the loop-closure gap is computed from the equality constraints' geometry
  (site positions, tendon lengths) instead of read from ``efc_pos``, whose
  storage MuJoCo moves within its arena from step to step, so a kernel
  cannot hold it; the values are the same (tested against ``efc_pos``);
* MuJoCo's warnings are read from ``mjData.warning`` in the kernel.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import mujoco
import numba
import numpy as np

from pals_mj.actuator.pmsm import _drive_step
from pals_mj.conventions import COLUMNS, N_MEAS, meas_row_columns
from pals_mj.drivers.kernels import driver_step
from pals_mj.physics.forces import _apply_kernel
from pals_mj.sim.sensing import sense

__all__ = ["mujoco_step_functions", "run_block", "physics_block", "equality_geometry",
           "loop_gap", "OK", "LOG_FULL", "GUARD", "OFF_ROAD", "BAD_OUTPUT", "LAW_ERROR",
           "PROGRESS"]

# Return codes of run_block / physics_block.
OK, LOG_FULL, GUARD, OFF_ROAD, BAD_OUTPUT, LAW_ERROR, PROGRESS = range(7)

ACT_LAG, ACT_PMSM = 0, 1

_MEAS_COLS = np.array(meas_row_columns(), dtype=np.int64)
_YAW, _SPEED, _X, _Y = COLUMNS["yaw"], COLUMNS["speed"], COLUMNS["x"], COLUMNS["y"]
_VY, _AX = COLUMNS["lateral_vel"], COLUMNS["longitudinal_acc"]


def _load_libmujoco():
    here = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(here, pattern)))
        if found:
            return ctypes.CDLL(found[0])
    return None


def _functions():
    lib = _load_libmujoco()
    if lib is None:
        return None
    out = []
    for name in ("mj_step1", "mj_step2"):
        f = getattr(lib, name)
        f.argtypes = [ctypes.c_size_t, ctypes.c_size_t]  # const mjModel*, mjData*
        f.restype = None
        out.append(f)
    return tuple(out)


_FUNCS = _functions()


def mujoco_step_functions():
    """``(mj_step1, mj_step2)`` of the MuJoCo library the bindings load, as ctypes
    functions a kernel takes as arguments (so the kernel, holding no address, can be
    cached); None where the library file is not found."""
    return _FUNCS


def equality_geometry(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The equality constraints as geometry: site pairs of the connects, and the tendon
    ids, reference lengths and offsets of the one-tendon equalities, in MuJoCo's row order.

    Raises ValueError for any other kind (the compiled loop then stays off)."""
    rows = []
    for i in range(model.neq):
        t = int(model.eq_type[i])
        if t == mujoco.mjtEq.mjEQ_CONNECT and int(model.eq_objtype[i]) == mujoco.mjtObj.mjOBJ_SITE:
            rows.append((0, int(model.eq_obj1id[i]), int(model.eq_obj2id[i]), 0.0, 0.0))
        elif t == mujoco.mjtEq.mjEQ_TENDON and int(model.eq_obj2id[i]) < 0:
            tid = int(model.eq_obj1id[i])
            rows.append((1, tid, -1, float(model.tendon_length0[tid]),
                         float(model.eq_data[i, 0])))
        else:
            raise ValueError(f"equality {i} ({mujoco.mjtEq(t).name}) has no compiled gap")
    kind_ids = np.array([[r[0], r[1], r[2]] for r in rows], dtype=np.int64).reshape(-1, 3)
    length0 = np.array([r[3] for r in rows], dtype=float)
    offset = np.array([r[4] for r in rows], dtype=float)
    return kind_ids, length0, offset


@numba.njit(cache=True)
def loop_gap(kind_ids, length0, offset, site_xpos, ten_length, eq_active, pos):
    """Fill ``pos`` with the active equality rows' violations (as MuJoCo's ``efc_pos``);
    return the number of rows."""
    n = 0
    for i in range(kind_ids.shape[0]):
        if not eq_active[i]:
            continue
        if kind_ids[i, 0] == 0:
            s1, s2 = kind_ids[i, 1], kind_ids[i, 2]
            for k in range(3):
                pos[n] = site_xpos[s1, k] - site_xpos[s2, k]
                n += 1
        else:
            pos[n] = ten_length[kind_ids[i, 1]] - length0[i] - offset[i]
            n += 1
    return n


@numba.njit(cache=True)
def _guard_flags(qpos, qvel, wheel_dof_mask, max_velocity, gap, max_gap, chassis_z, z_lo,
                 z_hi, warnings):
    """True where the Python guard (pals_mj.sim.guard) would raise."""
    for k in range(warnings.size):
        if warnings[k] > 0:
            return True
    for k in range(qpos.size):
        if not math.isfinite(qpos[k]):
            return True
    for k in range(qvel.size):
        v = qvel[k]
        if not math.isfinite(v):
            return True
        if not wheel_dof_mask[k] and abs(v) > max_velocity:
            return True
    if gap > max_gap:
        return True
    return not (z_lo < chassis_z < z_hi)


@numba.njit(cache=True)
def _physics(step1, step2, mp, dp, n, dt, mjd, frc, act, dvars):
    """``n`` physics steps: mj_step1, force elements, actuator chain, mj_step2.
    Returns -1 or the wheel that left the road (after mj_step1 of that step)."""
    qvel, ctrl, xfrc, sensordata = mjd[1], mjd[6], mjd[7], mjd[5]
    (sidx, table, nrow, ncol, x0, y0, dx, dy, flat, P, tread, out, dampers, use_dampers,
     wheel_ids, damper_ids, drive_ids, drive_share, brake_share, brake_p) = frc
    kind, alpha, torque, demand = act[0], act[1], act[2], act[3]
    pmsm_p, pmsm_s, n_cur, rocker_dof, rocker_act, rate = act[4], act[5], act[6], act[7], \
        act[8], act[9]
    for _ in range(n):
        step1(mp, dp)
        bad = _apply_kernel(sensordata, sidx, table, nrow, ncol, x0, y0, dx, dy, flat, P,
                            tread, dt, out, dampers, use_dampers, xfrc, wheel_ids, ctrl,
                            damper_ids, drive_ids, dvars[0], drive_share, dvars[1],
                            brake_share, brake_p)
        if bad >= 0:
            return bad
        if kind == ACT_LAG:
            for i in range(4):
                torque[i] += alpha * (demand[i] - torque[i])
        else:
            for i in range(4):
                rate[i] = qvel[rocker_dof[i]]
            _drive_step(pmsm_p, pmsm_s, demand, rate, dt, n_cur, torque)
        for i in range(4):
            ctrl[rocker_act[i]] = torque[i]
        step2(mp, dp)
    return -1


@numba.njit(cache=True)
def physics_block(step1, step2, mp, dp, n, dt, mjd, frc, act, dvars):
    """``n`` physics steps (the settling phase); returns -1 or a wheel off the road."""
    return _physics(step1, step2, mp, dp, n, dt, mjd, frc, act, dvars)


@numba.njit(cache=True)
def run_block(k0, n_ctrl, clock, n_sub, dt, control_dt, log_every, check_every, step1, step2,
              mp, dp, mjd, sns, gap, guard, frc, act, drv, law, law_f, law_i, lg, dvars, row,
              mv, out):
    """Control periods ``k0 ..`` until ``n_ctrl`` (exclusive), a progress tick, a full log
    chunk or a stop. Returns ``(code, k, info)``; ``clock`` = [t, next progress time].

    Per period, as :meth:`pals_mj.sim.loop.Simulation._run`: sense, guard check (every
    ``check_every``), log row (every ``log_every``), the law, the actuator demand, the
    driver (:func:`pals_mj.drivers.kernels.driver_step`), ``n_sub`` physics steps, the
    clock.
    """
    qpos, qvel, qacc, xpos, xmat, sensordata, ctrl, xfrc, site_xpos, ten_length, eq_active, \
        warnings = mjd
    (chassis, wheels, design_z, tire_static, rocker_qadr, strut_idx, beta_s, beta_tab, z0,
     forces_out) = sns
    kind_ids, length0, offset, eqpos = gap
    wheel_dof_mask, max_velocity, max_gap, z_lo, z_hi = guard
    torque, demand, battery = act[2], act[3], act[10]
    peak = act[11]
    drv_kind, drv_p, drv_s, drv_table, steer_act = drv
    log_t, log_rows, log_q, log_tq, counters = lg
    # counters: n_rows, n_poses, row0, pose0, n_log, n_pose, pose_every
    dem = dvars[2:6]  # the last demand (the torque_demand column)
    k = k0
    while k < n_ctrl:
        ne = loop_gap(kind_ids, length0, offset, site_xpos, ten_length, eq_active, eqpos)
        sense(qpos, qvel, qacc, xpos, xmat, sensordata, eqpos, ne, chassis, wheels,
              design_z, tire_static, rocker_qadr, strut_idx, beta_s, beta_tab, forces_out,
              torque, dem, dvars[0], z0, battery, row, dvars[6], dvars[1])
        if k % check_every == 0:
            g = 0.0
            for j in range(ne):
                g = max(g, abs(eqpos[j]))
            if _guard_flags(qpos, qvel, wheel_dof_mask, max_velocity, g, max_gap,
                            xpos[chassis, 2], z_lo, z_hi, warnings):
                return GUARD, k, 0
        if k % log_every == 0:
            il = counters[0]
            if il < counters[4]:
                j = il - counters[2]
                if j == log_t.size:
                    return LOG_FULL, k, 0
                log_t[j] = clock[0]
                log_rows[j, :] = row
                if il % counters[6] == 0 and counters[1] < counters[5]:
                    jp = counters[1] - counters[3]
                    log_q[jp, :] = qpos
                    log_tq[jp] = clock[0]
                    counters[1] += 1
                counters[0] += 1
        mv[0] = clock[0]
        for j in range(_MEAS_COLS.size):
            mv[j + 1] = row[_MEAS_COLS[j]]
        code = law(mv.ctypes.data, law_f.ctypes.data, law_i.ctypes.data, out.ctypes.data)
        if code != 0:
            return LAW_ERROR, k, code
        for i in range(4):
            if not math.isfinite(out[i]):
                return BAD_OUTPUT, k, i
        for i in range(4):
            dem[i] = out[i]
            demand[i] = min(peak, max(-peak, out[i]))
        ctrl[steer_act] = driver_step(
            drv_kind, drv_p, drv_s, drv_table, control_dt, clock[0], row[_X], row[_Y], qpos[1],
            row[_YAW], row[_SPEED], row[_VY], row[_AX], dvars)
        bad = _physics(step1, step2, mp, dp, n_sub, dt, mjd, frc, act, dvars)
        if bad >= 0:
            return OFF_ROAD, k, bad
        clock[0] += control_dt
        k += 1
        if clock[0] >= clock[1]:
            return PROGRESS, k, 0
    return OK, k, 0


def meas_vector() -> np.ndarray:
    """A scratch measurement vector (N_MEAS)."""
    return np.zeros(N_MEAS)
