"""From weights to controller files: PALS-H-inf and PALS-mu as :class:`ControllerFile` s.

The library behind ``pals synth``: build the generalized plant of the paper's
fig1-9 from the vehicle parameter set
(:func:`pals_mj.vehicle.linear_equivalent.linear_equivalent`), synthesize
(:func:`~pals_mj.controllers.synthesis.hinf.hinf_synthesis` on the nominal plant,
:func:`~pals_mj.controllers.synthesis.dk.synthesize_mu` on the uncertain one)
and return the implemented controller ``M K`` with its report, which holds a
whole-axis ``certificate`` (:mod:`~pals_mj.controllers.synthesis.certificate`:
the nominal norm by AB13DD for H-inf; for mu the robust-performance bound on a
grid covering every closed-loop pole, checked at 1e4, 1e6 rad/s and at
omega -> inf, plus the nominal norm by AB13DD). Deterministic,
so rerunning regenerates the shipped files (tests check this). Methods and
figures: docs/control.md, docs/mu_synthesis.md.
"""

from __future__ import annotations

import dataclasses

from pals_mj.controllers.io import ControllerFile, software_versions
from pals_mj.controllers.synthesis.certificate import hinf_certificate
from pals_mj.controllers.synthesis.hinf import hinf_synthesis
from pals_mj.controllers.synthesis.plant import (
    MEAS_UNITS_BY_NAME,
    generalized_plant,
    implemented_controller,
    residualize_fast_modes,
)
from pals_mj.controllers.synthesis.weights import Weights, resolve_weights
from pals_mj.vehicle.linear_equivalent import LinearEquivalentParams, linear_equivalent

__all__ = ["synthesize_hinf_controller", "synthesize_mu_controller", "MEAS_UNITS"]

MEAS_UNITS: tuple[str, ...] = ("N",) * 4 + ("m",) * 4 + ("m/s^2", "rad/s^2", "rad/s^2")
FAST_MODE_RAD_S = 5000.0
"""Controller modes faster than this (rad/s; the control rate is 1 kHz = 6283 rad/s)
are residualized (``plant.residualize_fast_modes``) before the file is written:
the shaped default set's Riccati controllers have a few at 2.8e4-5.7e4 rad/s.
The paper set's controllers have none (nothing changes)."""


def _units(sys) -> list[str]:
    return [MEAS_UNITS_BY_NAME[n] for n in sys.input_labels]


def _residualize(k, p, st):
    """K with its fast modes residualized, and the nominal closed-loop norm it gives."""
    import numpy as np

    from pals_mj.controllers.synthesis.hinf import hinf_norm, lower_lft

    kr = residualize_fast_modes(k, FAST_MODE_RAD_S)
    if kr.nstates == k.nstates:
        return k, None
    cl = lower_lft(p, kr, st.nmeas, st.ncon)
    stable = bool(np.linalg.eigvals(np.asarray(cl.A)).real.max() < 0)
    return kr, {
        "omega_max_rad_s": FAST_MODE_RAD_S,
        "modes_removed": int(k.nstates - kr.nstates),
        "closed_loop_stable": stable,
        "closed_loop_norm": float(hinf_norm(cl)) if stable else float("inf"),
    }


def synthesize_hinf_controller(
    lep: LinearEquivalentParams | None = None,
    weights: Weights | str | None = None,
    rtol: float = 1e-3,
) -> tuple[ControllerFile, dict]:
    """PALS-H-inf: synthesize ``K`` on the nominal plant and return ``M K`` as a file.

    Parameters
    ----------
    lep : LinearEquivalentParams, optional
        Default: ``linear_equivalent()`` of the default vehicle.
    weights : Weights or str, optional
        A set, a set name or a weight file; default the ``default`` set.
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
    wts = resolve_weights(weights)
    p, st = generalized_plant(lep, uncertain=False, weights=wts)
    k, cl, gamma, rep = hinf_synthesis(p, st.nmeas, st.ncon, rtol=rtol)
    k, resid = _residualize(k, p, st)
    if resid is not None:
        from pals_mj.controllers.synthesis.hinf import lower_lft

        cl = lower_lft(p, k, st.nmeas, st.ncon)
    mk = implemented_controller(k, wts)
    cert = hinf_certificate(cl)
    report = {
        "method": "gamma bisection over SLICOT SB10FD, closed-loop norm verified by AB13DD "
        "and a frequency sweep from 1e-4 rad/s",
        "gamma": gamma,
        "certificate": cert.as_dict(),
        "hinf": rep.as_dict(),
        "order_K": int(k.nstates),
        "order_implemented": int(mk.nstates),
        "fast_modes_residualized": resid,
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
        input_units=_units(mk),
        output_units=["N"] * 4,
        report=report,
    )
    return cf, {"K": k, "CL": cl, "P": p, "structure": st}


def synthesize_mu_controller(
    lep: LinearEquivalentParams | None = None,
    weights: Weights | str | None = None,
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
    from pals_mj.controllers.synthesis.dk import synthesize_mu

    lep = linear_equivalent() if lep is None else lep
    wts = resolve_weights(weights)
    k, rep = synthesize_mu(lep, weights=wts)
    p_nom, st_nom = generalized_plant(lep, uncertain=False, weights=wts)
    k, resid = _residualize(k, p_nom, st_nom)
    mk = implemented_controller(k, wts)
    report = {
        "method": "D-K iteration: complex mu upper bound with D scales (Osborne + BFGS) on a "
        "log frequency grid, order-1 minimum-phase D fits, H-inf K-steps by gamma bisection "
        "over SB10FD with verified closed-loop norms; closed-loop balanced truncation, "
        "certified by mu over the whole axis (grid extended to 1e6 rad/s with the closed-loop "
        "pole frequencies, and omega -> inf)",
        "mu": rep.as_dict(),
        "mu_peak": rep.mu_reduced,
        "certificate": rep.certificate,
        "nominal_certificate": rep.nominal_certificate,
        "fast_modes_residualized": resid,
        "order_K": int(k.nstates),
        "order_implemented": int(mk.nstates),
        "weights": wts.as_dict(),
        "linear_equivalent": dataclasses.asdict(lep),
        "software": software_versions(),
    }
    cf = ControllerFile(
        name="mu", sys=mk, input_units=_units(mk), output_units=["N"] * 4, report=report
    )
    return cf, {"K": k, "report": rep}
