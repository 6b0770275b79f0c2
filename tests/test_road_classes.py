"""Every ISO 8608 class is drivable or stops with the documented message; the car starts
on the road; the default left/right tracks follow the documented coherence model."""

import numpy as np
import pytest
from scipy import signal

from pals_mj.cli import main
from pals_mj.controllers.runtime.passive import PassiveController
from pals_mj.scenario import Scenario, road_track_m, run_scenario
from pals_mj.sim.guard import SimulationDiverged
from pals_mj.sim.loop import Simulation

#: The documented limit (docs/roads.md): classes A-E complete at 20, 60, 100 km/h.
DRIVABLE = "ABCDE"
DOCUMENTED_STOPS = ("loop-closure gap", "a wheel left the road surface", "MuJoCo warning")


@pytest.mark.parametrize("road_class", list("ABCDEFGH"))
@pytest.mark.parametrize("speed_kmh", [20.0, 60.0, 100.0])
def test_every_class_completes_or_stops_with_the_documented_message(road_class, speed_kmh):
    sc = Scenario(road="iso8608", road_class=road_class, speed_kmh=speed_kmh, duration_s=2.0,
                  seed=0)
    try:
        r = run_scenario(sc)
    except SimulationDiverged as e:
        assert road_class not in DRIVABLE, f"class {road_class} at {speed_kmh} km/h: {e}"
        assert any(s in str(e) for s in DOCUMENTED_STOPS), str(e)
        assert e.t >= 0.0 and "chassis_pos_m" in e.state
        return
    assert r["loop_gap"].max() < 1e-4
    assert np.all(np.isfinite(r["heave_acc"]))


@pytest.mark.parametrize("road_class", list("ACEGH"))
def test_the_car_starts_on_the_road(road_class):
    """After placement and settling every tire touches the road within 1 mm at t = 0.

    On the lag actuator: placement is the subject. With the PMSM drive the settling drop
    on class H turns the rockers past the drive's base speed, where the back-EMF beats
    the 48 V bus and the windings brake at zero demand (up to 165 N m measured), which
    slows the settling: after 1.5 s the RR tire is still 7 mm off the road (in contact
    after 3 s; docs/actuator.md)."""
    sc = Scenario(road="iso8608", road_class=road_class, speed_kmh=60.0, duration_s=1.0, seed=3,
                  actuator="lag")
    sim = Simulation(sc.vehicle(), PassiveController(), sc.sim_config(),
                     heightfield=sc.heightfield())
    sim.reset()
    # deflection = r0 - (distance of the wheel centre from the road): > -1 mm is contact
    assert np.all(sim.forces.deflection > -1e-3), sim.forces.deflection


def test_flat_start_is_not_moved():
    """On the bump road (flat where the car stands) placement changes nothing."""
    sc = Scenario(road="bump", duration_s=0.1)
    sim = Simulation(sc.vehicle(), PassiveController(), sc.sim_config(settle_s=0.0),
                     heightfield=sc.heightfield())
    sim.reset()
    import mujoco
    d = mujoco.MjData(sim.model)
    mujoco.mj_resetDataKeyframe(sim.model, d, 0)
    np.testing.assert_array_equal(sim.data.qpos[2:7], d.qpos[2:7])


def test_default_tracks_follow_the_exponential_coherence_model():
    """Welch coherence of a long default road against C(n) = exp(-2 n B)."""
    sc = Scenario(road="iso8608", speed_kmh=100.0, duration_s=700.0, seed=5)
    p = sc.road_profile()
    dx = float(p.x_m[1] - p.x_m[0])
    f, c = signal.coherence(p.left_m, p.right_m, fs=1.0 / dx, nperseg=int(round(200 / dx)))
    model = np.exp(-2.0 * f * road_track_m())
    for lo in (0.02, 0.04, 0.08, 0.16, 0.32):  # octave bands
        b = (f >= lo) & (f < 2 * lo)
        assert np.mean(c[b]) == pytest.approx(np.mean(model[b]), abs=0.03), lo
    band = (f >= 0.02) & (f <= 0.5)
    indep = sc.replace(road_coherence="independent").road_profile()
    _, ci = signal.coherence(indep.left_m, indep.right_m, fs=1.0 / dx,
                             nperseg=int(round(200 / dx)))
    assert np.mean(ci[band]) < 0.03


def test_a_too_rough_road_is_one_line_and_exit_3(tmp_path, capsys):
    rc = main(["run", "--road", "iso8608", "--road-class", "H", "--speed", "100",
               "--duration", "3", "--out", str(tmp_path / "h"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 3
    assert err.startswith("pals run: simulation diverged at t = ") and "Traceback" not in err
    assert err.strip().count("\n") == 0
    assert not (tmp_path / "h").exists()
