"""Force elements written every physics step: tires, nonlinear dampers, drive.

Called between ``mj_step1`` (positions, velocities and their sensors are
current) and ``mj_step2`` (actuation, acceleration, integration). Scalar
``math`` code on Python floats: on 4 corners it is cheaper than numpy's
per-call overhead on tiny arrays (see BENCHMARKS.md).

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
import numpy as np

from . import names
from .params import VehicleParams

__all__ = ["RoadSurface", "FlatSurface", "ForceOptions", "ForceElements"]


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


def _mf(x: float, B: float, C: float, D: float, E: float) -> float:
    bx = B * x
    return D * math.sin(C * math.atan(bx - E * (bx - math.atan(bx))))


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
        self.opt = options or ForceOptions()
        t = vp.tire
        self.r0 = t.unloaded_radius_m
        self.kt = t.stiffness_N_per_m
        self.ct = t.damping_Ns_per_m if self.opt.tire_damping else 0.0
        self.mu = t.mu
        self.sig_x, self.sig_y = t.relaxation_length_long_m, t.relaxation_length_lat_m
        self.Cx, self.Cy, self.E = t.shape_longitudinal, t.shape_lateral, t.curvature
        self.Bx = t.longitudinal_stiffness_per_load / (self.Cx * self.mu)
        self.By = t.cornering_stiffness_per_load / (self.Cy * self.mu)
        self.d_low = t.low_speed_damping_Ns_per_m
        self.dampers = [vp.axle(i).damper for i in range(4)]
        self.wheel_body = [model.body(n).id for n in names.WHEEL_BODIES]
        self.damper_act = [model.actuator(n).id for n in names.DAMPERS]
        self.drive_act = [model.actuator(n).id for n in names.DRIVES]
        adr = []
        for n in names.FORCE_SENSORS:
            s = model.sensor(n)
            adr.extend(range(int(s.adr[0]), int(s.adr[0]) + int(s.dim[0])))
        self.sensor_idx = np.array(adr, dtype=np.intp)
        self.u = [0.0] * 4  # longitudinal tread deflection (m)
        self.v = [0.0] * 4  # lateral tread deflection (m)
        self.drive_torque_Nm = 0.0
        # Last computed values, for logging (lists of 4).
        self.normal_force = [0.0] * 4
        self.fx = [0.0] * 4
        self.fy = [0.0] * 4
        self.deflection = [0.0] * 4
        self.damper_force = [0.0] * 4
        self.contact = [(0.0, 0.0, 0.0)] * 4
        self._frc = np.zeros((4, 6))

    def reset(self) -> None:
        self.u = [0.0] * 4
        self.v = [0.0] * 4

    def apply(self, d: mujoco.MjData, dt: float) -> None:
        """Compute and write all force elements for the current state."""
        s = d.sensordata[self.sensor_idx].tolist()
        frc = self._frc
        opt = self.opt
        for i in range(4):
            o = 12 * i
            wx, wy, wz = s[o], s[o + 1], s[o + 2]
            ax, ay, az = s[o + 3], s[o + 4], s[o + 5]
            vx, vy, vz = s[o + 6], s[o + 7], s[o + 8]
            ox, oy, oz = s[o + 9], s[o + 10], s[o + 11]
            h, hx, hy = self.road.height_and_slope(wx, wy)
            inv = 1.0 / math.sqrt(1.0 + hx * hx + hy * hy)
            nx, ny, nz = -hx * inv, -hy * inv, inv
            dist = (wz - h) * nz
            delta = self.r0 - dist
            self.deflection[i] = delta
            if delta <= 0.0:
                self.normal_force[i] = self.fx[i] = self.fy[i] = 0.0
                self.u[i] = self.v[i] = 0.0
                frc[i] = 0.0
                continue
            vn = vx * nx + vy * ny + vz * nz
            fn = self.kt * delta - self.ct * vn
            if fn < 0.0:
                fn = 0.0
            # Contact point and its velocity (rigid wheel point under the centre).
            rx, ry, rz = -dist * nx, -dist * ny, -dist * nz
            cvx = vx + oy * rz - oz * ry
            cvy = vy + oz * rx - ox * rz
            cvz = vz + ox * ry - oy * rx
            # Heading f = axis x n, lateral l = n x f.
            fx_, fy_, fz_ = ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx
            fnorm = math.sqrt(fx_ * fx_ + fy_ * fy_ + fz_ * fz_)
            fx_, fy_, fz_ = fx_ / fnorm, fy_ / fnorm, fz_ / fnorm
            lx, ly, lz = ny * fz_ - nz * fy_, nz * fx_ - nx * fz_, nx * fy_ - ny * fx_
            Fx = Fy = 0.0
            if opt.slip_forces:
                Vx = vx * fx_ + vy * fy_ + vz * fz_
                Vsx = cvx * fx_ + cvy * fy_ + cvz * fz_
                Vsy = cvx * lx + cvy * ly + cvz * lz
                aVx = abs(Vx)
                # Semi-implicit update of the tread deflections.
                u = (self.u[i] - dt * Vsx) / (1.0 + dt * aVx / self.sig_x)
                v = (self.v[i] - dt * Vsy) / (1.0 + dt * aVx / self.sig_y)
                self.u[i], self.v[i] = u, v
                D = self.mu * fn
                Fx = _mf(u / self.sig_x, self.Bx, self.Cx, D, self.E)
                Fy = _mf(v / self.sig_y, self.By, self.Cy, D, self.E)
                w = 1.0 - aVx / opt.low_speed_m_per_s
                if w > 0.0:
                    Fx -= self.d_low * w * Vsx
                    Fy -= self.d_low * w * Vsy
                ftot = math.hypot(Fx, Fy)
                if ftot > D > 0.0:
                    Fx *= D / ftot
                    Fy *= D / ftot
                Fx -= opt.rolling_resistance * fn * math.tanh(Vx / 0.1)
            self.normal_force[i], self.fx[i], self.fy[i] = fn, Fx, Fy
            Fwx = Fx * fx_ + Fy * lx + fn * nx
            Fwy = Fx * fy_ + Fy * ly + fn * ny
            Fwz = Fx * fz_ + Fy * lz + fn * nz
            self.contact[i] = (wx + rx, wy + ry, wz + rz)
            frc[i, 0], frc[i, 1], frc[i, 2] = Fwx, Fwy, Fwz
            frc[i, 3] = ry * Fwz - rz * Fwy
            frc[i, 4] = rz * Fwx - rx * Fwz
            frc[i, 5] = rx * Fwy - ry * Fwx
        d.xfrc_applied[self.wheel_body] = frc
        # Nonlinear dampers along the struts (tendon velocity, + = extension).
        ctrl = d.ctrl
        if opt.dampers:
            for i in range(4):
                f = self.dampers[i].force(s[48 + i])
                self.damper_force[i] = f
                ctrl[self.damper_act[i]] = -f
        else:
            for i in range(4):
                ctrl[self.damper_act[i]] = 0.0
        tq = 0.25 * self.drive_torque_Nm
        for i in range(4):
            ctrl[self.drive_act[i]] = tq

    def tire_potential_energy(self) -> float:
        """Elastic energy stored in the radial tire springs (J), for energy checks."""
        return sum(0.5 * self.kt * max(0.0, dl) ** 2 for dl in self.deflection)
