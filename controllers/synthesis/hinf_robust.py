"""An H∞ K-step that survives the D-scaled plants: a balanced minimal realization first.

The D-K iteration's scaled plants ``W_r D_L P D_R⁻¹`` (``dk.scale_plant``) are the
uncertain plant in series with the fitted D scales. On the `balanced` weight set
their realizations are numerically poor (measured on the first scaled K-step's
187-state plant, docs/mu_synthesis.md, issue 22): ``B`` and ``C`` entries reach
1e8, ten poles sit together at −3.1e-3 rad/s (D-fit corners held at the corner
range's end) and, after the D12/D21 normalization every Riccati solver applies
(``D12`` is 1.8e-4: the control channels' cost is an ε), the two H∞ Riccati
solutions ``X`` and ``Y`` have eigenvalues from ≈ −1e2 to 1.7e18 (X) and 2.5e17
(Y) — a 1e20 spread that no solver resolves: SB10FD fails at every γ, and even
the frequency response of that realization is wrong below ~1 rad/s (a σ̄ sweep
of the warm-start loop reads 4e6 at 1e-4 rad/s where AB13DD and the balanced
realization both give ≈ 0.45).

The same transfer function in **balanced coordinates** (square-root balanced
truncation, SLICOT AB09MD, of the D12/D21-normalized plant, keeping every
Hankel singular value above ``n·eps·σ₁``: a minimal realization, 187 → 162
states there) has ``0 ≤ X ≤ 1.7`` and ``0 ≤ Y ≤ 5.2`` at γ = 1.33, and SB10FD
(:func:`~pals_mj.controllers.synthesis.hinf.hinf_synthesis`, with its AB13DD
back-off and sweep check) succeeds on it: γ = 1.146. The controller is a
controller of the original plant (same input and output signals; only the
plant's state coordinates differ).

The limit, measured (docs/mu_synthesis.md, issue 22): the balanced realization
is computed from the ill-conditioned one, and where the D scales span several
decades (second-order sections with lightly damped zeros near 0.04 rad/s) it is
accurate only above ~0.3 rad/s; below, its σ̄ can read 10–20 where the exact
frequency-wise ``σ̄(W N W⁻¹)`` is ≤ 0.6. :func:`sigma_max_lu` (one LU solve of
``(jωI − A)`` per frequency, backward stable for each ω) evaluates the
*original* realization correctly there (1e-8 relative against the frequency-wise
product) while the Schur-based sweep and AB13DD do not; use it to check a
K-step's controller on the original plant.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from pals_mj.controllers.synthesis.hinf import (
    HinfError,
    HinfReport,
    hinf_synthesis,
    sigma_max_lu,
)

__all__ = [
    "BalancedPlant",
    "balanced_plant",
    "hinf_synthesis_balanced",
    "balanced_hinf_step",
    "sigma_max_lu",
]


@dataclass(frozen=True)
class BalancedPlant:
    """A generalized plant in balanced coordinates (:func:`balanced_plant`).

    Attributes
    ----------
    P : control.StateSpace
        The plant, same inputs ``[w, u]`` and outputs ``[z, y]`` as the original.
    order_in, order : int
        States before and after the minimal-realization truncation.
    n_unstable : int
        States kept unreduced (eigenvalues with real part ``>= alpha``).
    hsv : numpy.ndarray
        Hankel singular values of the normalized plant's stable part.
    error_bound : float
        ``2 Σ`` of the truncated Hankel singular values (normalized coordinates:
        ``D12`` columns and ``D21`` rows of unit norm).
    """

    P: ct.StateSpace
    order_in: int
    order: int
    n_unstable: int
    hsv: np.ndarray
    error_bound: float


def _io_scales(d: np.ndarray, nz: int, nw: int) -> tuple[np.ndarray, np.ndarray]:
    """Control and measurement scales that give ``D12`` unit columns, ``D21`` unit rows."""
    nu = np.linalg.norm(d[:nz, nw:], axis=0)
    ny = np.linalg.norm(d[nz:, :nw], axis=1)
    if np.any(nu == 0) or np.any(ny == 0):
        raise ValueError("D12 has a zero column or D21 a zero row (A2 fails)")
    return 1.0 / nu, 1.0 / ny


def balanced_plant(
    P: ct.StateSpace,
    nmeas: int,
    ncon: int,
    *,
    hsv_rtol: float = 0.0,
    alpha: float = 0.0,
) -> BalancedPlant:
    """``P`` in balanced coordinates, near-uncontrollable/unobservable states removed.

    The controls and measurements are first scaled as the H∞ solvers scale them
    (``D12`` unit columns, ``D21`` unit rows), so the Hankel singular values weigh the
    channels the way the synthesis will; SLICOT AB09MD (square-root balance and
    truncate, the eigenvalues with real part ``>= alpha`` kept unreduced) then
    balances the stable part and drops the states whose Hankel singular value is
    below ``max(hsv_rtol·σ₁, n·eps·σ₁)``; the scales are undone, so the returned
    plant maps the same signals.

    Parameters
    ----------
    P : control.StateSpace
        Generalized plant, inputs ``[w, u]``, outputs ``[z, y]``.
    nmeas, ncon : int
        Measurements and controls (last outputs / inputs).
    hsv_rtol : float
        Truncation level relative to the largest Hankel singular value; 0 (default):
        a minimal realization (AB09MD's ``n·eps·σ₁``).
    alpha : float
        Stability boundary (``<= 0``) of the part that is reduced.
    """
    import slycot

    a, b, c, d = (np.asarray(m, dtype=float) for m in (P.A, P.B, P.C, P.D))
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    nw, nz = m - ncon, p - nmeas
    if n == 0:
        return BalancedPlant(ct.ss(a, b, c, d), 0, 0, 0, np.zeros(0), 0.0)
    su, sy = _io_scales(d, nz, nw)
    ins = np.concatenate([np.ones(nw), su])
    outs = np.concatenate([np.ones(nz), sy])
    bn, cn = b * ins[None, :], c * outs[:, None]
    tol = float(hsv_rtol)
    nr, ar, br, cr, ns, hsv = slycot.ab09md(
        "C", "B", "N", n, m, p, a.copy(), bn.copy(), cn.copy(), alpha=float(alpha), tol=0.0
    )
    hsv = np.asarray(hsv[:ns], dtype=float)
    nu = n - ns
    if tol > 0 and hsv.size:
        keep = int(np.sum(hsv > tol * hsv[0]))
        if nu + keep < nr:  # truncate further: rerun with that order
            nr, ar, br, cr, ns, hsv2 = slycot.ab09md(
                "C", "B", "N", n, m, p, a.copy(), bn.copy(), cn.copy(), alpha=float(alpha),
                nr=nu + keep,
            )
    ar, br, cr = ar[:nr, :nr], br[:nr], cr[:, :nr]
    kept = nr - nu
    err = float(2.0 * np.sum(hsv[kept:])) if hsv.size else 0.0
    pr = ct.ss(ar, br / ins[None, :], cr / outs[:, None], d)
    return BalancedPlant(pr, n, int(nr), int(nu), hsv, err)


def hinf_synthesis_balanced(
    P: ct.StateSpace,
    nmeas: int,
    ncon: int,
    *,
    rtol: float = 1e-3,
    hsv_rtol: float = 0.0,
    **kwargs: object,
) -> tuple[ct.StateSpace, ct.StateSpace, float, HinfReport, BalancedPlant]:
    """:func:`~pals_mj.controllers.synthesis.hinf.hinf_synthesis` on :func:`balanced_plant`.

    Returns ``(K, CL, gamma, report, balanced)``: ``CL = F_l(P_bal, K)``, ``gamma`` and
    ``report`` as ``hinf_synthesis`` measured them on the balanced plant (stable,
    AB13DD norm ``<= gamma``, sweep check), ``balanced`` the realization used. ``K``
    has the order of the balanced plant and the original's inputs and outputs.
    """
    bal = balanced_plant(P, nmeas, ncon, hsv_rtol=hsv_rtol)
    k, cl, gamma, rep = hinf_synthesis(bal.P, nmeas, ncon, rtol=rtol, **kwargs)
    return k, cl, gamma, rep, bal


def balanced_hinf_step(
    P: ct.StateSpace, nmeas: int, ncon: int, *, fallback: bool = True
) -> tuple[ct.StateSpace, float]:
    """A D-K K-step (``hinf_step(P, nmeas, ncon) -> (K, gamma)``) that falls back on the
    balanced plant.

    ``fallback=True`` (default): ``hinf_synthesis`` on ``P`` as given, and only if that
    finds no verified controller (``HinfError``), on :func:`balanced_plant`. The
    balanced coordinates are not better everywhere: on Skogestad & Postlethwaite's
    Example 2.11 (a weight pole at 1e-3 rad/s, Hankel singular values 1e6 … 0.08)
    SB10FD's verified γ is 1.3760 on them against 1.3660 on the original realization.
    ``fallback=False``: the balanced plant only. Each synthesis runs at ``rtol`` 1e-3,
    retried at 2e-3 … 1.6e-2 when its final sweep check trips on a hair (as
    ``pipeline.retrying_hinf_step``); an infeasible bracket is not retried.
    """

    from pals_mj.controllers.synthesis.pipeline import retrying_hinf_step

    def solve(p: ct.StateSpace) -> tuple[ct.StateSpace, float]:
        return retrying_hinf_step(p, nmeas, ncon)

    if fallback:
        try:
            return solve(P)
        except HinfError:
            pass
    return solve(balanced_plant(P, nmeas, ncon).P)
