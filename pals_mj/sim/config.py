"""Run settings of one simulation, validated at the edge."""

from __future__ import annotations

from dataclasses import dataclass, field

from pals_mj.drivers.straight import DriverParams
from pals_mj.physics.forces import ForceOptions
from pals_mj.sim.sensors import SensorSpec
from pals_mj.vehicle.params import ParameterError, check_range

__all__ = ["SimConfig"]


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
    sensors: SensorSpec = field(default_factory=SensorSpec)
    """Noise and delay of what the controller measures (none by default)."""
    max_loop_gap_m: float = 1e-4
    """Bound on the loop-closure gap (m): beyond it the linkage is no longer the
    model's (a road too rough for the speed, docs/roads.md) and the run stops."""
    compiled_loop: bool = True
    """Run the control periods in the compiled kernel (:mod:`pals_mj.sim.compiled`)
    where every part of the run has a compiled form; False: always the Python loop.
    Both give the same run (tests/test_compiled_loop.py)."""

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
        check("max_velocity", self.max_velocity, 0.0, 1e6, lo_open=True)
        check("max_loop_gap_m", self.max_loop_gap_m, 0.0, 0.1, lo_open=True)
        for n, a, b in (
            ("control_dt_s", self.control_dt_s, self.physics_dt_s),
            ("log_dt_s", self.log_dt_s, self.control_dt_s),
            ("pose_dt_s", self.pose_dt_s, self.log_dt_s),
        ):
            r = a / b
            if abs(r - round(r)) > 1e-6:
                raise ParameterError(f"{n} = {a} must be an integer multiple of {b}")
        if not isinstance(self.driver, DriverParams):
            raise ParameterError(f"driver = {self.driver!r} must be a DriverParams")
        if not isinstance(self.sensors, SensorSpec):
            raise ParameterError(f"sensors = {self.sensors!r} must be a SensorSpec")
        if not isinstance(self.compiled_loop, bool):
            raise ParameterError(f"compiled_loop = {self.compiled_loop!r} must be True or False")
        if not isinstance(self.forces, ForceOptions):
            raise ParameterError(f"forces = {self.forces!r} must be a ForceOptions")

    @property
    def speed_m_per_s(self) -> float:
        return self.speed_kmh / 3.6
