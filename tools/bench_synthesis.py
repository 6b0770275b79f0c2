"""Time the H-infinity synthesis on the paper's plant; write docs/bench_synthesis.md.

Usage: ``python tools/bench_synthesis.py [--repeat N] [--no-sb10ad]``

Figures: plant build, bracketed SB10FD bisection (ours), SLICOT SB10AD's own
gamma iteration (``control.hinfsyn``, single-threaded BLAS) for comparison,
and gamma against the numerical shifts (warp leak, eps_M, W_trk pole). The
D-K iteration of :mod:`pals_mj.controllers.synthesis.dk` has its own section to fill.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from pathlib import Path

import control as ct
import numpy as np

from pals_mj.controllers.synthesis.hinf import (
    hinf_norm,
    hinf_synthesis,
    lower_lft,
    single_threaded_blas,
)
from pals_mj.controllers.synthesis.plant import generalized_plant
from pals_mj.controllers.synthesis.weights import Weights
from pals_mj.vehicle.linear_equivalent import linear_equivalent

OUT = Path(__file__).resolve().parents[1] / "docs" / "bench_synthesis.md"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-sb10ad", action="store_true", help="skip control.hinfsyn")
    args = ap.parse_args()
    lep = linear_equivalent()
    t = time.perf_counter()
    p, st = generalized_plant(lep)
    t_plant = time.perf_counter() - t
    times, reps = [], []
    for _ in range(args.repeat):
        t = time.perf_counter()
        _k, _cl, gam, rep = hinf_synthesis(p, st.nmeas, st.ncon)
        times.append(time.perf_counter() - t)
        reps.append(rep)
    rep = reps[-1]
    lines = [
        "# Synthesis benchmarks (controllers)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"python {platform.python_version()}, control {ct.__version__}. "
        "Written by `tools/bench_synthesis.py`.",
        "",
        "## H-infinity on the paper's plant (nominal, 42 states, nw 21, nz 15, 11 y, 4 u)",
        "",
        "| step | time | result |",
        "| --- | --- | --- |",
        f"| build plant | {t_plant * 1e3:.1f} ms | {p.nstates} states |",
        f"| bisection over SB10FD (rtol {rep.rtol:g}), median of {args.repeat} | "
        f"{np.median(times):.3f} s (min {min(times):.3f}) | gamma = {gam:.5g}, "
        f"lower {rep.gamma_lower:.5g}, ||CL|| = {rep.closed_loop_norm:.5g} at "
        f"{rep.sweep_peak_rad_s:.3g} rad/s, {rep.n_solves} solves, "
        f"{rep.n_backoffs} back-offs |",
    ]
    if not args.no_sb10ad:
        with single_threaded_blas():
            t = time.perf_counter()
            try:
                k_ad, _cl, g_ad, _rc = ct.hinfsyn(p, st.nmeas, st.ncon)
                cl_ad = lower_lft(p, k_ad, st.nmeas, st.ncon)
                stable = np.linalg.eigvals(np.asarray(cl_ad.A)).real.max() < 0
                true = f"{hinf_norm(cl_ad):.5g}" if stable else "unstable"
                res = f"reported gamma = {g_ad:.5g}, its closed loop measured: ||CL|| = {true}"
            except Exception as e:  # noqa: BLE001 - report whatever SB10AD does
                res = f"failed: {type(e).__name__}: {str(e).splitlines()[0][:80]}"
            lines.append(f"| control.hinfsyn (SB10AD) | {time.perf_counter() - t:.2f} s | {res} |")
    lines += [
        "",
        "## gamma against the numerical shifts (one changed at a time from the defaults)",
        "",
        "| setting | gamma | peak at (rad/s) | binding channel |",
        "| --- | --- | --- | --- |",
    ]
    tp = 2 * math.pi
    cases = [("defaults", {})]
    cases += [(f"warp_leak = 2pi {f:g}", {"warp_leak": tp * f}) for f in (1e-4, 1e-3, 1e-1)]
    cases += [(f"m_eps = 2pi {f:g}", {"m_eps": tp * f}) for f in (1e-4, 1e-2)]
    cases += [(f"trk_pole_hz = {f:g}", {"trk_pole_hz": f}) for f in (1e-4, 1e-2)]
    cases += [("noise_force_N = 10", {"noise_force_N": 10.0})]
    cases += [(f"noise_defl_m = {v:g}", {"noise_defl_m": v}) for v in (1e-5, 1e-3)]
    cases += [(f"noise_acc = {v:g}", {"noise_acc": v}) for v in (1e-3, 1e-1)]
    for label, kw in cases:
        pp, s2 = generalized_plant(lep, weights=Weights(**kw))
        _k, cl, g, r = hinf_synthesis(pp, s2.nmeas, s2.ncon)
        g0 = np.abs(np.asarray(cl(1j * r.sweep_peak_rad_s)))
        i, j = np.unravel_index(np.argmax(g0), g0.shape)
        lines.append(
            f"| {label} | {g:.4g} | {r.sweep_peak_rad_s:.3g} | "
            f"{s2.cost_names[i]} <- {s2.dist_names[j]} |"
        )
    lines += [
        "",
        "## D-K iteration (mu helper)",
        "",
        "To be filled by the D-K benchmark of `pals_mj.controllers.synthesis.dk`.",
        "",
    ]
    OUT.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
