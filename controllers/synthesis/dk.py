"""μ-synthesis by D-K iteration, and the reduction of its controller.

One iteration, on the uncertain generalized plant ``P`` (inputs
``[w_Δ, w, u]``, outputs ``[z_Δ, z, y]``)::

    K-step   K = hinf_step(D_L P D_R⁻¹)                      (H∞ on the scaled plant)
    verify   F_l(P_D, K) stable, σ̄ sweep ≤ γ (independent of the solver)
    μ-step   μ(ω), d(ω) = mu_analysis(F_l(P, K), blocks)     (complex D-scale bound)
    D-fit    d_k(ω) ≈ |W_k(jω)|, W_k stable, minimum phase, biproper

* **D fit** (:func:`fit_dscale`): weighted least squares on the log-magnitude,
  ``W(s) = c ∏ (s + z_i)/(s + p_i)`` with real ``z_i, p_i > 0`` (log
  parameters, so every fit is stable and minimum phase by construction, with
  an exact stable inverse; no spectral factorization needed). The weight
  ``(μ(ω)/μ_peak)²`` puts the fit where μ is high, where it matters. The order
  of each iteration is the lowest in ``0..max_d_order`` whose *fitted* scaled
  bound ``σ̄(W N W⁻¹)`` stays within ``fit_rtol`` of the gridded μ peak.
* **Minimax D fit** (:func:`fit_dscales_minimax`, ``d_fit="minimax"``): all
  scales at once, each ``c (s+z)/(s+p) · (s²+2ζ_zω_z s+ω_z²)/(s²+2ζ_pω_p s+ω_p²)``
  (log parameters: stable, minimum phase), chosen to minimize the peak of the
  fitted scaled bound ``σ̄(W N W⁻¹)`` on the grid extended to 1e-6…1e6 rad/s
  and ω = 1e9; then the state-space scaled loop's norm (AB13DD) is checked and
  an off-grid peak added to the grid. The scaled plant is balanced
  (``scale_plant(balance=True)``). With ``mixed_weight`` each K-step is judged
  by the mixed bound and the next plant carries a scalar weight fitted to
  ``μ_mixed/μ_complex`` (issue 9; docs/mu_synthesis.md).
* **Convergence**: stop when the peak μ falls by less than ``mu_rtol``
  (relative) from the best so far, or after ``max_iter`` K-steps; the best
  iteration's controller is returned.
* **Reduction** (:func:`reduce_controller`): closed-loop (frequency-weighted)
  balanced truncation, plain balanced truncation and singular-perturbation
  (DC-matched) candidates; a candidate is accepted at the lowest order whose
  closed loop is stable and whose μ stays within ``tol`` of the full loop's
  at every frequency of the certificate grid (extended to 1e6 rad/s, pole
  frequencies added) and at ω → ∞. The check first reuses the full loop's
  optimal D scales (one SVD a frequency: any D gives an upper bound) and
  re-optimizes D only if that is not enough.
* **Certificate** (:mod:`~pals_mj.controllers.certificate`): the returned
  loop's μ over the whole axis (a grid bound, ends, 1e4, 1e6 rad/s, ∞) and
  its nominal H∞ norm by AB13DD (state space).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import control as ct
import numpy as np
import scipy.optimize

from pals_mj.controllers.synthesis.mu import (
    Block,
    MuResult,
    _layout,
    default_omega,
    frequency_response,
    mu_analysis,
)

__all__ = [
    "DFit",
    "DKIterationRecord",
    "DKResult",
    "MuSynthesisReport",
    "blocks_from_structure",
    "closed_loop_balanced_truncation",
    "closed_loop_gramians",
    "dk_iteration",
    "fit_dscale",
    "fit_dscales_minimax",
    "fit_row_weight",
    "reduce_controller",
    "scale_plant",
    "synthesize_mu",
]

HinfStep = Callable[[ct.StateSpace, int, int], tuple[ct.StateSpace, float]]
"""``hinf_step(P, nmeas, ncon) -> (K, gamma)``: an H∞ (sub)optimal controller."""


# ---------------------------------------------------------------------------
# Structure bridge
# ---------------------------------------------------------------------------


def blocks_from_structure(structure: object) -> list[Block]:
    """μ block structure of a :class:`~pals_mj.controllers.plant.PlantStructure`.

    Real parametric blocks in Δ order (a repeated scalar stays one block),
    then the full complex performance block, fed by the ``nz`` costs and
    driving the ``nw`` disturbances.
    """
    out: list[Block] = []
    for b in structure.blocks:
        kind = "real" if b.kind == "real" else "complex"
        if b.repeated or b.size == 1:
            out.append(Block(kind=kind, rows=b.size, cols=b.size))
        else:
            out.append(Block.full(b.size, b.size))
    out.append(Block.full(structure.nz, structure.nw))
    return out


# ---------------------------------------------------------------------------
# D-scale fit
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DFit:
    """A stable, minimum-phase, biproper fit ``W(s) = gain ∏ (s+z_i)/(s+p_i)``.

    Zeros and poles are real, or complex in conjugate pairs (the minimax fit's
    second-order sections), all with ``Re > 0`` (the roots sit at ``s = -z_i``).
    """

    gain: float
    zeros: np.ndarray
    """Zero locations ``z_i`` (``Re z_i > 0``; the zeros sit at ``s = -z_i``), rad/s."""
    poles: np.ndarray
    """Pole locations ``p_i`` (``Re p_i > 0``; poles at ``s = -p_i``), rad/s."""

    @property
    def order(self) -> int:
        """Number of states."""
        return int(self.poles.size)

    def magnitude(self, omega: np.ndarray) -> np.ndarray:
        """``|W(jω)|``."""
        if np.iscomplexobj(self.zeros) or np.iscomplexobj(self.poles):
            return np.abs(self.response(omega))
        w2 = np.asarray(omega, dtype=float)[:, None] ** 2
        return self.gain * np.prod(np.sqrt((w2 + self.zeros**2) / (w2 + self.poles**2)), axis=1)

    def response(self, omega: np.ndarray) -> np.ndarray:
        """``W(jω)`` (complex)."""
        s = 1j * np.asarray(omega, dtype=float)[:, None]
        return self.gain * np.prod((s + self.zeros) / (s + self.poles), axis=1)

    def ss(self, inverse: bool = False) -> ct.StateSpace:
        """State-space realization of ``W`` (or its exact inverse ``W⁻¹``).

        A series of biproper first-order sections ``(s + z)/(s + p)`` (real
        roots) and second-order sections ``(s² + a₁s + a₀)/(s² + b₁s + b₀)``
        (a conjugate pair, or two real roots, on either side), each realized
        as ``1 + (num − den)/den`` in companion form.
        """
        zs, ps, g = (
            (self.poles, self.zeros, 1.0 / self.gain)
            if inverse
            else (
                self.zeros,
                self.poles,
                self.gain,
            )
        )
        sys = ct.ss([], [], [], [[g]])
        for num, den in _pair_sections(zs, ps):
            if len(den) == 2:
                z, p = num[1], den[1]
                # (s + z)/(s + p) = 1 + (z - p)/(s + p)
                sec = ct.ss([[-p]], [[1.0]], [[z - p]], [[1.0]])
            else:
                a = np.array([[0.0, 1.0], [-den[2], -den[1]]])
                sec = ct.ss(a, [[0.0], [1.0]], [[num[2] - den[2], num[1] - den[1]]], [[1.0]])
            sys = ct.series(sys, sec)
        return sys


def _factors(roots: np.ndarray) -> tuple[list[np.ndarray], list[float]]:
    """Monic real quadratics (conjugate pairs) and real roots of ``∏ (s + r)``."""
    roots = np.asarray(roots)
    quad, lin = [], []
    cplx = [r for r in roots if abs(complex(r).imag) > 0]
    for r in roots:
        if abs(complex(r).imag) == 0:
            lin.append(float(np.real(r)))
    cplx = sorted(cplx, key=lambda r: (round(r.real, 12), abs(r.imag)))
    used = [False] * len(cplx)
    for i, r in enumerate(cplx):
        if used[i]:
            continue
        j = next(
            (j for j in range(i + 1, len(cplx)) if not used[j] and np.isclose(cplx[j], np.conj(r))),
            None,
        )
        if j is None:
            raise ValueError("complex zeros and poles must come in conjugate pairs")
        used[i] = used[j] = True
        quad.append(np.array([1.0, 2.0 * r.real, abs(r) ** 2]))
    return quad, lin


def _pair_sections(zs: np.ndarray, ps: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Numerator/denominator polynomial pairs of equal degree (1 or 2), in s."""
    qz, lz = _factors(zs)
    qp, lp = _factors(ps)
    # Match quadratics with quadratics, building them from two real roots when short.
    while len(qz) < len(qp):
        a, b = lz.pop(), lz.pop()
        qz.append(np.array([1.0, a + b, a * b]))
    while len(qp) < len(qz):
        a, b = lp.pop(), lp.pop()
        qp.append(np.array([1.0, a + b, a * b]))
    out = [(n, d) for n, d in zip(qz, qp, strict=True)]
    out += [
        (np.array([1.0, z]), np.array([1.0, p])) for z, p in zip(lz, lp, strict=True)
    ]
    return out


