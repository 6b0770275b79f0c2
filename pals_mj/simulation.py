"""The simulation core: plant, force elements, sensors, driver and one controller.

Physics step (``physics_dt_s``)::

    mj_step1 -> force elements (tires, dampers, drive) + actuator chain -> mj_step2

Control step (every ``control_dt_s``, an integer number of physics steps):
measurements -> ``controller.step`` -> torque demands; the driver's speed loop;
logging; divergence checks. The plant knows nothing of the controller beyond
the :class:`pals_mj.interface.Controller` protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import names
from .actuator import RockerActuators
from .driver import Driver, DriverParams
from .forces import FlatSurface, ForceElements, ForceOptions, RoadSurface
from .interface import Controller, Measurements
from .kinematics import CornerKinematics
from .model import load_model
from .params import CORNERS, ParameterError, VehicleParams, check_range
from .sensing import COLUMNS, CORNER_SIGNALS, N_COLUMNS, SCALAR_SIGNALS, sense

__all__ = [
    "SimConfig", "Simulation", "SimulationDiverged", "RunResult", "quat_to_rpy",
    "SCALAR_SIGNALS", "CORNER_SIGNALS",
]


class SimulationDiverged(RuntimeError):
    """The state blew up; carries the time and a snapshot of the state."""

    def __init__(self, t: float, reason: str, state: dict):
        self.t, self.reason, self.state = t, reason, state
        detail = ", ".join(f"{k}={v}" for k, v in state.items())
        super().__init__(f"simulation diverged at t = {t:.4f} s: {reason} ({detail})")


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Run settings. Times in seconds, speed in km/h."""

    duration_s: float = 5.0
    speed_kmh: float = 20.0
    physics_dt_s: float = 0.001
    control_dt_s: float = 0.001
    log_dt_s: float = 0.001
    """Signal logging period; a multiple of control_dt_s."""
    pose_dt_s: float = 0.01
    """qpos logging period for replay/rendering; a multiple of log_dt_s."""
    settle_s: float = 1.5
    """Stand-still settling before the run starts (not recorded)."""
    x_start_m: float = 0.0
    """World x of the sprung-mass centre at t = 0."""
    driver: DriverParams = field(default_factory=DriverParams)
    forces: ForceOptions = field(default_factory=ForceOptions)
    check_dt_s: float = 0.01
    """Divergence/warning check period (s); a run stops within this of blowing up."""
    max_velocity: float = 500.0
    """Divergence bound on |qvel| (m/s or rad/s; wheel spin excluded)."""

    def __post_init__(self) -> None:
        check = check_range
        check("duration_s", self.duration_s, 1e-3, 36000.0)
        check("speed_kmh", self.speed_kmh, 0.0, 250.0)
        check("physics_dt_s", self.physics_dt_s, 1e-5, 5e-3)
        check("control_dt_s", self.control_dt_s, self.physics_dt_s, 0.1)
        check("log_dt_s", self.log_dt_s, self.control_dt_s, 1.0)
        check("pose_dt_s", self.pose_dt_s, self.log_dt_s, 1.0)
        check("settle_s", self.settle_s, 0.0, 60.0)
        check("check_dt_s", self.check_dt_s, self.control_dt_s, 1.0)
        check("x_start_m", self.x_start_m, -1e5, 1e5)
        for n, a, b in (
            ("control_dt_s", self.control_dt_s, self.physics_dt_s),
            ("log_dt_s", self.log_dt_s, self.control_dt_s),
            ("pose_dt_s", self.pose_dt_s, self.log_dt_s),
        ):
            r = a / b
            if abs(r - round(r)) > 1e-6:
                raise ParameterError(f"{n} = {a} must be an integer multiple of {b}")

    @property
    def speed_m_per_s(self) -> float:
        return self.speed_kmh / 3.6


