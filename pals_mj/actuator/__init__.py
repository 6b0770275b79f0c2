"""The actuator chain between a torque demand and the rocker (docs/actuator.md).

``lag``: the paper's 25 Hz first-order torque lag and peak clip; ``pmsm``: the
d-q PMSM drive with its limits and the battery power it draws.
"""

from pals_mj.actuator.lag import RockerActuators
from pals_mj.actuator.pmsm import PMSMDrive
from pals_mj.vehicle.params import ActuatorParams

__all__ = ["RockerActuators", "PMSMDrive", "make_actuator"]


def make_actuator(params: ActuatorParams, dt: float) -> RockerActuators | PMSMDrive:
    """The actuator model ``params.drive`` names, stepping every ``dt`` seconds."""
    return PMSMDrive(params, dt) if params.drive == "pmsm" else RockerActuators(params, dt)