def _fit_residual(theta, lw, logd, wt, n):
    c, lz, lp = theta[0], theta[1 : 1 + n], theta[1 + n :]
    z2, p2 = np.exp(2 * lz), np.exp(2 * lp)
    w2 = lw[:, None]
    model = c + 0.5 * np.sum(np.log(w2 + z2) - np.log(w2 + p2), axis=1)
    r = wt * (model - logd)
    jac = np.empty((lw.size, 1 + 2 * n))
    jac[:, 0] = wt
    jac[:, 1 : 1 + n] = wt[:, None] * z2 / (w2 + z2)
    jac[:, 1 + n :] = -wt[:, None] * p2 / (w2 + p2)
    return r, jac


def fit_dscale(
    omega: np.ndarray,
    d: np.ndarray,
    order: int,
    weight: np.ndarray | None = None,
) -> DFit:
    """Fit ``|W(jω)| ≈ d(ω)`` by a stable, minimum-phase, biproper ``W`` of given order.

    Weighted least squares on ``log|W| − log d`` over ``(log c, log z_i, log
    p_i)`` (real zeros and poles, kept in ``[ω_min/100, 100 ω_max]``), from
    several starts (corner frequencies spread over the grid, and the lower
    order's solution plus one pole-zero pair where its residual is largest).

    Parameters
    ----------
    omega : numpy.ndarray
        Frequencies (rad/s), increasing.
    d : numpy.ndarray
        Positive D-scale magnitudes, same length as ``omega``.
    order : int
        Number of poles (= zeros), ``>= 0``.
    weight : numpy.ndarray, optional
        Non-negative weights on the log residual (same length).

    Returns
    -------
    DFit
    """
    omega = np.asarray(omega, dtype=float)
    d = np.asarray(d, dtype=float)
    if omega.ndim != 1 or d.shape != omega.shape:
        raise ValueError(f"d must have the shape of omega {omega.shape}, got {d.shape}")
    if np.any(d <= 0) or not np.all(np.isfinite(d)):
        raise ValueError("d must be positive and finite")
    if not (isinstance(order, (int, np.integer)) and order >= 0):
        raise ValueError(f"order must be an integer >= 0, got {order!r}")
    wt = np.ones_like(d) if weight is None else np.sqrt(np.asarray(weight, dtype=float))
    if wt.shape != d.shape:
        raise ValueError(f"weight must have the shape of omega {omega.shape}, got {wt.shape}")
    logd = np.log(d)
    c0 = float(np.sum(wt**2 * logd) / np.sum(wt**2))
    if order == 0:
        return DFit(gain=float(np.exp(c0)), zeros=np.zeros(0), poles=np.zeros(0))
    lw = omega**2
    lo, hi = np.log(omega[0] / 100.0), np.log(omega[-1] * 100.0)
    starts = []
    prev = fit_dscale(omega, d, order - 1, weight)
    res_prev = logd - np.log(prev.magnitude(omega))
    k = int(np.argmax(np.abs(wt * res_prev)))
    wk = np.log(omega[k])
    sgn = np.sign(res_prev[k]) or 1.0
    starts.append(
        np.concatenate(
            [
                [np.log(prev.gain)],
                np.log(prev.zeros) if prev.order else [],
                [wk - 0.5 * sgn],
                np.log(prev.poles) if prev.order else [],
                [wk + 0.5 * sgn],
            ]
        )
    )
    corners = np.linspace(np.log(omega[0]), np.log(omega[-1]), order + 2)[1:-1]
    for shift in (-0.7, 0.7):
        starts.append(np.concatenate([[c0], corners + shift, corners - shift]))
    best = None
    for th0 in starts:
        th0 = np.clip(th0, [-np.inf] + [lo] * 2 * order, [np.inf] + [hi] * 2 * order)
        th0 = np.where(th0 <= lo, lo + 1e-6, np.where(th0 >= hi, hi - 1e-6, th0))
        th0[0] = np.clip(th0[0], -700, 700)
        sol = scipy.optimize.least_squares(
            lambda th: _fit_residual(th, lw, logd, wt, order)[0],
            th0,
            jac=lambda th: _fit_residual(th, lw, logd, wt, order)[1],
            bounds=([-np.inf] + [lo] * 2 * order, [np.inf] + [hi] * 2 * order),
            method="trf",
            x_scale="jac",
            max_nfev=200,
        )
        if best is None or sol.cost < best.cost:
            best = sol
    th = best.x
    cand = DFit(
        gain=float(np.exp(th[0])),
        zeros=np.exp(th[1 : 1 + order]),
        poles=np.exp(th[1 + order :]),
    )
    # Never worse than the lower order (which is an admissible order-n fit).
    if np.sum((wt * (np.log(cand.magnitude(omega)) - logd)) ** 2) > np.sum((wt * res_prev) ** 2):
        return prev
    return cand


def _sections_logmag(th: np.ndarray, n_real: int, n_quad: int, w2: np.ndarray):
    """``log|W(jω)|`` of the minimax parametrization and its Jacobian in ``th``.

    ``th = [log c, (log z, log p) × n_real, (log ω_z, log ζ_z, log ω_p, log ζ_p) × n_quad]``:
    first-order sections ``(s + z)/(s + p)`` and second-order sections
    ``(s² + 2ζ_z ω_z s + ω_z²)/(s² + 2ζ_p ω_p s + ω_p²)``; every parameter is
    the log of a positive number, so every ``th`` is stable and minimum phase.
    """
    logm = np.full(w2.size, th[0])
    cols = [np.ones(w2.size)]
    i = 1
    for _ in range(n_real):
        z2, p2 = np.exp(2 * th[i]), np.exp(2 * th[i + 1])
        i += 2
        logm += 0.5 * (np.log(w2 + z2) - np.log(w2 + p2))
        cols += [z2 / (w2 + z2), -p2 / (w2 + p2)]
    for _ in range(n_quad):
        for sgn in (1.0, -1.0):
            a, zt2 = np.exp(2 * th[i]), np.exp(2 * th[i + 1])
            i += 2
            q = (a - w2) ** 2 + 4.0 * zt2 * a * w2
            logm += sgn * 0.5 * np.log(q)
            cols += [sgn * a * (2.0 * (a - w2) + 4.0 * zt2 * w2) / q, sgn * 4.0 * zt2 * a * w2 / q]
    return logm, np.column_stack(cols)