def quat_to_rpy(q) -> tuple[float, float, float]:
    """MuJoCo quaternion (w, x, y, z) -> ISO roll, pitch, yaw (Z-Y-X intrinsic)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


@dataclass
class RunResult:
    """Time series of one run plus its metadata (see docs/outputs.md)."""

    signals: dict[str, np.ndarray]
    meta: dict

    def __getitem__(self, key: str) -> np.ndarray:
        return self.signals[key]


class Simulation:
    """One car, one road, one controller."""

    def __init__(
        self,
        vp: VehicleParams | None = None,
        controller: Controller | None = None,
        config: SimConfig | None = None,
        road: RoadSurface | None = None,
        heightfield=None,
    ):
        from .controllers.passive import PassiveController

        self.vp = vp or VehicleParams()
        self.cfg = config or SimConfig()
        self.controller = controller or PassiveController()
        if not isinstance(self.controller, Controller):
            raise TypeError("controller must implement pals_mj.interface.Controller")
        self.road = road if road is not None else (heightfield or FlatSurface())
        self.model = load_model(self.vp, heightfield)
        self.model.opt.timestep = self.cfg.physics_dt_s
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.forces = ForceElements(m, self.vp, self.road, self.cfg.forces)
        self.actuators = RockerActuators(self.vp.actuator, self.cfg.physics_dt_s)
        self.chassis = m.body(names.CHASSIS).id
        self.wheel = [m.body(n).id for n in names.WHEEL_BODIES]
        self.rocker_qadr = [int(m.joint(n).qposadr[0]) for n in names.ROCKER_JOINTS]
        self.wheel_dofadr = [int(m.joint(n).dofadr[0]) for n in names.WHEEL_JOINTS]
        self.rocker_act = [m.actuator(n).id for n in names.ROCKER_MOTORS]
        self.steer_act = m.actuator(names.STEERING).id
        # Design geometry: wheel centres in the chassis frame, tire static deflection.
        mujoco.mj_resetDataKeyframe(m, self.data, 0)
        mujoco.mj_forward(m, self.data)
        d = self.data
        R0 = d.xmat[self.chassis].reshape(3, 3)
        self.wheel_design_local = [
            R0.T @ (d.xpos[b] - d.xpos[self.chassis]) for b in self.wheel
        ]
        nominal = self.vp.with_payload(self.vp.sprung_mass_nominal_kg)
        self.tire_static_defl = [
            nominal.static_tire_load_N(i) / self.vp.tire.stiffness_N_per_m for i in range(4)
        ]
        self._wheel_design_z = np.array([w[2] for w in self.wheel_design_local])
        self._tire_static_defl = np.array(self.tire_static_defl)
        self._rocker_qadr_arr = np.array(self.rocker_qadr)
        self._strut_idx = self.forces.sensor_idx[48:52]
        self._wheel_ids = np.array(self.wheel)
        self._row = np.zeros(N_COLUMNS)
        self._demand = np.zeros(4)
        self._z0 = 0.0
        # beta maps from the planar kinematics (the MJCF shares its hardpoints).
        self._beta_s = np.linspace(-0.1, 0.1, 81)
        self._beta_tab = []
        for ax in (self.vp.front, self.vp.rear):
            k = CornerKinematics(ax, self.vp)
            self._beta_tab.append(np.array([k.beta(s) for s in self._beta_s]))
        self._beta_tab = np.array(self._beta_tab)
        self.t = 0.0

    # ------------------------------------------------------------------ setup
    def reset(self) -> None:
        """Design pose at x_start, settle at stand-still, then launch at speed."""
        m, d, cfg = self.model, self.data, self.cfg
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[0] = cfg.x_start_m
        self.forces.reset()
        self.actuators.reset()
        self.forces.drive_torque_Nm = 0.0
        n_settle = int(round(cfg.settle_s / cfg.physics_dt_s))
        for _ in range(n_settle):
            self._physics_step()
        # Launch: chassis forward speed, wheels rolling at their loaded radius.
        v = cfg.speed_m_per_s
        d.qvel[:] = 0.0
        d.qvel[0] = v
        for i, b in enumerate(self.wheel):
            h = self.road.height_and_slope(d.xpos[b][0], d.xpos[b][1])[0]
            d.qvel[self.wheel_dofadr[i]] = v / max(0.05, d.xpos[b][2] - h)
        self.forces.reset()
        mujoco.mj_forward(m, d)
        self.driver = Driver(cfg.driver, self.vp.wheelbase_m, cfg.speed_m_per_s)
        self.t = 0.0
        reset = getattr(self.controller, "reset", None)
        if reset is not None:
            reset(cfg.control_dt_s)

    def _physics_step(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        self.forces.apply(d, self.cfg.physics_dt_s)
        tq = self.actuators.step()
        for i in range(4):
            d.ctrl[self.rocker_act[i]] = tq[i]
        mujoco.mj_step2(m, d)

    # ------------------------------------------------------------- sensing
    def sense(self, demand=None) -> np.ndarray:
        """Fill and return the signal row of the current state (see pals_mj.sensing)."""
        d = self.data
        sense(
            d.qpos, d.qvel, d.qacc, d.xpos, d.xmat, d.sensordata, d.efc_pos, int(d.ne),
            self.chassis, self._wheel_ids, self._wheel_design_z, self._tire_static_defl,
            self._rocker_qadr_arr, self._strut_idx, self._beta_s, self._beta_tab,
            self.forces.out, np.asarray(self.actuators.torque),
            self._demand if demand is None else demand, self.forces.drive_torque_Nm,
            self._z0, self._row,
        )
        return self._row

    def measure(self) -> Measurements:
        """The controller's measurements at the current state (see interface).

        Positions and velocities are those after the last physics step; the
        accelerations (``qacc``) are those MuJoCo computed for that step, i.e.
        one physics step old (1 ms by default).
        """
        r = self.sense().copy()
        c = COLUMNS
        return Measurements(
            t=self.t,
            heave_acc=float(r[c["heave_acc"]]),
            pitch_acc=float(r[c["pitch_acc"]]),
            roll_acc=float(r[c["roll_acc"]]),
            pitch=float(r[c["pitch"]]),
            roll=float(r[c["roll"]]),
            pitch_rate=float(r[c["pitch_rate"]]),
            roll_rate=float(r[c["roll_rate"]]),
            heave_vel=float(r[c["heave_vel"]]),
            susp_defl=r[c["susp_defl"]],
            tire_defl=r[c["tire_defl"]],
            rocker_angle=r[c["rocker_angle"]],
            rocker_torque=r[c["rocker_torque"]],
            beta=r[c["beta"]],
            speed=float(r[c["speed"]]),
            lateral_acc=float(r[c["lateral_acc"]]),
            longitudinal_acc=float(r[c["longitudinal_acc"]]),
        )

    def loop_gap(self) -> float:
        """Largest loop-closure (equality constraint) violation (m)."""
        d = self.data
        ne = int(d.ne)
        return float(np.max(np.abs(d.efc_pos[:ne]))) if ne else 0.0

    def _check(self) -> None:
        d = self.data
        counts = d.warning.number
        if counts.any():
            w = int(np.argmax(counts > 0))
            raise SimulationDiverged(
                self.t, f"MuJoCo warning {mujoco.mjtWarning(w).name}", self._snapshot()
            )
        v = np.abs(d.qvel)
        v[self.wheel_dofadr] = 0.0
        if not np.all(np.isfinite(d.qpos)) or not np.all(np.isfinite(d.qvel)):
            raise SimulationDiverged(self.t, "non-finite state", self._snapshot())
        if v.max() > self.cfg.max_velocity:
            j = int(np.argmax(v))
            joint = self.model.joint(int(self.model.dof_jntid[j])).name
            raise SimulationDiverged(
                self.t,
                f"|qvel[{j}]| (joint {joint}) = {v[j]:.3g} exceeds {self.cfg.max_velocity}",
                self._snapshot(),
            )
        z = d.xpos[self.chassis][2]
        if not (0.1 < z < 3.0):
            raise SimulationDiverged(self.t, f"chassis height {z:.3f} m left (0.1, 3) m",
                                     self._snapshot())

    def _snapshot(self) -> dict:
        d = self.data
        roll, pitch, yaw = quat_to_rpy(d.qpos[3:7])
        return {
            "chassis_pos_m": np.round(d.qpos[0:3], 4).tolist(),
            "roll_pitch_yaw_rad": [round(roll, 4), round(pitch, 4), round(yaw, 4)],
            "chassis_vel": np.round(d.qvel[0:6], 3).tolist(),
            "tire_load_N": [round(float(f), 1) for f in self.forces.normal_force],
            "max_abs_qvel": float(np.max(np.abs(d.qvel))),
        }

    # ----------------------------------------------------------------- run
    def run(self, progress=None) -> RunResult:
        """Reset, settle, and simulate ``duration_s``; return the logged signals.

        ``progress``: optional callable ``progress(t, duration)`` called ~1 Hz sim time.
        """
        cfg = self.cfg
        self.reset()
        m, d = self.model, self.data
        n_sub = int(round(cfg.control_dt_s / cfg.physics_dt_s))
        log_every = int(round(cfg.log_dt_s / cfg.control_dt_s))
        pose_every = int(round(cfg.pose_dt_s / cfg.log_dt_s))
        n_ctrl = int(round(cfg.duration_s / cfg.control_dt_s))
        n_log = n_ctrl // log_every + 1
        n_pose = (n_log - 1) // pose_every + 1
        rows = np.zeros((n_log, N_COLUMNS))
        t_log = np.zeros(n_log)
        qpos_log = np.zeros((n_pose, m.nq))
        t_pose = np.zeros(n_pose)
        self._z0 = float(d.qpos[2])
        self._demand = np.zeros(4)
        next_progress = 1.0
        il = ip = 0
        check_every = max(1, int(round(cfg.check_dt_s / cfg.control_dt_s)))
        yaw_col, x_col = COLUMNS["yaw"], COLUMNS["x"]
        for k in range(n_ctrl + 1):
            meas = self.measure()
            if k % check_every == 0 or k == n_ctrl:
                self._check()
            if k % log_every == 0 and il < n_log:
                t_log[il] = self.t
                rows[il] = self._row
                if il % pose_every == 0 and ip < n_pose:
                    qpos_log[ip] = d.qpos
                    t_pose[ip] = self.t
                    ip += 1
                il += 1
            if k == n_ctrl:
                break
            demand = np.asarray(self.controller.step(meas), dtype=float)
            if demand.shape != (4,) or not np.all(np.isfinite(demand)):
                raise ValueError(
                    f"controller {self.controller.name!r} returned {demand!r}: "
                    "expected 4 finite rocker torques (N m)"
                )
            self._demand = demand
            self.actuators.set_demand(demand)
            torque, rack = self.driver.step(cfg.control_dt_s, self._row[x_col], d.qpos[1],
                                            self._row[yaw_col], meas.speed)
            self.forces.drive_torque_Nm = torque
            d.ctrl[self.steer_act] = rack
            for _ in range(n_sub):
                self._physics_step()
            self.t += cfg.control_dt_s
            if progress is not None and self.t >= next_progress:
                progress(self.t, cfg.duration_s)
                next_progress += 1.0
        S = {k: rows[:, COLUMNS[k]] for k in SCALAR_SIGNALS}
        C = {k: rows[:, COLUMNS[k]] for k in CORNER_SIGNALS}
        signals = {"t": t_log, **S, **C, "qpos": qpos_log, "t_pose": t_pose}
        meta = {
            "corners": list(CORNERS),
            "sprung_mass_kg": self.vp.sprung_mass_kg,
            "controller": getattr(self.controller, "name", type(self.controller).__name__),
            "config": {
                k: getattr(cfg, k)
                for k in ("duration_s", "speed_kmh", "physics_dt_s", "control_dt_s", "log_dt_s",
                          "pose_dt_s", "settle_s", "x_start_m")
            },
            "mujoco_version": mujoco.__version__,
        }
        return RunResult(signals=signals, meta=meta)
