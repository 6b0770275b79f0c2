"""The paper's weighting functions (Section III-A, eqs. 17-23), with its slips fixed.

All weights are SISO transfer functions in ``s`` (rad/s) returned as
``control.StateSpace``; :class:`Weights` collects them with the shifts that the
Riccati H-infinity solver needs, so a synthesis report can record exactly what
was used (:meth:`Weights.as_dict`).

Input (normalizing) weights, constants:
``W_ref = 1800 N`` (max |F_RC|), ``W_rd = 0.25 m/s`` (road velocity),
``W_tqp = 4050 N m``, ``W_tqr = 2700 N m``.

Cost weights::

    W_act = (1/700) (s^2/(2pi 10)^2 + 2 s/(2pi 10) + 1) / (s^2/(2pi 100)^2 + 2 s/(2pi 100) + 1)
    W_trk = (1/0.1) / (s/(2pi f_trk) + 1),                f_trk = 0.001 Hz (paper)
    W_td  = (10 s/(2pi 0.001) + 10) / (s^2/((2pi)^2 3) + 8 s/(2pi 4) + 1)
    W_cmv = 50 (s/(2pi 160) + 1) / (s/(2pi 20) + 1)
    W_cmp = W_cmr = 25 / (s/(2pi) + 1)
    M     = (s/(2pi 20) + 1) / (s + eps_M)

Slips resolved:

* ``W_td``: the paper's denominator reads ``... + 8/(2pi 4) + 1`` (no ``s``
  on the middle term, so it would be a first-order *improper* weight); the
  ``s`` is restored. Its ``(2pi)^2 3`` is kept as printed: poles at 0.56 Hz
  and 5.4 Hz, the "1-5 Hz band pass" the text describes.
* ``M``: the free integrator ``1/s`` is shifted to ``1/(s + eps_M)``;
  ``W_trk``'s pole at ``2pi 0.001`` rad/s is already off the axis (the paper's
  "pole at a very low frequency") and is kept; both are parameters so their
  effect on gamma can be measured (docs/control.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import control as ct

__all__ = [
    "W_REF",
    "W_RD",
    "W_TQP",
    "W_TQR",
    "Weights",
    "w_act",
    "w_trk",
    "w_td",
    "w_cmv",
    "w_cmp",
    "w_cmr",
    "m_block",
]

TWO_PI = 2.0 * math.pi
W_REF = 1800.0
"""Max linear-equivalent actuation force (N), eq. 18."""
W_RD = 0.25
"""Road vertical velocity scale (m/s), eq. 17."""
W_TQP = 4050.0
"""Pitch disturbance moment scale (N m), eq. 17."""
W_TQR = 2700.0
"""Roll disturbance moment scale (N m), eq. 17."""


def _tf(num: list[float], den: list[float]) -> ct.StateSpace:
    return ct.ss(ct.tf(num, den))


def w_act() -> ct.StateSpace:
    """Actuator weight: high pass 10 -> 100 Hz, 1/700 at DC, 1/7 at high frequency."""
    w1, w2 = TWO_PI * 10.0, TWO_PI * 100.0
    return _tf([1 / 700 / w1**2, 2 / 700 / w1, 1 / 700], [1 / w2**2, 2 / w2, 1.0])


def w_trk(f_pole_hz: float = 0.001) -> ct.StateSpace:
    """Tracking weight 10 / (s/(2 pi f) + 1): near-integrator with its pole at ``f`` Hz."""
    if not (math.isfinite(f_pole_hz) and f_pole_hz > 0):
        raise ValueError(f"f_pole_hz = {f_pole_hz!r} must be a positive frequency (Hz)")
    return _tf([10.0], [1.0 / (TWO_PI * f_pole_hz), 1.0])


def w_td() -> ct.StateSpace:
    """Tire-deflection weight, band pass (the paper's missing ``s`` restored)."""
    return _tf(
        [10.0 / (TWO_PI * 0.001), 10.0],
        [1.0 / (TWO_PI**2 * 3.0), 8.0 / (TWO_PI * 4.0), 1.0],
    )


def w_cmv() -> ct.StateSpace:
    """Vertical comfort weight: 50, lead-lag 20 -> 160 Hz."""
    return _tf([50.0 / (TWO_PI * 160.0), 50.0], [1.0 / (TWO_PI * 20.0), 1.0])


def w_cmp() -> ct.StateSpace:
    """Pitch comfort weight: 25, low pass at 1 Hz."""
    return _tf([25.0], [1.0 / TWO_PI, 1.0])


def w_cmr() -> ct.StateSpace:
    """Roll comfort weight: 25, low pass at 1 Hz."""
    return _tf([25.0], [1.0 / TWO_PI, 1.0])


def m_block(eps: float) -> ct.StateSpace:
    """The integrator block ``M = (s/(2 pi 20) + 1) / (s + eps)``.

    Parameters
    ----------
    eps : float
        Shift of the paper's free integrator into the left half plane (rad/s), > 0.
    """
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"eps = {eps!r} must be > 0 rad/s (a free integrator breaks H-inf)")
    return _tf([1.0 / (TWO_PI * 20.0), 1.0], [1.0, eps])


@dataclass(frozen=True, kw_only=True)
class Weights:
    """The weight set and the numerical shifts of one synthesis.

    Every field is recorded in the controller file's report.
    """

    w_ref: float = W_REF
    """F_RC^(L)* scale (N)."""
    w_rd: float = W_RD
    """Road velocity scale (m/s)."""
    w_tqp: float = W_TQP
    """Pitch moment scale (N m)."""
    w_tqr: float = W_TQR
    """Roll moment scale (N m)."""
    trk_pole_hz: float = 0.001
    """Pole of W_trk (Hz); the paper's value."""
    m_eps: float = 2.0 * math.pi * 1e-3
    """Shift of M's integrator (rad/s); 2 pi 0.001 = 0.00628 rad/s, at W_trk's pole."""
    warp_leak: float = 2.0 * math.pi * 1e-2
    """Leak of the road-warp eigenvalue (rad/s), see linear_model: 2 pi 0.01 rad/s
    (0.01 Hz). The uncontrollable warp sets a floor gamma ~ 0.37 / warp_leak at
    DC (docs/control.md); at 0.01 Hz the floor (5.9) is far below the optimum."""
    noise_force_N: float = 0.0
    """Measurement noise on the force-tracking error channels (N); 0 by default:
    those rows of D21 already have full rank through W_ref, and a force noise
    ``N_F`` sets a floor ``gamma >= W_trk(0) N_F = 10 N_F`` at DC (the integral
    action follows the noise)."""
    noise_defl_m: float = 1e-4
    """Measurement noise on the suspension deflections (m)."""
    noise_acc: float = 0.01
    """Measurement noise on z_s'' (m/s^2), theta'' and phi'' (rad/s^2)."""

    def __post_init__(self) -> None:
        for name in (
            "w_ref",
            "w_rd",
            "w_tqp",
            "w_tqr",
            "trk_pole_hz",
            "m_eps",
            "warp_leak",
            "noise_defl_m",
            "noise_acc",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r} must be a finite number > 0")
        v = self.noise_force_N
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"noise_force_N = {v!r} must be a finite number >= 0")

    def as_dict(self) -> dict[str, float]:
        """The fields as a plain dict (for reports and controller files)."""
        return asdict(self)
