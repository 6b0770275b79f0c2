"""The balanced-realization H∞ K-step (controllers/synthesis/hinf_robust.py).

Textbook plants: the fallback step gives SB10FD's γ (to 1e-3), the balanced
coordinates alone within 1 %, no worse than the loop of SLICOT SB10AD through
``control.hinfsyn``; each controller stabilizes the *original* plant and its
measured norm is ≤ γ. The D-K plant of the `balanced` set
(``tests/data/dk_balanced_scaled_plant.npz``: the first scaled K-step's plant of
``pals synth --kind mu``, 187 states, and the warm-start controller) on which
SB10FD finds no γ up to 1e12: the balanced K-step returns a controller whose
closed-loop norm, measured on the original realization, is below the warm start's
1.32 (docs/mu_synthesis.md, issue 22).
"""

from __future__ import annotations

from pathlib import Path

import control as ct
import numpy as np
import pytest

from pals_mj.controllers.synthesis.hinf import (
    HinfInfeasibleError,
    hinf_norm,
    hinf_synthesis,
    lower_lft,
)
from pals_mj.controllers.synthesis.hinf_robust import (
    balanced_hinf_step,
    balanced_plant,
    hinf_synthesis_balanced,
    sigma_max_lu,
)

DATA = Path(__file__).parent / "data" / "dk_balanced_scaled_plant.npz"


def _mixed_sensitivity() -> ct.StateSpace:
    """Skogestad & Postlethwaite Example 2.11: γ_opt = 1.37."""
    s = ct.tf("s")
    g = 200 / (10 * s + 1) / (0.05 * s + 1) ** 2
    return ct.augw(g, (s / 1.5 + 10) / (s + 1e-3), ct.tf(1, 1))


