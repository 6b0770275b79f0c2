"""Benchmark: whole-run cost per physics step for named controllers, × the bare step.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/bench_run_cost.py [--seconds 10] [--repeats 3]

ISO class C at 100 km/h, 1 ms physics, 1 kHz control and logging. For each
controller: wall time of a whole run (settling included) divided by the number
of physics steps, best of ``repeats``; the bare ``mj_step`` of the same model
is measured in the same process, so the ratio is comparable across machines.
"""

from __future__ import annotations

import argparse
import platform
import time

import mujoco

from pals_mj.scenario import Scenario


def _runner(sc: Scenario):
    try:
        from pals_mj.scenario import run_scenario

        return lambda: run_scenario(sc)
    except ImportError:  # before the structure move (kept for the record)
        from pals_mj.controllers.registry import make_controller
        from pals_mj.simulation import Simulation

        def go():
            Simulation(sc.vehicle(), make_controller(sc.controller), sc.sim_config(),
                       heightfield=sc.heightfield()).run()
        return go


def bare_step_s(sc: Scenario, n: int = 2000, repeats: int = 5) -> float:
    try:
        from pals_mj.vehicle.model import load_model
    except ImportError:  # before the structure move
        from pals_mj.model import load_model
    m = load_model(sc.vehicle(), sc.heightfield())
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--controllers", default="passive,hinf",
                    help="comma-separated controller names (module:Class and files too)")
    ap.add_argument("--actuator", default="lag", help="lag or pmsm (after issue 10)")
    args = ap.parse_args()
    base = Scenario(road="iso8608", road_class="C", speed_kmh=100.0, duration_s=args.seconds)
    bare = bare_step_s(base)
    settle = 1.5
    n_steps = round((args.seconds + settle) / base.physics_dt_s)
    print(f"machine: {platform.machine()}, Python {platform.python_version()}, "
          f"mujoco {mujoco.__version__}; bare mj_step {bare * 1e6:.1f} µs")
    print(f"actuator: {args.actuator}")
    print("| controller | µs per physics step | × bare step | real time |")
    print("| --- | --- | --- | --- |")
    for name in args.controllers.split(","):
        sc = base.replace(controller=name)
        if args.actuator != "lag":
            sc = sc.replace(actuator=args.actuator)
        go = _runner(sc)
        go()  # warm-up: numba caches, controller files
        best = float("inf")
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            go()
            best = min(best, time.perf_counter() - t0)
        per = best / n_steps
        print(f"| {name} | {per * 1e6:.1f} | {per / bare:.2f} | "
              f"{(args.seconds + settle) / best:.1f}× |", flush=True)


if __name__ == "__main__":
    main()
