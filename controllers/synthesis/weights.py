"""Weight sets of the generalized plant, as data: the paper's (eqs. 17-23) and ours.

A weight set (:class:`Weights`) holds the input scalings, the SISO cost
weights (each a :class:`WeightTF`: a gain times first/second-order factors in
Hz), the numerical shifts the Riccati solver needs, the measurement noises and
two plant options (which measurements the controller gets, and whether the
actuator torque lag is part of the plant). It is frozen, validated on
construction (messages name the field), written into every controller file's
report, and can be loaded by name (:data:`WEIGHT_SET_NAMES`) or from a JSON
or TOML file (:func:`load_weights`). ``docs/weights.md`` lists every field of
every set and why it differs from the paper.

``Weights()`` -- the dataclass defaults -- is the paper's set as printed
(``weight_set("paper")``): it keeps ``generalized_plant(lep)`` and the recorded
gamma = 57.82 where they were. ``pals synth`` uses :data:`DEFAULT_WEIGHT_SET`.

The paper's weights (``s`` in rad/s)::

    W_act = (1/700) (s^2/(2pi 10)^2 + 2 s/(2pi 10) + 1) / (s^2/(2pi 100)^2 + 2 s/(2pi 100) + 1)
    W_trk = 10 / (s/(2pi 0.001) + 1)
    W_td  = (10 s/(2pi 0.001) + 10) / (s^2/((2pi)^2 3) + 8 s/(2pi 4) + 1)
    W_cmv = 50 (s/(2pi 160) + 1) / (s/(2pi 20) + 1)
    W_cmp = W_cmr = 25 / (s/(2pi) + 1)
    M     = (s/(2pi 20) + 1) / (s + eps_M)

Slips resolved: ``W_td``'s denominator lacks an ``s`` on its middle term in the
paper (it would be improper); restored, ``(2pi)^2 3`` kept as printed, so the
denominator is the second-order factor ``f = sqrt(3) Hz, zeta = sqrt(3)``
(poles 0.56 and 5.4 Hz, the text's "1-5 Hz band pass"). ``M``'s free
integrator is shifted to ``1/(s + eps_M)``.

A :class:`WeightTF` is ``gain * prod(zeros) / prod(poles) * prod(highpass)``
with factors ``(f,) -> s/(2 pi f) + 1``, ``(f, zeta) -> s^2/(2 pi f)^2 +
2 zeta s/(2 pi f) + 1`` and ``highpass_hz = f -> s/(s + 2 pi f)``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

__all__ = [
    "W_REF",
    "W_RD",
    "W_TQP",
    "W_TQR",
    "WeightTF",
    "Weights",
    "WeightsError",
    "MEASUREMENT_SETS",
    "WEIGHT_SET_NAMES",
    "DEFAULT_WEIGHT_SET",
    "weight_set",
    "load_weights",
    "resolve_weights",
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

MEASUREMENT_SETS: dict[str, tuple[str, ...]] = {
    "paper": ("e_F", "dl_s", "acc"),
    "no_dl_s": ("e_F", "acc"),
}
"""Measurement sets by name (groups of :data:`plant.MEAS_NAMES`): ``paper`` is the
paper's ``[F_RC, dl_s, zdd_s, thdd, phdd]`` (11); ``no_dl_s`` drops the four
suspension deflections (7), so a static payload offset is not fed back."""


class WeightsError(ValueError):
    """A weight set is malformed; the message names the offending field."""


def _num(v: Any, name: str, *, positive: bool = True, allow_zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise WeightsError(f"{name} = {v!r} must be a finite number")
    if positive and not (v > 0 or (allow_zero and v == 0)):
        raise WeightsError(f"{name} = {v!r} must be {'>= 0' if allow_zero else '> 0'}")
    return float(v)


def _factor(s: np.ndarray, fac: tuple[float, ...]) -> np.ndarray:
    w = TWO_PI * fac[0]
    if len(fac) == 1:
        return s / w + 1.0
    return (s / w) ** 2 + 2.0 * fac[1] * s / w + 1.0


def _poly(fac: tuple[float, ...]) -> np.ndarray:
    w = TWO_PI * fac[0]
    if len(fac) == 1:
        return np.array([1.0 / w, 1.0])
    return np.array([1.0 / w**2, 2.0 * fac[1] / w, 1.0])


@dataclass(frozen=True)
class WeightTF:
    """A SISO weight ``gain * prod(zeros) / prod(poles) * prod(s / (s + 2 pi f_hp))``.

    Attributes
    ----------
    gain : float
        Gain of the zero/pole part at s = 0 (the high-pass factors are 1 at high frequency).
    zeros, poles : tuple of tuple of float
        Factors: ``(f_Hz,)`` is ``s/(2 pi f) + 1``; ``(f_Hz, zeta)`` is
        ``s^2/(2 pi f)^2 + 2 zeta s/(2 pi f) + 1``.
    highpass_hz : tuple of float
        First-order high-pass corners (Hz), each ``s / (s + 2 pi f)``.
    """

    gain: float
    zeros: tuple[tuple[float, ...], ...] = ()
    poles: tuple[tuple[float, ...], ...] = ()
    highpass_hz: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        self.validate("weight")

    def validate(self, name: str) -> None:
        """Raise :class:`WeightsError` naming ``name.<field>`` if anything is wrong."""
        _num(self.gain, f"{name}.gain")
        for key in ("zeros", "poles"):
            for i, fac in enumerate(getattr(self, key)):
                if not isinstance(fac, tuple) or len(fac) not in (1, 2):
                    raise WeightsError(
                        f"{name}.{key}[{i}] = {fac!r} must be [f_Hz] or [f_Hz, zeta]"
                    )
                _num(fac[0], f"{name}.{key}[{i}][0] (f_Hz)")
                if len(fac) == 2:
                    _num(fac[1], f"{name}.{key}[{i}][1] (zeta)")
        for i, f in enumerate(self.highpass_hz):
            _num(f, f"{name}.highpass_hz[{i}]")
        nz = sum(len(f) for f in self.zeros)
        npo = sum(len(f) for f in self.poles)
        if nz > npo:
            raise WeightsError(
                f"{name}: {nz} zeros > {npo} poles (improper); add poles or drop zeros"
            )

    @property
    def order(self) -> int:
        """Number of states of :meth:`ss`."""
        return sum(len(f) for f in self.poles) + len(self.highpass_hz)

    def tf(self) -> ct.TransferFunction:
        """The weight as a transfer function in ``s`` (rad/s)."""
        num, den = np.array([self.gain]), np.array([1.0])
        for fac in self.zeros:
            num = np.polymul(num, _poly(fac))
        for fac in self.poles:
            den = np.polymul(den, _poly(fac))
        for f in self.highpass_hz:
            num = np.polymul(num, [1.0, 0.0])
            den = np.polymul(den, [1.0, TWO_PI * f])
        return ct.tf(num, den)

    def ss(self) -> ct.StateSpace:
        """The weight as a state-space system (order :attr:`order`)."""
        return ct.ss(self.tf())

    def response(self, omega: np.ndarray) -> np.ndarray:
        """Complex frequency response at ``omega`` (rad/s)."""
        s = 1j * np.asarray(omega, dtype=float)
        h = np.full(s.shape, self.gain, dtype=complex)
        for fac in self.zeros:
            h *= _factor(s, fac)
        for fac in self.poles:
            h /= _factor(s, fac)
        for f in self.highpass_hz:
            h *= s / (s + TWO_PI * f)
        return h

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (JSON / TOML)."""
        return {
            "gain": self.gain,
            "zeros": [list(f) for f in self.zeros],
            "poles": [list(f) for f in self.poles],
            "highpass_hz": list(self.highpass_hz),
        }

    @classmethod
    def from_dict(cls, d: Any, name: str) -> WeightTF:
        """Build from a dict, with errors naming ``name.<field>``."""
        if isinstance(d, WeightTF):
            return d
        if not isinstance(d, Mapping):
            raise WeightsError(f"{name} must be a table/object with 'gain', got {d!r}")
        extra = set(d) - {"gain", "zeros", "poles", "highpass_hz"}
        if extra:
            raise WeightsError(
                f"{name}: unknown key(s) {sorted(extra)}; allowed gain, zeros, poles, highpass_hz"
            )
        if "gain" not in d:
            raise WeightsError(f"{name}.gain: missing")

        def facs(key: str) -> tuple[tuple[float, ...], ...]:
            v = d.get(key, [])
            if not isinstance(v, (list, tuple)):
                raise WeightsError(f"{name}.{key} must be a list of [f_Hz] or [f_Hz, zeta]")
            out = []
            for i, f in enumerate(v):
                if isinstance(f, (int, float)) and not isinstance(f, bool):
                    f = [f]
                if not isinstance(f, (list, tuple)):
                    raise WeightsError(f"{name}.{key}[{i}] = {f!r} must be [f_Hz] or [f_Hz, zeta]")
                out.append(tuple(f))
            return tuple(out)

        hp = d.get("highpass_hz", [])
        if not isinstance(hp, (list, tuple)):
            raise WeightsError(f"{name}.highpass_hz must be a list of frequencies (Hz)")
        w = cls.__new__(cls)
        object.__setattr__(w, "gain", d["gain"])
        object.__setattr__(w, "zeros", facs("zeros"))
        object.__setattr__(w, "poles", facs("poles"))
        object.__setattr__(w, "highpass_hz", tuple(hp))
        w.validate(name)
        object.__setattr__(w, "gain", float(w.gain))
        return w