def _sections_fit(th: np.ndarray, n_real: int, n_quad: int) -> DFit:
    zs: list[complex] = []
    ps: list[complex] = []
    i = 1
    for _ in range(n_real):
        zs.append(np.exp(th[i]))
        ps.append(np.exp(th[i + 1]))
        i += 2
    for _ in range(n_quad):
        for out in (zs, ps):
            wn, zt = np.exp(th[i]), np.exp(th[i + 1])
            i += 2
            disc = np.sqrt(complex(zt * zt - 1.0))
            if disc.imag == 0.0:
                out += [wn * (zt - disc.real), wn * (zt + disc.real)]
            else:
                out += [complex(wn * zt, wn * disc.imag), complex(wn * zt, -wn * disc.imag)]
    cplx = any(isinstance(v, complex) for v in zs + ps)
    dt = complex if cplx else float
    return DFit(gain=float(np.exp(th[0])), zeros=np.asarray(zs, dtype=dt),
                poles=np.asarray(ps, dtype=dt))


def _scaled_sigma(H: np.ndarray, lay, logm: np.ndarray) -> np.ndarray:
    dl = np.exp(logm @ lay.er)
    dr = np.exp(logm @ lay.ec)
    return np.linalg.norm(dl[:, :, None] * H / dr[:, None, :], 2, axis=(1, 2))


def fit_dscales_minimax(
    omega: np.ndarray,
    H: np.ndarray,
    blocks: Sequence[Block],
    logd: np.ndarray,
    mu_upper: np.ndarray,
    *,
    n_real: int = 1,
    n_quad: int = 1,
    corner_range: tuple[float, float] = (1e-5, 1e4),
    damping_range: tuple[float, float] = (0.05, 50.0),
    start: Sequence[np.ndarray] | None = None,
    betas: Sequence[float] = (30.0, 300.0),
    maxiter: int = 600,
) -> tuple[list[DFit | None], float, list[np.ndarray]]:
    """Fit all D scales at once by minimizing the peak of the *fitted* scaled bound.

    Instead of matching ``log d_k(ω)`` (a least-squares fit spends itself
    where μ is far below its peak and misses it where the optimal scales
    turn fast), the rational scales are chosen to minimize
    ``max_ω σ̄(W_L(jω) N(jω) W_R(jω)⁻¹)`` over ``omega`` (a smooth maximum,
    ``(1/β) log Σ exp(β log σ̄)``, β raised in ``betas``; L-BFGS-B with the
    analytic gradient ``σ̄ (|u_i|² − |v_i|²)`` of each frequency chained with
    the sections' Jacobian). This is the quantity the K-step inherits: its
    γ is at most the scaled norm of the current loop. Each scale is
    ``c ∏ (s+z)/(s+p) × ∏ (s² + 2ζ_z ω_z s + ω_z²)/(s² + 2ζ_p ω_p s + ω_p²)``
    (``n_real`` first-order, ``n_quad`` second-order sections, order
    ``n_real + 2 n_quad``): the second-order sections can follow the sharp
    dip the optimal scales make at a lightly damped mode (the default set's
    wheel hop, ~75 rad/s), which real poles and zeros cannot.

    Parameters
    ----------
    omega : numpy.ndarray
        Frequencies of the minimax (include points past the μ grid, up to a
        proxy for ω → ∞: the scaled plant is seen there too).
    H : numpy.ndarray
        ``N(jω)``, ``(len(omega), rows, cols)``.
    blocks : sequence of Block
    logd, mu_upper : numpy.ndarray
        Optimal log D scales and μ upper bound on ``omega`` (the start: a
        weighted least-squares fit of order ``n_real``, weight ``(μ/μ_peak)²⁰``).
    n_real, n_quad : int
        Sections per scale.
    corner_range, damping_range :
        Bounds on the corner frequencies (rad/s) and the dampings.
    start : sequence of numpy.ndarray, optional
        Parameter vectors (one per free scale) to start from instead.

    Returns
    -------
    fits : list of DFit or None
        One per D scale, ``None`` for the fixed one.
    peak : float
        Peak of the fitted scaled bound on ``omega``.
    theta : list of numpy.ndarray
        The parameters (a warm start for the next call).
    """
    lay = _layout(blocks)
    free = [k for k in range(lay.n_scales) if k != lay.fixed]
    omega = np.asarray(omega, dtype=float)
    w2 = omega**2
    npar = 1 + 2 * n_real + 4 * n_quad
    lw = (np.log(corner_range[0]), np.log(corner_range[1]))
    lz = (np.log(damping_range[0]), np.log(damping_range[1]))
    one = [(-700.0, 700.0)] + [lw] * (2 * n_real) + [lw, lz, lw, lz] * n_quad
    bounds = one * len(free)
    if start is None:
        mu_pk = float(np.max(mu_upper))
        wt = (mu_upper / mu_pk) ** 20
        start = []
        fits0 = []
        for k in free:
            f = fit_dscale(omega, np.exp(logd[:, k]), n_real, wt)
            fits0.append(f)
        logm0 = np.zeros((omega.size, lay.n_scales))
        for j, k in enumerate(free):
            logm0[:, k] = np.log(fits0[j].magnitude(omega))
        # Second-order sections start as shallow notches where the least-squares
        # fit's scaled bound peaks (within the corner range), one decade apart.
        fitted = _scaled_sigma(H, lay, logm0)
        inside = (omega >= corner_range[0]) & (omega <= corner_range[1])
        order = [i for i in np.argsort(fitted)[::-1] if inside[i]]
        centers: list[float] = []
        for i in order:
            if all(abs(np.log(omega[i] / c)) > 1.0 for c in centers):
                centers.append(float(omega[i]))
            if len(centers) == n_quad:
                break
        for f in fits0:
            th = [np.log(f.gain)]
            for z, p in zip(f.zeros, f.poles, strict=True):
                th += [np.log(z), np.log(p)]
            for c in centers:
                th += [np.log(c), np.log(0.1), np.log(c), np.log(0.5)]
            start.append(np.asarray(th, dtype=float))
    th0 = np.concatenate([np.asarray(t, dtype=float) for t in start])
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    th0 = np.clip(th0, lo + 1e-9, hi - 1e-9)

    def fg(th: np.ndarray, beta: float) -> tuple[float, np.ndarray]:
        logm = np.zeros((omega.size, lay.n_scales))
        jacs = []
        for j, k in enumerate(free):
            logm[:, k], jk = _sections_logmag(th[j * npar : (j + 1) * npar], n_real, n_quad, w2)
            jacs.append(jk)
        dl = np.exp(logm @ lay.er)
        dr = np.exp(logm @ lay.ec)
        U, sv, Vh = np.linalg.svd(dl[:, :, None] * H / dr[:, None, :])
        ls = np.log(sv[:, 0])
        gk = np.abs(U[:, :, 0]) ** 2 @ lay.er.T - np.abs(Vh[:, 0, :]) ** 2 @ lay.ec.T
        m = float(ls.max())
        e = np.exp(beta * (ls - m))
        wsm = e / e.sum()
        grad = np.concatenate([(wsm * gk[:, k]) @ jacs[j] for j, k in enumerate(free)])
        return m + float(np.log(e.sum())) / beta, grad

    th = th0
    for beta in betas:
        sol = scipy.optimize.minimize(
            fg, th, args=(beta,), jac=True, method="L-BFGS-B",
            bounds=list(zip(lo, hi, strict=True)), options={"maxiter": maxiter},
        )
        th = sol.x
    thetas = [th[j * npar : (j + 1) * npar].copy() for j in range(len(free))]
    fits: list[DFit | None] = [None] * lay.n_scales
    logm = np.zeros((omega.size, lay.n_scales))
    for j, k in enumerate(free):
        fits[k] = _sections_fit(thetas[j], n_real, n_quad)
        logm[:, k] = _sections_logmag(thetas[j], n_real, n_quad, w2)[0]
    peak = float(np.max(_scaled_sigma(H, lay, logm)))
    return fits, peak, thetas


