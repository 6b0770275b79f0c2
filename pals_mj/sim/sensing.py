"""The sensor layer: one compiled kernel fills a row of every logged signal.

Run once per control step. The row is both what the controller's
:class:`~pals_mj.interface.Measurements` are built from and what is logged, so
the two can never disagree. Layout: :data:`SCALAR_SIGNALS` then
:data:`CORNER_SIGNALS` (4 columns each, corner order FL, FR, RL, RR).
"""

from __future__ import annotations

import numba
import numpy as np

from pals_mj.conventions import (
    COLUMNS,
    CORNER_SIGNALS,
    N_COLUMNS,
    OUT_CZ,
    OUT_DAMPER,
    OUT_DELTA,
    OUT_FN,
    OUT_FX,
    OUT_FY,
    SCALAR_SIGNALS,
    quat_to_rpy,
)

__all__ = ["SCALAR_SIGNALS", "CORNER_SIGNALS", "COLUMNS", "N_COLUMNS", "sense"]

_rpy = numba.njit(cache=True)(quat_to_rpy)
_S = {n: COLUMNS[n] for n in SCALAR_SIGNALS}
_C = {n: COLUMNS[n].start for n in CORNER_SIGNALS}
# Integer offsets as module constants (numba folds globals).
_X, _SPEED, _HEAVE, _HVEL, _HACC = _S["x"], _S["speed"], _S["heave"], _S["heave_vel"], _S[
    "heave_acc"]
_PITCH, _ROLL, _YAW = _S["pitch"], _S["roll"], _S["yaw"]
_PRATE, _RRATE, _YRATE = _S["pitch_rate"], _S["roll_rate"], _S["yaw_rate"]
_PACC, _RACC, _LAT, _LON = _S["pitch_acc"], _S["roll_acc"], _S["lateral_acc"], _S[
    "longitudinal_acc"]
_DRIVE, _GAP = _S["drive_torque"], _S["loop_gap"]
_Y, _VLAT, _BETA_SLIP, _SWA, _BRAKE = (_S["y"], _S["lateral_vel"], _S["sideslip"],
                                       _S["steering_wheel_angle"], _S["brake_torque"])
#: Below this forward speed the sideslip is reported as 0 (m/s).
SIDESLIP_MIN_SPEED_M_PER_S = 1.0
_DEFL, _TDEFL, _LOAD, _FX, _FY = (_C["susp_defl"], _C["tire_defl"], _C["tire_load"],
                                  _C["tire_fx"], _C["tire_fy"])
_RANG, _DEM, _TQ, _DAMP, _SVEL, _ROAD, _BETA = (
    _C["rocker_angle"], _C["torque_demand"], _C["rocker_torque"], _C["damper_force"],
    _C["strut_vel"], _C["road_height"], _C["beta"])
_BATT = _C["battery_power"]


@numba.njit(cache=True)
def sense(qpos, qvel, qacc, xpos, xmat, sensordata, efc_pos, ne, chassis, wheels, design_z,
          tire_static, rocker_qadr, strut_idx, beta_s, beta_tab, forces_out, torque, demand,
          drive_torque, z0, battery_power, row, steering_wheel_angle=0.0, brake_torque=0.0):
    """Fill ``row`` (N_COLUMNS) from the MuJoCo state and the force elements' outputs.

    Accelerations are MuJoCo's ``qacc`` of the last step (one physics step old).
    ``forces_out`` is :attr:`pals_mj.physics.forces.ForceElements.out`
    (layout in :mod:`pals_mj.conventions`).
    """
    row[_ROLL], row[_PITCH], row[_YAW] = _rpy(qpos[3], qpos[4], qpos[5], qpos[6])
    R = xmat[chassis]  # row-major 3x3
    pc = xpos[chassis]
    row[_X] = qpos[0]
    row[_HEAVE] = qpos[2] - z0
    row[_HVEL] = qvel[2]
    row[_HACC] = qacc[2]
    row[_SPEED] = R[0] * qvel[0] + R[3] * qvel[1] + R[6] * qvel[2]
    row[_LON] = R[0] * qacc[0] + R[3] * qacc[1] + R[6] * qacc[2]
    row[_LAT] = R[1] * qacc[0] + R[4] * qacc[1] + R[7] * qacc[2]
    row[_RRATE], row[_PRATE], row[_YRATE] = qvel[3], qvel[4], qvel[5]
    row[_RACC], row[_PACC] = qacc[3], qacc[4]
    row[_DRIVE] = drive_torque
    row[_Y] = qpos[1]
    vlat = R[1] * qvel[0] + R[4] * qvel[1] + R[7] * qvel[2]
    row[_VLAT] = vlat
    row[_BETA_SLIP] = (np.arctan2(vlat, row[_SPEED])
                       if row[_SPEED] > SIDESLIP_MIN_SPEED_M_PER_S else 0.0)
    row[_SWA] = steering_wheel_angle
    row[_BRAKE] = brake_torque
    gap = 0.0
    for k in range(ne):
        a = abs(efc_pos[k])
        if a > gap:
            gap = a
    row[_GAP] = gap
    for i in range(4):
        b = wheels[i]
        dx, dy, dz = xpos[b, 0] - pc[0], xpos[b, 1] - pc[1], xpos[b, 2] - pc[2]
        defl = R[2] * dx + R[5] * dy + R[8] * dz - design_z[i]
        row[_DEFL + i] = defl
        row[_TDEFL + i] = forces_out[i, OUT_DELTA] - tire_static[i]
        row[_LOAD + i] = forces_out[i, OUT_FN]
        row[_FX + i] = forces_out[i, OUT_FX]
        row[_FY + i] = forces_out[i, OUT_FY]
        row[_DAMP + i] = forces_out[i, OUT_DAMPER]
        row[_ROAD + i] = forces_out[i, OUT_CZ]
        row[_RANG + i] = qpos[rocker_qadr[i]]
        row[_DEM + i] = demand[i]
        row[_TQ + i] = torque[i]
        row[_BATT + i] = battery_power[i]
        row[_SVEL + i] = sensordata[strut_idx[i]]
        row[_BETA + i] = np.interp(defl, beta_s, beta_tab[0 if i < 2 else 1])