# The paper's weights as printed (with the slips resolved, see the module docstring).
_SQRT3 = math.sqrt(3.0)
PAPER_ACT = WeightTF(1.0 / 700.0, zeros=((10.0, 1.0),), poles=((100.0, 1.0),))
PAPER_TRK = WeightTF(10.0, poles=((0.001,),))
PAPER_TD = WeightTF(10.0, zeros=((0.001,),), poles=((_SQRT3, _SQRT3),))
PAPER_CMV = WeightTF(50.0, zeros=((160.0,),), poles=((20.0,),))
PAPER_CMP = WeightTF(25.0, poles=((1.0,),))
PAPER_CMR = WeightTF(25.0, poles=((1.0,),))

_TF_FIELDS = ("act", "trk", "td", "cmv", "cmp", "cmr")
_POSITIVE_FIELDS = (
    "w_ref", "w_rd", "w_tqp", "w_tqr", "m_eps", "warp_leak", "noise_defl_m", "noise_acc",
)


@dataclass(frozen=True, kw_only=True)
class Weights:
    """One weight set: scalings, cost weights, shifts, noises and plant options.

    The defaults are the paper's set as printed. Every field is recorded in the
    controller file's report (:meth:`as_dict`); :meth:`from_dict` reads it back.
    """

    name: str = "paper"
    """Label of the set (recorded in reports)."""
    w_ref: float = W_REF
    """F_RC^(L)* scale (N), eq. 18."""
    w_rd: float = W_RD
    """Road velocity scale (m/s), eq. 17."""
    w_tqp: float = W_TQP
    """Pitch moment scale (N m), eq. 17."""
    w_tqr: float = W_TQR
    """Roll moment scale (N m), eq. 17."""
    ref_lowpass_hz: float = 0.0
    """First-order low-pass (Hz) on F_RC^(L)* (its expected spectrum: the PID's
    references are slow); 0 = none (the paper: a constant scale)."""
    tq_lowpass_hz: float = 0.0
    """First-order low-pass (Hz) on T_p, T_r (driver-induced moments are slow);
    0 = none (the paper)."""
    act: WeightTF = PAPER_ACT
    """W_act on the control u = F_RC^(H)* (1/N)."""
    trk: WeightTF = PAPER_TRK
    """W_trk on the tracking error F_RC^(L)* - F_RC (1/N)."""
    td: WeightTF = PAPER_TD
    """W_td on each tire deflection dl_t (1/m)."""
    cmv: WeightTF = PAPER_CMV
    """W_cmv on z_s'' (s^2/m)."""
    cmp: WeightTF = PAPER_CMP
    """W_cmp on theta'' (s^2/rad)."""
    cmr: WeightTF = PAPER_CMR
    """W_cmr on phi'' (s^2/rad)."""
    m_eps: float = 2.0 * math.pi * 1e-3
    """Shift of M's integrator (rad/s); 2 pi 0.001 = 0.00628 rad/s, at W_trk's pole."""
    warp_leak: float = 2.0 * math.pi * 1e-2
    """Leak of the road-warp eigenvalue (rad/s), see linear_model: 2 pi 0.01 rad/s
    (0.01 Hz). The uncontrollable warp sets a floor gamma ~ 0.37 / warp_leak at
    DC with the paper's W_td (docs/control.md)."""
    noise_force_N: float = 0.0
    """Measurement noise on the force-tracking error channels (N); 0 by default:
    those rows of D21 already have full rank through W_ref, and a force noise
    ``N_F`` sets a floor ``gamma >= W_trk(0) N_F`` at DC."""
    noise_defl_m: float = 1e-4
    """Measurement noise on the suspension deflections (m)."""
    noise_acc: float = 0.01
    """Measurement noise on z_s'' (m/s^2), theta'' and phi'' (rad/s^2)."""
    delta_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Constant scaling of the uncertainty channels (dM, dc_f, dc_r blocks):
    ``z_Delta`` multiplied, ``w_Delta`` divided by it. It commutes with Delta,
    so mu and every closed loop are unchanged; it only conditions the first,
    unscaled D-K step and leaves the D fits a smaller range (the optimal D
    scales of the default set's loops are ~1e-3 across 0.1-100 Hz: the Delta
    channels are in N and N m)."""
    ls: WeightTF | None = None
    """W_ls on each suspension deflection dl_s (1/m): the stroke (rattle-space) cost;
    ``None`` = no such cost (the paper's set has none). When set, the plant has four
    more costs ``z_ls_FL..RR`` after ``z_cmr``."""
    td_axle_scale: tuple[float, float] = (1.0, 1.0)
    """Multipliers of W_td on the front and rear tires (the paper: one weight for all
    four). The front tires' deflection rises more under body isolation (the front
    carries more unsprung load per wheel rate); a heavier front weight evens them."""
    measurements: str = "paper"
    """Measurement set, a key of :data:`MEASUREMENT_SETS`."""
    blend: str = "tracked"
    """How the blended schemes (PID-H-inf, PID-mu) use this controller: ``tracked``
    (the paper's fig1-11: the PID reference enters only through e_F and the
    controller's integral action must make the force follow it) or
    ``feedforward`` (the reference is also added to the controller's force
    demand; the controller, designed to hold its own force at zero below
    0.3 Hz, sees e_F = minus its own force). Recorded in the file's report and
    read by the registry."""
    actuator_lag: bool = False
    """Put the first-order torque lag of the actuator chain (bandwidth
    ``LinearEquivalentParams.torque_bandwidth_Hz``, from ``ActuatorParams``)
    between M and the car. The paper's plant has none."""
    road_model: str = "corners"
    """The road the design sees: ``corners`` (the paper: four independent road velocities
    ``w_rd_<c>``) or ``wheelbase`` (one road per track, ``w_rd_FL`` / ``w_rd_FR``; each
    rear wheel meets its front wheel's road ``(a_f + a_r)/V`` later at the design speed
    ``road_speed_kmh``, through a Padé cascade ``road_pade``): the controller can then
    use wheelbase preview (issue 20's lever; docs/h2_bound.md, "Preview")."""
    road_speed_kmh: float = 100.0
    """Design speed (km/h) of the ``wheelbase`` road's delay."""
    road_pade: tuple[int, int] = (6, 2)
    """Order of each ``[n/n]`` Padé section and the number of sections of that delay
    (``road_delay.pade_delay``)."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise WeightsError(f"name = {self.name!r} must be a non-empty string")
        for n in _POSITIVE_FIELDS:
            _num(getattr(self, n), n)
        _num(self.noise_force_N, "noise_force_N", allow_zero=True)
        _num(self.ref_lowpass_hz, "ref_lowpass_hz", allow_zero=True)
        _num(self.tq_lowpass_hz, "tq_lowpass_hz", allow_zero=True)
        for n in _TF_FIELDS:
            v = getattr(self, n)
            if isinstance(v, Mapping):
                v = WeightTF.from_dict(v, n)
                object.__setattr__(self, n, v)
            if not isinstance(v, WeightTF):
                raise WeightsError(f"{n} must be a WeightTF, got {type(v).__name__}")
            v.validate(n)
        if self.ls is not None:
            v = self.ls
            if isinstance(v, Mapping):
                v = WeightTF.from_dict(v, "ls")
                object.__setattr__(self, "ls", v)
            if not isinstance(v, WeightTF):
                raise WeightsError(f"ls must be a WeightTF or None, got {type(v).__name__}")
            v.validate("ls")
        self._positive_tuple("delta_scale", 3, "dM, dcf, dcr")
        self._positive_tuple("td_axle_scale", 2, "front, rear")
        if self.measurements not in MEASUREMENT_SETS:
            raise WeightsError(
                f"measurements = {self.measurements!r} must be one of {sorted(MEASUREMENT_SETS)}"
            )
        if self.blend not in ("tracked", "feedforward"):
            raise WeightsError(f"blend = {self.blend!r} must be 'tracked' or 'feedforward'")
        if not isinstance(self.actuator_lag, bool):
            raise WeightsError(f"actuator_lag = {self.actuator_lag!r} must be true or false")
        if self.road_model not in ("corners", "wheelbase"):
            raise WeightsError(
                f"road_model = {self.road_model!r} must be 'corners' or 'wheelbase'")
        _num(self.road_speed_kmh, "road_speed_kmh")
        v = self.road_pade
        if isinstance(v, list):
            v = tuple(v)
            object.__setattr__(self, "road_pade", v)
        if not (isinstance(v, tuple) and len(v) == 2
                and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
                and 1 <= v[0] <= 12 and 1 <= v[1] <= 8):
            raise WeightsError(f"road_pade = {v!r} must be (order 1..12, sections 1..8)")

    def _positive_tuple(self, name: str, n: int, what: str) -> None:
        v = getattr(self, name)
        if isinstance(v, list):
            v = tuple(v)
            object.__setattr__(self, name, v)
        if not isinstance(v, tuple) or len(v) != n:
            raise WeightsError(f"{name} = {v!r} must be {n} positive numbers ({what})")
        for i, x in enumerate(v):
            _num(x, f"{name}[{i}]")

    def as_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (for reports, controller files and weight files)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.as_dict() if isinstance(v, WeightTF) else v
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, base: Weights | None = None) -> Weights:
        """A set from a dict; missing fields are taken from ``base`` (default: the paper set).

        Raises :class:`WeightsError` naming the field that is unknown or invalid.
        """
        if not isinstance(d, Mapping):
            raise WeightsError(f"a weight set must be a table/object, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        extra = set(d) - names - {"base"}
        if extra:
            raise WeightsError(f"unknown field(s) {sorted(extra)}; allowed: {sorted(names)}")
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k == "base":
                continue
            is_tf = k in _TF_FIELDS or (k == "ls" and v is not None)
            kw[k] = WeightTF.from_dict(v, k) if is_tf else v
        b = base if base is not None else Weights()
        return dataclasses.replace(b, **kw)

    def replace(self, **kw: Any) -> Weights:
        """A copy with fields replaced (validated)."""
        return dataclasses.replace(self, **kw)


# ---------------------------------------------------------------------------
# Our default set (docs/weights.md: the procedure, each change and its reason).
# ---------------------------------------------------------------------------


def search_family(
    c_cmv: float,
    c_td: float,
    c_hop: float,
    c_tdf: float = 1.0,
    hp_cm_hz: float = 2.0,
    c_ls: float = 0.0,
    scale: float = 1.0,
    name: str = "candidate",
    lp_cm_hz: float = 5.0,
) -> Weights:
    """The weight family of the search (``tools/weight_search.py``, docs/weights.md).

    Parameters
    ----------
    c_cmv : float
        Comfort gain on z_s'' (s^2/m); pitch 0.5 x, roll 0.45 x (the passive car's
        ratio of roll to heave acceleration at 4 Hz).
    c_td : float
        Tire-deflection gain (1/m).
    c_hop : float
        Peak factor of the wheel-hop term at 10.5 Hz (1 = none).
    c_tdf : float
        Front/rear ratio of the tire-deflection weight (``td_axle_scale = (c_tdf, 1)``).
    hp_cm_hz : float
        Corner (Hz) of the comfort weights' double high-pass.
    c_ls : float
        Stroke gain (1/m) of W_ls, a first-order low-pass at 2 Hz (double high-pass
        at 0.3 Hz: quasi-static road warp twists the suspension whatever the
        controller does, as it does the tires) on each
        suspension deflection (the travel body isolation adds is below 2 Hz);
        0 = no stroke cost.
    scale : float
        Multiplies every cost weight (the normalization to gamma = 1).
    lp_cm_hz : float
        Corner (Hz) of the comfort weights' two second-order low-passes (zeta 0.3):
        with the 2 Hz double high-pass the weight peaks just below it, so 4 Hz puts
        the comfort effort on the paper's 3.5-4.5 Hz band and leaves 6-10 Hz, where
        body isolation raises tire deflection (the invariant point, docs/weights.md),
        to the tire weight; 5 Hz was the previous default.
    """
    for k, v in (("c_cmv", c_cmv), ("c_td", c_td), ("c_hop", c_hop), ("c_tdf", c_tdf),
                 ("hp_cm_hz", hp_cm_hz), ("scale", scale), ("lp_cm_hz", lp_cm_hz)):
        _num(v, k)
    _num(c_ls, "c_ls", allow_zero=True)
    lp = ((lp_cm_hz, 0.3), (lp_cm_hz, 0.3))
    hp_c = (hp_cm_hz, hp_cm_hz)
    hop_z = ((10.5, 0.3 * c_hop),) if c_hop != 1.0 else ()
    hop_p = ((10.5, 0.3),) if c_hop != 1.0 else ()
    s = scale
    return Weights(
        name=name,
        ref_lowpass_hz=0.5,
        tq_lowpass_hz=0.5,
        act=WeightTF(1e-4 * s, zeros=((10.0, 1.0),), poles=((100.0, 1.0),)),
        trk=WeightTF(0.01 * s, poles=((0.3,),)),
        td=WeightTF(c_td * s, zeros=hop_z, poles=((20.0,),) + hop_p, highpass_hz=(0.5, 0.5)),
        td_axle_scale=(c_tdf, 1.0),
        ls=WeightTF(c_ls * scale, poles=((2.0,),), highpass_hz=(0.3, 0.3)) if c_ls > 0 else None,
        cmv=WeightTF(c_cmv * s, highpass_hz=hp_c, poles=lp),
        cmp=WeightTF(0.5 * c_cmv * s, highpass_hz=hp_c, poles=lp),
        cmr=WeightTF(0.45 * c_cmv * s, highpass_hz=hp_c, poles=lp),
        noise_force_N=0.1,
        delta_scale=(1e-3, 2e-3, 2e-3),
        measurements="no_dl_s",
        actuator_lag=True,
        blend="feedforward",
    )


# ISO 2631-1 W_k (Annex A, Table A.1) as WeightTF factors: the a-v transition
# (1 + s/w3)/(1 + s/(Q4 w4) + s^2/w4^2) and the upward step N5/N6 (w5/w6)^2, where N is the
# normalized second-order factor; the standard's 0.4 Hz / 100 Hz band limits are left out
# (the family's own double high-pass takes the low one; the car has nothing at 100 Hz).
_WK_ZEROS: tuple[tuple[float, ...], ...] = ((12.5,), (2.37, 1.0 / (2.0 * 0.91)))
_WK_POLES: tuple[tuple[float, ...], ...] = ((12.5, 1.0 / (2.0 * 0.63)), (3.35, 1.0 / (2.0 * 0.91)))
_WK_GAIN = (2.37 / 3.35) ** 2


def comfort_family(
    c_cm: float,
    c_td: float,
    c_hop: float = 1.0,
    c_tdf: float = 1.0,
    hp_cm_hz: float = 1.0,
    c_ls: float = 100.0,
    c_cmp: float = 0.5,
    c_cmr: float = 0.45,
    boost: float = 1.0,
    boost_hz: float = 4.0,
    boost_pr: float = 1.0,
    boost2: float = 1.0,
    boost2_hz: float = 4.0,
    scale: float = 1.0,
    name: str = "candidate",
) -> Weights:
    """The comfort family: the comfort weights take the ISO 2631-1 W_k shape (issue 20).

    Everything but the comfort weights is :func:`search_family`'s (actuator, tracking,
    tire deflection with its hop term, stroke, noises, plant options), so the two
    families differ in one thing: what the design calls comfort.

    Parameters
    ----------
    c_cm : float
        Comfort gain on z_s'' (s^2/m) on W_k's plateau (4-8 Hz, where W_k ~ 1).
    c_td, c_hop, c_tdf, c_ls : float
        Tire-deflection gain (1/m), its wheel-hop peak factor at 10.5 Hz (1 = none), the
        front/rear ratio, and the stroke gain (1/m; 0 = none), as in :func:`search_family`.
    hp_cm_hz : float
        Corner (Hz) of the comfort weights' double first-order high-pass, in place of
        W_k's 0.4 Hz band limit: it keeps torque off the road-following band.
    c_cmp, c_cmr : float
        Pitch and roll comfort weights as multiples of the heave one (s^2/rad per s^2/m).
    boost : float
        Peak factor (>= 1) of a second-order emphasis (zeta 0.3) at ``boost_hz`` on the
        heave comfort weight (1 = W_k alone).
    boost_hz : float
        Centre (Hz) of that emphasis.
    boost_pr : float
        The same emphasis's peak factor on the pitch and roll weights (1 = none).
    boost2 : float
        Peak factor (>= 1) of a second emphasis (zeta 0.3) at ``boost2_hz`` on the heave
        weight alone (1 = none). At 4 Hz its half-power band, 2.8-5.2 Hz, covers what the
        paper's 3.5-4.5 Hz figure reads (a Welch PSD with 4 s segments reads 3-5 Hz,
        docs/h2_bound.md), while ``boost`` at 2.5 Hz keeps the bump (docs/weights.md).
    boost2_hz : float
        Centre (Hz) of the second emphasis.
    scale : float
        Multiplies every cost weight (the normalization to gamma = 1).
    """
    for k, v in (("c_cm", c_cm), ("c_td", c_td), ("c_hop", c_hop), ("c_tdf", c_tdf),
                 ("hp_cm_hz", hp_cm_hz), ("c_cmp", c_cmp), ("c_cmr", c_cmr),
                 ("boost", boost), ("boost_hz", boost_hz), ("boost_pr", boost_pr),
                 ("boost2", boost2), ("boost2_hz", boost2_hz), ("scale", scale)):
        _num(v, k)
    for k, v in (("boost", boost), ("boost_pr", boost_pr), ("boost2", boost2)):
        if v < 1.0:
            raise WeightsError(f"{k} = {v!r} must be >= 1 (1 = no emphasis)")
    base = search_family(c_cmv=1.0, c_td=c_td, c_hop=c_hop, c_tdf=c_tdf, hp_cm_hz=hp_cm_hz,
                         c_ls=c_ls, scale=scale, name=name)
    hp_c = (hp_cm_hz, hp_cm_hz)

    def comfort(ratio: float, emphases: tuple[tuple[float, float], ...]) -> WeightTF:
        zeros, poles = _WK_ZEROS, _WK_POLES
        for hz, peak in emphases:
            if peak != 1.0:
                zeros = zeros + ((hz, 0.3 * peak),)
                poles = poles + ((hz, 0.3),)
        return WeightTF(ratio * c_cm * scale * _WK_GAIN, zeros=zeros, poles=poles,
                        highpass_hz=hp_c)

    return base.replace(cmv=comfort(1.0, ((boost_hz, boost), (boost2_hz, boost2))),
                        cmp=comfort(c_cmp, ((boost_hz, boost_pr),)),
                        cmr=comfort(c_cmr, ((boost_hz, boost_pr),)))


WEIGHT_FAMILIES = {"search": search_family, "comfort": comfort_family}
"""The weight families by name: ``family(**parameters) -> Weights`` (``pals tune``)."""


SECOND_SEARCH_POINT: dict[str, float] = {
    "c_cmv": 40.0, "c_td": 1000.0, "c_hop": 2.0, "c_tdf": 1.15, "hp_cm_hz": 2.0, "c_ls": 100.0,
    "lp_cm_hz": 4.0,
}
"""The second search's choice (tools/weight_search.py, docs/bench_weights.md), the default
until the comfort search (issue 20), kept as the named set ``second-search``; the first
search chose c_cmv 50, c_hop 1.5, c_tdf 1, lp_cm_hz 5 at RMS Delta l_t 1.15 x passive,
docs/bench_weights_first.md)."""
SECOND_GAMMA_SEARCH = 11.82
"""gamma of that point before normalization (rounded); the default set divides every
cost weight by it, so its gamma is ~1."""


FIRST_SEARCH_POINT: dict[str, float] = {
    "c_cmv": 50.0, "c_td": 1000.0, "c_hop": 1.5, "c_tdf": 1.0, "hp_cm_hz": 2.0, "c_ls": 100.0,
    "lp_cm_hz": 5.0,
}
"""The first search's choice (docs/bench_weights_first.md): the default set until the
second search; kept as the named set ``first-search`` for comparisons."""
FIRST_GAMMA_SEARCH = 13.41


COMFORT_POINTS: dict[str, dict[str, float]] = {
    "balanced": {"c_cm": 60.0, "c_td": 1300.0, "c_hop": 2.0, "c_tdf": 1.15, "hp_cm_hz": 1.0,
                 "c_ls": 1000.0, "boost": 3.0, "boost_hz": 2.5, "boost2": 2.5, "boost2_hz": 4.0,
                 "c_cmp": 0.625, "c_cmr": 0.225},
    "balanced-v1": {"c_cm": 80.0, "c_td": 1000.0, "c_hop": 2.0, "c_tdf": 1.15, "hp_cm_hz": 1.0,
                    "c_ls": 400.0, "boost": 3.0, "boost_hz": 2.5},
    "comfort": {"c_cm": 110.0, "c_td": 1000.0, "c_hop": 2.0, "c_tdf": 1.15, "hp_cm_hz": 1.0,
                "c_ls": 400.0},
    "road-holding": {"c_cm": 90.0, "c_td": 1000.0, "c_hop": 3.0, "c_tdf": 1.15,
                     "hp_cm_hz": 1.0, "c_ls": 400.0},
}
"""The named sets on the measured comfort/road-holding front (tools/comfort_search.py,
docs/bench_comfort_weights.md; the rule that picked each: docs/weights.md). ``balanced``
is the ``default`` (since the 3.5-4.5 Hz search; ``balanced-v1`` is the earlier one)."""
COMFORT_GAMMAS: dict[str, float] = {"balanced": 53.1, "balanced-v1": 52.3, "comfort": 63.9,
                                     "road-holding": 57.2}
"""gamma of each point before normalization (rounded); each set divides every cost weight
by it, so its gamma is ~1."""


def _comfort_set(name: str, label: str | None = None) -> Weights:
    return comfort_family(**COMFORT_POINTS[name], scale=1.0 / COMFORT_GAMMAS[name],
                          name=label or name)


def _default_set() -> Weights:
    return _comfort_set("balanced", "default")


def _second_search_set() -> Weights:
    return search_family(**SECOND_SEARCH_POINT, scale=1.0 / SECOND_GAMMA_SEARCH,
                         name="second-search")


def _first_search_set() -> Weights:
    return search_family(**FIRST_SEARCH_POINT, scale=1.0 / FIRST_GAMMA_SEARCH,
                         name="first-search")


_SETS = {"paper": Weights, "default": _default_set, "first-search": _first_search_set,
         "second-search": _second_search_set,
         "balanced": lambda: _comfort_set("balanced"),
         "balanced-v1": lambda: _comfort_set("balanced-v1"),
         "comfort": lambda: _comfort_set("comfort"),
         "road-holding": lambda: _comfort_set("road-holding")}
WEIGHT_SET_NAMES: tuple[str, ...] = tuple(_SETS)
DEFAULT_WEIGHT_SET = "default"
"""The set ``pals synth`` uses (and the shipped hinf.json / mu.json)."""


def weight_set(name: str) -> Weights:
    """A named weight set: ``"paper"`` (as printed), ``"default"`` (ours: ``balanced``),
    ``"balanced"``, ``"comfort"``, ``"road-holding"`` (the comfort family's points on the
    measured front), ``"first-search"`` and ``"second-search"`` (our earlier defaults,
    docs/weights.md)."""
    if name not in _SETS:
        raise WeightsError(f"weight set {name!r} unknown; named sets: {list(WEIGHT_SET_NAMES)}")
    return _SETS[name]()


def load_weights(path: str | Path) -> Weights:
    """Read a weight set from a JSON (``.json``) or TOML (``.toml``) file.

    The document holds :class:`Weights` fields; ``base = "paper" | "default"``
    (default ``"paper"``) supplies the fields it leaves out. Errors name the field.
    """
    p = Path(path)
    text = p.read_text()
    try:
        if p.suffix.lower() == ".toml":
            doc = tomllib.loads(text)
        elif p.suffix.lower() == ".json":
            doc = json.loads(text)
        else:
            raise WeightsError(f"{p}: weight files must end in .json or .toml")
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise WeightsError(f"{p}: cannot parse ({e})") from e
    if not isinstance(doc, dict):
        raise WeightsError(f"{p}: must hold a table/object of weight fields")
    base = doc.get("base", "paper")
    if base not in _SETS:
        raise WeightsError(f"base = {base!r} must be one of {list(WEIGHT_SET_NAMES)}")
    try:
        return Weights.from_dict(doc, base=weight_set(base))
    except WeightsError as e:
        raise WeightsError(f"{p}: {e}") from e


def resolve_weights(spec: str | Path | Weights | None) -> Weights:
    """A weight set from a name, a file path, or a :class:`Weights` (None: the default set)."""
    if spec is None:
        return weight_set(DEFAULT_WEIGHT_SET)
    if isinstance(spec, Weights):
        return spec
    s = str(spec)
    if s in _SETS:
        return weight_set(s)
    p = Path(s)
    if p.suffix.lower() in (".json", ".toml"):
        if not p.exists():
            raise FileNotFoundError(f"weight file {p} not found")
        return load_weights(p)
    raise WeightsError(
        f"weights {s!r}: not a named set {list(WEIGHT_SET_NAMES)} nor a .json/.toml file"
    )


# Backward-compatible constructors of the paper's weights.
def w_act() -> ct.StateSpace:
    """The paper's actuator weight: high pass 10 -> 100 Hz, 1/700 at DC, 1/7 at high frequency."""
    return PAPER_ACT.ss()


