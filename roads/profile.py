"""Road profiles: two wheel tracks sampled along the driving distance.

A :class:`RoadProfile` is the common output of every road generator in
:mod:`pals_mj.roads` (ISO 8608 random roads, the paper's bump, flat roads, a
user's measured CSV). It is pure data: a strictly increasing distance grid
``x_m`` and the heights of the left (``y = +track/2``) and right
(``y = -track/2``) wheel tracks on it, in metres, plus metadata.

Profile distance maps to world x directly: the profile value at ``x_m = s``
is the road height under a wheel whose world x is ``s`` (see
``docs/roads.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["RoadError", "RoadProfile", "Track"]

Track = Literal["left", "right"]


class RoadError(ValueError):
    """A road parameter or input is outside its allowed range.

    The message names the offending field and the allowed range.
    """


def _readonly_1d(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(value, dtype=np.float64, copy=True)
    if arr.ndim != 1:
        raise RoadError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise RoadError(f"{name}[{bad}] = {arr[bad]!r} is not finite; allowed: finite metres")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True, eq=False)
class RoadProfile:
    """Heights of the left and right wheel tracks along the driving distance.

    Arrays are copied on construction and made read-only. Equality is identity
    (``eq=False``): compare the arrays with :func:`numpy.array_equal`.

    Examples
    --------
    >>> import numpy as np
    >>> p = RoadProfile(x_m=np.array([0.0, 1.0]), left_m=np.array([0.0, 0.1]),
    ...                 right_m=np.array([0.0, 0.0]), kind="user")
    >>> round(p.height(0.5, "left"), 3)
    0.05
    """

    x_m: NDArray[np.float64]
    """Distance grid (m), strictly increasing, at least two points."""
    left_m: NDArray[np.float64]
    """Left-track height (m) at ``x_m``; the left track is at y = +track/2."""
    right_m: NDArray[np.float64]
    """Right-track height (m) at ``x_m``; the right track is at y = -track/2."""
    kind: str
    """What generated it: ``"iso8608"``, ``"bump"``, ``"flat"``, ``"sine"``, ``"csv"``, ..."""
    road_class: str | None = None
    """ISO 8608 class letter (``"A"``..``"H"``) or ``None``."""
    seed: int | None = None
    """Integer seed of the random generator, ``None`` if not random or a Generator was given."""
    band_cycles_per_m: tuple[float, float] | None = None
    """Spatial-frequency band (cycles/m) a random profile was synthesised over."""
    description: str = ""
    """Free text: parameters, source file, ..."""

    def __post_init__(self) -> None:
        x = _readonly_1d("x_m", self.x_m)
        left = _readonly_1d("left_m", self.left_m)
        right = _readonly_1d("right_m", self.right_m)
        if x.size < 2:
            raise RoadError(f"x_m has {x.size} points; allowed: at least 2")
        steps = np.diff(x)
        if not np.all(steps > 0.0):
            bad = int(np.flatnonzero(steps <= 0.0)[0])
            raise RoadError(
                f"x_m must be strictly increasing: x_m[{bad + 1}] = {x[bad + 1]!r} <= "
                f"x_m[{bad}] = {x[bad]!r}"
            )
        for name, arr in (("left_m", left), ("right_m", right)):
            if arr.shape != x.shape:
                raise RoadError(
                    f"{name} has shape {arr.shape}; allowed: the shape of x_m {x.shape}"
                )
        if self.band_cycles_per_m is not None:
            lo, hi = self.band_cycles_per_m
            if not (0.0 < lo < hi and math.isfinite(hi)):
                raise RoadError(
                    f"band_cycles_per_m = {self.band_cycles_per_m!r}; allowed: 0 < n_min < n_max"
                )
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "left_m", left)
        object.__setattr__(self, "right_m", right)

    @property
    def x_start_m(self) -> float:
        """First distance of the grid (m)."""
        return float(self.x_m[0])

    @property
    def x_end_m(self) -> float:
        """Last distance of the grid (m)."""
        return float(self.x_m[-1])

    @property
    def length_m(self) -> float:
        """Covered length ``x_end_m - x_start_m`` (m)."""
        return self.x_end_m - self.x_start_m

    @property
    def dx_m(self) -> float:
        """Mean grid spacing (m); equal to the spacing of the uniform generators."""
        return self.length_m / (self.x_m.size - 1)

    def track(self, track: Track) -> NDArray[np.float64]:
        """Heights (m) of one track, ``"left"`` or ``"right"``."""
        if track == "left":
            return self.left_m
        if track == "right":
            return self.right_m
        raise RoadError(f"track = {track!r}; allowed: 'left' or 'right'")

    def height(self, x_m: ArrayLike, track: Track) -> float | NDArray[np.float64]:
        """Height of one track at distance(s) ``x_m`` by linear interpolation.

        Parameters
        ----------
        x_m : float or array_like
            Distance(s) along the road (m), inside ``[x_start_m, x_end_m]``.
        track : {"left", "right"}
            Which wheel track.

        Returns
        -------
        float or numpy.ndarray
            Height(s) in metres; a float for a scalar input.

        Raises
        ------
        RoadError
            If a distance lies outside the profile.
        """
        h = self.track(track)
        xq = np.asarray(x_m, dtype=np.float64)
        if xq.size and (np.min(xq) < self.x_m[0] or np.max(xq) > self.x_m[-1]):
            raise RoadError(
                f"x_m outside the profile: allowed range [{self.x_start_m}, {self.x_end_m}] m, "
                f"got [{np.min(xq)}, {np.max(xq)}]"
            )
        out = np.interp(xq, self.x_m, h)
        return float(out) if out.ndim == 0 else out


def _uniform_grid(length_m: float, dx_m: float, x_start_m: float) -> NDArray[np.float64]:
    """Uniform grid from ``x_start_m`` covering at least ``length_m`` with spacing ``dx_m``."""
    _check_positive("length_m", length_m)
    _check_positive("dx_m", dx_m)
    _check_finite("x_start_m", x_start_m)
    if dx_m > length_m:
        raise RoadError(f"dx_m = {dx_m!r} m; allowed range (0, length_m = {length_m!r}] m")
    n = math.ceil(length_m / dx_m - 1e-9) + 1
    return x_start_m + dx_m * np.arange(n, dtype=np.float64)


def _check_positive(name: str, value: float, hi: float = math.inf) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 < value <= hi):
        rng = f"(0, {hi}]" if math.isfinite(hi) else "(0, inf)"
        raise RoadError(f"{name} = {value!r}; allowed range {rng}")


def _check_finite(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise RoadError(f"{name} = {value!r}; allowed: a finite number")
