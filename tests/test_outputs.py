"""Run folders are whole or absent: staged writes, the COMPLETE marker, --force, paths
checked before the simulation, Ctrl-C and SIGKILL really sent to `pals run`."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

import pals_mj.scenario
from pals_mj.cli import main
from pals_mj.outputs import COMPLETE_MARKER, IncompleteRunError, load_run

PALS = [sys.executable, "-m", "pals_mj.cli"]


@pytest.fixture
def no_simulation(monkeypatch):
    """Any simulation started fails the test: path errors must come first."""
    def boom(*a, **k):
        raise AssertionError("the simulation started before the paths were checked")
    monkeypatch.setattr(pals_mj.scenario, "run_scenario", boom)


@pytest.mark.parametrize("case", ["out-is-file", "out-exists", "rerun-is-dir", "rerun-suffix",
                                  "out-parent-is-file"])
def test_bad_output_paths_fail_before_the_simulation(tmp_path, capsys, no_simulation, case):
    f = tmp_path / "afile"
    f.write_text("x")
    existing = tmp_path / "existing"
    existing.mkdir()
    args = {
        "out-is-file": ["--out", str(f)],
        "out-exists": ["--out", str(existing)],
        "rerun-is-dir": ["--out", str(tmp_path / "o"), "--rerun", str(existing)],
        "rerun-suffix": ["--out", str(tmp_path / "o"), "--rerun", str(tmp_path / "r.txt")],
        "out-parent-is-file": ["--out", str(f / "sub")],
    }[case]
    rc = main(["run", "--quiet", *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.strip().count("\n") == 0 and err.startswith("pals run: error: ")
    expect = {"out-is-file": "is a file", "out-exists": "pass --force",
              "rerun-is-dir": "is a folder", "rerun-suffix": "must end in .rrd",
              "out-parent-is-file": "is a file"}[case]
    assert expect in err
    assert not (tmp_path / "o").exists()


def test_force_replaces_the_folder_whole(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.png").write_bytes(b"old plot")
    (out / "stale.txt").write_text("from another run")
    rc = main(["run", "--duration", "0.5", "--out", str(out), "--force", "--no-plot",
               "--quiet"])
    assert rc == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["timeseries.npz", "timeseries.csv", "metrics.json", "run.json",
                            COMPLETE_MARKER])
    marker = json.loads((out / COMPLETE_MARKER).read_text())
    assert set(marker["files"]) == set(names) - {COMPLETE_MARKER}
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # no staging left


def test_default_folder_is_named_after_the_scenario(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--duration", "0.2", "--no-plot", "--quiet"]) == 0
    assert main(["run", "--duration", "0.2", "--no-plot", "--quiet", "--sprung-mass",
                 "2403"]) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["passive-bump-20kmh-2403kg", "passive-bump-20kmh-2700kg"]


def test_readers_refuse_a_folder_without_the_marker(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--duration", "0.2", "--out", str(out), "--no-plot", "--quiet"]) == 0
    assert load_run(out).signals["t"][-1] == pytest.approx(0.2)
    (out / COMPLETE_MARKER).unlink()
    with pytest.raises(IncompleteRunError, match="not a complete run folder"):
        load_run(out)


def _start(tmp_path, out, duration):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [*PALS, "run", "--road", "iso8608", "--duration", str(duration), "--out", str(out)],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env, cwd=tmp_path,
        # a shell without job control starts background jobs with SIGINT ignored, and
        # Python keeps an ignored SIGINT: give the child the default, as a terminal would
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(proc, text, timeout=120.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        line = proc.stderr.readline()
        if not line:
            break
        if text in line:
            return line
    raise AssertionError(f"pals run never printed {text!r}")


def _whole_or_absent(out):
    if out.exists():
        r = load_run(out)  # raises unless complete
        assert (out / COMPLETE_MARKER).is_file()
        return r
    return None


def test_ctrl_c_during_the_simulation_exits_130_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    proc = _start(tmp_path, out, 60)
    _wait_for(proc, "t =   2.0")
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130
    lines = [ln for ln in rest.splitlines() if ln.startswith("pals run:")]
    assert len(lines) == 1 and "interrupted" in lines[0], rest
    assert "Traceback" not in rest
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".run.staging")]


@pytest.mark.parametrize("sig, delay_s", [(signal.SIGKILL, 0.3), (signal.SIGKILL, 0.9),
                                          (signal.SIGINT, 0.5)])
def test_signal_during_the_write_leaves_a_whole_folder_or_none(tmp_path, sig, delay_s):
    """Killed after the last simulated second, i.e. while the outputs are written."""
    out = tmp_path / "run"
    proc = _start(tmp_path, out, 40)
    _wait_for(proc, "t =  39.0")  # the last progress line; then 1 s more, then the write
    time.sleep(delay_s)
    proc.send_signal(sig)
    proc.stderr.read()
    rc = proc.wait(timeout=60)
    assert rc in (0, 130, -signal.SIGKILL)
    r = _whole_or_absent(out)
    if rc == 0:
        assert r is not None
    if sig == signal.SIGINT and rc == 130:
        assert r is None
    # A rerun into the same folder cleans what a killed writer left and completes.
    assert main(["run", "--duration", "0.2", "--out", str(out), "--force", "--no-plot",
                 "--quiet"]) == 0
    assert _whole_or_absent(out) is not None
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".run.staging")]
