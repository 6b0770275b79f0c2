"""The batch folder on disk (layout in docs/batch.md): run folders, whole or absent, and the
batch table.

::

    BATCH/
      spec.toml, batch.json          the spec as given; versions, git revision, run list
      runs/<run_id>/                 one run, staged and renamed into place (pals_mj.outputs):
          timeseries.npz             signals in the format of docs/outputs.md
          timeseries.mat             the same for MATLAB (optional)
          recording.rrd              rerun recording (optional: spec ``record``, --record)
          metrics.json               pals run's summary
          row.json                   the run's row of the table
          run.json                   scenario, run id, code version, status, wall time
          COMPLETE                   written last; a folder without it is not a result
      table.csv, table.parquet, table.mat   one row per run of the spec, in spec order
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from pals_mj.outputs import COMPLETE_MARKER, _npz_from_spool, atomic_file, staged_dir
from pals_mj.sim.spool import SpoolSignals

__all__ = ["RUNS_DIR", "RECORDING_FILE", "run_path", "finished", "recording_path", "read_row",
           "read_run_json", "write_run", "write_table", "read_table", "save_mat", "TABLE_FILES"]

RUNS_DIR = "runs"
RECORDING_FILE = "recording.rrd"
TABLE_FILES = ("table.csv", "table.parquet", "table.mat")


def run_path(batch_dir: str | Path, run_id: str) -> Path:
    return Path(batch_dir) / RUNS_DIR / run_id


def recording_path(batch_dir: str | Path, run_id: str) -> Path:
    return run_path(batch_dir, run_id) / RECORDING_FILE


def finished(batch_dir: str | Path, run_id: str, *, recording: bool = False) -> str | None:
    """The status of a finished run ('ok', 'failed', 'diverged'), or None if it has no
    complete folder (never run, or interrupted: only COMPLETE folders count).

    ``recording``: the run is also asked for its recording, so an 'ok' run without
    ``recording.rrd`` in its complete folder is not finished (it runs again and its
    folder is rewritten whole, recording included; failed and diverged runs have no
    result to record and stay finished).
    """
    p = run_path(batch_dir, run_id)
    if not (p / COMPLETE_MARKER).is_file():
        return None
    try:
        status = json.loads((p / "run.json").read_text())["status"]
    except (OSError, ValueError, KeyError):
        return None
    if recording and status == "ok" and not (p / RECORDING_FILE).is_file():
        return None
    return status


def read_row(batch_dir: str | Path, run_id: str) -> dict:
    return json.loads((run_path(batch_dir, run_id) / "row.json").read_text())


def read_run_json(batch_dir: str | Path, run_id: str) -> dict:
    return json.loads((run_path(batch_dir, run_id) / "run.json").read_text())


def save_mat(signals: dict, path: str | Path, extra: dict | None = None) -> None:
    """Write signals (and ``extra`` fields) to a MATLAB .mat file (scipy.io.savemat)."""
    from scipy.io import savemat

    savemat(str(path), _MatVariables(signals, extra or {}), do_compression=True,
            oned_as="column", long_field_names=True)


class _MatVariables(Mapping):
    """The signals then the extra fields, each loaded when savemat writes it (a streamed
    run's signals are read from disk one at a time)."""

    def __init__(self, signals: Mapping, extra: dict):
        self._s, self._extra = signals, extra
        self._names = [k for k in signals if k not in extra] + list(extra)

    def __getitem__(self, k):
        return self._extra[k] if k in self._extra else np.asarray(self._s[k])

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def write_run(batch_dir: str | Path, run_id: str, *, row: dict, run_json: dict,
              signals: dict | None = None, metrics: dict | None = None,
              mat: bool = False, recording: Callable[[Path], object] | None = None) -> Path:
    """Write one run folder whole (staged, renamed into place; replaces an older one).

    ``recording(path)`` writes the run's recording into the staging folder, so it lands
    with the other files or not at all; its wall time goes to run.json
    (``recording_s``), and an error is recorded there (``recording_error``) without
    failing the run (the file is then absent, and a batch asking for recordings runs
    the run again).
    """
    target = run_path(batch_dir, run_id)
    with staged_dir(target, replace=True) as tmp:
        if recording is not None:
            t0 = time.perf_counter()
            try:
                recording(tmp / RECORDING_FILE)
            except Exception as e:  # noqa: BLE001 - the run's result stands without it
                (tmp / RECORDING_FILE).unlink(missing_ok=True)
                run_json = {**run_json, "recording_error": f"{type(e).__name__}: {e}"}
            else:
                run_json = {**run_json, "recording_s": time.perf_counter() - t0}
        if signals is not None:
            # Uncompressed: ride signals compress by < 10 % and deflate costs ~0.5 s a run.
            if isinstance(signals, SpoolSignals):  # a streamed run, from disk in blocks
                _npz_from_spool(signals.spool, tmp / "timeseries.npz", compress=False)
            else:
                np.savez(tmp / "timeseries.npz", **signals)
            if mat:
                save_mat(signals, tmp / "timeseries.mat",
                         {"corners": np.array(["FL", "FR", "RL", "RR"], dtype=object),
                          "run_id": run_id})
        if metrics is not None:
            (tmp / "metrics.json").write_text(json.dumps(metrics, indent=1))
        (tmp / "row.json").write_text(json.dumps(row, indent=1, default=_json_default))
        (tmp / "run.json").write_text(json.dumps(run_json, indent=1, default=_json_default))
    return target


def _columns(rows: list[dict]) -> list[str]:
    cols: list[str] = []
    seen = set()
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return v


def write_table(batch_dir: str | Path, rows: list[dict], *, parquet: bool = True) -> list[Path]:
    """Write table.csv (and table.parquet, table.mat), each atomically. Returns the paths."""
    out = Path(batch_dir)
    cols = _columns(rows)
    written = []
    with atomic_file(out / "table.csv") as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for r in rows:
                w.writerow([_csv_value(r.get(c)) for c in cols])
    written.append(out / "table.csv")
    columns = {c: [r.get(c) for r in rows] for c in cols}
    if parquet:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            pq = None
        if pq is not None:
            with atomic_file(out / "table.parquet") as tmp:
                pq.write_table(pa.table(columns), tmp)
            written.append(out / "table.parquet")
    mat = {}
    for c, vals in columns.items():
        if len(c) > 63:  # MATLAB's limit on a struct field name
            continue
        if all(isinstance(v, (int, float)) or v is None for v in vals):
            mat[c] = np.array([np.nan if v is None else float(v) for v in vals])
        else:
            mat[c] = np.array(["" if v is None else str(v) for v in vals], dtype=object)
    with atomic_file(out / "table.mat") as tmp:
        save_mat({}, tmp, {"table": mat})
    written.append(out / "table.mat")
    return written


def read_table(batch_dir: str | Path) -> list[dict]:
    """table.csv back as rows (numbers as float, empty cells as NaN/None)."""
    with open(Path(batch_dir) / "table.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        d = {}
        for k, v in r.items():
            try:
                d[k] = float(v) if v != "" else None
            except ValueError:
                d[k] = v
        out.append(d)
    return out
