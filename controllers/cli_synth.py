"""``pals synth``: synthesize the robust controllers and write controller files.

``pals synth`` builds the generalized plant of the paper's fig1-9 from the
vehicle parameter set (:func:`pals_mj.linear_equivalent.linear_equivalent`),
runs the H-infinity synthesis (:func:`~pals_mj.controllers.hinf.hinf_synthesis`)
and writes ``hinf.json`` (the implemented controller ``M K``, with its report).
``--assets`` writes into the package's ``assets`` folder, which is how the
shipped default is made; the synthesis is deterministic, so rerunning it
regenerates the shipped file (a test checks this).

``--kind mu`` runs the D-K iteration (:func:`pals_mj.controllers.dk.synthesize_mu`)
on the uncertain plant, reduces the controller, and writes ``mu.json`` the same
way; ``--kind all`` writes both.

BLAS threads: :func:`~pals_mj.controllers.hinf.hinf_synthesis` runs SLICOT
with the loaded OpenBLAS libraries set to one thread at run time, so nothing
has to be exported before Python starts.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from pals_mj.linear_equivalent import LinearEquivalentParams, linear_equivalent

from .hinf import hinf_synthesis, sigma_max_sweep
from .io import ControllerFile, save_controller, software_versions
from .plant import generalized_plant, implemented_controller
from .weights import Weights

__all__ = [
    "add_arguments", "main", "synthesize_hinf_controller", "synthesize_mu_controller",
    "MEAS_UNITS",
]

MEAS_UNITS: tuple[str, ...] = ("N",) * 4 + ("m",) * 4 + ("m/s^2", "rad/s^2", "rad/s^2")


def synthesize_hinf_controller(
    lep: LinearEquivalentParams | None = None,
    weights: Weights | None = None,
    rtol: float = 1e-3,
) -> tuple[ControllerFile, dict]:
    """PALS-H-inf: synthesize ``K`` on the nominal plant and return ``M K`` as a file.

    Parameters
    ----------
    lep : LinearEquivalentParams, optional
        Default: ``linear_equivalent()`` of the default vehicle.
    weights : Weights, optional
        Default ``Weights()``.
    rtol : float, optional
        Bisection tolerance on gamma.

    Returns
    -------
    cf : ControllerFile
        ``name = "hinf"``, continuous, 11 inputs (``plant.MEAS_NAMES``), 4 force outputs.
    extra : dict
        ``{"K": K, "CL": CL, "P": P, "structure": st}`` for reports and tests.
    """
    lep = linear_equivalent() if lep is None else lep
    wts = Weights() if weights is None else weights
    p, st = generalized_plant(lep, uncertain=False, weights=wts)
    k, cl, gamma, rep = hinf_synthesis(p, st.nmeas, st.ncon, rtol=rtol)
    mk = implemented_controller(k, wts)
    report = {
        "method": "gamma bisection over SLICOT SB10FD, closed-loop norm verified by AB13DD "
        "and a frequency sweep from 1e-4 rad/s",
        "gamma": gamma,
        "hinf": rep.as_dict(),
        "order_K": int(k.nstates),
        "order_implemented": int(mk.nstates),
        "plant": {
            "nstates": int(p.nstates),
            "nw": st.nw,
            "nz": st.nz,
            "nmeas": st.nmeas,
            "ncon": st.ncon,
        },
        "weights": wts.as_dict(),
        "linear_equivalent": dataclasses.asdict(lep),
        "software": software_versions(),
    }
    cf = ControllerFile(
        name="hinf",
        sys=mk,
        input_units=list(MEAS_UNITS),
        output_units=["N"] * 4,
        report=report,
    )
    return cf, {"K": k, "CL": cl, "P": p, "structure": st}


def synthesize_mu_controller(
    lep: LinearEquivalentParams | None = None,
    weights: Weights | None = None,
) -> tuple[ControllerFile, dict]:
    """PALS-mu: D-K iteration on the uncertain plant, reduced; ``M K`` as a file.

    Returns
    -------
    cf : ControllerFile
        ``name = "mu"``, continuous, 11 inputs, 4 force outputs; the report holds
        gamma and mu per K-step, orders before/after reduction, the grid, weights.
    extra : dict
        ``{"K": K, "report": MuSynthesisReport}``.
    """
    from .dk import synthesize_mu

    lep = linear_equivalent() if lep is None else lep
    wts = Weights() if weights is None else weights
    k, rep = synthesize_mu(lep, weights=wts)
    mk = implemented_controller(k, wts)
    report = {
        "method": "D-K iteration: complex mu upper bound with D scales (Osborne + BFGS) on a "
        "log frequency grid, order-1 minimum-phase D fits, H-inf K-steps by gamma bisection "
        "over SB10FD with verified closed-loop norms; DC-matched balanced reduction certified "
        "by mu",
        "mu": rep.as_dict(),
        "mu_peak": rep.mu_reduced,
        "order_K": int(k.nstates),
        "order_implemented": int(mk.nstates),
        "weights": wts.as_dict(),
        "linear_equivalent": dataclasses.asdict(lep),
        "software": software_versions(),
    }
    cf = ControllerFile(
        name="mu", sys=mk, input_units=list(MEAS_UNITS), output_units=["N"] * 4, report=report
    )
    return cf, {"K": k, "report": rep}


def _assets_dir() -> Path:
    from importlib import resources

    return Path(str(resources.files("pals_mj.assets")))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pals synth``."""
    parser.add_argument(
        "--kind",
        choices=("hinf", "mu", "all"),
        default="hinf",
        help="which controller(s) to synthesize (default hinf)",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--out-dir",
        type=Path,
        default=Path("."),
        help="folder for <kind>.json (default: current folder)",
    )
    where.add_argument(
        "--assets", action="store_true", help="write into the package assets (the shipped defaults)"
    )
    parser.add_argument(
        "--rtol",
        type=float,
        default=1e-3,
        help="relative tolerance of the gamma bisection (default 1e-3)",
    )
    parser.add_argument(
        "--report",
        action="store_true",
        help="also plot the closed-loop singular values (<kind>_sigma.png) and the "
        "robust-performance mu of each synthesized closed loop on the uncertain plant "
        "(mu_report.png)",
    )


