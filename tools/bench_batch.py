"""Benchmark: wall time of a batch (default: the shipped Section IV spec) on 1 and 2 local
worker processes, and the parallel efficiency T1 / (2 T2).

    .venv/bin/python tools/bench_batch.py [--spec SPEC] [--workers 1 2] [--out DIR]

Each measurement runs the whole spec into a fresh folder through `pals_mj.batch`'s
process pool (spawn; worker start-up included). Prints a Markdown table for
BENCHMARKS.md; the load average before each run, and the CPU time the workers got
against workers x wall, say how much of the cores the batch really had (on a
shared machine other processes take their part and the efficiency says little).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

from pals_mj.batch import store
from pals_mj.batch.executors import process_pool
from pals_mj.batch.runner import run_batch
from pals_mj.batch.spec import load_spec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=None)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", default=None, help="keep the batch folders here")
    args = ap.parse_args()
    spec = load_spec(args.spec)
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_batch_"))
    res = {}
    for w in args.workers:
        folder = base / f"workers{w}"
        shutil.rmtree(folder, ignore_errors=True)
        load = os.getloadavg()[0]
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        with process_pool(w) as ex:
            r = run_batch(spec, folder, ex, progress=lambda *a: None, executor_name=f"pool {w}")
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the pool's workers, joined
        cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        run_walls = [store.read_run_json(folder, rid)["wall_s"] for rid in r.run_ids]
        res[w] = {"wall_s": wall, "runs": len(r.computed), "failed": len(r.failed),
                  "sum_run_wall_s": sum(run_walls), "load_before": load,
                  "workers_cpu_s": cpu, "cpu_share": cpu / (w * wall)}
        print(json.dumps({w: res[w]}), flush=True)
    print()
    print("| workers | runs | wall (s) | sum of run walls (s) | workers' CPU (s) | "
          "CPU got / (workers x wall) | load avg before |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for w, v in res.items():
        print(f"| {w} | {v['runs']} ({v['failed']} failed) | {v['wall_s']:.1f} | "
              f"{v['sum_run_wall_s']:.1f} | {v['workers_cpu_s']:.1f} | {v['cpu_share']:.0%} | "
              f"{v['load_before']:.1f} |")
    if 1 in res and 2 in res:
        eff = res[1]["wall_s"] / (2 * res[2]["wall_s"])
        print(f"\nparallel efficiency 1 -> 2 workers: T1 / (2 T2) = {eff:.0%}")
    if not args.out:
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
