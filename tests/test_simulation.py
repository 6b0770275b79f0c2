"""Simulation contracts: loop closure on the bump, no warnings under noisy inputs,
determinism, divergence reporting, the car really drives."""

import dataclasses

import numpy as np
import pytest

from helpers import NoisyTorque
from pals_mj.controllers.runtime.passive import PassiveController
from pals_mj.scenario import Scenario
from pals_mj.sim.loop import SimConfig, Simulation, SimulationDiverged
from pals_mj.vehicle.params import DamperCurve, VehicleParams


@pytest.fixture(scope="module")
def bump_run():
    sc = Scenario(road="bump", speed_kmh=20.0, duration_s=3.5)
    sim = Simulation(sc.vehicle(), PassiveController(), sc.sim_config(),
                     heightfield=sc.heightfield())
    return sim.run()


def test_bump_loop_gaps_below_0p1_mm(bump_run):
    assert bump_run["loop_gap"].max() < 1e-4


def test_bump_reaches_both_axles_by_geometry(bump_run):
    r = bump_run
    t, x = r["t"], r["x"]
    # The front wheels meet the bump when the front axle (x + a_f) reaches 8 m, the rear
    # ones a wheelbase later: read the road height each tire saw.
    v = 20 / 3.6
    t_front = t[np.argmax(r["road_height"][:, 0] > 1e-4)]
    t_rear = t[np.argmax(r["road_height"][:, 2] > 1e-4)]
    assert t_rear - t_front == pytest.approx(3.076 / v, abs=0.003)
    assert x[-1] - x[0] == pytest.approx(v * 3.5, rel=0.01)  # it really drives at speed
    # The bump lifts the body: peak heave acceleration well above the ride level.
    assert np.ptp(r["heave_acc"]) > 1.0


def run_noisy(seed: int, duration_s: float = 1.0):
    sc = Scenario(road="bump", speed_kmh=20.0, duration_s=duration_s, bump_start_m=3.0)
    sim = Simulation(sc.vehicle(), NoisyTorque(seed), sc.sim_config(), heightfield=sc.heightfield())
    return sim, sim.run()


def test_noisy_actuators_no_warnings_and_deterministic():
    sim, a = run_noisy(seed=7)
    # run() raises SimulationDiverged on any MuJoCo warning; check the counters too.
    assert all(w.number == 0 for w in sim.data.warning)
    assert np.all(np.isfinite(a["qpos"]))
    assert a["loop_gap"].max() < 1e-4
    assert np.abs(a["torque_demand"]).max() > 100.0  # the noise really went in
    _, b = run_noisy(seed=7)
    _, c = run_noisy(seed=8)
    for k in ("qpos", "heave_acc", "tire_load", "rocker_torque"):
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["heave_acc"], c["heave_acc"])


def test_diverging_run_stops_with_time_and_state():
    # A strut damper far too stiff for the explicit force element at a 5 ms step:
    # c*IR^2*dt/m_u ~ 20 >> 2, so the wheel-hop mode grows without bound.
    base = VehicleParams()
    stiff = dataclasses.replace(base.front, damper=DamperCurve.from_nominal(7.5e5))
    vp = dataclasses.replace(base, front=stiff)
    cfg = SimConfig(duration_s=2.0, physics_dt_s=0.005, control_dt_s=0.005, log_dt_s=0.005,
                    pose_dt_s=0.01, settle_s=0.0, speed_kmh=10.0)
    with pytest.raises(SimulationDiverged) as e:
        Simulation(vp, PassiveController(), config=cfg).run()
    assert 0.0 <= e.value.t < 2.0
    msg = str(e.value)
    assert "diverged at t =" in msg and "chassis_pos_m" in msg and "tire_load_N" in msg


def test_controller_returning_garbage_is_named():
    class Bad:
        name = "bad"

        def reset(self, dt):
            pass

        def step(self, meas):
            return np.array([np.nan, 0, 0, 0])

    with pytest.raises(ValueError, match="controller 'bad' returned"):
        Simulation(controller=Bad(), config=SimConfig(duration_s=0.01, settle_s=0.0)).run()


def test_custom_road_python_path_equals_compiled_path():
    """A user's RoadSurface runs the same corner function as plain Python: same car."""
    sc = Scenario(road="bump", speed_kmh=20.0, duration_s=1.0, bump_start_m=3.0)
    hf = sc.heightfield()

    class Wrapped:  # not a Heightfield: forces take the plain-Python path
        def height_and_slope(self, x, y):
            return hf.height_and_slope(x, y)

    a = Simulation(sc.vehicle(), PassiveController(), sc.sim_config(), heightfield=hf).run()
    b = Simulation(sc.vehicle(), PassiveController(), sc.sim_config(), heightfield=hf,
                   road=Wrapped()).run()
    assert b["road_height"][:, 0].max() > 0.01  # the bump was met
    for k in ("qpos", "tire_load", "heave_acc", "damper_force"):
        np.testing.assert_allclose(b[k], a[k], rtol=1e-9, atol=1e-9)
