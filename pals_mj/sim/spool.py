"""A run's log on disk, written chunk by chunk so that memory stays flat (docs/outputs.md).

A spool folder holds one raw file per signal (``<name>.f64``: little-endian
float64, C order, rows appended as the log's chunks fill) and, written last by
an atomic rename, ``spool.json``: the signal names in log order, their shapes
and the byte size of each file. A folder without ``spool.json``, or with a file
of the wrong size, is not a log (:class:`IncompleteSpoolError`): an interrupted
run is never read as a result.

:class:`SpoolWriter` is the :class:`~pals_mj.sim.log.LogSink` the loop writes to;
:class:`Spool` reads a complete folder back whole, in blocks, or memory-mapped;
:class:`SpoolSignals` is the read-only mapping ``name -> array`` that a streamed
:class:`~pals_mj.sim.log.RunResult` carries, loading one signal at a time.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pals_mj.conventions import COLUMNS, CORNER_SIGNALS, SCALAR_SIGNALS
from pals_mj.sim.log import LazySignals

__all__ = ["SPOOL_INDEX", "DTYPE", "IncompleteSpoolError", "SpoolWriter", "Spool",
           "SpoolSignals"]

SPOOL_INDEX = "spool.json"
#: Every spooled array is float64, little-endian (what the log holds).
DTYPE = np.dtype("<f8")
_SUFFIX = ".f64"


class IncompleteSpoolError(FileNotFoundError):
    """A spool folder that is not a complete log (no index, or a file of the wrong size)."""


def _signal_names() -> list[str]:
    # The order of RunLog.signals(), which is the member order of timeseries.npz.
    return ["t", *SCALAR_SIGNALS, *CORNER_SIGNALS, "qpos", "t_pose"]


class SpoolWriter:
    """Appends the log's chunks to one raw file per signal; :meth:`close` writes the index.

    Parameters
    ----------
    folder : str or Path
        Created if missing; must not already hold a spool.
    nq : int
        Width of a ``qpos`` row.
    """

    def __init__(self, folder: str | Path, nq: int):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        if (self.folder / SPOOL_INDEX).exists():
            raise FileExistsError(f"{self.folder} already holds a spool")
        self.nq = int(nq)
        self.n_rows = 0
        self.n_poses = 0
        self.closed = False
        for name in _signal_names():
            (self.folder / (name + _SUFFIX)).write_bytes(b"")

    def _append(self, name: str, a: np.ndarray) -> None:
        with open(self.folder / (name + _SUFFIX), "ab") as fh:
            fh.write(np.ascontiguousarray(a, dtype=DTYPE).data)

    def write(self, t: np.ndarray, rows: np.ndarray, t_pose: np.ndarray,
              qpos: np.ndarray) -> None:
        """Append ``len(t)`` log rows and ``len(t_pose)`` poses (arrays are copied out)."""
        if self.closed:
            raise ValueError("spool already closed")
        self._append("t", t)
        for k in SCALAR_SIGNALS:
            self._append(k, rows[:, COLUMNS[k]])
        for k in CORNER_SIGNALS:
            self._append(k, rows[:, COLUMNS[k]])
        self._append("qpos", qpos)
        self._append("t_pose", t_pose)
        self.n_rows += len(t)
        self.n_poses += len(t_pose)

    def close(self) -> None:
        """Write ``spool.json`` (temp file + rename): from now on the folder is a log."""
        shapes: dict[str, list[int]] = {"t": [self.n_rows], "t_pose": [self.n_poses],
                                        "qpos": [self.n_poses, self.nq]}
        for k in SCALAR_SIGNALS:
            shapes[k] = [self.n_rows]
        for k in CORNER_SIGNALS:
            shapes[k] = [self.n_rows, 4]
        index = {"dtype": DTYPE.str, "signals": {
            k: {"shape": shapes[k], "bytes": int(np.prod(shapes[k])) * DTYPE.itemsize}
            for k in _signal_names()}}
        tmp = self.folder / f".{SPOOL_INDEX}.tmp"
        tmp.write_text(json.dumps(index, indent=1))
        os.replace(tmp, self.folder / SPOOL_INDEX)
        self.closed = True


class Spool:
    """A complete spool folder, read back (raises :class:`IncompleteSpoolError` otherwise)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        idx = self.folder / SPOOL_INDEX
        if not idx.is_file():
            raise IncompleteSpoolError(
                f"{self.folder} is not a complete run log (no {SPOOL_INDEX}): "
                "the run was interrupted or is still being written")
        index = json.loads(idx.read_text())
        self.dtype = np.dtype(index["dtype"])
        self._shapes = {k: tuple(v["shape"]) for k, v in index["signals"].items()}
        for k, v in index["signals"].items():
            size = self.path(k).stat().st_size if self.path(k).is_file() else -1
            if size != v["bytes"]:
                raise IncompleteSpoolError(
                    f"{self.path(k)}: {size} bytes, the index says {v['bytes']}: "
                    "a partial or damaged run log")

    @property
    def names(self) -> list[str]:
        """Signal names in log order."""
        return list(self._shapes)

    def shape(self, name: str) -> tuple[int, ...]:
        return self._shapes[name]

    def path(self, name: str) -> Path:
        return self.folder / (name + _SUFFIX)

    def nbytes(self, name: str) -> int:
        return int(np.prod(self._shapes[name])) * self.dtype.itemsize

    def read(self, name: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Rows ``start:stop`` of a signal as a new array (the whole signal by default)."""
        shape = self._shapes[name]
        n = shape[0]
        stop = n if stop is None else min(stop, n)
        start = min(max(start, 0), stop)
        width = int(np.prod(shape[1:], dtype=int))
        a = np.fromfile(self.path(name), dtype=self.dtype, count=(stop - start) * width,
                        offset=start * width * self.dtype.itemsize)
        return a.reshape((stop - start, *shape[1:]))

    def blocks(self, name: str, rows: int) -> Iterator[np.ndarray]:
        """The signal in consecutive blocks of ``rows`` rows (the last may be shorter)."""
        n = self._shapes[name][0]
        for a in range(0, n, rows):
            yield self.read(name, a, a + rows)

    def memmap(self, name: str) -> np.ndarray:
        """A read-only memory map of a signal (pages are read as they are touched)."""
        shape = self._shapes[name]
        if shape[0] == 0:
            return np.zeros(shape, dtype=self.dtype)
        return np.memmap(self.path(name), dtype=self.dtype, mode="r", shape=shape)


class SpoolSignals(LazySignals):
    """The signals of a :class:`Spool` as a read-only mapping, loaded one at a time
    (:class:`~pals_mj.sim.log.LazySignals`)."""

    def __init__(self, spool: Spool):
        super().__init__(spool.names, spool.read)
        self.spool = spool
