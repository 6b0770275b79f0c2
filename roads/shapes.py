"""Deterministic road shapes: flat, the paper's raised-cosine bump, a sine, a CSV.

The bump of the paper (Section IV) is laterally uniform by default::

    h(x) = (H / 2) * (1 - cos(2 pi (x - x0) / L))   for x0 <= x <= x0 + L,  else 0

with H = 0.05 m and L = 2 m. The rear wheels meet it one wheelbase after the
front ones because they drive over the same heightfield (no hand-made delay).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .profile import RoadError, RoadProfile, _check_finite, _check_positive, _uniform_grid

__all__ = [
    "BumpTracks",
    "bump_height",
    "bump_profile",
    "flat_profile",
    "sine_profile",
    "csv_profile",
]

#: Which tracks a bump is on: both (the paper's, laterally uniform) or one side.
BumpTracks = Literal["both", "left", "right"]


def _check_height(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and abs(value) <= 1.0):
        raise RoadError(f"{name} = {value!r}; allowed range [-1, 1] m")


def bump_height(
    x_m: ArrayLike, *, height_m: float = 0.05, length_m: float = 2.0, start_m: float = 10.0
) -> NDArray[np.float64]:
    """Raised-cosine bump ``(H/2)(1 - cos(2 pi (x - x0)/L))`` on ``[x0, x0 + L]``, else 0.

    Parameters
    ----------
    x_m : array_like
        Distances (m).
    height_m : float
        Peak height ``H`` (m), in [-1, 1] (negative: a dip).
    length_m : float
        Base length ``L`` (m), > 0.
    start_m : float
        Start ``x0`` (m).

    Returns
    -------
    numpy.ndarray
        Heights (m).
    """
    _check_height("height_m", height_m)
    _check_positive("length_m", length_m, 1e4)
    _check_finite("start_m", start_m)
    x = np.asarray(x_m, dtype=np.float64)
    on = (x >= start_m) & (x <= start_m + length_m)
    h = 0.5 * height_m * (1.0 - np.cos(2.0 * np.pi * (x - start_m) / length_m))
    return np.where(on, h, 0.0)


def flat_profile(
    *, length_m: float = 100.0, dx_m: float = 0.05, x_start_m: float = -10.0, height_m: float = 0.0
) -> RoadProfile:
    """A flat road at ``height_m`` (m) from ``x_start_m`` over ``length_m`` (m).

    Examples
    --------
    >>> flat_profile(length_m=10.0, dx_m=1.0).x_m.size
    11
    """
    _check_height("height_m", height_m)
    x = _uniform_grid(length_m, dx_m, x_start_m)
    h = np.full_like(x, float(height_m))
    return RoadProfile(x_m=x, left_m=h, right_m=h, kind="flat", description=f"flat {height_m} m")


def bump_profile(
    *,
    height_m: float = 0.05,
    bump_length_m: float = 2.0,
    bump_start_m: float = 10.0,
    tracks: BumpTracks = "both",
    length_m: float = 60.0,
    dx_m: float = 0.01,
    x_start_m: float = -10.0,
) -> RoadProfile:
    """The paper's raised-cosine bump on a flat road (see :func:`bump_height`).

    Parameters
    ----------
    height_m, bump_length_m, bump_start_m : float
        ``H`` (m, default 0.05), ``L`` (m, default 2) and ``x0`` (m, default 10).
    tracks : {"both", "left", "right"}
        ``"both"`` is the paper's laterally uniform bump; one side excites roll.
    length_m, dx_m, x_start_m : float
        Road grid: covered length (m), spacing (m), first distance (m).

    Examples
    --------
    >>> p = bump_profile(dx_m=0.5)
    >>> float(p.height(11.0, "left"))
    0.05
    """
    if tracks not in ("both", "left", "right"):
        raise RoadError(f"tracks = {tracks!r}; allowed: 'both', 'left' or 'right'")
    x = _uniform_grid(length_m, dx_m, x_start_m)
    h = bump_height(x, height_m=height_m, length_m=bump_length_m, start_m=bump_start_m)
    zero = np.zeros_like(x)
    return RoadProfile(
        x_m=x,
        left_m=h if tracks in ("both", "left") else zero,
        right_m=h if tracks in ("both", "right") else zero,
        kind="bump",
        description=(
            f"raised-cosine bump H={height_m} m, L={bump_length_m} m, x0={bump_start_m} m, "
            f"tracks={tracks}"
        ),
    )


def sine_profile(
    *,
    amplitude_m: float = 0.01,
    wavelength_m: float = 5.0,
    phase_right_rad: float = 0.0,
    length_m: float = 200.0,
    dx_m: float = 0.05,
    x_start_m: float = -10.0,
) -> RoadProfile:
    """A sinusoidal road ``A sin(2 pi x / lambda)`` (right track shifted by a phase).

    At speed ``v`` it excites the car at ``v / wavelength_m`` Hz; a right phase
    of ``pi`` makes a pure roll input.
    """
    _check_height("amplitude_m", amplitude_m)
    _check_positive("wavelength_m", wavelength_m, 1e4)
    _check_finite("phase_right_rad", phase_right_rad)
    x = _uniform_grid(length_m, dx_m, x_start_m)
    arg = 2.0 * np.pi * x / wavelength_m
    return RoadProfile(
        x_m=x,
        left_m=amplitude_m * np.sin(arg),
        right_m=amplitude_m * np.sin(arg + phase_right_rad),
        kind="sine",
        description=f"sine A={amplitude_m} m, lambda={wavelength_m} m",
    )


def csv_profile(
    path: str | Path,
    *,
    distance_column: str = "distance_m",
    left_column: str = "left_m",
    right_column: str = "right_m",
    delimiter: str = ",",
) -> RoadProfile:
    """A user's measured profile from a CSV with a header row.

    The file holds one row per station: distance (m, strictly increasing) and
    the left and right track heights (m). Other columns are ignored.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    distance_column, left_column, right_column : str
        Header names of the three columns.
    delimiter : str
        Field separator.

    Raises
    ------
    RoadError
        For a missing column (naming the columns found), a non-numeric or
        non-finite (NaN) cell (naming the column and line), fewer than two
        rows, or a distance that does not strictly increase.
    """
    path = Path(path)
    with path.open(newline="") as fh:
        reader = csv.reader(fh, delimiter=delimiter)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise RoadError(
                f"CSV {path}: empty file; allowed: a header row and >= 2 rows"
            ) from None
        wanted = {
            "distance_column": distance_column,
            "left_column": left_column,
            "right_column": right_column,
        }
        idx = {}
        for field_name, col in wanted.items():
            if col not in header:
                raise RoadError(
                    f"CSV {path}: {field_name} = {col!r} not in the header; allowed: one of "
                    f"{header}"
                )
            idx[field_name] = header.index(col)
        cols: dict[str, list[float]] = {k: [] for k in wanted}
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            for field_name, i in idx.items():
                cell = row[i].strip() if i < len(row) else ""
                try:
                    v = float(cell)
                except ValueError:
                    raise RoadError(
                        f"CSV {path} line {line_no}: column {wanted[field_name]!r} = {cell!r} "
                        "is not a number; allowed: finite metres"
                    ) from None
                if not math.isfinite(v):
                    raise RoadError(
                        f"CSV {path} line {line_no}: column {wanted[field_name]!r} = {cell!r}; "
                        "allowed: finite metres (no NaN/inf)"
                    )
                cols[field_name].append(v)
    x = np.asarray(cols["distance_column"])
    if x.size < 2:
        raise RoadError(f"CSV {path}: {x.size} data rows; allowed: at least 2")
    steps = np.diff(x)
    if np.any(steps <= 0.0):
        bad = int(np.flatnonzero(steps <= 0.0)[0])
        raise RoadError(
            f"CSV {path}: column {distance_column!r} must strictly increase; data row {bad + 2} "
            f"({x[bad + 1]!r}) <= data row {bad + 1} ({x[bad]!r})"
        )
    return RoadProfile(
        x_m=x,
        left_m=np.asarray(cols["left_column"]),
        right_m=np.asarray(cols["right_column"]),
        kind="csv",
        description=f"measured profile from {path.name}",
    )
