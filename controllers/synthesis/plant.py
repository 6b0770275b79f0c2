"""The weighted generalized plant of the paper's interconnection (LaTeX label fig1-9).

::

                       w_ref(4)   w_rd(4)  w_tqp w_tqr          n_e(4) n_ls(4) n_acc(3)
                          |          |       |     |               |      |       |
                        W_ref      W_rd   W_tqp W_tqr             N_F    N_d     N_a
                          |F_L*      |zrd    |T_p  |T_r            |      |       |
                          |          v       v     v               |      |       |
        u(4) ---+--> M ---+-F_RC--> [ linear equivalent full car ] |      |       |
       F_RC^(H)*|        (-)        [  G(s)  (Delta: dM, dcf, dcr) ]      |       |
                |         |          |dl_t    |dl_s   |zdd_s thdd phdd    |       |
                |   e = F_L* - F_RC  |        |       |                   |       |
              W_act     W_trk      W_td       |   W_cmv W_cmp W_cmr       |       |
                |         |          |        |       |                   |       |
                v         v          v        |       v                   |       |
              z_act(4) z_trk(4)   z_td(4)     |   z_cmv z_cmp z_cmr       |       |
                                              |                           |       |
               y = [ e + N_F n_e (4),   dl_s + N_d n_ls (4),   [zdd_s, thdd, phdd] + N_a n_acc (3) ]

* ``u`` (4) is the paper's ``F_RC^(H)*``; the actuation force applied to the
  car is ``F_RC = M u`` with ``M = (s/(2pi 20)+1)/(s+eps_M)``. The block M is
  part of the implemented controller: the controller that runs in the car is
  ``M K`` (see :func:`implemented_controller`).
* The force channel of the measurements is the *tracking error*
  ``e = F_RC^(L)* - F_RC`` (the paper's measurement "F_RC", with the reference
  it must follow subtracted): with ``F_RC^(L)* = 0`` (PALS-H-inf alone) it is
  ``-F_RC``; in the blended schemes (fig1-11) the PID's low-frequency force
  reference enters here, and the integral action of M drives ``e`` to zero at
  low frequency while ``K`` adds the high-frequency part.
* Measurement noise ``n`` (unit inputs, weights ``N_F``, ``N_d``, ``N_a`` from
  :class:`~pals_mj.controllers.weights.Weights`) makes ``D21`` full row rank,
  as the Riccati solution requires (``dl_s`` has no feedthrough from any
  disturbance).

Channel order of the returned plant (``uncertain=True`` prepends the Delta
channels, ``w_Delta`` in and ``z_Delta`` out, in
:data:`~pals_mj.controllers.linear_model.DELTA_NAMES` order)::

    inputs : [w_Delta (7)], w_ref (4), w_rd (4), w_tqp, w_tqr, n_e (4), n_ls (4), n_acc (3), u (4)
    outputs: [z_Delta (7)], z_act (4), z_trk (4), z_td (4), z_cmv, z_cmp, z_cmr, y (11)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from pals_mj.controllers.io import CON_NAMES, MEAS_NAMES
from pals_mj.controllers.synthesis.linear_model import (
    CORNERS,
    DELTA_NAMES,
    UncertainBlock,
    full_car,
    full_car_lft,
)
from pals_mj.controllers.synthesis.weights import (
    Weights,
    m_block,
    w_act,
    w_cmp,
    w_cmr,
    w_cmv,
    w_td,
    w_trk,
)
from pals_mj.vehicle.linear_equivalent import LinearEquivalentParams

__all__ = [
    "PlantStructure",
    "generalized_plant",
    "implemented_controller",
    "DIST_NAMES",
    "COST_NAMES",
    "MEAS_NAMES",
    "CON_NAMES",
]

DIST_NAMES: tuple[str, ...] = (
    tuple(f"w_ref_{c}" for c in CORNERS)
    + tuple(f"w_rd_{c}" for c in CORNERS)
    + ("w_tqp", "w_tqr")
    + tuple(f"n_e_{c}" for c in CORNERS)
    + tuple(f"n_ls_{c}" for c in CORNERS)
    + ("n_zdd_s", "n_thdd", "n_phdd")
)
COST_NAMES: tuple[str, ...] = (
    tuple(f"z_act_{c}" for c in CORNERS)
    + tuple(f"z_trk_{c}" for c in CORNERS)
    + tuple(f"z_td_{c}" for c in CORNERS)
    + ("z_cmv", "z_cmp", "z_cmr")
)


@dataclass(frozen=True)
class PlantStructure:
    """The partition of a generalized plant, as data.

    Attributes
    ----------
    blocks : tuple of UncertainBlock
        Real parametric blocks in Delta order (empty for the nominal plant).
        ``Delta = diag(dM_s I_3, dc_eqf I_2, dc_eqr I_2)``.
    n_delta : int
        Number of Delta channels (first inputs and first outputs of ``P``).
    nw : int
        Exogenous inputs (disturbances and noise), after the Delta channels.
    nz : int
        Cost outputs, after the Delta channels.
    nmeas : int
        Measurements (last outputs).
    ncon : int
        Controls (last inputs).
    weights : Weights
        The weight set the plant was built with.
    dist_names, cost_names, meas_names, con_names : tuple of str
        Signal names of each partition.
    """

    blocks: tuple[UncertainBlock, ...]
    n_delta: int
    nw: int
    nz: int
    nmeas: int
    ncon: int
    weights: Weights
    dist_names: tuple[str, ...] = field(default=DIST_NAMES)
    cost_names: tuple[str, ...] = field(default=COST_NAMES)
    meas_names: tuple[str, ...] = field(default=MEAS_NAMES)
    con_names: tuple[str, ...] = field(default=CON_NAMES)

    @property
    def performance_block(self) -> tuple[str, int, int]:
        """The fictitious performance block ``("complex", rows, cols)``: ``w = Delta_p z``,
        so it is ``nw x nz``."""
        return ("complex", self.nw, self.nz)

    def mussv_blk(self) -> np.ndarray:
        """Block structure in MATLAB ``mussv`` convention (rows ``[-k, 0]`` for a real
        scalar repeated ``k`` times, ``[m, n]`` for a full complex ``m x n`` block),
        uncertainty blocks then the performance block."""
        rows = [[-b.size, 0] if b.repeated else [b.size, b.size] for b in self.blocks]
        rows.append([self.nw, self.nz])
        return np.array(rows, dtype=int)


def _siso_diag(sys: ct.StateSpace, n: int, inputs: list[str], outputs: list[str], name: str):
    return ct.ss(ct.append(*([sys] * n)), inputs=inputs, outputs=outputs, name=name)


def generalized_plant(
    lep: LinearEquivalentParams,
    uncertain: bool = False,
    weights: Weights | None = None,
) -> tuple[ct.StateSpace, PlantStructure]:
    """Build the weighted generalized plant ``P`` of fig1-9.

    Parameters
    ----------
    lep : LinearEquivalentParams
        Nominal vehicle parameters.
    uncertain : bool, optional
        If True, the Delta channels of the LFT are pulled out as the first
        ``n_delta = 7`` inputs and outputs (for mu analysis and D-K iteration).
    weights : Weights, optional
        Weights and shifts; defaults to ``Weights()``.

    Returns
    -------
    P : control.StateSpace
        42 states; inputs ``[w_Delta], w (21), u (4)``; outputs ``[z_Delta], z (15), y (11)``,
        all named (see the module docstring).
    structure : PlantStructure
        The partition (``nmeas = 11``, ``ncon = 4``) and the block structure.

    Examples
    --------
    >>> P, st = generalized_plant(lep)                       # doctest: +SKIP
    >>> K, CL, gam, rep = hinf_synthesis(P, st.nmeas, st.ncon)  # doctest: +SKIP
    """
    if not isinstance(lep, LinearEquivalentParams):
        raise TypeError(f"lep must be a LinearEquivalentParams, got {type(lep).__name__}")
    wts = Weights() if weights is None else weights
    if not isinstance(wts, Weights):
        raise TypeError(f"weights must be a Weights, got {type(wts).__name__}")

    cn = list(CORNERS)
    if uncertain:
        car, blocks = full_car_lft(lep, warp_leak=wts.warp_leak)
    else:
        car, blocks = full_car(lep, warp_leak=wts.warp_leak), ()
    dnames = [f"w_{n}" for n in DELTA_NAMES] if uncertain else []
    znames = [f"z_{n}" for n in DELTA_NAMES] if uncertain else []

    sub = [
        car,
        _siso_diag(m_block(wts.m_eps), 4, [f"u_{c}" for c in cn], [f"F_RC_{c}" for c in cn], "M"),
        _siso_diag(w_act(), 4, [f"u_{c}" for c in cn], [f"z_act_{c}" for c in cn], "W_act"),
        _siso_diag(
            w_trk(wts.trk_pole_hz), 4, [f"e_{c}" for c in cn], [f"z_trk_{c}" for c in cn], "W_trk"
        ),
        _siso_diag(w_td(), 4, [f"dl_t_{c}" for c in cn], [f"z_td_{c}" for c in cn], "W_td"),
        ct.ss(w_cmv(), inputs=["zdd_s"], outputs=["z_cmv"], name="W_cmv"),
        ct.ss(w_cmp(), inputs=["thdd"], outputs=["z_cmp"], name="W_cmp"),
        ct.ss(w_cmr(), inputs=["phdd"], outputs=["z_cmr"], name="W_cmr"),
    ]
    # Static maps: input scalings, tracking error, measurement sums.
    n_static_in = 4 + 4 + 2 + 11
    ins = (
        list(DIST_NAMES)
        + [f"F_RC_{c}" for c in cn]
        + [f"dl_s_{c}" for c in cn]
        + ["zdd_s", "thdd", "phdd"]
    )
    outs = (
        [f"F_L_{c}" for c in cn]
        + [f"zrd_{c}" for c in cn]
        + ["T_p", "T_r"]
        + [f"e_{c}" for c in cn]
        + list(MEAS_NAMES)
    )
    dmat = np.zeros((len(outs), len(ins)))
    ii = {n: k for k, n in enumerate(ins)}
    oo = {n: k for k, n in enumerate(outs)}
    for c in cn:
        dmat[oo[f"F_L_{c}"], ii[f"w_ref_{c}"]] = wts.w_ref
        dmat[oo[f"zrd_{c}"], ii[f"w_rd_{c}"]] = wts.w_rd
        dmat[oo[f"e_{c}"], ii[f"w_ref_{c}"]] = wts.w_ref
        dmat[oo[f"e_{c}"], ii[f"F_RC_{c}"]] = -1.0
        dmat[oo[f"e_F_{c}"], ii[f"w_ref_{c}"]] = wts.w_ref
        dmat[oo[f"e_F_{c}"], ii[f"F_RC_{c}"]] = -1.0
        dmat[oo[f"e_F_{c}"], ii[f"n_e_{c}"]] = wts.noise_force_N
        dmat[oo[f"y_dl_s_{c}"], ii[f"dl_s_{c}"]] = 1.0
        dmat[oo[f"y_dl_s_{c}"], ii[f"n_ls_{c}"]] = wts.noise_defl_m
    dmat[oo["T_p"], ii["w_tqp"]] = wts.w_tqp
    dmat[oo["T_r"], ii["w_tqr"]] = wts.w_tqr
    for a in ("zdd_s", "thdd", "phdd"):
        dmat[oo[f"y_{a}"], ii[a]] = 1.0
        dmat[oo[f"y_{a}"], ii[f"n_{a}"]] = wts.noise_acc
    assert n_static_in == len(DIST_NAMES)
    sub.append(
        ct.ss(
            np.zeros((0, 0)),
            np.zeros((0, len(ins))),
            np.zeros((len(outs), 0)),
            dmat,
            inputs=ins,
            outputs=outs,
            name="static",
        )
    )
    # Rename the car's road/torque inputs to the scaled signals (already equal names).
    inplist = dnames + list(DIST_NAMES) + list(CON_NAMES)
    outlist = znames + list(COST_NAMES) + list(MEAS_NAMES)
    p = ct.interconnect(
        sub,
        inplist=inplist,
        outlist=outlist,
        inputs=inplist,
        outputs=outlist,
        name="P_unc" if uncertain else "P",
        check_unused=False,
    )
    p = ct.ss(
        p.A,
        p.B,
        p.C,
        p.D,
        inputs=inplist,
        outputs=outlist,
        states=list(p.state_labels),
        name=p.name,
    )
    st = PlantStructure(
        blocks=tuple(blocks),
        n_delta=len(dnames),
        nw=len(DIST_NAMES),
        nz=len(COST_NAMES),
        nmeas=len(MEAS_NAMES),
        ncon=len(CON_NAMES),
        weights=wts,
    )
    return p, st


def implemented_controller(k: ct.StateSpace, weights: Weights | None = None) -> ct.StateSpace:
    """The controller that runs in the car: ``M K`` (11 measurements -> 4 forces, N).

    Parameters
    ----------
    k : control.StateSpace
        The synthesized controller, ``nmeas = 11`` inputs, ``ncon = 4`` outputs.
    weights : Weights, optional
        Must be the weights the plant was built with (for ``eps_M``).
    """
    wts = Weights() if weights is None else weights
    if k.ninputs != len(MEAS_NAMES) or k.noutputs != len(CON_NAMES):
        raise ValueError(
            f"k must have {len(MEAS_NAMES)} inputs and {len(CON_NAMES)} outputs, "
            f"got {k.ninputs} and {k.noutputs}"
        )
    m4 = ct.append(*([m_block(wts.m_eps)] * 4))
    mk = ct.series(ct.ss(k.A, k.B, k.C, k.D), m4)
    return ct.ss(
        mk.A,
        mk.B,
        mk.C,
        mk.D,
        inputs=list(MEAS_NAMES),
        outputs=[f"F_RC_dem_{c}" for c in CORNERS],
        name="MK",
    )
