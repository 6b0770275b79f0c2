"""ISO 8608 random road profiles for two wheel tracks.

Displacement PSD (one-sided, per track, ISO 8608:2016 eq. 2)::

    G_d(n) = G_d(n0) * (n / n0) ** (-w),   n0 = 0.1 cycles/m

with ``G_d(n0) = 16e-6 * 4**k`` m^3 for classes A..H (k = 0..7; class C is
256e-6 m^3) and waviness ``w = 2``. Heights are a sum of cosines

    h(x) = sum_k sqrt(2 * P_k) * cos(2 pi n_k x + phi_k)

at the harmonics ``n_k = k / L_fft`` of an FFT grid, with independent uniform
phases and ``P_k`` the exact integral of ``G_d`` over the bin
``[n_k - dn/2, n_k + dn/2]`` clipped to the band ``[n_min, n_max]`` (so
``sum P_k = integral of G_d over the band``: the variance is exact, not a
rectangle-rule estimate). The sum is evaluated by one inverse real FFT.
``L_fft`` is at least the requested length and at least ``8 / n_min`` so the
band's lowest octave is resolved; the profile is its first samples.

Right track: by default independent phases (coherence 0). With a coherence
model ``C(n)`` (magnitude-squared coherence, in [0, 1]) the right track's
complex amplitudes are ``sqrt(C) Z_left + sqrt(1 - C) Z_indep``, which keeps
its expected PSD equal to ``G_d`` and gives the expected coherence ``C(n)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray

from .profile import RoadError, RoadProfile, _check_finite, _check_positive, _uniform_grid

__all__ = [
    "ISO8608_CLASSES",
    "N0_CYCLES_PER_M",
    "DEFAULT_BAND_CYCLES_PER_M",
    "Coherence",
    "Iso8608Road",
    "iso8608_gd_n0",
    "iso8608_psd",
    "iso8608_band_variance",
    "iso8608_profile",
    "exponential_coherence",
]

#: ISO 8608 class letters, in order of roughness; class k has G_d(n0) = 16e-6 * 4**k m^3.
ISO8608_CLASSES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H")
#: Reference spatial frequency of ISO 8608 (cycles/m).
N0_CYCLES_PER_M: float = 0.1
#: Default band (cycles/m): ISO 8608's 0.011 to 2.83 cycles/m (wavelengths 91 m to 0.35 m).
DEFAULT_BAND_CYCLES_PER_M: tuple[float, float] = (0.011, 2.83)

#: Magnitude-squared left/right coherence: a constant in [0, 1] or a function of n (cycles/m).
Coherence = float | Callable[[NDArray[np.float64]], ArrayLike]


def iso8608_gd_n0(road_class: str) -> float:
    """Displacement PSD at n0 = 0.1 cycles/m of an ISO 8608 class (m^3).

    Parameters
    ----------
    road_class : str
        One of ``"A"`` .. ``"H"`` (the class's geometric mean value).

    Returns
    -------
    float
        ``16e-6 * 4**k`` m^3 with k = 0 for A .. 7 for H (C: 256e-6).

    Raises
    ------
    RoadError
        For an unknown class.
    """
    if road_class not in ISO8608_CLASSES:
        raise RoadError(
            f"road_class = {road_class!r}; allowed: one of {', '.join(ISO8608_CLASSES)}"
        )
    return 16e-6 * 4.0 ** ISO8608_CLASSES.index(road_class)


def iso8608_psd(
    n_cycles_per_m: ArrayLike, gd_n0_m3: float, waviness: float = 2.0
) -> NDArray[np.float64]:
    """One-sided displacement PSD ``G_d(n) = G_d(n0) (n/n0)^-w`` (m^3).

    Parameters
    ----------
    n_cycles_per_m : array_like
        Spatial frequency (cycles/m), > 0.
    gd_n0_m3 : float
        ``G_d(n0)`` (m^3).
    waviness : float
        Exponent ``w`` (ISO 8608: 2).
    """
    n = np.asarray(n_cycles_per_m, dtype=np.float64)
    return gd_n0_m3 * (n / N0_CYCLES_PER_M) ** (-waviness)


def _psd_integral(a: NDArray[np.float64], b: NDArray[np.float64], gd_n0: float, w: float):
    """Exact integral of G_d from a to b (elementwise, a <= b, both > 0)."""
    n0 = N0_CYCLES_PER_M
    if abs(w - 1.0) < 1e-12:
        return gd_n0 * n0 * np.log(b / a)
    p = 1.0 - w
    return gd_n0 * n0**w * (b**p - a**p) / p


def iso8608_band_variance(
    gd_n0_m3: float, waviness: float, n_min_cycles_per_m: float, n_max_cycles_per_m: float
) -> float:
    """Height variance ``integral of G_d(n) dn`` over ``[n_min, n_max]`` (m^2).

    Its square root is the analytic RMS of a profile synthesised over that band
    (class C, w = 2, 0.011..2.83 cycles/m: 15.1 mm).
    """
    a = np.array(n_min_cycles_per_m, dtype=np.float64)
    b = np.array(n_max_cycles_per_m, dtype=np.float64)
    return float(_psd_integral(a, b, gd_n0_m3, waviness))


def exponential_coherence(
    track_m: float = 1.69, decay: float = 1.0
) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """A simple left/right coherence model ``C(n) = exp(-2 * decay * n * track_m)``.

    Parallel tracks are coherent at long wavelengths (C -> 1 as n -> 0) and
    independent at short ones; ``decay`` sets how fast. This is a documented
    modelling choice (cf. the isotropic-road models of Dodds & Robson), not a
    standardised one; pass your own callable for a measured coherence.

    Parameters
    ----------
    track_m : float
        Lateral distance between the tracks (m).
    decay : float
        Dimensionless decay rate (> 0).
    """
    _check_positive("track_m", track_m, 10.0)
    _check_positive("decay", decay, 1e3)

    def coherence(n: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.exp(-2.0 * decay * np.asarray(n) * track_m)

    return coherence


@dataclass(frozen=True, kw_only=True)
class Iso8608Road:
    """Settings of an ISO 8608 two-track random road; :meth:`generate` makes it.

    Either ``road_class`` or ``gd_n0_m3`` (a user's roughness) is given.

    Examples
    --------
    >>> road = Iso8608Road(road_class="C", length_m=100.0, dx_m=0.05)
    >>> p = road.generate(seed=1)
    >>> p.x_m.size, p.road_class
    (2001, 'C')
    """

    road_class: str | None = "C"
    """ISO 8608 class ``"A"``..``"H"``; ``None`` when ``gd_n0_m3`` is given."""
    gd_n0_m3: float | None = None
    """User ``G_d(n0)`` (m^3), in (0, 1]; give it together with ``road_class=None``."""
    waviness: float = 2.0
    """Exponent ``w`` of the PSD, in [0.5, 4] (ISO: 2)."""
    length_m: float = 1000.0
    """Length covered (m), > 0; the grid reaches at least ``x_start_m + length_m``."""
    dx_m: float = 0.01
    """Sample spacing along the track (m), in (0, 1]."""
    x_start_m: float = 0.0
    """World x (m) of the first sample (profile distance maps to world x)."""
    n_min_cycles_per_m: float = DEFAULT_BAND_CYCLES_PER_M[0]
    """Lower band edge (cycles/m), > 0."""
    n_max_cycles_per_m: float | None = None
    """Upper band edge (cycles/m); ``None``: min(2.83, Nyquist 1/(2 dx_m)).
    An explicit value must not exceed the Nyquist frequency."""
    coherence: Coherence | None = None
    """Left/right magnitude-squared coherence: ``None`` (independent), a constant
    in [0, 1], or a callable of n (cycles/m), e.g. :func:`exponential_coherence`."""

    def __post_init__(self) -> None:
        if (self.road_class is None) == (self.gd_n0_m3 is None):
            raise RoadError(
                "road_class and gd_n0_m3: give exactly one "
                f"(got road_class={self.road_class!r}, gd_n0_m3={self.gd_n0_m3!r})"
            )
        if self.road_class is not None:
            iso8608_gd_n0(self.road_class)
        else:
            _check_positive("gd_n0_m3", self.gd_n0_m3, 1.0)
        if not (isinstance(self.waviness, (int, float)) and 0.5 <= self.waviness <= 4.0):
            raise RoadError(f"waviness = {self.waviness!r}; allowed range [0.5, 4]")
        _check_positive("length_m", self.length_m)
        _check_positive("dx_m", self.dx_m, 1.0)
        _check_finite("x_start_m", self.x_start_m)
        nyq = self.nyquist_cycles_per_m
        _check_positive("n_min_cycles_per_m", self.n_min_cycles_per_m, nyq)
        if self.n_max_cycles_per_m is not None and not (
            isinstance(self.n_max_cycles_per_m, (int, float))
            and self.n_min_cycles_per_m < self.n_max_cycles_per_m <= nyq
        ):
            raise RoadError(
                f"n_max_cycles_per_m = {self.n_max_cycles_per_m!r}; allowed range "
                f"(n_min_cycles_per_m = {self.n_min_cycles_per_m}, Nyquist 1/(2 dx_m) = {nyq}]"
            )
        if self.band_cycles_per_m[1] <= self.n_min_cycles_per_m:
            raise RoadError(
                f"n_min_cycles_per_m = {self.n_min_cycles_per_m!r}; allowed range "
                f"(0, {self.band_cycles_per_m[1]}) (below the upper band edge)"
            )
        c = self.coherence
        if c is not None and not callable(c):
            if not (isinstance(c, (int, float)) and 0.0 <= c <= 1.0):
                raise RoadError(f"coherence = {c!r}; allowed: None, a callable, or [0, 1]")

    @property
    def nyquist_cycles_per_m(self) -> float:
        """Nyquist frequency of the grid, ``1 / (2 dx_m)`` (cycles/m)."""
        return 0.5 / self.dx_m

    @property
    def gd_n0(self) -> float:
        """``G_d(n0)`` in use (m^3)."""
        return iso8608_gd_n0(self.road_class) if self.road_class is not None else self.gd_n0_m3

    @property
    def band_cycles_per_m(self) -> tuple[float, float]:
        """Synthesised band ``(n_min, n_max)`` (cycles/m), n_max clamped to Nyquist."""
        hi = self.n_max_cycles_per_m
        if hi is None:
            hi = min(DEFAULT_BAND_CYCLES_PER_M[1], self.nyquist_cycles_per_m)
        return (float(self.n_min_cycles_per_m), float(hi))

    @property
    def rms_m(self) -> float:
        """Analytic RMS height per track over the band (m)."""
        lo, hi = self.band_cycles_per_m
        return math.sqrt(iso8608_band_variance(self.gd_n0, self.waviness, lo, hi))

    def fft_length(self, n_samples: int) -> int:
        """Number of FFT points: >= n_samples and >= 8 / (n_min dx) (fast size)."""
        need = max(n_samples, math.ceil(8.0 / (self.n_min_cycles_per_m * self.dx_m)))
        return scipy.fft.next_fast_len(need + (need % 2), real=True)

    def generate(self, *, seed: int | np.random.Generator) -> RoadProfile:
        """Synthesise the two tracks.

        Parameters
        ----------
        seed : int or numpy.random.Generator
            Source of the random phases (no global randomness is used). The same
            integer seed gives the identical profile.

        Returns
        -------
        RoadProfile
            ``kind="iso8608"``, with class, seed and band in its metadata.
        """
        if isinstance(seed, np.random.Generator):
            rng, seed_meta = seed, None
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            rng, seed_meta = np.random.default_rng(int(seed)), int(seed)
        else:
            raise RoadError(f"seed = {seed!r}; allowed: an int or a numpy.random.Generator")
        x = _uniform_grid(self.length_m, self.dx_m, self.x_start_m)
        n_fft = self.fft_length(x.size)
        dn = 1.0 / (n_fft * self.dx_m)
        k = np.arange(n_fft // 2 + 1)
        n = k * dn
        lo, hi = self.band_cycles_per_m
        a = np.clip(n - 0.5 * dn, lo, hi)
        b = np.clip(n + 0.5 * dn, lo, hi)
        power = np.zeros_like(n)
        inside = b > a
        power[inside] = _psd_integral(a[inside], b[inside], self.gd_n0, self.waviness)
        power[0] = 0.0  # no mean
        power[-1] = 0.0  # n_fft is even: a Nyquist cosine's power depends on its phase
        amp = np.sqrt(2.0 * power)  # cosine amplitude of each harmonic (m)
        del k, a, b, power, inside  # long roads: free what is no longer needed first
        phases = rng.uniform(0.0, 2.0 * math.pi, size=(2, amp.size))
        z_left = amp * np.exp(1j * phases[0])
        z_right = amp * np.exp(1j * phases[1])
        del amp, phases
        if self.coherence is not None:
            if callable(self.coherence):
                c = np.zeros_like(n)
                c[1:] = np.asarray(self.coherence(n[1:]), dtype=np.float64)
                if c.shape != n.shape or np.any(~np.isfinite(c)) or np.any((c < 0) | (c > 1)):
                    raise RoadError("coherence(n) must return values in [0, 1], one per frequency")
            else:
                c = np.full_like(n, float(self.coherence))
            z_right = np.sqrt(c) * z_left + np.sqrt(1.0 - c) * z_right
            del c
        del n
        scale = 0.5 * n_fft  # irfft: h_j = (2/N) Re sum_k X_k e^{2 pi i k j / N}
        z_left *= scale  # in place: the same products as z * scale, no temporary
        left = scipy.fft.irfft(z_left, n=n_fft)[: x.size]
        del z_left
        z_right *= scale
        right = scipy.fft.irfft(z_right, n=n_fft)[: x.size]
        del z_right
        label = self.road_class if self.road_class is not None else f"G_d(n0)={self.gd_n0:g} m^3"
        return RoadProfile(
            x_m=x,
            left_m=left,
            right_m=right,
            kind="iso8608",
            road_class=self.road_class,
            seed=seed_meta,
            band_cycles_per_m=(lo, hi),
            description=(
                f"ISO 8608 {label}, w={self.waviness:g}, band {lo:g}..{hi:g} cycles/m, "
                f"dx={self.dx_m:g} m, coherence={'none' if self.coherence is None else 'model'}"
            ),
        )


def iso8608_profile(
    road_class: str | None = "C",
    *,
    seed: int | np.random.Generator,
    length_m: float = 1000.0,
    dx_m: float = 0.01,
    x_start_m: float = 0.0,
    gd_n0_m3: float | None = None,
    waviness: float = 2.0,
    n_min_cycles_per_m: float = DEFAULT_BAND_CYCLES_PER_M[0],
    n_max_cycles_per_m: float | None = None,
    coherence: Coherence | None = None,
) -> RoadProfile:
    """Generate an ISO 8608 two-track random road (shortcut for :class:`Iso8608Road`).

    Parameters are those of :class:`Iso8608Road` plus ``seed``; pass
    ``road_class=None`` with ``gd_n0_m3`` for a user roughness.

    Examples
    --------
    >>> p = iso8608_profile("C", seed=0, length_m=200.0, dx_m=0.05)
    >>> p.kind, p.band_cycles_per_m
    ('iso8608', (0.011, 2.83))
    """
    return Iso8608Road(
        road_class=road_class,
        gd_n0_m3=gd_n0_m3,
        waviness=waviness,
        length_m=length_m,
        dx_m=dx_m,
        x_start_m=x_start_m,
        n_min_cycles_per_m=n_min_cycles_per_m,
        n_max_cycles_per_m=n_max_cycles_per_m,
        coherence=coherence,
    ).generate(seed=seed)
