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
from pals_mj.controllers.synthesis.plant import generalized_plant, implemented_controller
from pals_mj.controllers.synthesis.weights import Weights
from pals_mj.vehicle.linear_equivalent import LinearEquivalentParams, linear_equivalent

__all__ = ["synthesize_hinf_controller", "synthesize_mu_controller", "MEAS_UNITS"]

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
    cert = hinf_certificate(cl)
    report = {
        "method": "gamma bisection over SLICOT SB10FD, closed-loop norm verified by AB13DD "
        "and a frequency sweep from 1e-4 rad/s",
        "gamma": gamma,
        "certificate": cert.as_dict(),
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
    from pals_mj.controllers.synthesis.dk import synthesize_mu

    lep = linear_equivalent() if lep is None else lep
    wts = Weights() if weights is None else weights
    k, rep = synthesize_mu(lep, weights=wts)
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
