"""Write and read a run's output folder (formats in docs/outputs.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pals_mj.analysis.metrics import summary
from pals_mj.conventions import CORNER_SIGNALS, CORNERS, SCALAR_SIGNALS
from pals_mj.sim.log import RunResult

__all__ = ["save_run", "load_run"]


def save_run(result: RunResult, out_dir: str | Path, scenario: dict | None = None,
             metrics: dict | None = None) -> Path:
    """Write timeseries.npz, timeseries.csv, metrics.json and run.json to ``out_dir``.

    ``metrics``: the run's :func:`pals_mj.analysis.metrics.summary`, computed here
    if not given.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = result.signals
    np.savez_compressed(out / "timeseries.npz", **s)
    cols = ["t", *SCALAR_SIGNALS] + [f"{k}_{c}" for k in CORNER_SIGNALS for c in CORNERS]
    data = np.column_stack(
        [s["t"], *(s[k] for k in SCALAR_SIGNALS)] + [s[k][:, i] for k in CORNER_SIGNALS
                                                     for i in range(4)]
    )
    np.savetxt(out / "timeseries.csv", data, delimiter=",", header=",".join(cols), comments="",
               fmt="%.9g")
    metrics = summary(s) if metrics is None else metrics
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    (out / "run.json").write_text(json.dumps({"scenario": scenario or {}, **result.meta},
                                             indent=2, default=str))
    return out


def load_run(out_dir: str | Path) -> RunResult:
    """Read a run folder back (signals from timeseries.npz, meta from run.json)."""
    out = Path(out_dir)
    with np.load(out / "timeseries.npz") as z:
        signals = {k: z[k] for k in z.files}
    meta = json.loads((out / "run.json").read_text())
    return RunResult(signals=signals, meta=meta)
