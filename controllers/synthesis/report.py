"""Synthesis reports: closed-loop singular values and robust-performance mu, as plots.

Called by ``pals synth --report``; each function is usable from Python.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pals_mj.controllers.synthesis.hinf import sigma_max_sweep
from pals_mj.controllers.synthesis.plant import generalized_plant
from pals_mj.vehicle.linear_equivalent import linear_equivalent

__all__ = ["plot_sigma", "mu_certificates", "plot_mu"]


def plot_sigma(cl, path: Path, gamma: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.logspace(-4, 4, 600)
    sv = sigma_max_sweep(cl, w)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogx(w / (2 * np.pi), sv, label=r"$\bar\sigma(F_l(P,K))$")
    ax.axhline(gamma, color="k", ls="--", label=f"gamma = {gamma:.4g}")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("largest singular value")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def mu_certificates(controllers: dict[str, object], omega: np.ndarray | None = None,
                    weights=None):
    """Robust-performance mu (upper and lower bound) of ``F_l(P_unc, K)`` per controller.

    ``controllers`` maps a label to a synthesized ``K`` (11 measurements -> 4 forces,
    without ``M``, which is inside the plant). Returns ``{label: MuResult}``, each on
    its loop's certificate grid (``omega`` extended to 1e6 rad/s with every
    closed-loop pole frequency added, ``certificate.certificate_grid``).
    """
    from pals_mj.controllers.synthesis.certificate import certificate_grid
    from pals_mj.controllers.synthesis.dk import blocks_from_structure
    from pals_mj.controllers.synthesis.hinf import lower_lft, single_threaded_blas
    from pals_mj.controllers.synthesis.mu import default_omega, mu_analysis

    p, st = generalized_plant(linear_equivalent(), uncertain=True, weights=weights)
    blocks = blocks_from_structure(st)
    w = default_omega(160) if omega is None else omega
    out = {}
    with single_threaded_blas():
        for label, k in controllers.items():
            n = lower_lft(p, k, st.nmeas, st.ncon)
            out[label] = mu_analysis(n, blocks, certificate_grid(n, w)[0], method="complex")
    return out


def plot_mu(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for label, r in results.items():
        f = r.omega / (2 * np.pi)
        (line,) = ax.loglog(f, r.upper, label=f"{label}: upper bound, peak {r.peak:.4g}")
        ax.loglog(f, r.lower, ls=":", color=line.get_color(), label=f"{label}: lower bound")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="mu = 1")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("robust-performance mu")
    ax.set_title("mu of F_l(P_unc, K): dM_s, dc_eqf, dc_eqr (real) + performance")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
