"""Force elements written every physics step: tires, nonlinear dampers, drive.

Called between ``mj_step1`` (positions, velocities and their sensors are
current) and ``mj_step2`` (actuation, acceleration, integration). The per-corner
math is one scalar function, :func:`corner_forces`, compiled with numba for the
heightfield and flat roads (the road query :func:`pals_mj.roads.surface_query`
is compiled into the same kernel) and called as plain Python for any other
:class:`RoadSurface` a user supplies. See BENCHMARKS.md for what this buys.

Tire (per wheel, point contact under the wheel centre, see docs/model.md):

* radial: ``F_n = k_t*delta + c_t*delta_dot`` for ``delta > 0`` and ``F_n >= 0``
  (lift-off), ``delta = r0 - (W - p_c).n``; road height and slope come from the
  road surface query, the one source of road height;
* slip: Magic Formula (Pacejka) of the transient slips of a relaxation-length
  tread model ``du/dt = -V_s - |V_x| u / sigma`` (well posed at stand-still),
  friction ellipse for combined slip, rolling resistance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numba
import numpy as np

from . import names
from .params import VehicleParams
from .roads.heightfield import Heightfield, OutsideHeightfieldError, surface_query

__all__ = ["RoadSurface", "FlatSurface", "ForceOptions", "ForceElements", "corner_forces"]


class RoadSurface(Protocol):
    """Road height query: the one source of road height for the tires."""

    def height_and_slope(self, x: float, y: float) -> tuple[float, float, float]:
        """Height h (m) and slopes dh/dx, dh/dy at world (x, y)."""
        ...


class FlatSurface:
    """Flat ground at z = 0."""

    def height_and_slope(self, x: float, y: float) -> tuple[float, float, float]:
        return 0.0, 0.0, 0.0


@dataclass(frozen=True, kw_only=True)
class ForceOptions:
    """Switches for the force elements (tests turn parts off)."""

    dampers: bool = True
    tire_damping: bool = True
    slip_forces: bool = True
    rolling_resistance: float = 0.008
    """Rolling resistance coefficient (-)."""
    low_speed_m_per_s: float = 3.0
    """Below this speed the tread-deflection damping fades in."""


# Parameter vector layout of corner_forces (float64 array).
_R0, _KT, _CT, _MU, _SX, _SY, _CX, _CY, _E, _BX, _BY, _DLOW, _SLIP, _RR, _VLOW = range(15)
# Output row layout per corner.
OUT_FRC = slice(0, 6)  # world force and torque about the wheel centre (xfrc_applied)
OUT_FN, OUT_FX, OUT_FY, OUT_DELTA, OUT_CX, OUT_CY, OUT_CZ, OUT_DAMPER = range(6, 14)
N_OUT = 14


def corner_forces(s, i, h, hx, hy, P, tread, dt, out):
    """Tire forces of corner ``i`` from the force sensors ``s`` (see names.FORCE_SENSORS).

    Writes row ``out[i]`` and updates the tread deflections ``tread[i]``. Pure
    scalar code: numba compiles it; plain Python runs it for custom roads.
    """
    o = 12 * i
    wx, wy, wz = s[o], s[o + 1], s[o + 2]
    ax, ay, az = s[o + 3], s[o + 4], s[o + 5]
    vx, vy, vz = s[o + 6], s[o + 7], s[o + 8]
    ox, oy, oz = s[o + 9], s[o + 10], s[o + 11]
    inv = 1.0 / math.sqrt(1.0 + hx * hx + hy * hy)
    nx, ny, nz = -hx * inv, -hy * inv, inv
    dist = (wz - h) * nz
    delta = P[_R0] - dist
    out[i, OUT_DELTA] = delta
    rx, ry, rz = -dist * nx, -dist * ny, -dist * nz
    out[i, OUT_CX], out[i, OUT_CY], out[i, OUT_CZ] = wx + rx, wy + ry, wz + rz
    if delta <= 0.0:
        for k in range(6):
            out[i, k] = 0.0
        out[i, OUT_FN] = out[i, OUT_FX] = out[i, OUT_FY] = 0.0
        tread[i, 0] = tread[i, 1] = 0.0
        return
    vn = vx * nx + vy * ny + vz * nz
    fn = P[_KT] * delta - P[_CT] * vn
    if fn < 0.0:
        fn = 0.0
    # Velocity of the rigid-wheel point at the contact.
    cvx = vx + oy * rz - oz * ry
    cvy = vy + oz * rx - ox * rz
    cvz = vz + ox * ry - oy * rx
    # Heading f = axis x n, lateral l = n x f.
    fx_, fy_, fz_ = ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx
    fnorm = math.sqrt(fx_ * fx_ + fy_ * fy_ + fz_ * fz_)
    fx_, fy_, fz_ = fx_ / fnorm, fy_ / fnorm, fz_ / fnorm
    lx, ly, lz = ny * fz_ - nz * fy_, nz * fx_ - nx * fz_, nx * fy_ - ny * fx_
    Fx = 0.0
    Fy = 0.0
    if P[_SLIP] > 0.0:
        Vx = vx * fx_ + vy * fy_ + vz * fz_
        Vsx = cvx * fx_ + cvy * fy_ + cvz * fz_
        Vsy = cvx * lx + cvy * ly + cvz * lz
        aVx = abs(Vx)
        # Semi-implicit update of the tread deflections (relaxation length model).
        u = (tread[i, 0] - dt * Vsx) / (1.0 + dt * aVx / P[_SX])
        v = (tread[i, 1] - dt * Vsy) / (1.0 + dt * aVx / P[_SY])
        tread[i, 0], tread[i, 1] = u, v
        # Magic Formula F = D sin(C atan(B x - E (B x - atan(B x)))), written out
        # (numba compiles this function as a unit).
        D = P[_MU] * fn
        E = P[_E]
        bx = P[_BX] * u / P[_SX]
        Fx = D * math.sin(P[_CX] * math.atan(bx - E * (bx - math.atan(bx))))
        by = P[_BY] * v / P[_SY]
        Fy = D * math.sin(P[_CY] * math.atan(by - E * (by - math.atan(by))))
        w = 1.0 - aVx / P[_VLOW]
        if w > 0.0:
            Fx -= P[_DLOW] * w * Vsx
            Fy -= P[_DLOW] * w * Vsy
        ftot = math.sqrt(Fx * Fx + Fy * Fy)
        if ftot > D > 0.0:
            Fx *= D / ftot
            Fy *= D / ftot
        Fx -= P[_RR] * fn * math.tanh(Vx / 0.1)
    out[i, OUT_FN], out[i, OUT_FX], out[i, OUT_FY] = fn, Fx, Fy
    Fwx = Fx * fx_ + Fy * lx + fn * nx
    Fwy = Fx * fy_ + Fy * ly + fn * ny
    Fwz = Fx * fz_ + Fy * lz + fn * nz
    out[i, 0], out[i, 1], out[i, 2] = Fwx, Fwy, Fwz
    out[i, 3] = ry * Fwz - rz * Fwy
    out[i, 4] = rz * Fwx - rx * Fwz
    out[i, 5] = rx * Fwy - ry * Fwx


def damper_force(v, c_low, c_high, v_knee):
    """Digressive damper force (N, + resists extension), as DamperCurve.force."""
    a = abs(v)
    f = c_low * a if a <= v_knee else c_low * v_knee + c_high * (a - v_knee)
    return f if v >= 0.0 else -f


_corner_jit = numba.njit(cache=True)(corner_forces)
_damper_jit = numba.njit(cache=True)(damper_force)
_surface_jit = numba.njit(cache=True)(surface_query)


@numba.njit(cache=True)
def _apply_kernel(sensordata, sidx, table, nrow, ncol, x0, y0, dx, dy, flat, P, tread, dt,
                  out, dampers, use_dampers, xfrc, wheel_ids, ctrl, damper_ids, drive_ids,
                  drive_tq):
    """All four corners on a heightfield (or flat ground); returns -1 or a wheel off the road."""
    s = np.empty(sidx.shape[0])
    for k in range(sidx.shape[0]):
        s[k] = sensordata[sidx[k]]
    bad = -1
    for i in range(4):
        if flat:
            h = hx = hy = 0.0
        else:
            h, hx, hy, ok = _surface_jit(table, nrow, ncol, x0, y0, dx, dy, s[12 * i],
                                         s[12 * i + 1])
            if not ok:
                bad = i
                continue
        _corner_jit(s, i, h, hx, hy, P, tread, dt, out)
        for k in range(6):
            xfrc[wheel_ids[i], k] = out[i, k]
    for i in range(4):
        f = 0.0
        if use_dampers:
            f = _damper_jit(s[48 + i], dampers[i, 0], dampers[i, 1], dampers[i, 2])
        out[i, OUT_DAMPER] = f
        ctrl[damper_ids[i]] = -f
        ctrl[drive_ids[i]] = 0.25 * drive_tq
    return bad


class ForceElements:
    """Tires, dampers and drive torque of the car; owns the tread states."""

    def __init__(
        self,
        model: mujoco.MjModel,
        vp: VehicleParams,
        road: RoadSurface,
        options: ForceOptions | None = None,
    ):
        self.m = model
        self.vp = vp
        self.road = road
        self.opt = opt = options or ForceOptions()
        t = vp.tire
        P = np.zeros(15)
        P[_R0], P[_KT] = t.unloaded_radius_m, t.stiffness_N_per_m
        P[_CT] = t.damping_Ns_per_m if opt.tire_damping else 0.0
        P[_MU], P[_SX], P[_SY] = t.mu, t.relaxation_length_long_m, t.relaxation_length_lat_m
        P[_CX], P[_CY], P[_E] = t.shape_longitudinal, t.shape_lateral, t.curvature
        P[_BX] = t.longitudinal_stiffness_per_load / (t.shape_longitudinal * t.mu)
        P[_BY] = t.cornering_stiffness_per_load / (t.shape_lateral * t.mu)
        P[_DLOW], P[_SLIP] = t.low_speed_damping_Ns_per_m, 1.0 if opt.slip_forces else 0.0
        P[_RR], P[_VLOW] = opt.rolling_resistance, opt.low_speed_m_per_s
        self.P = P
        self.kt = t.stiffness_N_per_m
        self.dampers = np.array(
            [[c.c_low_Ns_per_m, c.c_high_Ns_per_m, c.v_knee_m_per_s]
             for c in (vp.axle(i).damper for i in range(4))]
        )
        self.wheel_body = np.array([model.body(n).id for n in names.WHEEL_BODIES])
        self.damper_act = np.array([model.actuator(n).id for n in names.DAMPERS])
        self.drive_act = np.array([model.actuator(n).id for n in names.DRIVES])
        adr = []
        for n in names.FORCE_SENSORS:
            s = model.sensor(n)
            adr.extend(range(int(s.adr[0]), int(s.adr[0]) + int(s.dim[0])))
        self.sensor_idx = np.array(adr, dtype=np.int64)
        self.tread = np.zeros((4, 2))  # longitudinal, lateral tread deflection (m)
        self.out = np.zeros((4, N_OUT))
        self.drive_torque_Nm = 0.0
        if isinstance(road, Heightfield):
            self._surface = road.surface_table()
            self._table = np.frombuffer(self._surface[0], dtype=np.float64)
            self._flat = False
        elif isinstance(road, FlatSurface):
            self._surface = (None, 2, 2, 0.0, 0.0, 1.0, 1.0)
            self._table = np.zeros(4)
            self._flat = True
        else:
            self._surface = None  # a user's surface: plain-Python path

    # Last computed values (views of one row each, corner order FL..RR).
    @property
    def normal_force(self) -> np.ndarray:
        return self.out[:, OUT_FN]

    @property
    def fx(self) -> np.ndarray:
        return self.out[:, OUT_FX]

    @property
    def fy(self) -> np.ndarray:
        return self.out[:, OUT_FY]

    @property
    def deflection(self) -> np.ndarray:
        return self.out[:, OUT_DELTA]

    @property
    def damper_force(self) -> np.ndarray:
        return self.out[:, OUT_DAMPER]

    @property
    def contact(self) -> np.ndarray:
        """Contact points (4, 3), world (m)."""
        return self.out[:, OUT_CX : OUT_CZ + 1]

    def reset(self) -> None:
        self.tread[:] = 0.0

    def apply(self, d: mujoco.MjData, dt: float) -> None:
        """Compute and write all force elements for the current state."""
        if self._surface is None:
            self._apply_python(d, dt)
            return
        _, nrow, ncol, x0, y0, dx, dy = self._surface
        bad = _apply_kernel(
            d.sensordata, self.sensor_idx, self._table, nrow, ncol, x0, y0, dx, dy,
            self._flat, self.P, self.tread, dt, self.out, self.dampers, self.opt.dampers,
            d.xfrc_applied, self.wheel_body, d.ctrl, self.damper_act, self.drive_act,
            self.drive_torque_Nm,
        )
        if bad >= 0:
            o = 12 * bad
            x = float(d.sensordata[self.sensor_idx[o]])
            y = float(d.sensordata[self.sensor_idx[o + 1]])
            self.road.height_and_slope(x, y)  # raises the road's own error with the ranges
            raise OutsideHeightfieldError(f"wheel {bad} left the road at x={x}, y={y}")

    def _apply_python(self, d: mujoco.MjData, dt: float) -> None:
        s = d.sensordata[self.sensor_idx]
        for i in range(4):
            h, hx, hy = self.road.height_and_slope(float(s[12 * i]), float(s[12 * i + 1]))
            corner_forces(s, i, h, hx, hy, self.P, self.tread, dt, self.out)
        d.xfrc_applied[self.wheel_body] = self.out[:, OUT_FRC]
        for i in range(4):
            c = self.dampers[i]
            f = damper_force(float(s[48 + i]), c[0], c[1], c[2]) if self.opt.dampers else 0.0
            self.out[i, OUT_DAMPER] = f
            d.ctrl[self.damper_act[i]] = -f
            d.ctrl[self.drive_act[i]] = 0.25 * self.drive_torque_Nm

    def tire_potential_energy(self) -> float:
        """Elastic energy stored in the radial tire springs (J), for energy checks."""
        dl = np.maximum(self.deflection, 0.0)
        return float(0.5 * self.kt * np.sum(dl * dl))