def _plot_sigma(cl, path: Path, gamma: float) -> None:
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


def mu_certificates(controllers: dict[str, object], omega: np.ndarray | None = None):
    """Robust-performance mu (upper and lower bound) of ``F_l(P_unc, K)`` per controller.

    ``controllers`` maps a label to a synthesized ``K`` (11 measurements -> 4 forces,
    without ``M``, which is inside the plant). Returns ``{label: MuResult}``.
    """
    from .dk import blocks_from_structure
    from .hinf import lower_lft, single_threaded_blas
    from .mu import default_omega, mu_analysis

    p, st = generalized_plant(linear_equivalent(), uncertain=True)
    blocks = blocks_from_structure(st)
    w = default_omega(160) if omega is None else omega
    out = {}
    with single_threaded_blas():
        for label, k in controllers.items():
            n = lower_lft(p, k, st.nmeas, st.ncon)
            out[label] = mu_analysis(n, blocks, w, method="complex")
    return out


def _plot_mu(results: dict, path: Path) -> None:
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


def main(args: argparse.Namespace) -> int:
    """Run ``pals synth``; returns the exit status."""
    out = _assets_dir() if args.assets else Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    synthesized: dict[str, object] = {}
    kinds = ("hinf", "mu") if args.kind == "all" else (args.kind,)
    if "hinf" in kinds:
        cf, extra = synthesize_hinf_controller(rtol=args.rtol)
        path = save_controller(out / "hinf.json", cf)
        rep = cf.report["hinf"]
        print(
            f"hinf: gamma = {cf.report['gamma']:.6g} (lower {rep['gamma_lower']:.6g}), "
            f"||CL|| = {rep['closed_loop_norm']:.6g}, order {cf.report['order_implemented']}, "
            f"{rep['n_solves']} SB10FD solves, {rep['seconds']:.2f} s -> {path}"
        )
        synthesized["PALS-Hinf"] = extra["K"]
        if args.report:
            _plot_sigma(extra["CL"], out / "hinf_sigma.png", cf.report["gamma"])
    if "mu" in kinds:
        print("mu: D-K iteration (about half a minute)...", flush=True)
        cf, extra = synthesize_mu_controller()
        path = save_controller(out / "mu.json", cf)
        rep = extra["report"]
        per_it = ", ".join(f"{m:.4g}" for m in rep.mu_peak)
        print(
            f"mu: peak mu per K-step [{per_it}], reduced order {rep.order_full} -> "
            f"{rep.order_reduced} (mu {rep.mu_reduced:.5g}), "
            f"{rep.seconds_dk + rep.seconds_reduction:.1f} s -> {path}"
        )
        synthesized["PALS-mu"] = extra["K"]
    if args.report:
        res = mu_certificates(synthesized)
        _plot_mu(res, out / "mu_report.png")
        for label, r in res.items():
            print(f"report: {label} robust-performance mu peak {r.peak:.5g} at "
                  f"{r.peak_omega:.4g} rad/s -> {out / 'mu_report.png'}")
    return 0

