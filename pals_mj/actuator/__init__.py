"""The actuator chain between a torque demand and the rocker: today the 25 Hz lag."""

from pals_mj.actuator.lag import RockerActuators

__all__ = ["RockerActuators"]
