"""Benchmark: what the per-process model memo saves a batch run (pals_mj.vehicle.model).

    .venv/bin/python tools/bench_model_memo.py [--repeat 7]

For the roads of the shipped Section IV spec (ISO 8608 class C 100 km/h 20 s, the
bump 20 km/h 5 s, flat ground for the manoeuvres): the compile (``load_model`` with the
memo off) against the memo's copy (``mj_copyModel``), and the whole ``Simulation``
set-up both ways; best of ``--repeat``, CPU time, interleaved. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import time

from pals_mj.controllers.runtime.passive import PassiveController
from pals_mj.scenario import Scenario
from pals_mj.sim.loop import Simulation
from pals_mj.vehicle import model as vmodel

CASES = {
    "ISO 8608 C, 100 km/h, 20 s": Scenario(road="iso8608", speed_kmh=100.0, duration_s=20.0,
                                           seed=1),
    "bump, 20 km/h, 5 s (PMSM)": Scenario(road="bump", speed_kmh=20.0, duration_s=5.0,
                                          actuator="pmsm"),
    "flat (manoeuvres), PMSM": Scenario(road="flat", speed_kmh=100.0, duration_s=6.0,
                                        actuator="pmsm", manoeuvre="step-steer"),
}


def _cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}; best of {args.repeat}, CPU ms\n")
    print("| road | compile (memo off) | memo copy | Simulation set-up, memo off | "
          "memo on | saved a run |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, sc in CASES.items():
        vp, hf = sc.vehicle(), sc.heightfield()
        best = {k: float("inf") for k in ("compile", "copy", "sim_off", "sim_on")}
        for _ in range(args.repeat):
            vmodel.set_model_memo(0)
            best["compile"] = min(best["compile"], _cpu(lambda: vmodel.load_model(vp, hf)))  # noqa: B023
            best["sim_off"] = min(best["sim_off"], _cpu(lambda: Simulation(  # noqa: B023
                vp, PassiveController(), sc.sim_config(), heightfield=hf)))  # noqa: B023
            vmodel.set_model_memo(4)
            vmodel.load_model(vp, hf)  # the memo holds it
            best["copy"] = min(best["copy"], _cpu(lambda: vmodel.load_model(vp, hf)))  # noqa: B023
            best["sim_on"] = min(best["sim_on"], _cpu(lambda: Simulation(  # noqa: B023
                vp, PassiveController(), sc.sim_config(), heightfield=hf)))  # noqa: B023
        vmodel.set_model_memo(0)
        ms = {k: 1e3 * v for k, v in best.items()}
        print(f"| {label} | {ms['compile']:.1f} | {ms['copy']:.2f} | {ms['sim_off']:.1f} | "
              f"{ms['sim_on']:.1f} | {ms['sim_off'] - ms['sim_on']:.1f} |")


if __name__ == "__main__":
    main()
