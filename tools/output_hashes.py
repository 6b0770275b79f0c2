"""Hash the output arrays of five fixed scenarios: a behaviour fingerprint.

A refactoring that must not change behaviour keeps every hash; record them in
docs/structure.md before and after. The hash is SHA-256 over each signal's
name, dtype, shape and raw bytes, in sorted name order.

    .venv/bin/python tools/output_hashes.py [--json FILE] [--exclude SIGNAL ...] [--streamed]

``--exclude`` leaves signals out of the hash: a change that only *adds* a
signal keeps the hashes of the others (check it with ``--exclude NEW``).
``--streamed`` hashes what `pals run` writes instead of the in-memory result: the
run streamed to disk in chunks (``pals_mj.outputs.run_to_folder``, 1000 rows a
chunk) and read back from its ``timeseries.npz``; it must give the same hashes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from pals_mj.scenario import Scenario

SCENARIOS: dict[str, dict] = {
    "passive-bump": dict(road="bump", speed_kmh=20.0, duration_s=4.0, controller="passive"),
    "hinf-C": dict(road="iso8608", road_class="C", speed_kmh=100.0, duration_s=3.0, seed=1,
                   controller="hinf"),
    "mu-C": dict(road="iso8608", road_class="C", speed_kmh=100.0, duration_s=3.0, seed=1,
                 controller="mu"),
    "pid-mu-C": dict(road="iso8608", road_class="C", speed_kmh=100.0, duration_s=3.0, seed=1,
                     controller="pid-mu"),
    "hinf-bump-2403kg": dict(road="bump", speed_kmh=20.0, duration_s=4.0, sprung_mass_kg=2403.0,
                             controller="hinf"),
}


def signals_hash(signals: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for k in sorted(signals):
        a = np.ascontiguousarray(signals[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def run(name: str, kw: dict) -> dict[str, np.ndarray]:
    sc = Scenario(**kw)
    try:
        from pals_mj.scenario import run_scenario
    except ImportError:  # before the structure move (kept for the record)
        from pals_mj.controllers.registry import make_controller
        from pals_mj.simulation import Simulation

        sim = Simulation(sc.vehicle(), make_controller(sc.controller), sc.sim_config(),
                         heightfield=sc.heightfield())
        return sim.run().signals
    return run_scenario(sc).signals


def run_streamed(name: str, kw: dict) -> dict[str, np.ndarray]:
    from pals_mj.outputs import load_run, run_to_folder

    with tempfile.TemporaryDirectory() as d:
        written = run_to_folder(Scenario(**kw), Path(d) / name, chunk_rows=1000)
        return dict(load_run(written.path).signals)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="also write the hashes to this file")
    ap.add_argument("--exclude", nargs="*", default=[], metavar="SIGNAL",
                    help="signals left out of the hash (e.g. ones a change added)")
    ap.add_argument("--streamed", action="store_true",
                    help="hash the run streamed to disk and read back (pals run's path)")
    args = ap.parse_args(argv)
    out = {}
    for name, kw in SCENARIOS.items():
        signals = (run_streamed if args.streamed else run)(name, kw)
        sig = {k: v for k, v in signals.items() if k not in set(args.exclude)}
        out[name] = signals_hash(sig)
        print(f"{name:18s} {out[name]}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
