"""Write and read a run's output folder (formats in docs/outputs.md): whole or not at all.

A run folder is written into a hidden staging folder beside the target and
renamed into place only when every file is complete; its last file is
``COMPLETE`` (JSON: the files and their sizes). :func:`load_run` refuses a
folder without it. An existing target is replaced whole (old files never mix
with new ones) when ``replace=True``, else refused; an interrupted write
(exception, Ctrl-C) removes its staging folder. A process killed outright
(SIGKILL) can leave only a hidden ``.<name>.staging-*`` folder, which readers
never take for a run and the next write into the same parent removes.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pals_mj.analysis.metrics import summary
from pals_mj.conventions import CORNER_SIGNALS, CORNERS, SCALAR_SIGNALS
from pals_mj.sim.log import RunResult

__all__ = [
    "COMPLETE_MARKER",
    "IncompleteRunError",
    "OutputPathError",
    "check_output_dir",
    "check_output_file",
    "staged_dir",
    "write_run_files",
    "save_run",
    "load_run",
    "atomic_file",
]

COMPLETE_MARKER = "COMPLETE"


class OutputPathError(ValueError):
    """An output path cannot be written (named in the message)."""


class IncompleteRunError(FileNotFoundError):
    """A folder that is not a complete run (no COMPLETE marker)."""


def _writable_parent(path: Path, what: str) -> None:
    parent = path.parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OutputPathError(f"{what} {path}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {path}: folder {probe} is not writable")


def check_output_dir(path: str | Path, *, replace: bool, what: str = "--out") -> Path:
    """Check, before any work, that a run folder can be written at ``path``.

    Raises :class:`OutputPathError` if ``path`` is a file, its parent cannot be
    created or written, or it exists and ``replace`` is False.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{what} {p} is a file, not a folder")
    if p.exists() and not replace:
        raise OutputPathError(f"{what} {p} already exists: pass --force to replace it")
    _writable_parent(p, what)
    return p


def check_output_file(path: str | Path, *, suffix: str | None = None,
                      what: str = "--rerun") -> Path:
    """Check, before any work, that a file can be written at ``path``."""
    p = Path(path)
    if p.is_dir():
        raise OutputPathError(f"{what} {p} is a folder, not a file")
    if suffix is not None and p.suffix != suffix:
        raise OutputPathError(f"{what} {p} must end in {suffix}")
    _writable_parent(p, what)
    return p


def _remove_stale_staging(parent: Path, name: str) -> None:
    for old in parent.glob(f".{name}.staging-*"):
        pid = old.name.rsplit("-", 1)[-1]
        if pid.isdigit() and _pid_alive(int(pid)):
            continue
        shutil.rmtree(old, ignore_errors=True)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def staged_dir(out_dir: str | Path, *, replace: bool = False) -> Iterator[Path]:
    """A staging folder that becomes ``out_dir`` (marked COMPLETE) when the block ends.

    On an exception (KeyboardInterrupt included) the staging folder is removed
    and ``out_dir`` is left as it was.
    """
    out = Path(out_dir)
    check_output_dir(out, replace=replace)
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_staging(out.parent, out.name)
    final = out.parent / f".{out.name}.staging-{os.getpid()}"
    shutil.rmtree(final, ignore_errors=True)
    final.mkdir()
    try:
        yield final
        files = sorted(p.name for p in final.iterdir())
        (final / COMPLETE_MARKER).write_text(json.dumps(
            {"files": {f: (final / f).stat().st_size for f in files}}, indent=1))
        if out.exists():
            if not replace:
                raise OutputPathError(f"--out {out} already exists: pass --force to replace it")
            trash = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.rename(out, trash)
            os.rename(final, out)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.rename(final, out)
    except BaseException:
        shutil.rmtree(final, ignore_errors=True)
        raise


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """A temporary file beside ``path``, renamed onto it when the block ends."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}{p.suffix}")
    try:
        yield tmp
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_run_files(result: RunResult, folder: Path, scenario: dict | None = None,
                    metrics: dict | None = None) -> None:
    """Write timeseries.npz, timeseries.csv, metrics.json and run.json into ``folder``."""
    s = result.signals
    np.savez_compressed(folder / "timeseries.npz", **s)
    cols = ["t", *SCALAR_SIGNALS] + [f"{k}_{c}" for k in CORNER_SIGNALS for c in CORNERS]
    data = np.column_stack(
        [s["t"], *(s[k] for k in SCALAR_SIGNALS)] + [s[k][:, i] for k in CORNER_SIGNALS
                                                     for i in range(4)]
    )
    np.savetxt(folder / "timeseries.csv", data, delimiter=",", header=",".join(cols),
               comments="", fmt="%.9g")
    metrics = summary(s) if metrics is None else metrics
    (folder / "metrics.json").write_text(json.dumps(metrics, indent=2))
    (folder / "run.json").write_text(json.dumps({"scenario": scenario or {}, **result.meta},
                                                indent=2, default=str))


def save_run(result: RunResult, out_dir: str | Path, scenario: dict | None = None,
             metrics: dict | None = None, *, replace: bool = True) -> Path:
    """Write a complete run folder at ``out_dir`` (staged, then renamed into place).

    ``metrics``: the run's :func:`pals_mj.analysis.metrics.summary`, computed here
    if not given. ``replace``: replace an existing folder whole (default), or
    refuse it (:class:`OutputPathError`).
    """
    out = Path(out_dir)
    with staged_dir(out, replace=replace) as tmp:
        write_run_files(result, tmp, scenario, metrics)
    return out


def load_run(out_dir: str | Path) -> RunResult:
    """Read a complete run folder back (signals from timeseries.npz, meta from run.json).

    Raises :class:`IncompleteRunError` for a folder without the COMPLETE marker.
    """
    out = Path(out_dir)
    if not (out / COMPLETE_MARKER).is_file():
        raise IncompleteRunError(
            f"{out} is not a complete run folder (no {COMPLETE_MARKER} marker): "
            "it was interrupted or not written by pals run"
        )
    with np.load(out / "timeseries.npz") as z:
        signals = {k: z[k] for k in z.files}
    meta = json.loads((out / "run.json").read_text())
    return RunResult(signals=signals, meta=meta)
