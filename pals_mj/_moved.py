"""Old import paths, kept for one release (0.2) with a DeprecationWarning.

The structure move (docs/structure.md) put each module in a room by concern.
``import pals_mj.simulation`` and the like still work: a meta-path finder
aliases each old name to its new module and warns once.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

__all__ = ["MOVED_MODULES"]

#: old module -> new module
MOVED_MODULES: dict[str, str] = {
    "pals_mj.cli_run": "pals_mj.cli.run",
    "pals_mj.cli_render": "pals_mj.cli.render",
    "pals_mj.cli_view": "pals_mj.cli.view",
    "pals_mj.driver": "pals_mj.drivers.straight",
    "pals_mj.forces": "pals_mj.physics.forces",
    "pals_mj.kinematics": "pals_mj.vehicle.kinematics",
    "pals_mj.linear_equivalent": "pals_mj.vehicle.linear_equivalent",
    "pals_mj.metrics": "pals_mj.analysis.metrics",
    "pals_mj.mj_kinematics": "pals_mj.vehicle.mj_kinematics",
    "pals_mj.mjcf": "pals_mj.vehicle.mjcf",
    "pals_mj.model": "pals_mj.vehicle.model",
    "pals_mj.names": "pals_mj.vehicle.names",
    "pals_mj.output": "pals_mj.outputs",
    "pals_mj.params": "pals_mj.vehicle.params",
    "pals_mj.plots": "pals_mj.viz.plots",
    "pals_mj.recording": "pals_mj.viz.recording",
    "pals_mj.render": "pals_mj.viz.render",
    "pals_mj.sensing": "pals_mj.sim.sensing",
    "pals_mj.simulation": "pals_mj.sim.legacy",
    "pals_mj.terrain": "pals_mj.vehicle.terrain",
    "pals_mj.controllers.blended": "pals_mj.controllers.runtime.blended",
    "pals_mj.controllers.lti_controller": "pals_mj.controllers.runtime.lti",
    "pals_mj.controllers.passive": "pals_mj.controllers.runtime.passive",
    "pals_mj.controllers.pid": "pals_mj.controllers.runtime.pid",
    "pals_mj.controllers.registry": "pals_mj.controllers.runtime.registry",
    "pals_mj.controllers.dk": "pals_mj.controllers.synthesis.dk",
    "pals_mj.controllers.hinf": "pals_mj.controllers.synthesis.hinf",
    "pals_mj.controllers.linear_model": "pals_mj.controllers.synthesis.linear_model",
    "pals_mj.controllers.mu": "pals_mj.controllers.synthesis.mu",
    "pals_mj.controllers.plant": "pals_mj.controllers.synthesis.plant",
    "pals_mj.controllers.weights": "pals_mj.controllers.synthesis.weights",
    "pals_mj.controllers.cli_synth": "pals_mj.cli.synth",
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        return importlib.import_module(self.new)

    def exec_module(self, module) -> None:
        pass


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        new = MOVED_MODULES.get(fullname)
        if new is None:
            return None
        warnings.warn(
            f"{fullname} moved to {new}; the old path goes in pals-mj 0.3",
            DeprecationWarning, stacklevel=2,
        )
        return importlib.util.spec_from_loader(fullname, _AliasLoader(new))


def install() -> None:
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