def w_trk(f_pole_hz: float = 0.001) -> ct.StateSpace:
    """Tracking weight 10 / (s/(2 pi f) + 1): near-integrator with its pole at ``f`` Hz."""
    if not (math.isfinite(f_pole_hz) and f_pole_hz > 0):
        raise ValueError(f"f_pole_hz = {f_pole_hz!r} must be a positive frequency (Hz)")
    return WeightTF(10.0, poles=((f_pole_hz,),)).ss()


def w_td() -> ct.StateSpace:
    """The paper's tire-deflection weight, band pass (its missing ``s`` restored)."""
    return PAPER_TD.ss()


def w_cmv() -> ct.StateSpace:
    """The paper's vertical comfort weight: 50, lead-lag 20 -> 160 Hz."""
    return PAPER_CMV.ss()


def w_cmp() -> ct.StateSpace:
    """The paper's pitch comfort weight: 25, low pass at 1 Hz."""
    return PAPER_CMP.ss()


def w_cmr() -> ct.StateSpace:
    """The paper's roll comfort weight: 25, low pass at 1 Hz."""
    return PAPER_CMR.ss()


def m_block(eps: float) -> ct.StateSpace:
    """The integrator block ``M = (s/(2 pi 20) + 1) / (s + eps)``.

    Parameters
    ----------
    eps : float
        Shift of the paper's free integrator into the left half plane (rad/s), > 0.
    """
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"eps = {eps!r} must be > 0 rad/s (a free integrator breaks H-inf)")
    return ct.ss(ct.tf([1.0 / (TWO_PI * 20.0), 1.0], [1.0, eps]))


