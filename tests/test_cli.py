"""`pals run`: outputs in the documented formats, metrics equal to the arrays, clear errors."""

import json

import numpy as np
import pytest

from pals_mj.cli import main
from pals_mj.outputs import load_run


def test_pals_run_writes_documented_outputs(tmp_path):
    out = tmp_path / "run"
    rc = main(["run", "--road", "bump", "--duration", "2.5", "--out", str(out), "--quiet"])
    assert rc == 0
    for f in ("timeseries.npz", "timeseries.csv", "metrics.json", "run.json", "summary.png"):
        assert (out / f).stat().st_size > 0
    r = load_run(out)
    metrics = json.loads((out / "metrics.json").read_text())
    acc = r.signals["heave_acc"]
    assert len(r.signals["t"]) == 2501  # 2.5 s at 1 kHz, both ends
    assert metrics["heave_acc"]["rms"] == pytest.approx(np.sqrt(np.mean(acc**2)), rel=1e-12)
    assert metrics["heave_acc"]["p2p"] == pytest.approx(np.ptp(acc), rel=1e-12)
    csv = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    np.testing.assert_allclose(csv["tire_defl_FL"], r.signals["tire_defl"][:, 0], rtol=1e-8,
                               atol=1e-12)
    meta = json.loads((out / "run.json").read_text())
    assert meta["scenario"]["road"] == "bump" and meta["sprung_mass_kg"] == 2700.0
    # The front wheels went over the 5 cm bump: the road under FL peaked at its height.
    assert r.signals["road_height"][:, 0].max() == pytest.approx(0.05, abs=2e-4)


@pytest.mark.parametrize(
    "args, text",
    [
        (["--payload", "5000"], "--payload 5000.0 is outside the allowed range"),
        (["--sprung-mass", "100"], "--sprung-mass 100.0 is outside the allowed range"),
        (["--road", "cobbles"], "--road 'cobbles' must be one of flat, bump, iso8608"),
        (["--road", "iso8608", "--road-class", "K"], "--road-class 'K'"),
        (["--speed", "-3"], "--speed -3.0 is outside the allowed range [0.0, 250.0]"),
        (["--controller", "nonsense"], "--controller nonsense"),
        (["--road-class", "D"], "--road-class do(es) not apply to --road bump"),
        (["--road", "iso8608", "--bump-height", "0.1"], "--bump-height do(es) not apply"),
        (["--bump-height", "0.5"], "--bump-height 0.5 is outside the allowed range"),
    ],
)
def test_pals_run_rejects_bad_options(tmp_path, capsys, args, text):
    rc = main(["run", *args, "--out", str(tmp_path / "x"), "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert text in err
    assert err.strip().count("\n") == 0, f"one line expected, got {err!r}"
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("name", ["helpers:BadOutput"])
def test_a_user_controller_returning_nan_is_one_line(tmp_path, capsys, name):
    rc = main(["run", "--controller", name, "--duration", "0.2", "--out", str(tmp_path / "x"),
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("pals run: error: --controller helpers:BadOutput: controller "
                          "'bad-output' returned")
    assert err.strip().count("\n") == 0
    assert not (tmp_path / "x").exists()


def test_render_rejects_a_negative_end_time(tmp_path, capsys):
    rc = main(["render", str(tmp_path), "--t-end", "-1", "--quiet"])
    assert rc == 2
    assert "--t-end -1.0 must be a number > 0" in capsys.readouterr().err