def _with_dead_states(p: ct.StateSpace, nw: int) -> ct.StateSpace:
    """``p`` with 3 stable states appended: an uncontrollable one, an unobservable
    one, and one driven by the first disturbance but seen by nothing."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in (p.A, p.B, p.C, p.D))
    n = a.shape[0]
    a2 = np.zeros((n + 3, n + 3))
    a2[:n, :n] = a
    a2[n:, n:] = np.diag([-0.5, -2.0, -7.0])
    a2[n, :n] = 0.3 * c[0]  # uncontrollable state fed by the plant...
    b2 = np.vstack([b, np.zeros((3, b.shape[1]))])
    b2[n + 1, -1] = 1.0  # ...an unobservable one driven by u...
    b2[n + 2, 0] = 1.0  # ...and one driven by w that feeds nothing
    c2 = np.hstack([c, np.zeros((c.shape[0], 3))])
    c2[0, n] = 0.0
    return ct.ss(a2, b2, c2, d)


def test_balanced_plant_is_minimal_and_keeps_the_transfer_function():
    p = _with_dead_states(_mixed_sensitivity(), 1)
    bal = balanced_plant(p, 1, 1)
    assert bal.order_in == p.nstates
    assert bal.order == p.nstates - 3  # the three dead states go
    om = np.logspace(-4, 4, 60)
    g0 = np.array([ct.evalfr(p, 1j * w) for w in om])
    g1 = np.array([ct.evalfr(bal.P, 1j * w) for w in om])
    assert np.max(np.abs(g1 - g0)) <= 1e-8 * np.max(np.abs(g0))
    assert bal.error_bound < 1e-6


@pytest.mark.parametrize("dead", [False, True])
def test_textbook_plant_gamma_beside_sb10fd_and_sb10ad(dead):
    p = _mixed_sensitivity()
    if dead:
        p = _with_dead_states(p, 1)
    _k0, _cl0, g0, _ = hinf_synthesis(p, 1, 1, rtol=1e-4)
    # the fallback step: SB10FD on the plant as given when that succeeds (γ to 1e-3)
    k, g = balanced_hinf_step(p, 1, 1)
    assert abs(g / g0 - 1.0) <= 1e-3
    # the balanced coordinates alone: within 1 % here (measured 1.3760 against 1.3660)
    kb, _cl, gb, _rep, _bal = hinf_synthesis_balanced(p, 1, 1, rtol=1e-4)
    assert g0 * (1 - 1e-3) <= gb <= g0 * 1.01
    # SB10AD's own γ is optimistic (1.366 here); its loop's measured norm is the figure
    _k, cl_ad, _g_ad, _rcond = ct.hinfsyn(p, 1, 1)
    assert g <= hinf_norm(cl_ad) * (1 + 1e-3)
    assert g == pytest.approx(1.37, abs=0.01)
    for kk, gg in ((k, g), (kb, gb)):
        cl = lower_lft(p, kk, 1, 1)  # on the original realization
        assert np.linalg.eigvals(np.asarray(cl.A)).real.max() < 0
        assert hinf_norm(cl) <= gg * (1 + 1e-6)


def test_mimo_plant_matches_sb10fd():
    """A random, well-conditioned 2-control, 2-measurement plant."""
    rng = np.random.default_rng(3)
    n, nw, nu, nz, ny = 6, 3, 2, 3, 2
    a = rng.standard_normal((n, n))
    a -= (np.abs(np.linalg.eigvals(a).real).max() + 0.5) * np.eye(n)
    b = rng.standard_normal((n, nw + nu))
    c = rng.standard_normal((nz + ny, n))
    d = np.zeros((nz + ny, nw + nu))
    d[nz - nu :nz, nw:] = np.eye(nu)  # D12 = [0; I]
    d[nz:, nw - ny :nw] = np.eye(ny)  # D21 = [0 I]
    p = ct.ss(a, b, c, d)
    _k0, _cl0, g0, _ = hinf_synthesis(p, ny, nu, rtol=1e-4)
    k, g = balanced_hinf_step(p, ny, nu, fallback=False)
    assert abs(g / g0 - 1.0) <= 1.5e-3  # the step bisects to rtol 1e-3
    cl = lower_lft(p, k, ny, nu)
    assert np.linalg.eigvals(np.asarray(cl.A)).real.max() < 0
    assert hinf_norm(cl) <= g * (1 + 1e-6)


def test_kstep_on_the_failing_dk_plant():
    z = np.load(DATA)
    p = ct.ss(z["A"], z["B"], z["C"], z["D"])
    nm, nc = int(z["nmeas"]), int(z["ncon"])
    k_warm = ct.ss(z["KA"], z["KB"], z["KC"], z["KD"])
    om = np.logspace(-4, 4, 81)
    warm = float(sigma_max_lu(lower_lft(p, k_warm, nm, nc), om).max())
    assert 1.25 < warm < 1.40  # the plant is feasible at γ ≈ 1.32 ...
    with pytest.raises(HinfInfeasibleError):  # ... but SB10FD finds no γ ≤ 1e12 on it
        hinf_synthesis(p, nm, nc, gamma_max=1e12)
    k, _cl, gamma, _rep, bal = hinf_synthesis_balanced(p, nm, nc)
    assert bal.order < p.nstates  # 187 -> 162
    assert gamma < 1.2
    cl = lower_lft(p, k, nm, nc)  # on the original realization
    assert np.linalg.eigvals(np.asarray(cl.A)).real.max() < 0
    measured = float(sigma_max_lu(cl, om).max())
    assert measured <= gamma * (1 + 1e-3)
    assert measured < warm


def test_scale_plant_minimal_keeps_the_transfer_function():
    from pals_mj.controllers.synthesis.dk import scale_plant
    from pals_mj.controllers.synthesis.dscale_fit import fit_dscale
    from pals_mj.controllers.synthesis.mu import Block, default_omega, frequency_response

    rng = np.random.default_rng(0)
    a = rng.standard_normal((5, 5))
    a -= (np.abs(np.linalg.eigvals(a).real).max() + 0.3) * np.eye(5)
    P = ct.ss(a, rng.standard_normal((5, 5)), rng.standard_normal((5, 5)),
              0.1 * rng.standard_normal((5, 5)))
    blocks = [Block.complex(), Block.complex(), Block.full(2, 2)]
    om = default_omega(30, 1e-2, 1e2)
    f = fit_dscale(om, 2.0 * np.abs((1j * om + 0.5) / (1j * om + 5.0)), 1)
    Pd = scale_plant(P, blocks, [f, None, None], 1, 1, minimal=True)
    H, Hd = frequency_response(P, om), frequency_response(Pd, om)
    w = f.response(om)
    expect = H.copy()
    expect[:, 0, :] *= w[:, None]
    expect[:, :, 0] /= w[:, None]
    np.testing.assert_allclose(Hd, expect, rtol=1e-8, atol=1e-10)
    Pb = scale_plant(P, blocks, [f, None, None], 1, 1, balance=True, minimal=True)
    np.testing.assert_allclose(frequency_response(Pb, om), expect, rtol=1e-8, atol=1e-10)
