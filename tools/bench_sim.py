"""Benchmark: bare MuJoCo step vs the full passive step, and real-time factor.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/bench_sim.py [--seconds 10]

Measures, on ISO class C at 100 km/h (the heaviest road case), per physics step
of 1 ms: ``mj_step`` alone on the same model; the full physics step
(mj_step1 + tires/dampers/drive + actuator chain + mj_step2); the force elements
alone; and per control step (1 kHz) the measurement, logging and driver
overhead; then a whole ``Simulation.run`` as a real-time factor. Prints a
markdown table (the numbers in BENCHMARKS.md come from this script).
"""

from __future__ import annotations

import argparse
import platform
import time

import mujoco

from pals_mj.controllers.runtime.passive import PassiveController
from pals_mj.scenario import Scenario
from pals_mj.sim.loop import Simulation


def best_of(fn, n: int, repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time of the full run")
    args = ap.parse_args()
    sc = Scenario(road="iso8608", speed_kmh=100.0, duration_s=args.seconds)
    sim = Simulation(sc.vehicle(), PassiveController(), sc.sim_config(),
                     heightfield=sc.heightfield())
    sim.run()  # warm-up (numba compile, caches)
    sim.reset()
    m, d = sim.model, sim.data
    n = 2000
    bare = best_of(lambda: mujoco.mj_step(m, d), n)
    sim.reset()
    full = best_of(sim._physics_step, n)
    forces = best_of(lambda: sim.forces.apply(d, 0.001), n)
    meas = best_of(sim.measure, n)
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    simulated = args.seconds + sim.cfg.settle_s
    rows = [
        ("bare `mj_step` (same model)", bare * 1e6, 1.0),
        ("full passive physics step", full * 1e6, full / bare),
        ("  of which force elements (numba)", forces * 1e6, forces / bare),
        ("control-step measurement (1 kHz)", meas * 1e6, meas / bare),
    ]
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}, "
          f"mujoco {mujoco.__version__}, nv={m.nv}, neq rows={d.ne}")
    print("| what | µs per call | × bare step |\n| --- | --- | --- |")
    for name, us, ratio in rows:
        print(f"| {name} | {us:.1f} | {ratio:.2f} |")
    print(f"\nfull run: {simulated:.1f} s simulated in {wall:.2f} s wall = "
          f"{simulated / wall:.1f}x real time (1 ms physics, 1 kHz control and logging)")


if __name__ == "__main__":
    main()
