"""Benchmark of the road package (not a test).

Times the generation of a 1 km two-track ISO 8608 class C profile at 1 cm, its
heightfield (at the default 5 cm columns and at the profile's 1 cm), adding it
to an MjSpec and compiling, and one four-tire height query (scalar path: four
calls of ``height_and_slope``; vectorised path: one call with four points).
Prints a markdown table and writes it as the section "## Roads" of
``docs/bench_roads.md``.

Usage: ``python tools/bench_roads.py [--out docs/bench_roads.md]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from pals_mj.roads import heightfield_from_profile, iso8608_profile
from pals_mj.vehicle.terrain import add_heightfield

HALF_TRACK_F_M, HALF_TRACK_R_M, WHEELBASE_M = 1.677 / 2, 1.696 / 2, 3.076


def best_of(fn: Callable[[], object], repeat: int, number: int = 1) -> float:
    """Best mean time per call (s) over ``repeat`` runs of ``number`` calls."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/bench_roads.md"))
    args = parser.parse_args()

    rows: list[tuple[str, str]] = []

    def gen() -> object:
        return iso8608_profile("C", seed=1, length_m=1000.0, dx_m=0.01)

    t = best_of(gen, 5)
    rows.append(("ISO 8608 class C, 1 km, 1 cm, two tracks (100 001 samples)", f"{t * 1e3:.1f} ms"))
    profile = gen()
    for dx in (0.05, 0.01):
        t = best_of(lambda dx=dx: heightfield_from_profile(profile, dx_m=dx), 5)
        hf = heightfield_from_profile(profile, dx_m=dx)
        rows.append(
            (
                f"heightfield at {dx * 100:.0f} cm ({hf.nrow} x {hf.ncol} cells, "
                f"{hf.nbytes / 1e6:.1f} MB)",
                f"{t * 1e3:.1f} ms",
            )
        )

    def build() -> mujoco.MjModel:
        spec = mujoco.MjSpec()
        add_heightfield(spec, hf)
        return spec.compile()

    t = best_of(build, 3)
    rows.append((f"add_heightfield + MjSpec.compile ({hf.nrow} x {hf.ncol})", f"{t * 1e3:.1f} ms"))

    x_f = 500.123
    xs = (x_f, x_f, x_f - WHEELBASE_M, x_f - WHEELBASE_M)
    ys = (HALF_TRACK_F_M, -HALF_TRACK_F_M, HALF_TRACK_R_M, -HALF_TRACK_R_M)
    hf.height_and_slope(xs[0], ys[0])  # build the scalar table once

    def four_scalar() -> None:
        q = hf.height_and_slope
        for x, y in zip(xs, ys, strict=True):
            q(x, y)

    xa, ya = np.array(xs), np.array(ys)
    n = 20_000
    t_s = best_of(four_scalar, 5, n)
    t_v = best_of(lambda: hf.height_and_slope(xa, ya), 5, n)
    rows.append(("four-tire height + slope query, scalar (4 calls)", f"{t_s * 1e6:.2f} us"))
    rows.append(("four-tire height + slope query, vectorised (1 call)", f"{t_v * 1e6:.2f} us"))

    table = ["| operation | time |", "| --- | --- |"] + [f"| {a} | {b} |" for a, b in rows]
    machine = f"{platform.machine()} ({os.cpu_count()} cores), Python {platform.python_version()}"
    text = "\n".join(
        [
            "## Roads",
            "",
            f"`python tools/bench_roads.py` on {machine}, numpy {np.__version__}, "
            f"mujoco {mujoco.__version__}; best of several runs.",
            "",
            *table,
            "",
            "A physics step at 1 kHz has 1000 us; the scalar four-tire query is the",
            "path for per-step tire code (no numpy overhead on tiny arrays).",
            "",
        ]
    )
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
