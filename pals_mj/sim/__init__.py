"""The simulation loop and its parts: config, sensing, log, divergence guard, launch."""

from pals_mj.sim.config import SimConfig
from pals_mj.sim.guard import SimulationDiverged
from pals_mj.sim.log import RunResult
from pals_mj.sim.loop import Simulation

__all__ = ["SimConfig", "Simulation", "SimulationDiverged", "RunResult"]
