"""The synthesized controllers in the MuJoCo car: the whole chain (measurement signs,
beta conversion, actuator chain) must make the bump ride better than passive.

Guards the conventions shared by pals_mj (plant) and pals_mj.controllers (linear
model): a sign slip anywhere turns these reductions into amplifications.
"""

import numpy as np
import pytest

from pals_mj.controllers.runtime.registry import make_controller
from pals_mj.scenario import Scenario
from pals_mj.sim.loop import Simulation


def bump_run(controller: str, sprung_mass_kg: float = 2700.0):
    sc = Scenario(road="bump", speed_kmh=20.0, duration_s=4.0, sprung_mass_kg=sprung_mass_kg)
    sim = Simulation(sc.vehicle(), make_controller(controller), sc.sim_config(),
                     heightfield=sc.heightfield())
    return sim.run()


@pytest.fixture(scope="module")
def passive():
    return bump_run("passive")


@pytest.mark.parametrize("name", ["hinf", "mu"])
def test_robust_controllers_improve_the_bump(passive, name):
    r = bump_run(name)
    p2p = np.ptp(r["heave_acc"]) / np.ptp(passive["heave_acc"])
    tire = np.ptp(r["tire_defl"][:, 0]) / np.ptp(passive["tire_defl"][:, 0])
    assert p2p < 0.8, f"{name}: heave acc p2p only {100 * (1 - p2p):.0f} % below passive"
    assert tire < 1.0, f"{name}: front tire deflection p2p {100 * (tire - 1):.0f} % above passive"
    assert np.abs(r["rocker_torque"]).max() <= 273.0 + 1e-9
    assert r["loop_gap"].max() < 1e-4


def test_pid_levels_pitch_on_the_bump(passive):
    r = bump_run("pid")
    assert np.ptp(r["pitch"]) < 0.7 * np.ptp(passive["pitch"])
