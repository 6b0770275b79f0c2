"""A user's own controller (examples/skyhook.py) and controller files through `pals run`."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from pals_mj.analysis.metrics import welch_psd
from pals_mj.cli import main
from pals_mj.controllers.runtime.registry import controller_file_path
from pals_mj.outputs import load_run

ROOT = Path(__file__).resolve().parents[1]
SKYHOOK = f"{ROOT / 'examples' / 'skyhook.py'}:Skyhook"
ISO = ["--road", "iso8608", "--speed", "100", "--duration", "10", "--seed", "2", "--quiet",
       "--no-plot"]


@pytest.fixture(scope="module")
def iso_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("user")
    for name, ctl in (("passive", "passive"), ("sky", SKYHOOK)):
        assert main(["run", *ISO, "--controller", ctl, "--out", str(d / name)]) == 0
    return load_run(d / "passive"), load_run(d / "sky")


def test_skyhook_from_a_file_damps_the_body_modes(iso_runs):
    p, s = iso_runs
    assert s.meta["controller"] == "skyhook"
    f, pp = welch_psd(p["heave_acc"], 1e-3)
    _, ps = welch_psd(s["heave_acc"], 1e-3)
    body = (f >= 1.0) & (f <= 2.0)  # heave and pitch modes, 1.2-1.5 Hz
    assert 10 * np.log10(ps[body].mean() / pp[body].mean()) < -5.0
    assert np.std(s["heave_vel"]) < 0.65 * np.std(p["heave_vel"])
    assert np.abs(s["rocker_torque"]).max() < 273.0  # inside the actuator, unsaturated


def test_a_controller_file_and_a_controller_dir_equal_the_built_in(tmp_path):
    args = ["--duration", "1.5", "--quiet", "--no-plot"]
    assert main(["run", *args, "--controller", "hinf", "--out", str(tmp_path / "a")]) == 0
    shipped = controller_file_path("hinf")
    assert main(["run", *args, "--controller", str(shipped), "--out", str(tmp_path / "b")]) == 0
    d = tmp_path / "ctrl"
    d.mkdir()
    shutil.copy(shipped, d / "hinf.json")
    assert main(["run", *args, "--controller", "hinf", "--controller-dir", str(d),
                 "--out", str(tmp_path / "c")]) == 0
    a, b, c = (load_run(tmp_path / k) for k in "abc")
    np.testing.assert_array_equal(a["heave_acc"], b["heave_acc"])
    np.testing.assert_array_equal(a["rocker_torque"], c["rocker_torque"])


def test_a_broken_controller_file_is_named(tmp_path, capsys):
    cf = json.loads(controller_file_path("hinf").read_text())
    cf["A"][0][0] = float("nan")
    bad = tmp_path / "broken.json"
    bad.write_text(json.dumps(cf).replace("NaN", "NaN"))
    rc = main(["run", "--controller", str(bad), "--out", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and f"controller file {bad}" in err
    assert err.strip().count("\n") == 0


def test_skyhook_beats_passive_on_the_bump(tmp_path):
    for name, ctl in (("p", "passive"), ("s", SKYHOOK)):
        assert main(["run", "--controller", ctl, "--duration", "5", "--out",
                     str(tmp_path / name), "--quiet", "--no-plot"]) == 0
    p, s = load_run(tmp_path / "p"), load_run(tmp_path / "s")
    assert np.ptp(s["heave_acc"]) < 0.75 * np.ptp(p["heave_acc"])  # measured 0.66


def test_a_users_compiled_law_runs_in_the_compiled_loop_with_the_same_run():
    """examples/skyhook.py:SkyhookCompiled (a numba cfunc behind the CompiledController
    protocol) gives the Python Skyhook's run bit for bit, through the compiled loop."""
    from pals_mj.controllers.runtime.registry import make_controller
    from pals_mj.scenario import Scenario
    from pals_mj.sim.loop import Simulation

    sc = Scenario(road="iso8608", road_class="C", speed_kmh=100.0, duration_s=1.5, seed=2)
    runs = {}
    for cls in ("Skyhook", "SkyhookCompiled"):
        sim = Simulation(sc.vehicle(), make_controller(f"{ROOT / 'examples' / 'skyhook.py'}:{cls}"),
                         sc.sim_config(), heightfield=sc.heightfield())
        runs[cls] = (sim.run(), sim.compiled_steps)
    (a, na), (b, nb) = runs["Skyhook"], runs["SkyhookCompiled"]
    assert na == 0 and nb == 1499
    for sig in a.signals:
        np.testing.assert_array_equal(np.asarray(a[sig]), np.asarray(b[sig]), err_msg=sig)
    assert np.ptp(np.asarray(b["torque_demand"])) > 10.0
