"""The passive car: PALS actuators demand zero torque."""

from __future__ import annotations

import numpy as np

from pals_mj.interface import Measurements

__all__ = ["Passive"]


class Passive:
    """Zero rocker torque demand (the passive suspension; rotor inertia remains)."""

    name = "passive"

    def reset(self, control_period_s: float) -> None:
        pass

    def step(self, meas: Measurements) -> np.ndarray:
        return np.zeros(4)