def fit_row_weight(
    omega: np.ndarray,
    target: np.ndarray,
    sigma: np.ndarray,
    order: int = 2,
    beta: float = 50.0,
) -> DFit:
    """Scalar weight ``W_r`` with ``|W_r(jω)| σ̄(ω) ≥ target(ω)`` on the grid, lowest peak.

    The upper envelope (not a least-squares fit) of ``target/σ̄``: minimizes the
    smooth maximum of ``log |W_r| + log σ̄`` subject to ``log |W_r| ≥ log target
    − log σ̄`` at every grid point (SLSQP), ``W_r = c ∏ (s+z_i)/(s+p_i)`` of
    the given order (real, log parameters: stable, minimum phase), corners in
    ``[ω_0/10, 10 ω_end]``. Started from the weighted least-squares fit
    (:func:`fit_dscale`, weight ``(target/peak)²⁰``) raised until feasible.
    """
    omega = np.asarray(omega, dtype=float)
    lr = np.log(np.asarray(target, dtype=float)) - np.log(np.asarray(sigma, dtype=float))
    lsig = np.log(np.asarray(sigma, dtype=float))
    w2 = omega**2
    t = np.asarray(target, dtype=float)
    f0 = fit_dscale(omega, np.exp(lr), order, (t / t.max()) ** 20)
    th0 = [np.log(f0.gain)]
    for z, p in zip(f0.zeros, f0.poles, strict=True):
        th0 += [np.log(z), np.log(p)]
    th0 = np.asarray(th0, dtype=float)
    th0[0] += max(0.0, float(np.max(lr - np.log(f0.magnitude(omega))))) + 1e-6
    lw = (np.log(omega[0] / 10.0), np.log(omega[-1] * 10.0))
    bounds = [(-50.0, 50.0)] + [lw] * (2 * order)
    th0[1:] = np.clip(th0[1:], lw[0] + 1e-9, lw[1] - 1e-9)

    def obj(th):
        lm, jac = _sections_logmag(th, order, 0, w2)
        v = lm + lsig
        m = float(v.max())
        e = np.exp(beta * (v - m))
        wsm = e / e.sum()
        return m + float(np.log(e.sum())) / beta, wsm @ jac

    def con(th):
        return _sections_logmag(th, order, 0, w2)[0] - lr

    def con_jac(th):
        return _sections_logmag(th, order, 0, w2)[1]

    sol = scipy.optimize.minimize(
        obj, th0, jac=True, method="SLSQP", bounds=bounds,
        constraints=[{"type": "ineq", "fun": con, "jac": con_jac}],
        options={"maxiter": 300, "ftol": 1e-10},
    )
    th = sol.x if np.all(con(sol.x) >= -1e-6) else th0
    return _sections_fit(th, order, 0)


# ---------------------------------------------------------------------------
# Scaled plant
# ---------------------------------------------------------------------------


def _diag_ss(systems: Sequence[ct.StateSpace]) -> ct.StateSpace:
    return ct.append(*systems)


def scale_plant(
    P: ct.StateSpace,
    blocks: Sequence[Block],
    fits: Sequence[DFit | None],
    nmeas: int,
    ncon: int,
    balance: bool = False,
    row_weight: DFit | None = None,
) -> ct.StateSpace:
    """``diag(D_L, I) P diag(D_R⁻¹, I)`` with the fitted D scales.

    ``balance``: diagonal similarity of the realization (LAPACK ``gebal``
    scaling, no permutation; the transfer function is unchanged). With the
    minimax fits (corners from 1e-5 to 1e4 rad/s, gains of 1e3) SB10FD on the
    unbalanced series realization returned controllers whose verified γ was
    1.8–2.1 and whose sweep exceeded AB13DD's norm; balanced: γ = 1.27.

    ``row_weight``: a scalar weight ``W_r`` on every row closing around Δ
    (Δ and performance block): the plant of ``W_r · D N D⁻¹`` (see
    ``dk_iteration(mixed_weight=True)``).

    Parameters
    ----------
    P : control.StateSpace
        Uncertain generalized plant: inputs ``[w_Δ, w, u]``, outputs
        ``[z_Δ, z, y]``, the first ``sum(b.cols)`` inputs and ``sum(b.rows)``
        outputs closing around Δ (performance block included).
    blocks : sequence of Block
        The structure (as in :func:`~pals_mj.controllers.mu.mu_analysis`).
    fits : sequence of DFit or None
        One per D scale (see :attr:`MuResult.logd`); ``None`` for identity
        (the fixed scale).
    nmeas, ncon : int
        Measurements and controls (last outputs / inputs).
    """
    lay = _layout(blocks)
    if len(fits) != lay.n_scales:
        raise ValueError(
            f"fits must hold {lay.n_scales} entries (one per D scale), got {len(fits)}"
        )
    if P.noutputs != lay.n_rows + nmeas or P.ninputs != lay.n_cols + ncon:
        raise ValueError(
            f"P must have {lay.n_rows}+{nmeas} outputs and {lay.n_cols}+{ncon} inputs, "
            f"got {P.noutputs} and {P.ninputs}"
        )
    one = ct.ss([], [], [], [[1.0]])
    left = [one] * lay.n_rows
    right = [one] * lay.n_cols
    for k, f in enumerate(fits):
        if f is None or (f.order == 0 and f.gain == 1.0):
            continue
        w, wi = f.ss(), f.ss(inverse=True)
        for r in np.flatnonzero(lay.er[k]):
            left[r] = w
        for c in np.flatnonzero(lay.ec[k]):
            right[c] = wi
    if row_weight is not None:
        wr = row_weight.ss()
        left = [ct.series(x, wr) for x in left]
    DL = _diag_ss(left + [one] * nmeas)
    DR = _diag_ss(right + [one] * ncon)
    Pd = ct.series(DR, ct.ss(P.A, P.B, P.C, P.D), DL)
    if not balance or Pd.nstates == 0:
        return ct.ss(Pd.A, Pd.B, Pd.C, Pd.D)
    import scipy.linalg as sla

    a = np.asarray(Pd.A, dtype=float)
    _, (sc, _perm) = sla.matrix_balance(a, permute=False, separate=True)
    return ct.ss(
        a * (1.0 / sc)[:, None] * sc[None, :],
        np.asarray(Pd.B) / sc[:, None],
        np.asarray(Pd.C) * sc[None, :],
        np.asarray(Pd.D),
    )


# ---------------------------------------------------------------------------
# D-K iteration
# ---------------------------------------------------------------------------


def _default_hinf_step() -> HinfStep:
    from pals_mj.controllers.synthesis.hinf import hinf_synthesis

    def step(P: ct.StateSpace, nmeas: int, ncon: int) -> tuple[ct.StateSpace, float]:
        K, _cl, gam, _rep = hinf_synthesis(P, nmeas, ncon, rtol=1e-3)
        return K, gam

    return step


def _lower_lft(P: ct.StateSpace, K: ct.StateSpace, nmeas: int, ncon: int) -> ct.StateSpace:
    from pals_mj.controllers.synthesis.hinf import lower_lft

    return lower_lft(P, K, nmeas, ncon)


