"""pals batch: spec validation, Dask == serial, kill and resume, failures recorded."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from pals_mj.batch import store
from pals_mj.batch.executors import InlineExecutor, dask_executor
from pals_mj.batch.provenance import code_version
from pals_mj.batch.runner import run_batch
from pals_mj.batch.spec import SpecError, load_spec, parse_spec
from pals_mj.cli import main as pals
from pals_mj.controllers.runtime.registry import CONTROLLER_NAMES
from pals_mj.vehicle.params import PAYLOAD_SWEEP_KG, SPRUNG_MASS_NOMINAL_KG

ROOT = Path(__file__).resolve().parents[1]

TINY = """
name = "tiny"
[sim]
settle_s = 0.2
[[group]]
name = "bump"
road = "bump"
bump_start_m = 2.0
speed_kmh = 20
duration_s = {duration}
[group.sweep]
controller = {controllers}
sprung_mass_kg = {masses}
"""


def _spec_file(tmp_path, name="spec.toml", duration=0.5, controllers=("passive", "hinf"),
               masses=(2403, 2997)):
    p = tmp_path / name
    p.write_text(TINY.format(duration=duration, controllers=json.dumps(list(controllers)),
                             masses=json.dumps(list(masses))))
    return p


# ------------------------------------------------------------------ the spec
def test_default_spec_is_the_papers_section_iv():
    spec = load_spec()
    assert len(spec.runs) == 62
    groups = {r.group for r in spec.runs}
    assert groups == {"random-C", "bump", "steady-cornering", "step-steer", "brake-in-turn"}
    for g in ("steady-cornering", "step-steer", "brake-in-turn"):
        runs = [r for r in spec.runs if r.group == g]
        assert [r.scenario.controller for r in runs] == ["passive", "pid", "pid-hinf", "pid-mu"]
        assert {(r.scenario.manoeuvre, r.scenario.sprung_mass_kg, r.scenario.actuator)
                for r in runs} == {(g, SPRUNG_MASS_NOMINAL_KG, "pmsm")}
    for g in ("random-C", "bump"):
        runs = [r for r in spec.runs if r.group == g]
        assert {r.scenario.controller for r in runs} == {"passive", "hinf", "mu", "pid-hinf",
                                                         "pid-mu"}
        assert sorted({r.scenario.sprung_mass_kg for r in runs}) == list(PAYLOAD_SWEEP_KG)
    c = next(r.scenario for r in spec.runs if r.group == "random-C")
    assert (c.road, c.road_class, c.speed_kmh) == ("iso8608", "C", 100.0)
    b = next(r.scenario for r in spec.runs if r.group == "bump")
    assert (b.road, b.bump_height_m, b.bump_length_m, b.speed_kmh) == ("bump", 0.05, 2.0, 20.0)
    assert b.actuator == "pmsm"  # the bump carries the paper's battery-power figures
    code = code_version()
    assert len({r.run_id(code) for r in spec.runs}) == 62


def test_shipped_monte_carlo_spec_draws_payload_dampers_and_seeds():
    spec = load_spec("monte_carlo")
    assert len(spec.runs) == 100 and {r.draw for r in spec.runs} == set(range(20))
    masses = {r.scenario.sprung_mass_kg for r in spec.runs}
    assert len(masses) == 20 and min(masses) >= 2403 and max(masses) <= 2997
    assert len({r.scenario.seed for r in spec.runs}) == 20
    assert all(0.7 <= r.vehicle[k] <= 1.3 for r in spec.runs
               for k in ("front_damper_scale", "rear_damper_scale"))


BAD_SPECS = [
    # (what to change in the tiny spec, the words the error must contain)
    ('controller = ["passive", "skyhook"]', "sweep.controller[1] = 'skyhook': unknown scheme"),
    ("sprung_mass_kg = [2403, 5000]", "sweep.sprung_mass_kg[1]: sprung_mass_kg = 5000.0 is "
                                      "outside"),
    ('sprung_mass_kg = ["heavy"]', "sweep.sprung_mass_kg[0] = 'heavy': must be a number"),
    ("sprung_mass_kg = 2403", "sweep.sprung_mass_kg = 2403: must be a non-empty list"),
    ("sprung_mas_kg = [2403]", "sweep.sprung_mas_kg: unknown field"),
]


@pytest.mark.parametrize("line,words", BAD_SPECS)
def test_spec_errors_name_the_field_before_any_run(tmp_path, capsys, line, words):
    text = _spec_file(tmp_path).read_text()
    key = line.split(" =")[0]
    lines = [ln for ln in text.splitlines() if not ln.startswith(("controller =",
                                                                  "sprung_mass_kg ="))]
    keep = {"controller": 'controller = ["passive"]', "sprung_mass_kg": "sprung_mass_kg = [2403]"}
    lines += [line] + [v for k, v in keep.items() if k != key]
    bad = tmp_path / "bad.toml"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert pals(["batch", str(bad), "--out", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "group[1] 'bump'" in err and words in err, err
    assert not out.exists()  # nothing ran, nothing written


def test_more_spec_errors():
    base = {"group": [{"name": "g", "road": "bump"}]}
    parse_spec(base)
    cases = [
        ({"group": [{"name": "g", "road": "cobbles"}]}, "group[1] 'g': road: road = 'cobbles'"),
        ({"group": [{"name": "g", "speed_kmh": "fast"}]}, "speed_kmh = 'fast': must be a number"),
        ({"group": [{"name": "g", "controller_dir": "/nonexistent/ctl"}]}, "no such folder"),
        ({"group": [{"name": "g", "sim": {"settle": 1}}]}, "sim.settle: unknown SimConfig"),
        ({"group": [{"name": "g"}], "gruop": []}, "spec.gruop: unknown key"),
        ({"defaults": {"seed": 1.5}, "group": [{"name": "g"}]}, "defaults.seed = 1.5: must be "
                                                                  "an integer"),
        ({"group": []}, "at least one [[group]]"),
        ({"group": [{"name": "g", "sweep": {"seed": [1, 1]}}]}, "is also in group[1]"),
        ({"group": [{"name": "g", "controller": "nosuchmodule:Ctl"}]}, "cannot find module"),
        ({"group": [{"name": "g", "sensors": 3}]}, "sensors = 3: must be a table of SensorSpec"),
        ({"group": [{"name": "g", "vehicle": 3}]}, "vehicle = 3: must be a table of vehicle"),
        ({"group": [{"name": "g", "sensors": {"noise_std": {"heave_acc": -1.0}}}]},
         "group[1] 'g': sensors: noise_std['heave_acc'] = -1.0 is outside"),
    ]
    for data, words in cases:
        with pytest.raises(SpecError) as e:
            parse_spec(data)
        assert words in str(e.value), (words, str(e.value))
    assert set(CONTROLLER_NAMES) >= {"passive", "hinf", "mu", "pid-hinf", "pid-mu"}


# ----------------------------------------------------- Dask == serial, resume
def _arrays(batch_dir, run_id):
    with np.load(store.run_path(batch_dir, run_id) / "timeseries.npz") as z:
        return {k: z[k] for k in z.files}


def test_dask_local_cluster_with_two_workers_equals_a_serial_run(tmp_path):
    spec = load_spec(_spec_file(tmp_path))
    serial = run_batch(spec, tmp_path / "serial", InlineExecutor(), progress=lambda *a: None)
    with dask_executor(workers=2) as ex:
        dask = run_batch(spec, tmp_path / "dask", ex, progress=lambda *a: None)
    assert len(serial.computed) == len(dask.computed) == 4
    assert not dask.failed and not serial.failed
    pids = {store.read_run_json(tmp_path / "dask", r)["worker_pid"] for r in dask.run_ids}
    assert os.getpid() not in pids  # the runs ran in the cluster's worker processes
    assert (tmp_path / "serial" / "table.csv").read_bytes() == \
        (tmp_path / "dask" / "table.csv").read_bytes()
    for rid in serial.run_ids:
        a, b = _arrays(tmp_path / "serial", rid), _arrays(tmp_path / "dask", rid)
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _complete(batch_dir):
    """Run folders in place and COMPLETE. Not staging folders (``.<id>.staging-<pid>``):
    pathlib's glob matches dot names, and a staging folder holds its COMPLETE marker a
    moment before it is renamed into place -- a kill in that moment leaves a run that
    is rightly redone."""
    runs = Path(batch_dir) / store.RUNS_DIR
    return sorted(p.name for p in runs.glob("*")
                  if not p.name.startswith(".") and (p / "COMPLETE").is_file()) \
        if runs.is_dir() else []


def _pals_batch(spec, out, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "pals_mj.cli", "batch", str(spec), "--out",
                             str(out), "--workers", "2", *extra], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _kill_group(proc):
    """SIGKILL the process group of a batch this test started (the batch and its workers)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def test_killed_batch_resumes_without_redoing_or_losing_a_run(tmp_path):
    spec_path = _spec_file(tmp_path, duration=1.0, controllers=("passive", "hinf", "pid-mu"),
                           masses=(2403, 2700, 2997))
    spec = load_spec(spec_path)
    n = len(spec.runs)
    out = tmp_path / "batch"
    proc = _pals_batch(spec_path, out)
    try:
        deadline = time.monotonic() + 90
        while len(_complete(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
    finally:
        _kill_group(proc)  # the batch and its workers, really killed
    time.sleep(0.2)
    done = _complete(out)
    print(f"killed with {len(done)} of {n} runs complete")
    assert 2 <= len(done) < n, f"killed with {len(done)} of {n} runs complete"
    assert not (out / "table.csv").exists()
    # A partial run folder (no COMPLETE, garbage inside) must not be taken for a result.
    code = code_version()
    todo = [r.run_id(code) for r in spec.runs if r.run_id(code) not in done]
    partial = store.run_path(out, todo[0])
    shutil_rmtree = __import__("shutil").rmtree
    shutil_rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    (partial / "row.json").write_text('{"status": "ok", "heave_acc_rms": -1}')
    (partial / "run.json").write_text('{"status": "ok"}')
    before = {rid: (store.run_path(out, rid) / "run.json").stat() for rid in done}

    proc = _pals_batch(spec_path, out)
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:  # never leave the batch we started running
            _kill_group(proc)
    assert proc.returncode == 0, err
    assert f"{n - len(done)} run, {len(done)} already finished" in err, err
    for rid, st in before.items():  # no finished run recomputed or rewritten
        now = (store.run_path(out, rid) / "run.json").stat()
        assert (now.st_ino, now.st_mtime_ns) == (st.st_ino, st.st_mtime_ns), rid
    assert _complete(out) == sorted(r.run_id(code) for r in spec.runs)
    assert store.read_row(out, todo[0])["heave_acc_rms"] > 0

    ref = run_batch(spec, tmp_path / "ref", InlineExecutor(), progress=lambda *a: None)
    assert len(ref.computed) == n
    assert (out / "table.csv").read_bytes() == (tmp_path / "ref" / "table.csv").read_bytes()


# --------------------------------------------------------- failures recorded
def test_a_failed_run_is_recorded_and_does_not_stop_the_batch(tmp_path, monkeypatch):
    mod = tmp_path / "exploding_ctl.py"
    mod.write_text(textwrap.dedent("""
        class Exploding:
            name = "exploding"
            def reset(self, control_period_s):
                pass
            def step(self, meas):
                if meas.t > 0.1:
                    raise RuntimeError("boom at t > 0.1 s")
                return [0.0, 0.0, 0.0, 0.0]
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = load_spec(_spec_file(tmp_path, controllers=("passive", "exploding_ctl:Exploding"),
                                masses=(2700,)))
    out = tmp_path / "b"
    res = run_batch(spec, out, InlineExecutor(), progress=lambda *a: None)
    assert len(res.computed) == 2 and len(res.failed) == 1
    rows = store.read_table(out)
    bad = next(r for r in rows if r["sc_controller"] != "passive")
    assert bad["status"] == "failed" and "boom at t > 0.1 s" in bad["error"]
    ok = next(r for r in rows if r["sc_controller"] == "passive")
    assert ok["status"] == "ok" and ok["heave_acc_rms"] > 0
    again = run_batch(spec, out, InlineExecutor(), progress=lambda *a: None)
    assert again.computed == [] and len(again.skipped) == 2
    retry = run_batch(spec, out, InlineExecutor(), progress=lambda *a: None, retry_failed=True)
    assert retry.computed == res.failed


def test_table_files_and_mat_export(tmp_path):
    from scipy.io import loadmat

    spec = load_spec(_spec_file(tmp_path, controllers=("passive", "hinf"), masses=(2700,)))
    res = run_batch(spec, tmp_path / "b", InlineExecutor(), progress=lambda *a: None, mat=True)
    b = tmp_path / "b"
    for f in store.TABLE_FILES + ("batch.json", "spec.toml"):
        assert (b / f).is_file(), f
    meta = json.loads((b / "batch.json").read_text())
    assert meta["code_version"] == code_version() and "mujoco" in meta["software"]
    assert "revision" in meta["git"] and len(meta["runs"]) == 2
    import pyarrow.parquet as pq

    t = pq.read_table(b / "table.parquet").to_pylist()
    csv_rows = store.read_table(b)
    assert [r["run_id"] for r in t] == [r["run_id"] for r in csv_rows] == res.run_ids
    assert t[1]["heave_acc_rms"] == csv_rows[1]["heave_acc_rms"]
    assert t[1]["heave_acc_psd4hz_impr_db"] == pytest.approx(
        10 * np.log10(t[0]["heave_acc_psd4hz"] / t[1]["heave_acc_psd4hz"]))
    m = loadmat(store.run_path(b, res.run_ids[1]) / "timeseries.mat")
    z = _arrays(b, res.run_ids[1])
    np.testing.assert_array_equal(m["heave_acc"].ravel(), z["heave_acc"])
    np.testing.assert_array_equal(m["tire_defl"], z["tire_defl"])
    tm = loadmat(b / "table.mat", squeeze_me=True)["table"]
    assert tm["heave_acc_rms"].item()[1] == csv_rows[1]["heave_acc_rms"]


# ------------------------------------------------------------------- report
def test_report_has_a_row_for_every_number_of_the_papers_table(tmp_path):
    from pals_mj.report.build import build_report
    from pals_mj.report.paper import PAPER_NUMBERS

    # The paper's result table (pals_mj/report/paper.py): 6 PSD figures, 6 + 6 bump PTP
    # figures, 6 battery powers,
    # 1 cornering, 3 + 3 step-steer roll figures (the paper's RMS roll and our steady roll
    # beside it) + 3 step-steer powers, 1 brake-in-turn figure.
    assert len(PAPER_NUMBERS) == 35
    rows = []
    for s, psd in (("passive", 1.0), ("hinf", 0.1), ("mu", 0.2)):
        rows.append({"run_id": s, "group": "random-C", "sc_road": "iso8608",
                     "sc_road_class": "C", "sc_speed_kmh": 100.0, "sc_sprung_mass_kg": 2700.0,
                     "sc_controller": s, "status": "ok", "heave_acc_psd4hz": psd})
    from pals_mj.analysis.metrics import add_improvements

    b = tmp_path / "b"
    store.write_table(b, add_improvements(rows))
    out = build_report(b)
    md = (out / "report.md").read_text()
    head = md.split("## Qualitative claims")[0]  # the paper table
    table = [ln for ln in head.splitlines() if ln.startswith("| ") and "---" not in ln][1:]
    assert len(table) == 35
    hinf_nom = next(ln for ln in table if "PSD reduction" in ln and "| hinf | M_nom |" in ln)
    assert "| 14.1 dB | 10.0 dB | -4.1 | outside band |" in hinf_nom
    assert "4 Hz emphasis" in hinf_nom  # an outside-band number carries its reason
    # (a synthetic table: in the real batch both are at 10.3-11.7 dB since the 4 Hz
    # emphasis) an outside-band mu carries the same measured reason
    mu_nom = next(ln for ln in table if "PSD reduction" in ln and "| mu | M_nom |" in ln)
    assert "| 7.0 dB | -5.4 | outside band |" in mu_nom and "4 Hz emphasis" in mu_nom
    assert sum("not yet" in ln for ln in table) == 33
    assert (out / "rms_over_payload.png").is_file() and (out / "COMPLETE").is_file()


def test_report_handling_figures_and_power_from_the_runs_time_series(tmp_path):
    """The handling figures are drawn from each manoeuvre run's time series; the power
    table is the mean and peak of the four corners' battery power summed."""
    from pals_mj.analysis.metrics import add_improvements
    from pals_mj.report.build import build_report, handling_power, handling_series

    b = tmp_path / "b"
    t = np.linspace(0.0, 6.0, 601)
    rows = []
    for k, s in enumerate(("passive", "pid", "pid-hinf", "pid-mu")):
        for man in ("steady-cornering", "step-steer", "brake-in-turn"):
            rid = f"{man}-{s}"
            rows.append({"run_id": rid, "group": man, "sc_road": "flat", "sc_manoeuvre": man,
                         "sc_controller": s, "sc_sprung_mass_kg": 2700.0, "status": "ok"})
            p = store.run_path(b, rid)
            p.mkdir(parents=True)
            corner_power = np.outer(100.0 * (k + 1) * (1.0 + np.sin(t)), [0.1, 0.2, 0.3, 0.4])
            np.savez(p / "timeseries.npz", t=t, roll=0.01 * (4 - k) * t / 6.0,
                     pitch=np.zeros_like(t), lateral_acc=t, battery_power=corner_power)
    store.write_table(b, add_improvements(rows))
    ser = handling_series(b, store.read_table(b), "step-steer")
    assert list(ser) == ["passive", "pid", "pid-hinf", "pid-mu"]
    np.testing.assert_allclose(ser["pid"]["roll"][-1], 0.03 * 180.0 / np.pi)
    pw = handling_power(b, store.read_table(b))
    ref = 200.0 * (1.0 + np.sin(t))  # pid: k = 1, the corners' shares sum to 1
    assert pw["pid"]["brake-in-turn"]["mean_W"] == pytest.approx(ref.mean(), rel=1e-12)
    assert pw["pid"]["brake-in-turn"]["peak_W"] == pytest.approx(ref.max(), rel=1e-12)
    out = build_report(b)
    for f in ("cornering_roll_vs_ay.png", "step_steer_roll_power.png",
              "brake_in_turn_pitch_roll.png", "handling_power.png"):
        assert (out / f).is_file(), f


def test_vehicle_parameter_sweep_damper_scale(tmp_path):
    spec = parse_spec({"sim": {"settle_s": 0.2}, "group": [{
        "name": "g", "road": "bump", "bump_start_m": 2.0, "duration_s": 0.5,
        "sweep": {"vehicle": {"damper_scale": [0.7, 1.3]}, "controller": ["passive", "pid"]}}]})
    assert [r.vehicle["damper_scale"] for r in spec.runs] == [0.7, 0.7, 1.3, 1.3]
    res = run_batch(spec, tmp_path / "b", InlineExecutor(), progress=lambda *a: None)
    assert not res.failed
    rows = store.read_table(tmp_path / "b")
    assert [r["veh_damper_scale"] for r in rows] == [0.7, 0.7, 1.3, 1.3]
    soft, stiff = rows[0], rows[2]  # passive at 0.7 and 1.3 x the damping
    assert soft["susp_defl_FL_p2p"] > stiff["susp_defl_FL_p2p"]
    assert soft["heave_acc_rms_impr_pct"] == 0.0 and stiff["heave_acc_rms_impr_pct"] == 0.0
    with pytest.raises(SpecError, match="sweep.vehicle.damper_scale\\[0\\]"):
        parse_spec({"group": [{"name": "g", "sweep": {"vehicle": {"damper_scale": [-1.0]}}}]})
    with pytest.raises(SpecError, match="unknown vehicle parameter"):
        parse_spec({"group": [{"name": "g", "vehicle": {"front": {"dampr": 1.0}}}]})


def test_monte_carlo_draws_are_paired_across_schemes_and_reported(tmp_path):
    from pals_mj.report.build import build_report

    data = {"sim": {"settle_s": 0.2}, "group": [{
        "name": "mc", "road": "bump", "bump_start_m": 2.0, "duration_s": 0.5,
        "random": {"n": 3, "rng_seed": 4, "sprung_mass_kg": {"uniform": [2403, 2997]},
                   "vehicle": {"rear_damper_scale": {"uniform": [0.7, 1.3]}}},
        "sweep": {"controller": ["passive", "pid"]}}]}
    spec = parse_spec(data)
    assert [r.draw for r in spec.runs] == [0, 1, 2, 0, 1, 2]
    by = {(r.scenario.controller, r.draw): r for r in spec.runs}
    for d in range(3):  # the same draw for both schemes
        a, b = by["passive", d], by["pid", d]
        assert a.scenario.sprung_mass_kg == b.scenario.sprung_mass_kg
        assert a.vehicle == b.vehicle and 0.7 <= a.vehicle["rear_damper_scale"] <= 1.3
    assert parse_spec(data).runs == spec.runs  # seeded: the same draws every time
    res = run_batch(spec, tmp_path / "b", InlineExecutor(), progress=lambda *a: None)
    assert not res.failed
    md = (build_report(tmp_path / "b") / "report.md").read_text()
    assert "## Monte-Carlo groups" in md and "| mc | pid | 3 |" in md
    with pytest.raises(SpecError, match="random.n = 0"):
        parse_spec({"group": [{"name": "g", "random": {"n": 0, "seed": {"integers": [0, 5]}}}]})


def test_parameter_group_fields_and_the_pmsm_battery_power_reach_the_table(tmp_path):
    spec = parse_spec({"sim": {"settle_s": 0.2}, "group": [{
        "name": "g", "road": "bump", "bump_start_m": 2.0, "duration_s": 0.5,
        "controller": "pid", "sensors": {"noise_std": {"heave_acc": 0.05}, "seed": 2},
        "sweep": {"actuator": ["lag", "pmsm"]}}]})
    assert spec.runs[0].scenario.sensors.noise_std == {"heave_acc": 0.05}
    res = run_batch(spec, tmp_path / "b", InlineExecutor(), progress=lambda *a: None)
    assert not res.failed, [store.read_row(tmp_path / "b", r)["error"] for r in res.failed]
    lag, pmsm = store.read_table(tmp_path / "b")
    assert json.loads(lag["sc_sensors"])["noise_std"] == {"heave_acc": 0.05}
    assert lag.get("battery_power_rms_W") is None and pmsm["battery_power_rms_W"] > 0


def test_user_controller_files_resolve_against_the_spec_folder(tmp_path):
    import shutil

    shutil.copy(ROOT / "examples" / "skyhook.py", tmp_path / "sky.py")
    shutil.copy(ROOT / "assets" / "mu.json", tmp_path / "my_mu.json")
    spec = parse_spec({"group": [{"name": "g", "sweep": {
        "controller": ["sky.py:Skyhook", "my_mu.json"]}}]}, base_dir=tmp_path)
    assert [r.scenario.controller for r in spec.runs] == [
        f"{(tmp_path / 'sky.py').resolve()}:Skyhook", str((tmp_path / "my_mu.json").resolve())]
    ids = [r.run_id("x") for r in spec.runs]
    (tmp_path / "my_mu.json").write_text((tmp_path / "my_mu.json").read_text() + " ")
    again = parse_spec({"group": [{"name": "g", "sweep": {
        "controller": ["sky.py:Skyhook", "my_mu.json"]}}]}, base_dir=tmp_path)
    assert [r.run_id("x") for r in again.runs] == [ids[0], again.runs[1].run_id("x")]
    assert again.runs[1].run_id("x") != ids[1]  # the controller file is part of the id
    for bad, words in (("nope.json", "controller file"), ("nope.py:K", "no such file")):
        with pytest.raises(SpecError, match=words):
            parse_spec({"group": [{"name": "g", "controller": bad}]}, base_dir=tmp_path)


def test_a_lost_dask_worker_costs_nothing(tmp_path):
    """A worker process killed in the middle of a run: Dask's nanny restarts it and the run
    is done again on a worker; every run ends finished, none twice in the table."""
    flag = tmp_path / "killed-once"
    (tmp_path / "killer.py").write_text(textwrap.dedent(f"""
        import os, signal
        from pathlib import Path

        class Killer:
            name = "killer"
            def reset(self, control_period_s):
                pass
            def step(self, meas):
                flag = Path({str(flag)!r})
                if meas.t > 0.1 and not flag.exists():
                    flag.write_text(str(os.getpid()))
                    os.kill(os.getpid(), signal.SIGKILL)  # this worker process dies here
                return [0.0, 0.0, 0.0, 0.0]
    """))
    spec = load_spec(_spec_file(tmp_path, controllers=("passive", "killer.py:Killer"),
                                masses=(2700,)))
    with dask_executor(workers=2) as ex:
        res = run_batch(spec, tmp_path / "b", ex, progress=lambda *a: None)
    assert flag.exists()  # a worker really died
    killed_pid = int(flag.read_text())
    assert res.complete and not res.failed and len(res.computed) == 2, res.lost
    pids = {store.read_run_json(tmp_path / "b", r)["worker_pid"] for r in res.run_ids}
    assert killed_pid not in pids
    assert [r["status"] for r in store.read_table(tmp_path / "b")] == ["ok", "ok"]


def test_a_manoeuvre_run_gets_its_handling_figures(tmp_path):
    spec = parse_spec({"sim": {"settle_s": 0.2}, "group": [{
        "name": "ss", "road": "flat", "manoeuvre": "step-steer", "speed_kmh": 100,
        "duration_s": 3.5, "steering_wheel_angle_deg": 30,
        "sweep": {"controller": ["passive", "pid"]}}]})
    assert spec.runs[0].scenario.steering_wheel_angle_deg == 30.0  # optional float field
    run_batch(spec, tmp_path / "b", InlineExecutor(), progress=lambda *a: None)
    passive, pid = store.read_table(tmp_path / "b")
    assert passive["status"] == pid["status"] == "ok"
    assert passive["hd_steady_lateral_acc"] > 1.0 and passive["hd_roll_peak_rad"] > 0
    assert pid["hd_roll_peak_rad"] < passive["hd_roll_peak_rad"]  # PALS-PID levels the body
    assert pid["hd_roll_peak_rad_impr_pct"] > 0


def test_a_batch_run_streams_its_log_and_gives_the_in_memory_numbers(tmp_path, monkeypatch):
    """The worker streams (its log buffer is the same for 0.5 s and 3 s runs)
    and its files and table row are those of the same run held in memory."""
    from pals_mj.analysis.metrics import run_metrics
    from pals_mj.batch.spec import scenario_from_dict
    from pals_mj.scenario import run_scenario
    from pals_mj.sim.loop import Simulation

    log_bytes = []
    orig = Simulation.run

    def spy(self, *a, **kw):
        out = orig(self, *a, **kw)
        if self.cfg.duration_s > 1.0:  # not the worker's warm-up run
            log_bytes.append((kw.get("stream_dir") is not None, self.log.nbytes))
        return out

    monkeypatch.setattr(Simulation, "run", spy)
    rows = {}
    for dur in (4.5, 9.0):  # both longer than one 4096-row chunk
        spec = load_spec(_spec_file(tmp_path, f"s{dur}.toml", duration=dur,
                                    controllers=("hinf",), masses=(2700,)))
        res = run_batch(spec, tmp_path / f"b{dur}", InlineExecutor(),
                        progress=lambda *a: None, mat=True)
        rows[dur] = (res.run_ids[0], spec)
    assert len(log_bytes) == 2 and all(streamed for streamed, _ in log_bytes)
    assert log_bytes[-1][1] == log_bytes[-2][1]  # bounded by the chunk, not the run
    run_id, spec = rows[9.0]
    b = tmp_path / "b9.0"
    task = json.loads((store.run_path(b, run_id) / "run.json").read_text())
    sc = scenario_from_dict(task["scenario"])
    mem = run_scenario(sc, config_overrides=task["sim"] or None)
    z = _arrays(b, run_id)
    assert set(z) == set(mem.signals)
    for k in mem.signals:
        np.testing.assert_array_equal(z[k], np.asarray(mem.signals[k]), err_msg=k)
    row = store.read_table(b)[0]
    want = run_metrics(mem.signals, torque_limit_Nm=sc.vehicle().actuator.peak_torque_Nm)
    checked = 0
    for k, v in want.items():
        if isinstance(v, float) and np.isfinite(v):
            assert float(row[k]) == v, k
            checked += 1
    assert checked > 20 and "heave_acc_rms" in want


@pytest.mark.parametrize("pid_hinf_db, verdict", [
    (7.0, "holds"),           # PID-H-inf loses 3 dB, PID-mu 0.5 dB: 2.5 dB more
    (9.6, "does not hold"),   # loses 0.4 dB: 0.1 dB less than PID-mu, no difference
    (9.2, "does not hold"),   # 0.3 dB more: below the claim resolution
])
def test_a_comparison_claim_needs_more_than_the_claim_resolution(pid_hinf_db, verdict):
    """'PID-H-inf loses more' holds only where its blending loss exceeds PID-mu's by more
    than CLAIM_RESOLUTION_DB (a 0.0 against -0.0 dB difference once read 'holds')."""
    from pals_mj.report.build import _qualitative
    from pals_mj.report.paper import CLAIM_RESOLUTION_DB, M_NOM

    assert CLAIM_RESOLUTION_DB == 1.0
    figures = {"hinf": 10.0, "pid-hinf": pid_hinf_db, "mu": 10.0, "pid-mu": 9.5}
    rows = [{"status": "ok", "sc_road": "iso8608", "sc_road_class": "C",
             "sc_speed_kmh": 100, "sc_sprung_mass_kg": M_NOM, "sc_controller": s,
             "heave_acc_psd4hz_impr_db": v} for s, v in figures.items()]
    lines = dict(_qualitative(rows))
    assert f"({verdict}:" in lines["PID-H-inf loses more"]


@pytest.mark.parametrize("roll_impr_pct, verdict", [(20.4, "holds"), (5.0, "does not hold")])
def test_the_levelling_half_of_the_pid_mu_claim_is_judged_on_the_step_steer(roll_impr_pct,
                                                                           verdict):
    """'PID-mu ~ mu at high frequency while levelling at low frequency': the levelling
    half is PID-mu's steady roll in the ISO 7401 step against passive's, beyond the %
    band (15 points)."""
    from pals_mj.report.build import _qualitative
    from pals_mj.report.paper import M_NOM

    rows = [{"status": "ok", "sc_road": "flat", "sc_manoeuvre": "step-steer",
             "sc_sprung_mass_kg": M_NOM, "sc_controller": "pid-mu",
             "hd_roll_steady_rad_impr_pct": roll_impr_pct}]
    lines = dict(_qualitative(rows))
    assert f"{roll_impr_pct:.1f} % below passive ({verdict}:" in \
        lines["PID-mu levels at low frequency"]
    assert "PID-mu levels at low frequency" not in dict(_qualitative([]))


# ----------------------------------------------------------- one batch a folder
def _lock_holder_process(out):
    """Another process holding ``out``'s batch lock (as a running ``pals batch`` does)."""
    code = ("import sys, time\n"
            "from pals_mj.batch.store import batch_lock\n"
            "with batch_lock(sys.argv[1], command='pals batch held-by-test'):\n"
            "    print('held', flush=True)\n"
            "    time.sleep(120)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(out)], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, start_new_session=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_batch_on_a_busy_folder_stops_at_once_naming_the_first(tmp_path, capsys):
    import socket

    spec = _spec_file(tmp_path, duration=0.3, controllers=("passive",), masses=(2700,))
    out = tmp_path / "batch"
    holder = _lock_holder_process(out)
    try:
        info = store.lock_holder(out)
        assert info["pid"] == holder.pid and info["host"] == socket.gethostname()
        before = sorted(p.name for p in out.rglob("*"))
        assert before == [store.LOCK_FILE]
        rc = pals(["batch", str(spec), "--out", str(out), "--workers", "0", "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2
        assert err == (f"pals batch: error: batch folder {out} is in use by pid {holder.pid} on "
                       f"{socket.gethostname()} since {info['started']} (pals batch "
                       "held-by-test): wait for it to end, or stop it\n")
        with pytest.raises(store.BatchLockedError, match=f"in use by pid {holder.pid} "):
            run_batch(load_spec(spec), out, InlineExecutor(), progress=lambda *a: None)
        assert sorted(p.name for p in out.rglob("*")) == before  # nothing written
        assert store.lock_holder(out) == info  # and the holder's lock untouched
    finally:
        _kill_group(holder)  # SIGKILL: its lock file stays behind, naming a dead pid
    assert store.lock_holder(out)["pid"] == holder.pid

    # A lock left by a process that is gone is taken over, with one warning line.
    rc = pals(["batch", str(spec), "--out", str(out), "--workers", "0", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    warned = [ln for ln in err.splitlines() if "warning" in ln]
    assert warned == [f"pals batch: warning: batch folder {out}: taking over the lock left by "
                      f"pid {holder.pid} on {socket.gethostname()} since {info['started']} "
                      "(pals batch held-by-test), no longer running"], err
    assert len(_complete(out)) == 1 and (out / "table.csv").is_file()
    assert not (out / store.LOCK_FILE).exists()  # released when the batch ended


def test_the_batch_lock_is_held_while_the_runs_run_and_freed_after(tmp_path):
    spec = load_spec(_spec_file(tmp_path, duration=0.3, controllers=("passive",),
                                masses=(2700,)))
    out = tmp_path / "b"
    seen = []

    def progress(label, status, wall_s):  # called in this process while the batch runs
        seen.append(store.lock_holder(out))
        with pytest.raises(store.BatchLockedError, match=f"pid {os.getpid()} "):
            with store.batch_lock(out):
                pass

    res = run_batch(spec, out, InlineExecutor(), progress=progress)
    assert len(res.computed) == 1 and seen[0]["pid"] == os.getpid()
    assert not (out / store.LOCK_FILE).exists()
    again = run_batch(spec, out, InlineExecutor(), progress=progress)  # resume: nothing to do
    assert again.computed == [] and again.skipped == res.run_ids


def test_an_unstable_controller_file_in_a_spec_is_named_in_one_warning_line(tmp_path, capsys):
    import control as ct

    from pals_mj.controllers.io import ControllerFile, save_controller

    corners = ("FL", "FR", "RL", "RR")
    sys_ = ct.ss([[0.25]], [[0.0]], np.zeros((4, 1)), np.zeros((4, 1)), inputs=["y_zdd_s"],
                 outputs=[f"u_{c}" for c in corners])  # zero output: the car runs passive
    p = save_controller(tmp_path / "unstable.json",
                        ControllerFile("unstable", sys_, ["m/s^2"], ["N"] * 4, {}))
    spec = _spec_file(tmp_path, duration=0.3, controllers=(str(p),), masses=(2700,))
    rc = pals(["batch", str(spec), "--out", str(tmp_path / "b"), "--workers", "0", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    warned = {ln for ln in err.splitlines() if "warning" in ln}
    assert warned == {f"pals batch: warning: controller file {p}: open-loop unstable: the "
                      "largest real part of A's eigenvalues is 0.25 1/s >= 0; running it as "
                      "given (an unstable or integrating controller can still stabilise the "
                      "closed loop, so this may be intended)"}, err
    assert store.read_table(tmp_path / "b")[0]["status"] == "ok"  # it ran, not refused


def test_report_leads_the_ride_section_with_iso2631_comfort(tmp_path):
    """The comfort table reads each figure against passive, and its road-holding cell is
    the worst corner's dynamic tire load coefficient (a 20 % worse FR corner shows, though
    the other three improve)."""
    from pals_mj.analysis.metrics import add_improvements
    from pals_mj.report.build import build_report

    rows = []
    for s, aw, fr in (("passive", 1.0, 0.20), ("mu", 0.6, 0.24)):
        rows.append({"run_id": s, "group": "random-C", "sc_road": "iso8608",
                     "sc_road_class": "C", "sc_speed_kmh": 100.0, "sc_sprung_mass_kg": 2700.0,
                     "sc_controller": s, "status": "ok", "heave_acc_psd4hz": 1.0,
                     "aw_wk_cg": aw, "aw_wk_driver": aw, "aw_wk_rear": 1.1 * aw,
                     "aw_wk_band_4_8_cg": 1.25 if s == "mu" else 1.0,
                     "dtlc_FL": 0.18 if s == "mu" else 0.20, "dtlc_FR": fr,
                     "dtlc_RL": 0.18 if s == "mu" else 0.20,
                     "dtlc_RR": 0.18 if s == "mu" else 0.20})
    b = tmp_path / "b"
    store.write_table(b, add_improvements(rows))
    md = (build_report(b) / "report.md").read_text()
    section = md.split("## Comfort as the riders feel it")[1].split("\n## ")[0]
    mu_row = next(ln for ln in section.splitlines() if ln.startswith("| mu |"))
    cells = [c.strip() for c in mu_row.strip("|").split("|")]
    assert cells[2:5] == ["40.0", "40.0", "40.0"]  # a_w 1.0 -> 0.6 at CoM and seats
    assert cells[5] == "-25.0"  # the 4-8 Hz band is worse: negative
    assert cells[-1] == "-20.0"  # worst corner: FR 0.20 -> 0.24
