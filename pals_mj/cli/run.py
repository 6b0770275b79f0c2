"""``pals run``: simulate one scenario and write its time series and metrics.

Thin: parses the options into a :class:`~pals_mj.scenario.Scenario`, calls
:func:`~pals_mj.scenario.run_scenario`, computes the metrics once
(:mod:`pals_mj.analysis.metrics`) and writes the run folder (:mod:`pals_mj.outputs`).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from pals_mj.vehicle.params import SPRUNG_MASS_NOMINAL_KG, ParameterError

DEFAULT_OUT = "runs/default"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--road", default="bump", help="flat | bump | iso8608 (default bump)")
    p.add_argument("--road-class", default="C", help="ISO 8608 class A-H (default C)")
    p.add_argument("--speed", type=float, default=None,
                   help="speed in km/h (default 20 on the bump, 100 otherwise)")
    p.add_argument("--payload", type=float, default=SPRUNG_MASS_NOMINAL_KG,
                   help=f"sprung mass in kg, 2403..2997 (default {SPRUNG_MASS_NOMINAL_KG:g} "
                   "= M_nom)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time in s (default 5 on the bump, 10 otherwise)")
    p.add_argument("--seed", type=int, default=0, help="road seed (iso8608)")
    p.add_argument("--controller", default="passive", help="controller name (default passive)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--rerun", default=None, metavar="FILE.rrd", help="also write a rerun recording")
    p.add_argument("--no-plot", action="store_true", help="do not write summary.png")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def main(args: argparse.Namespace) -> int:
    from pals_mj.analysis.metrics import summary
    from pals_mj.controllers.runtime.registry import make_controller
    from pals_mj.outputs import save_run
    from pals_mj.scenario import Scenario, run_scenario
    from pals_mj.sim.guard import SimulationDiverged

    bump = args.road == "bump"
    try:
        sc = Scenario(
            road=args.road,
            road_class=args.road_class,
            speed_kmh=args.speed if args.speed is not None else (20.0 if bump else 100.0),
            sprung_mass_kg=args.payload,
            duration_s=args.duration if args.duration is not None else (5.0 if bump else 10.0),
            seed=args.seed,
            controller=args.controller,
        )
        controller = make_controller(sc.controller)
    except (ParameterError, ValueError) as e:
        print(f"pals run: error: {e}", file=sys.stderr)
        return 2
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    log(f"pals run: {sc.road} road, {sc.speed_kmh:g} km/h, M_s = {sc.sprung_mass_kg:g} kg, "
        f"{sc.duration_s:g} s, controller {sc.controller}")
    t0 = time.perf_counter()

    def progress(t, total):
        log(f"  t = {t:5.1f} / {total:g} s  ({time.perf_counter() - t0:5.1f} s wall)")

    try:
        result = run_scenario(sc, controller, progress=None if args.quiet else progress)
    except SimulationDiverged as e:
        print(f"pals run: {e}", file=sys.stderr)
        return 3
    run_wall = time.perf_counter() - t0
    metrics = summary(result.signals)
    out = save_run(result, Path(args.out), scenario=dataclasses.asdict(sc), metrics=metrics)
    if not args.no_plot:
        from pals_mj.viz.plots import plot_run

        title = (f"{sc.controller} on {sc.road}"
                 f"{' ' + sc.road_class if sc.road == 'iso8608' else ''}, "
                 f"{sc.speed_kmh:g} km/h, M_s = {sc.sprung_mass_kg:g} kg")
        plot_run(result, out / "summary.png", title=title)
    if args.rerun:
        from pals_mj.vehicle.model import load_model
        from pals_mj.viz.recording import record_run

        record_run(result, args.rerun, model=load_model(sc.vehicle(), sc.heightfield()))
        log(f"  rerun recording: {args.rerun}")
    wall = time.perf_counter() - t0
    settle_s = result.meta["config"]["settle_s"]
    m = metrics
    log(f"done in {wall:.1f} s wall (simulation {run_wall:.1f} s incl. settling, "
        f"{(sc.duration_s + settle_s) / run_wall:.1f}x real time) -> {out}")
    log(f"  heave acc RMS {m['heave_acc']['rms']:.3f} m/s^2, p2p {m['heave_acc']['p2p']:.3f}; "
        f"max loop gap {m['loop_gap_max_m'] * 1e3:.4f} mm; min tire load "
        f"{m['min_tire_load_N']:.0f} N")
    return 0