def _sigma_sweep(sys: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    from pals_mj.controllers.synthesis.hinf import sigma_max_sweep

    return sigma_max_sweep(sys, omega)


@dataclass(frozen=True)
class DKIterationRecord:
    """One K-step and the μ analysis of its closed loop."""

    iteration: int
    gamma: float
    """γ returned by the H∞ step on the scaled plant."""
    gamma_sweep: float
    """Independent σ̄ sweep peak of the scaled closed loop (≤ γ when verified)."""
    stable: bool
    """Closed loop ``F_l(P_D, K)`` stable."""
    mu_peak: float
    mu_peak_rad_s: float
    mu_lower_peak: float
    d_orders: tuple[int, ...]
    """Orders of the D fits that scaled this K-step's plant (0 = constant)."""
    controller_order: int
    seconds: float
    fit_bound: float = float("nan")
    mu_mixed_peak: float = float("nan")
    """Peak mixed (AB13MD) μ upper bound of this K-step's loop (``mixed_weight`` only)."""
    mu_mixed_peak_rad_s: float = float("nan")
    """Verified H∞ norm (AB13DD) of the D-scaled loop of the *previous* K-step
    with the fits that scaled this one's plant: the γ this K-step could at
    worst reach (``nan`` for the first step and for least-squares fits)."""


@dataclass
class DKResult:
    """Outcome of :func:`dk_iteration`."""

    K: ct.StateSpace
    """Best (lowest peak μ) controller, full order."""
    mu: MuResult
    """μ of the best controller's closed loop."""
    iterations: list[DKIterationRecord]
    best_iteration: int
    fits: list[DFit | None]
    """The D fits of the best K-step's scaled plant."""
    omega: np.ndarray
    blocks: tuple[Block, ...]
    seconds: float
    mu_mixed: MuResult | None = None
    """Mixed μ of the best controller's loop (``mixed_weight=True`` only)."""
    row_weight: DFit | None = None
    """The scalar row weight of the best K-step's plant (``mixed_weight``)."""
    K_reduced: ct.StateSpace | None = None
    mu_reduced: MuResult | None = None
    reduction: dict = field(default_factory=dict)


def _choose_fits(
    omega: np.ndarray,
    H: np.ndarray,
    mu: MuResult,
    max_order: int,
    fit_rtol: float,
) -> tuple[list[DFit | None], float]:
    lay = _layout(mu.blocks)
    wt = (mu.upper / mu.peak) ** 2
    best = None
    for order in range(max_order + 1):
        fits: list[DFit | None] = []
        for k in range(lay.n_scales):
            if k == lay.fixed:
                fits.append(None)
            else:
                fits.append(fit_dscale(omega, np.exp(mu.logd[:, k]), order, wt))
        resp = np.ones((omega.size, lay.n_scales), dtype=complex)
        for k, f in enumerate(fits):
            if f is not None:
                resp[:, k] = f.response(omega)
        dl = resp @ lay.er
        dr = resp @ lay.ec
        S = dl[:, :, None] * H / dr[:, None, :]
        fitted = np.linalg.norm(S, 2, axis=(1, 2))
        err = float(np.max(np.abs(fitted - mu.upper)) / mu.peak)
        if best is None or err < best[1]:
            best = (fits, err)
        if err <= fit_rtol:
            return fits, err
    return best


def _minimax_fits(P, K, N, mu, blocks, nmeas, ncon, sections, theta):
    """Minimax D fits for the loop ``N = F_l(P, K)``, checked on the state-space scaled loop."""
    omega = mu.omega
    lo, hi = np.log10(omega[0]), np.log10(omega[-1])
    ext = np.concatenate(
        [np.logspace(min(-6.0, lo - 1), lo, 8)[:-1], np.logspace(hi, max(6.0, hi + 1), 31)[1:]]
    )
    mu_ext = mu_analysis(N, blocks, ext, method="complex", lower=False)
    om = np.concatenate([omega, ext, [1e9]])
    order = np.argsort(om)
    om = om[order]
    logd = np.concatenate([mu.logd, mu_ext.logd, mu_ext.logd[-1:]])[order]
    up = np.concatenate([mu.upper, mu_ext.upper, mu_ext.upper[-1:]])[order]
    H = frequency_response(N, om)
    n_real, n_quad = sections
    best = None
    start = theta
    for _ in range(4):
        fits, peak, th = fit_dscales_minimax(
            om, H, blocks, logd, up, n_real=n_real, n_quad=n_quad, start=start
        )
        Pd = scale_plant(P, blocks, fits, nmeas, ncon, balance=True)
        cl = _lower_lft(Pd, K, nmeas, ncon)
        if np.linalg.eigvals(np.asarray(cl.A)).real.max() >= 0:
            true, fpk = np.inf, np.nan
        else:
            g, fpk = ct.linfnorm(cl, 1e-6)
            true = float(g)
        if best is None or true < best[1]:
            best = (fits, true, th)
        if not np.isfinite(fpk) or true <= peak * (1.0 + 1e-3) or fpk <= 0:
            break
        add = float(fpk) * np.array([0.97, 1.0, 1.03])
        mu_add = mu_analysis(N, blocks, add, method="complex", lower=False)
        om = np.concatenate([om, add])
        logd = np.concatenate([logd, mu_add.logd])
        up = np.concatenate([up, mu_add.upper])
        H = np.concatenate([H, frequency_response(N, add)])
        start = th
    return best[0], best[1], best[2]


def dk_iteration(
    P: ct.StateSpace,
    blocks: Sequence[Block],
    nmeas: int,
    ncon: int,
    omega: np.ndarray | None = None,
    *,
    hinf_step: HinfStep | None = None,
    max_iter: int = 5,
    max_d_order: int = 1,
    fit_rtol: float = 0.02,
    mu_rtol: float = 0.005,
    verify_omega: np.ndarray | None = None,
    d_fit: str = "ls",
    d_sections: tuple[int, int] = (1, 1),
    patience: int = 0,
    mixed_weight: bool = False,
    mixed_weight_order: int = 2,
    mixed_weight_power: float = 1.0,
) -> DKResult:
    """μ-synthesis by D-K iteration (complex D scales).

    Parameters
    ----------
    P : control.StateSpace
        Uncertain generalized plant, inputs ``[w_Δ, w, u]``, outputs
        ``[z_Δ, z, y]``; Δ channels (performance block included) first.
    blocks : sequence of Block
        Structure of ``diag(Δ, Δ_p)``.
    nmeas, ncon : int
        Measurements ``y`` and controls ``u`` (last outputs / inputs).
    omega : numpy.ndarray, optional
        μ grid (rad/s); ``default_omega(160)`` (1e-4 to 1e3 rad/s).
    hinf_step : callable, optional
        ``hinf_step(P, nmeas, ncon) -> (K, gamma)``; default
        :func:`pals_mj.controllers.hinf.hinf_synthesis` (bracketed γ
        bisection over SB10FD with its own norm check).
    max_iter : int
        Maximum K-steps (the first, unscaled, included).
    max_d_order : int
        Highest D-fit order tried.
    fit_rtol : float
        Accepted relative error of the fitted scaled bound against the μ peak.
    mu_rtol : float
        Stop when the peak μ falls by less than this (relative).
    verify_omega : numpy.ndarray, optional
        Grid of the independent σ̄ check of each K-step; default
        ``logspace(-4, 4, 600)``.
    d_fit : {"ls", "minimax"}
        ``"ls"``: per-scale weighted least squares on ``log d``
        (:func:`fit_dscale`, orders ``0..max_d_order``). ``"minimax"``: all
        scales at once, minimizing the peak of the fitted scaled bound
        (:func:`fit_dscales_minimax`, ``d_sections = (n_real, n_quad)``) on
        the μ grid extended to 1e-6 … 1e6 rad/s plus ω = 1e9 (a proxy for
        ∞), then checked on the state-space scaled loop (AB13DD): while its
        peak lies off the grid above the fitted one, its frequency is added
        and the fit redone (at most 3 times).
    patience : int
        K-steps without improvement tolerated before stopping.
    mixed_weight : bool
        Judge each K-step by the *mixed* μ upper bound (AB13MD, real δ kept
        real) and scale the next K-step's plant by a scalar row weight ``W_r``
        (order ``mixed_weight_order``, a weighted least-squares fit of
        ``μ_mixed(ω)/μ_complex(ω)``, weight ``(μ_mixed/peak)²⁰``) on top of the
        D scales: the K-step then minimizes ``sup |W_r| σ̄(D N D⁻¹)``, at the
        current K ≈ the mixed bound, instead of the complex one. A heuristic
        stand-in for G scales (DG-K): nothing rests on it, the returned
        controller is the one with the lowest *measured* mixed peak.

    Returns
    -------
    DKResult
    """
    t0 = time.perf_counter()
    blocks = tuple(blocks)
    lay = _layout(blocks)
    omega = default_omega(160) if omega is None else np.asarray(omega, dtype=float)
    vomega = np.logspace(-4, 4, 600) if verify_omega is None else np.asarray(verify_omega)
    step = _default_hinf_step() if hinf_step is None else hinf_step
    if max_iter < 1:
        raise ValueError(f"max_iter must be >= 1, got {max_iter}")
    fits: list[DFit | None] = [None] * lay.n_scales
    records: list[DKIterationRecord] = []
    if d_fit not in ("ls", "minimax"):
        raise ValueError(f"d_fit must be 'ls' or 'minimax', got {d_fit!r}")
    best = None
    logd0 = None
    stale = 0
    theta = None
    fit_bound = float("nan")
    row_weight: DFit | None = None
    for it in range(max_iter):
        ti = time.perf_counter()
        Pd = (
            scale_plant(
                P, blocks, fits, nmeas, ncon, balance=d_fit == "minimax", row_weight=row_weight
            )
            if it
            else P
        )
        K, gam = step(Pd, nmeas, ncon)
        cld = _lower_lft(Pd, K, nmeas, ncon)
        poles = np.linalg.eigvals(np.asarray(cld.A))
        stable = bool(poles.size == 0 or poles.real.max() < 0)
        gsweep = float(np.max(_sigma_sweep(cld, vomega))) if stable else np.inf
        N = _lower_lft(P, K, nmeas, ncon)
        H = frequency_response(N, omega)
        mu = mu_analysis(H, blocks, omega, method="complex", lower=True, logd0=logd0)
        logd0 = mu.logd
        mixed = None
        if mixed_weight and stable:
            mixed = mu_analysis(H, blocks, omega, method="mixed", lower=False, logd0=mu.logd)
        records.append(
            DKIterationRecord(
                iteration=it,
                gamma=float(gam),
                gamma_sweep=gsweep,
                stable=stable,
                mu_peak=mu.peak,
                mu_peak_rad_s=mu.peak_omega,
                mu_lower_peak=mu.lower_peak,
                d_orders=tuple(0 if f is None else f.order for f in fits),
                controller_order=int(K.nstates),
                seconds=time.perf_counter() - ti,
                fit_bound=fit_bound,
                mu_mixed_peak=float("nan") if mixed is None else mixed.peak,
                mu_mixed_peak_rad_s=float("nan") if mixed is None else mixed.peak_omega,
            )
        )
        # The quantity judged: the mixed bound with mixed_weight, else the complex one.
        score = mixed.peak if mixed is not None else (mu.peak if stable else np.inf)
        if mixed_weight and not stable:
            score = np.inf
        improved = stable and (best is None or score < best[4] * (1.0 - mu_rtol))
        if stable and (best is None or score < best[4]):
            best = (K, mu, it, list(fits), score, mixed, row_weight)
        stale = 0 if improved else stale + 1
        if it > 0 and stale > patience:
            break
        if it + 1 < max_iter:
            if d_fit == "minimax":
                if not stable:
                    K, mu, mixed = best[0], best[1], best[5]
                    N = _lower_lft(P, K, nmeas, ncon)
                    H = frequency_response(N, omega)
                fits, fit_bound, theta = _minimax_fits(
                    P, K, N, mu, blocks, nmeas, ncon, d_sections, theta
                )
            else:
                fits, _err = _choose_fits(omega, H, mu, max_d_order, fit_rtol)
            if mixed_weight:
                # |W_r| ≥ μ_mixed/σ̄(D_fit N D_fit⁻¹) on the grid, lowest peak of the
                # weighted scaled bound: the K-step then sees the real parameters'
                # slack (DG-K without G fits) and never less than the mixed bound.
                logm = np.zeros((omega.size, lay.n_scales))
                for k, f in enumerate(fits):
                    if f is not None:
                        logm[:, k] = np.log(f.magnitude(omega))
                sig = _scaled_sigma(H, lay, logm)
                target = sig * (mixed.upper / sig) ** mixed_weight_power
                row_weight = fit_row_weight(omega, target, sig, mixed_weight_order)
    if best is None:
        raise RuntimeError("D-K iteration: no K-step gave a stable closed loop")
    K, mu, ib, bfits, _score, bmixed, brw = best
    return DKResult(
        K=K,
        mu=mu,
        iterations=records,
        best_iteration=ib,
        fits=bfits,
        mu_mixed=bmixed,
        row_weight=brw,
        omega=omega,
        blocks=blocks,
        seconds=time.perf_counter() - t0,
    )


# ---------------------------------------------------------------------------
# Reduction
# ---------------------------------------------------------------------------


def _psd_factor(x: np.ndarray) -> np.ndarray:
    """``L`` with ``L Lᵀ = x`` for a symmetric positive semidefinite ``x`` (eigh, clipped)."""
    x = 0.5 * (x + x.T)
    w, v = np.linalg.eigh(x)
    return v * np.sqrt(np.clip(w, 0.0, None))


def closed_loop_gramians(
    P: ct.StateSpace,
    K: ct.StateSpace,
    nmeas: int,
    ncon: int,
    channels: tuple[slice, slice] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Controller blocks of the closed loop's controllability and observability Gramians.

    ``F_l(P, K)`` (stable) from its exogenous inputs to its costs (``channels
    = (input slice, output slice)`` to restrict them, e.g. to the performance
    channels); the returned ``n_K x n_K`` blocks are the Gramians of K's states
    *as the closed loop excites and observes them*: the frequency weights of
    closed-loop balanced truncation (Enns 1984; Wortelboer & Bosgra; Obinata &
    Anderson, *Model Reduction for Control System Design*, ch. 5). They exist
    whenever the loop is stable, also for an unstable K.
    """
    import scipy.linalg as sla

    cl = _lower_lft(P, K, nmeas, ncon)
    a, b, c = (np.asarray(m, dtype=float) for m in (cl.A, cl.B, cl.C))
    if channels is not None:
        b, c = b[:, channels[0]], c[channels[1]]
    if np.linalg.eigvals(a).real.max() >= 0:
        raise ValueError("closed-loop Gramians need a stable closed loop F_l(P, K)")
    wc = sla.solve_continuous_lyapunov(a, -b @ b.T)
    wo = sla.solve_continuous_lyapunov(a.T, -c.T @ c)
    n_p = int(P.nstates)
    return wc[n_p:, n_p:], wo[n_p:, n_p:]


def closed_loop_balanced_truncation(
    P: ct.StateSpace,
    K: ct.StateSpace,
    nmeas: int,
    ncon: int,
    order: int,
    channels: tuple[slice, slice] | None = None,
) -> tuple[ct.StateSpace, np.ndarray]:
    """Frequency-weighted (closed-loop) balanced truncation of a controller.

    K's realization is balanced with the controller blocks of the closed-loop
    Gramians (:func:`closed_loop_gramians`, square-root method) and truncated
    to ``order`` states. Truncation keeps ``D``: the reduced controller has
    the full one's high-frequency gain ``K(∞) = D_K``, so the closed loop's
    feedthrough (its ``ω → ∞`` value) is unchanged.

    Returns
    -------
    K_r : control.StateSpace
    hsv : numpy.ndarray
        The closed-loop weighted Hankel singular values of K (decreasing).
    """
    wc, wo = closed_loop_gramians(P, K, nmeas, ncon, channels)
    lc, lo = _psd_factor(wc), _psd_factor(wo)
    u, hsv, vt = np.linalg.svd(lo.T @ lc)
    if not 1 <= order <= int(np.count_nonzero(hsv > hsv[0] * 1e-15)):
        raise ValueError(f"order {order} out of range for {K.nstates} states")
    si = np.diag(hsv[:order] ** -0.5)
    v = lc @ vt[:order].T @ si  # right (states -> reduced)
    w = lo @ u[:, :order] @ si  # left, wᵀ v = I
    a, b, c, d = (np.asarray(m, dtype=float) for m in (K.A, K.B, K.C, K.D))
    return ct.ss(w.T @ a @ v, w.T @ b, c @ v, d), hsv


def _reduced_candidates(
    P: ct.StateSpace,
    K: ct.StateSpace,
    order: int,
    nmeas: int,
    ncon: int,
    perf: tuple[slice, slice],
) -> list[tuple[str, ct.StateSpace]]:
    out = []
    for method, ch in (("closed-loop-bt-performance", perf), ("closed-loop-bt-robust", None)):
        try:
            Kr, _ = closed_loop_balanced_truncation(P, K, nmeas, ncon, order, ch)
        except (ValueError, np.linalg.LinAlgError):
            continue
        out.append((method, Kr))
    for method in ("truncate", "matchdc"):
        try:
            Kr = ct.balred(K, order, method=method)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # noqa: PERF203
            del exc
            continue
        except Exception:  # slycot raises its own error types  # noqa: BLE001
            continue
        out.append((method, ct.ss(Kr.A, Kr.B, Kr.C, Kr.D)))
    return out


def reduce_controller(
    P: ct.StateSpace,
    K: ct.StateSpace,
    blocks: Sequence[Block],
    nmeas: int,
    ncon: int,
    mu_full: MuResult,
    *,
    tol: float = 0.02,
    min_order: int = 1,
    floor: float = 0.01,
) -> tuple[ct.StateSpace, MuResult, dict]:
    """Lowest-order controller that keeps μ within ``tol`` of the full one, on the whole axis.

    Candidates of each order: closed-loop balanced truncation
    (:func:`closed_loop_balanced_truncation`, weighted by the performance
    channels, and by all channels Δ included), plain balanced truncation, and
    singular-perturbation (DC-matched) balanced reduction. A candidate passes
    when ``F_l(P, K_r)`` is stable and its μ upper bound stays under the full
    loop's *at every frequency* of the certificate grid
    (:func:`~pals_mj.controllers.certificate.certificate_grid`: the μ grid
    extended to 1e6 rad/s with every closed-loop pole frequency added) and at
    ``ω → ∞`` (μ of the feedthrough)::

        μ_r(ω) ≤ (1 + tol) · max(μ_full(ω), floor · peak μ_full)

    The ``floor`` keeps a relative test from failing where μ is negligible
    (1 % of the peak by default). A DC-matched reduction changes ``D`` and
    was seen to raise μ at ∞ above the peak (69.9 vs 57.8 on the paper's
    plant): the test rejects it. The μ of a candidate is first bounded with
    the full loop's optimal D scales (one SVD a frequency; any D gives an
    upper bound), re-optimized only where that is not enough. Orders are
    bisected on ``[min_order, n_K]`` (μ is not strictly monotone in the
    order: the accepted order is the lowest *found* to pass).

    Returns
    -------
    K_r : control.StateSpace
    mu_r : MuResult
        μ upper bound of the reduced loop on its certificate grid (optimized D
        scales; no lower bound: :func:`~pals_mj.controllers.certificate.mu_certificate`
        makes the full record).
    info : dict
        ``order_full``, ``order``, ``method``, ``tried`` (order, method, worst
        ratio to the allowed envelope), ``grid_n``, ``mu_full_peak_axis``
        (full loop, certificate grid and ∞), ``mu_full_inf``, ``mu_reduced_inf``,
        ``max_ratio`` (largest ``μ_r/μ_full`` on the grid and at ∞).
    """
    from pals_mj.controllers.synthesis.certificate import certificate_grid, mu_at_infinity

    blocks = tuple(blocks)
    lay = _layout(blocks)
    N_full = _lower_lft(P, K, nmeas, ncon)
    omega, _ = certificate_grid(N_full, mu_full.omega)
    mu_f = mu_analysis(N_full, blocks, omega, method="complex", lower=False)
    inf_f = mu_at_infinity(np.asarray(N_full.D), blocks)
    peak_f = max(mu_f.peak, inf_f)
    env = (1.0 + tol) * np.maximum(mu_f.upper, floor * peak_f)
    env_inf = (1.0 + tol) * max(inf_f, floor * peak_f)
    dl = np.exp(mu_f.logd @ lay.er)
    dr = np.exp(mu_f.logd @ lay.ec)
    nrows, ncols = lay.n_rows, lay.n_cols
    perf = (slice(ncols - blocks[-1].cols, ncols), slice(nrows - blocks[-1].rows, nrows))
    tried: list[tuple[int, str, float]] = []
    cache: dict[int, tuple[str, ct.StateSpace, float] | None] = {}

    def check(order: int):
        if order in cache:
            return cache[order]
        res = None
        for method, Kr in _reduced_candidates(P, K, order, nmeas, ncon, perf):
            N = _lower_lft(P, Kr, nmeas, ncon)
            if np.linalg.eigvals(np.asarray(N.A)).real.max() >= 0:
                tried.append((order, method, np.inf))
                continue
            ratio_inf = mu_at_infinity(np.asarray(N.D), blocks) / env_inf
            if ratio_inf > 1.0:
                tried.append((order, method, float(ratio_inf)))
                continue
            H = frequency_response(N, omega)
            quick = np.linalg.norm(dl[:, :, None] * H / dr[:, None, :], 2, axis=(1, 2))
            up = quick.copy()
            idx = np.flatnonzero(quick > env)
            if idx.size:  # re-optimize D only where the reused scales are not enough
                up[idx] = mu_analysis(
                    H[idx], blocks, omega[idx], method="complex", lower=False,
                    logd0=mu_f.logd[idx],
                ).upper
            worst = float(max(np.max(up / env), ratio_inf))
            tried.append((order, method, worst))
            if worst <= 1.0 and (res is None or worst < res[2]):
                res = (method, Kr, worst)
        cache[order] = res
        return res

    n = int(K.nstates)
    lo, hi = max(min_order, 0) - 1, n  # lo fails (assumed), hi passes (full K)
    best = ("full", K, 0.0)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        r = check(mid)
        if r is None:
            lo = mid
        else:
            hi, best = mid, r
    method, Kr, _ = best
    N = _lower_lft(P, Kr, nmeas, ncon)
    omega_r, _ = certificate_grid(N, mu_full.omega)
    mu_r = mu_analysis(N, blocks, omega_r, method="complex", lower=False)
    inf_r = mu_at_infinity(np.asarray(N.D), blocks)
    up_r_on_f = (
        mu_analysis(N, blocks, omega, method="complex", lower=False, logd0=mu_f.logd).upper
    )
    info = {
        "order_full": n,
        "order": int(Kr.nstates),
        "method": method,
        "tried": tried,
        "grid_n": int(omega.size),
        "mu_full_peak_axis": float(peak_f),
        "mu_full_inf": float(inf_f),
        "mu_reduced_inf": float(inf_r),
        "max_ratio": float(
            max(np.max(up_r_on_f / mu_f.upper), inf_r / inf_f if inf_f > 0 else 1.0)
        ),
        "k_high_frequency_gain": float(np.linalg.norm(np.asarray(Kr.D), 2)),
    }
    return Kr, mu_r, info


# ---------------------------------------------------------------------------
# Entry point for `pals synth`
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class MuSynthesisReport:
    """What :func:`synthesize_mu` did (for the controller file)."""

    gamma: tuple[float, ...]
    """γ of each K-step (on the D-scaled plant)."""
    gamma_sweep: tuple[float, ...]
    """Independent σ̄ sweep peak of each scaled closed loop."""
    mu_peak: tuple[float, ...]
    """Peak complex μ upper bound of each K-step's closed loop."""
    mu_peak_rad_s: tuple[float, ...]
    mu_lower_peak: tuple[float, ...]
    d_orders: tuple[tuple[int, ...], ...]
    best_iteration: int
    order_full: int
    order_reduced: int
    reduction_method: str
    mu_full: float
    mu_reduced: float
    mu_mixed_reduced: float | None
    """Mixed real/complex (AB13MD) μ peak of the reduced loop, if computed
    (whole-axis certificate: grid, its ends, 1e4, 1e6 rad/s and ∞)."""
    reduction: dict
    """What the reduction checked: the whole-axis μ of the full and reduced
    loops (``mu_full_peak_axis``, ``mu_full_inf``, ``mu_reduced_inf``), the
    largest pointwise ratio ``max_ratio``, K's high-frequency gain ``σ̄(D_K)``."""
    certificate: dict
    """Whole-axis robust-performance μ certificate of the returned loop
    (:class:`~pals_mj.controllers.certificate.Certificate` as a dict)."""
    nominal_certificate: dict
    """Nominal closed-loop H∞ norm of the returned loop by AB13DD (state space)."""
    omega_lo: float
    omega_hi: float
    omega_n: int
    seconds_dk: float
    seconds_reduction: float
    blocks: tuple[str, ...]
    mu_mixed_peak: tuple[float | None, ...] = ()
    """Peak mixed μ of each K-step's loop (``mixed_weight`` only, else None)."""
    fit_bound: tuple[float | None, ...] = ()
    """Verified scaled norm of the previous loop with each K-step's D fits
    (minimax fits only, else None; None for the first step)."""

    def as_dict(self) -> dict[str, object]:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def synthesize_mu(
    lep: object | None = None,
    *,
    weights: object | None = None,
    omega: np.ndarray | None = None,
    max_iter: int = 5,
    max_d_order: int = 1,
    mu_rtol: float = 0.005,
    reduce: bool = True,
    reduce_tol: float = 0.02,
    mixed_certificate: bool = False,
    hinf_step: HinfStep | None = None,
    d_fit: str = "ls",
    d_sections: tuple[int, int] = (1, 1),
    patience: int = 0,
    mixed_weight: bool = False,
) -> tuple[ct.StateSpace, MuSynthesisReport]:
    """PALS-μ: D-K iteration on the paper's uncertain plant, then reduction.

    Parameters
    ----------
    lep : LinearEquivalentParams, optional
        Vehicle parameters (default :func:`pals_mj.linear_equivalent.linear_equivalent`).
    weights : Weights, optional
        Plant weights (default ``Weights()``).
    omega : numpy.ndarray, optional
        μ grid, default ``default_omega(160)`` (1e-4 … 1e3 rad/s).
    max_iter, max_d_order, mu_rtol :
        See :func:`dk_iteration`.
    reduce : bool
        Reduce the controller (:func:`reduce_controller`).
    reduce_tol : float
        Allowed relative rise of the peak μ by the reduction.
    mixed_certificate : bool
        Also compute the mixed real/complex μ (AB13MD) of the final loop.
    hinf_step : callable, optional
        H∞ step, default :func:`pals_mj.controllers.hinf.hinf_synthesis`.
    d_fit, d_sections, patience, mixed_weight :
        See :func:`dk_iteration` (``d_fit="minimax"``: the D fits minimize the
        peak of the fitted scaled bound, with second-order sections).

    Returns
    -------
    K : control.StateSpace
        Controller ``u = K y`` (11 measurements → 4 ``F_RC^(H)*``), reduced
        if ``reduce``; the car runs ``implemented_controller(K)``.
    report : MuSynthesisReport
    """
    from pals_mj.controllers.synthesis.certificate import hinf_certificate, mu_certificate
    from pals_mj.controllers.synthesis.hinf import single_threaded_blas
    from pals_mj.controllers.synthesis.plant import generalized_plant
    from pals_mj.vehicle.linear_equivalent import linear_equivalent

    lep = linear_equivalent() if lep is None else lep
    P, st = generalized_plant(lep, uncertain=True, weights=weights)
    blocks = blocks_from_structure(st)
    with single_threaded_blas():
        res = dk_iteration(
            P,
            blocks,
            st.nmeas,
            st.ncon,
            omega,
            hinf_step=hinf_step,
            max_iter=max_iter,
            max_d_order=max_d_order,
            mu_rtol=mu_rtol,
            d_fit=d_fit,
            d_sections=d_sections,
            patience=patience,
            mixed_weight=mixed_weight,
        )
        t1 = time.perf_counter()
        if reduce:
            Kr, _mu_r, info = reduce_controller(
                P, res.K, blocks, st.nmeas, st.ncon, res.mu, tol=reduce_tol
            )
        else:
            Kr = res.K
            info = {"order_full": int(res.K.nstates), "order": int(res.K.nstates), "method": "none"}
        t_red = time.perf_counter() - t1
        N = _lower_lft(P, Kr, st.nmeas, st.ncon)
        cert, _ = mu_certificate(N, blocks, res.omega, method="complex", lower=True)
        nd = st.n_delta
        nom = ct.ss(N.A, np.asarray(N.B)[:, nd:], np.asarray(N.C)[nd:],
                    np.asarray(N.D)[nd:, nd:])
        nom_cert = hinf_certificate(nom, res.omega)
        mixed = None
        if mixed_certificate:
            mixed = mu_certificate(N, blocks, res.omega, method="mixed", lower=False)[0].peak
    its = res.iterations
    rep = MuSynthesisReport(
        gamma=tuple(r.gamma for r in its),
        gamma_sweep=tuple(r.gamma_sweep for r in its),
        mu_peak=tuple(r.mu_peak for r in its),
        mu_peak_rad_s=tuple(r.mu_peak_rad_s for r in its),
        mu_lower_peak=tuple(r.mu_lower_peak for r in its),
        d_orders=tuple(r.d_orders for r in its),
        best_iteration=res.best_iteration,
        order_full=info["order_full"],
        order_reduced=info["order"],
        reduction_method=info["method"],
        mu_full=res.mu.peak,
        mu_reduced=cert.peak,
        mu_mixed_reduced=mixed,
        reduction={k: v for k, v in info.items() if k != "tried"},
        certificate=cert.as_dict(),
        nominal_certificate=nom_cert.as_dict(),
        omega_lo=float(res.omega[0]),
        omega_hi=float(res.omega[-1]),
        omega_n=int(res.omega.size),
        seconds_dk=res.seconds,
        seconds_reduction=t_red,
        blocks=tuple(f"{b.kind}:{b.rows}x{b.cols}" for b in blocks),
        mu_mixed_peak=tuple(_finite_or_none(r.mu_mixed_peak) for r in its),
        fit_bound=tuple(_finite_or_none(r.fit_bound) for r in its),
    )
    return Kr, rep
