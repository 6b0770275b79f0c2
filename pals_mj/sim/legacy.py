"""``pals_mj.simulation`` as it was (deprecated): a passive car when no controller is given.

The new :class:`pals_mj.sim.loop.Simulation` takes its controller from the
caller; this shim fills in the registry's ``passive`` for old code.
"""

from __future__ import annotations

from pals_mj.conventions import quat_to_rpy as _quat_to_rpy
from pals_mj.sim.config import SimConfig
from pals_mj.sim.guard import SimulationDiverged
from pals_mj.sim.log import RunResult
from pals_mj.sim.loop import Simulation as _Simulation
from pals_mj.sim.sensing import CORNER_SIGNALS, SCALAR_SIGNALS

__all__ = ["SimConfig", "Simulation", "SimulationDiverged", "RunResult", "quat_to_rpy",
           "SCALAR_SIGNALS", "CORNER_SIGNALS"]


def quat_to_rpy(q) -> tuple[float, float, float]:
    """MuJoCo quaternion (w, x, y, z) -> ISO roll, pitch, yaw (deprecated signature)."""
    return _quat_to_rpy(*(float(v) for v in q))


class Simulation(_Simulation):
    """:class:`pals_mj.sim.loop.Simulation` with ``controller=None`` meaning passive."""

    def __init__(self, vp=None, controller=None, config=None, road=None, heightfield=None,
                 driver=None):
        if controller is None:
            from pals_mj.controllers.runtime.registry import make_controller

            controller = make_controller("passive")
        super().__init__(vp, controller, config, road=road, heightfield=heightfield,
                         driver=driver)
