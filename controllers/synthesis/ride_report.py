"""The physical, weight-free synthesis report: what a controller does to the car.

For each controller, from the *linear* closed loop:

* **Ride on a random road** (:func:`ride_table`): road → ``z̈_s``, ``θ̈``,
  ``φ̈``, ``Δl_t``, ``Δl_s`` — PSD at 1, 4 and 8 Hz, the 3.5–4.5 Hz band and
  the 1–8 Hz RMS, each against the passive car, at ``δM = −1, 0, +1``
  (payload 2403 / 2700 / 2997 kg, sprung mass and pitch/roll inertias scaled
  together, as the MuJoCo model does), on an ISO 8608 road (class C at
  100 km/h by default).
* **Static stiffness** (:func:`static_stiffness`): the controller's DC force
  per unit suspension deflection in each corner mode (heave, pitch, roll,
  warp), N/m, beside the passive wheel rate; and the static sag under a
  +297 kg payload (:func:`static_sag`) against the passive car's.

The loop (all exact in the frequency domain)::

    ż_r ──▶ [ full_car(lep, mass_scale) ] ──▶ z̈_s, θ̈, φ̈, Δl_s, Δl_t
                  ▲ F_RC (delivered)                 │
                  │                                  ▼ measurements, by name
            L(s) = 1/(1 + s/(2π f_τ))  ◀── F_dem ── [ M K ] ◀── y

* the car: :func:`~pals_mj.controllers.synthesis.linear_model.full_car` (15 states,
  no warp leak: the physical model), T_p = T_r = 0;
* the actuator: the runtime's first-order torque lag
  (:class:`~pals_mj.actuator.lag.RockerActuators`), bandwidth
  ``VehicleParams().actuator.torque_bandwidth_Hz`` (25 Hz); in linear
  equivalent units the delivered force is ``L(s) F_dem`` (β cancels);
* the controller: the implemented ``M K`` of the controller file, as
  :mod:`~pals_mj.controllers.runtime.lti` runs it (continuous; its Tustin
  map at 1 ms changes ``|K|`` by < 1e-4 below 10 Hz), with each measurement
  built from the controller's *input names*: ``e_F_<c> = −F_RC,c``
  (delivered force, no reference), ``y_dl_s_<c> = Δl_s,c``,
  ``y_zdd_s``, ``y_thdd``, ``y_phdd``; any subset, in any order, works.

With the car's frequency responses ``G_oR`` (outputs from road), ``G_oF``
(outputs from F_RC), ``G_yR``, ``G_yF`` (measurements), the loop is closed
per frequency::

    F = (I − L C G_yF)⁻¹ L C G_yR ż_r,        o = G_oR ż_r + G_oF F

so a zero controller gives ``F = 0`` and *exactly* the passive response.

**Road.** Per track, ISO 8608 ``G_d(n) = G_d(n0) (n/n0)^−2``
(:func:`pals_mj.roads.iso8608.iso8608_psd`, one-sided, m³). At speed V the
temporal displacement PSD is ``G_z(f) = G_d(f/V)/V`` and the velocity PSD
``G_ż(f) = (2πf)² G_z(f) = (2π n0)² G_d(n0) V``: white (one-sided, (m/s)²/Hz).
Left and right tracks are exponentially coherent as the Scenario's road
(``RoadSpec.coherence``; or independent); each rear wheel sees its front
wheel's road ``τ = (a_f + a_r)/V`` later, done exactly as ``e^{−jωτ}``::

    G_o(f) = G_ż (|h_L|² + |h_R|² + 2 sqrt(C(f/V)) Re(h_L h_R*)),
    h_track = H_o,front(jω) + H_o,rear(jω) e^{−jωτ}

(no Padé approximation). RMS over a band: ``sqrt(∫ G_o df)`` (trapezoid on a
0.005 Hz grid).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np

from pals_mj.controllers.synthesis.linear_model import (
    CORNERS,
    INPUT_NAMES,
    OUTPUT_NAMES,
    corner_geometry,
    full_car,
    warp_vector,
)
from pals_mj.vehicle.linear_equivalent import LinearEquivalentParams, linear_equivalent

__all__ = [
    "RoadSpec",
    "REPORT_OUTPUTS",
    "DELTA_M",
    "MODES",
    "measurement_map",
    "road_velocity_psd",
    "actuator_bandwidth_hz",
    "car_frf",
    "closed_loop_frf",
    "output_psd",
    "ride_table",
    "static_stiffness",
    "static_sag",
    "ride_report",
    "ride_markdown",
    "plot_ride",
    "write_ride_report",
]

#: Outputs of the report, in order (the car's outputs, ``linear_model.OUTPUT_NAMES``).
REPORT_OUTPUTS: tuple[str, ...] = OUTPUT_NAMES
#: Normalized payload perturbations of the report: 2403 / 2700 / 2997 kg.
DELTA_M: tuple[float, ...] = (-1.0, 0.0, 1.0)
#: Corner modes of the static stiffness.
MODES: tuple[str, ...] = ("heave", "pitch", "roll", "warp")
#: Car outputs a controller may measure (as ``y_<name>``): what the runtime's sensors give.
_MEASURABLE: tuple[str, ...] = ("zdd_s", "thdd", "phdd") + tuple(f"dl_s_{c}" for c in CORNERS)
#: Frequencies (Hz) of the point values in the report.
POINT_HZ: tuple[float, ...] = (1.0, 4.0, 8.0)
#: The 4 Hz band (Hz) of the MuJoCo evaluation (Welch PSD over 3.5–4.5 Hz).
BAND_4HZ: tuple[float, float] = (3.5, 4.5)


@dataclass(frozen=True)
class RoadSpec:
    """An ISO 8608 random road driven at constant speed."""

    road_class: str = "C"
    speed_kmh: float = 100.0
    band_hz: tuple[float, float] = (1.0, 8.0)
    """Band of the RMS figures (Hz)."""
    df_hz: float = 0.005
    """Grid step of the band integrals (Hz)."""
    coherence: str = "exponential"
    """Left/right tracks: ``exponential`` (the Scenario's road, docs/roads.md) or
    ``none`` (independent)."""
    track_m: float | None = None
    """Track distance of the coherence (m); None = the car's mean track."""

    def __post_init__(self) -> None:
        if self.coherence not in ("exponential", "none"):
            raise ValueError(f"coherence = {self.coherence!r} must be 'exponential' or 'none'")

    @property
    def speed_m_s(self) -> float:
        """Speed (m/s)."""
        return self.speed_kmh / 3.6


def road_velocity_psd(road: RoadSpec) -> float:
    """One-sided road *velocity* PSD per track, ``(2π n0)² G_d(n0) V`` ((m/s)²/Hz).

    From ``G_d(n) = G_d(n0)(n/n0)^-2`` (the exponent 2 of ISO 8608 makes the
    velocity white): ``(2π f)² G_d(f/V) / V``.
    """
    from pals_mj.controllers.synthesis.ride import road_velocity_psd as track_velocity_psd

    return track_velocity_psd(road.road_class, road.speed_m_s)


def actuator_bandwidth_hz(vp: object | None = None) -> float:
    """The runtime's torque-lag bandwidth (Hz), ``VehicleParams().actuator.torque_bandwidth_Hz``."""
    from pals_mj.vehicle.params import VehicleParams

    vp = VehicleParams() if vp is None else vp
    return float(vp.actuator.torque_bandwidth_Hz)


def measurement_map(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """The measurements ``names`` as rows on the car's outputs and on ``F_RC``.

    ``y = S_o o + S_F F_RC`` with ``o`` the 11 car outputs
    (:data:`~pals_mj.controllers.synthesis.linear_model.OUTPUT_NAMES`) and ``F_RC`` the
    4 delivered forces. Known names: ``e_F_<c>`` (``= −F_RC,c``, no
    reference), ``y_dl_s_<c>``, ``y_zdd_s``, ``y_thdd``, ``y_phdd``.

    Raises
    ------
    ValueError
        For a name the car cannot measure.
    """
    s_o = np.zeros((len(names), len(OUTPUT_NAMES)))
    s_f = np.zeros((len(names), 4))
    oi = {n: k for k, n in enumerate(OUTPUT_NAMES)}
    for r, name in enumerate(names):
        if name.startswith("e_F_") and name[4:] in CORNERS:
            s_f[r, CORNERS.index(name[4:])] = -1.0
        elif name.startswith("y_") and name[2:] in _MEASURABLE:
            s_o[r, oi[name[2:]]] = 1.0
        else:
            raise ValueError(
                f"measurement {name!r} is not known to the ride report (known: e_F_<c>, "
                f"y_<x> for x in {list(_MEASURABLE)}, c in {list(CORNERS)})"
            )
    return s_o, s_f


def _frf(sys: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """``sys(jω)`` as ``(len(omega), p, m)`` (one Hessenberg reduction, numpy solves)."""
    import scipy.linalg as sla

    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    out = np.empty((omega.size, c.shape[0], b.shape[1]), dtype=complex)
    if a.size == 0:
        out[:] = d
        return out
    h, q = sla.hessenberg(a, calc_q=True)
    bq, cq = q.T @ b, c @ q
    eye = np.eye(a.shape[0])
    for i, w in enumerate(omega):
        out[i] = cq @ np.linalg.solve(1j * w * eye - h, bq) + d
    return out


def car_frf(
    lep: LinearEquivalentParams, omega: np.ndarray, mass_scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """The car's responses ``(G_oR, G_oF)``: 11 outputs from the 4 road velocities and 4 forces."""
    car = full_car(lep, mass_scale=mass_scale)
    g = _frf(car, omega)
    ir = [INPUT_NAMES.index(f"zrd_{c}") for c in CORNERS]
    jf = [INPUT_NAMES.index(f"F_RC_{c}") for c in CORNERS]
    return g[:, :, ir], g[:, :, jf]


def closed_loop_frf(
    lep: LinearEquivalentParams,
    controller: ct.StateSpace | None,
    omega: np.ndarray,
    *,
    mass_scale: float = 1.0,
    lag_hz: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Outputs and delivered forces from the 4 road velocities, loop closed.

    Parameters
    ----------
    lep : LinearEquivalentParams
    controller : control.StateSpace or None
        The implemented controller (``M K``): inputs named as measurements
        (:func:`measurement_map`), 4 outputs (force demands, N). ``None``:
        the passive car.
    omega : numpy.ndarray
        Frequencies (rad/s).
    mass_scale : float
        ``M_s / M_nom``.
    lag_hz : float, optional
        Torque-lag bandwidth; default :func:`actuator_bandwidth_hz`.

    Returns
    -------
    H_o : numpy.ndarray
        ``(len(omega), 11, 4)``: car outputs from ``ż_r``.
    H_F : numpy.ndarray
        ``(len(omega), 4, 4)``: delivered ``F_RC`` from ``ż_r``.
    """
    omega = np.asarray(omega, dtype=float)
    g_or, g_of = car_frf(lep, omega, mass_scale)
    h_f = np.zeros((omega.size, 4, 4), dtype=complex)
    if controller is None:
        return g_or, h_f
    if controller.noutputs != 4:
        raise ValueError(
            f"controller must have 4 outputs (force demands), got {controller.noutputs}"
        )
    s_o, s_f = measurement_map(list(controller.input_labels))
    c = _frf(controller, omega)
    fb = actuator_bandwidth_hz() if lag_hz is None else float(lag_hz)
    lag = 1.0 / (1.0 + 1j * omega / (2.0 * math.pi * fb))
    g_yr = np.einsum("mo,kor->kmr", s_o, g_or)
    g_yf = np.einsum("mo,kof->kmf", s_o, g_of) + s_f[None]
    eye = np.eye(4)
    for k in range(omega.size):
        lc = lag[k] * c[k]
        h_f[k] = np.linalg.solve(eye - lc @ g_yf[k], lc @ g_yr[k])
    return g_or + g_of @ h_f, h_f


def output_psd(
    h: np.ndarray,
    omega: np.ndarray,
    tau_s: float,
    gv: float,
    *,
    speed_m_s: float | None = None,
    coherence: str = "none",
    track_m: float | None = None,
) -> np.ndarray:
    """One-sided PSDs of the outputs of ``h`` (``(nf, p, 4)``, from ż_r in corner order).

    Left (FL → RL) and right (FR → RR) tracks of velocity PSD ``gv`` each; the
    rear wheel sees the front's road ``tau_s`` later (``e^{−jωτ}``, exact).
    Tracks independent (``coherence="none"``) or exponentially coherent
    (``"exponential"``, needs ``speed_m_s``): :func:`ride.two_track_psd`, the
    one formula.
    """
    from pals_mj.controllers.synthesis.ride import two_track_psd

    if coherence != "none" and speed_m_s is None:
        raise ValueError("speed_m_s is needed for coherent tracks")
    return two_track_psd(h, np.asarray(omega) / (2.0 * math.pi), tau_s, gv,
                         speed_m_s=speed_m_s or 1.0, coherence=coherence, track_m=track_m)


def _band_rms(f: np.ndarray, psd: np.ndarray, lo: float, hi: float) -> np.ndarray:
    m = (f >= lo - 1e-12) & (f <= hi + 1e-12)
    return np.sqrt(np.trapezoid(psd[m], f[m], axis=0))


def _band_mean(f: np.ndarray, psd: np.ndarray, lo: float, hi: float) -> np.ndarray:
    m = (f >= lo - 1e-12) & (f <= hi + 1e-12)
    return np.trapezoid(psd[m], f[m], axis=0) / (hi - lo)


def _db(x: np.ndarray) -> np.ndarray:
    return 10.0 * np.log10(x)


def _ride_psds(
    lep: LinearEquivalentParams,
    controller: ct.StateSpace | None,
    road: RoadSpec,
    mass_scale: float,
    f: np.ndarray,
    lag_hz: float | None,
) -> tuple[np.ndarray, np.ndarray]:
    w = 2.0 * math.pi * f
    h_o, h_f = closed_loop_frf(lep, controller, w, mass_scale=mass_scale, lag_hz=lag_hz)
    tau = (lep.a_f_m + lep.a_r_m) / road.speed_m_s
    gv = road_velocity_psd(road)
    kw = {"speed_m_s": road.speed_m_s, "coherence": road.coherence, "track_m": road.track_m}
    return output_psd(h_o, w, tau, gv, **kw), output_psd(h_f, w, tau, gv, **kw)


def _grid(road: RoadSpec, extra: Sequence[float] = ()) -> np.ndarray:
    lo, hi = road.band_hz
    n = int(round((hi - lo) / road.df_hz)) + 1
    pts = [np.linspace(lo, hi, n), np.asarray(POINT_HZ), np.asarray(BAND_4HZ), np.asarray(extra)]
    b = np.linspace(BAND_4HZ[0], BAND_4HZ[1], int(round((BAND_4HZ[1] - BAND_4HZ[0]) /
                                                          road.df_hz)) + 1)
    return np.unique(np.concatenate([*pts, b]))


def ride_table(
    controllers: Mapping[str, ct.StateSpace],
    *,
    lep: LinearEquivalentParams | None = None,
    road: RoadSpec | None = None,
    delta_m: Sequence[float] = DELTA_M,
    lag_hz: float | None = None,
) -> dict[str, object]:
    """Ride figures of each controller against the passive car, at each payload.

    Returns a JSON-ready dict: ``road`` (class, speed, delay, velocity PSD),
    and per controller name and ``δM`` (key ``"-1"``, ``"0"``, ``"+1"``):
    ``mass_kg``; per output (``zdd_s``, ``thdd``, ``phdd``, ``dl_t_<c>``,
    ``dl_s_<c>``): ``psd_db_<f>Hz`` (10 log10 of controlled/passive PSD at
    1, 4, 8 Hz), ``band_db_3.5-4.5Hz``, ``rms_ratio`` (1–8 Hz RMS,
    controlled/passive), ``rms`` and ``rms_passive``; the worst corner of
    ``dl_t`` and ``dl_s``; and the RMS delivered force per corner (N).
    """
    lep = linear_equivalent() if lep is None else lep
    road = RoadSpec() if road is None else road
    f = _grid(road)
    lo, hi = road.band_hz
    out: dict[str, object] = {
        "road": {
            "class": road.road_class,
            "speed_kmh": road.speed_kmh,
            "rear_delay_s": (lep.a_f_m + lep.a_r_m) / road.speed_m_s,
            "velocity_psd_m2_s2_per_Hz": road_velocity_psd(road),
            "band_hz": list(road.band_hz),
            "tracks": (
                "left/right independent" if road.coherence == "none"
                else "left/right exponentially coherent, C(n) = exp(-2 n track)"
            ) + ", rear = front delayed (exact e^{-j w tau})",
        },
        "actuator_lag_hz": actuator_bandwidth_hz() if lag_hz is None else float(lag_hz),
        "controllers": {},
    }
    passive = {}
    for dm in delta_m:
        ms = 1.0 + lep.mass_uncertainty * dm
        passive[dm] = _ride_psds(lep, None, road, ms, f, lag_hz)[0]
    for name, sys in controllers.items():
        per = {}
        for dm in delta_m:
            ms = 1.0 + lep.mass_uncertainty * dm
            psd_o, psd_f = _ride_psds(lep, sys, road, ms, f, lag_hz)
            psd_p = passive[dm]
            rms_c, rms_p = _band_rms(f, psd_o, lo, hi), _band_rms(f, psd_p, lo, hi)
            band = _band_mean(f, psd_o, *BAND_4HZ) / _band_mean(f, psd_p, *BAND_4HZ)
            rec: dict[str, object] = {"mass_kg": lep.sprung_mass_kg * ms}
            for j, o in enumerate(REPORT_OUTPUTS):
                r = {}
                for fp in POINT_HZ:
                    k = int(np.argmin(np.abs(f - fp)))
                    r[f"psd_db_{fp:g}Hz"] = float(_db(psd_o[k, j] / psd_p[k, j]))
                r["band_db_3.5-4.5Hz"] = float(_db(band[j]))
                r["rms_ratio"] = float(rms_c[j] / rms_p[j])
                r["rms"] = float(rms_c[j])
                r["rms_passive"] = float(rms_p[j])
                rec[o] = r
            for grp in ("dl_t", "dl_s"):
                names = [f"{grp}_{c}" for c in CORNERS]
                worst = max(names, key=lambda n: rec[n]["rms_ratio"])
                rec[f"{grp}_worst"] = {"corner": worst[len(grp) + 1 :], **rec[worst]}
            rec["force_rms_N"] = [float(x) for x in _band_rms(f, psd_f, lo, hi)]
            rec["force_rms_N_band"] = list(road.band_hz)
            per[f"{dm:+g}" if dm else "0"] = rec
        out["controllers"][name] = per
    return out


# ---------------------------------------------------------------------------
# Static stiffness and sag
# ---------------------------------------------------------------------------


def _mode_vectors(lep: LinearEquivalentParams) -> dict[str, np.ndarray]:
    """Corner deflection patterns (compression +) of body heave, pitch, roll, and warp."""
    x, y = corner_geometry(lep)
    # Body down by 1 (heave), nose down (pitch: z_i = -x_i theta), left down (roll):
    # deflection dl_s = z_u - z_i = -z_i with wheels fixed.
    return {
        "heave": np.ones(4),
        "pitch": x.copy(),
        "roll": -y.copy(),
        "warp": warp_vector(lep),
    }


def _dc_gain(sys: ct.StateSpace) -> np.ndarray:
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    if a.size == 0:
        return d
    return d - c @ np.linalg.solve(a, b)


def _stiffness_matrix(
    controller: ct.StateSpace, c_w: np.ndarray, lag: complex = 1.0
) -> np.ndarray:
    """``F_RC = S Δl_s`` for a controller response ``c_w`` (4 x m), accelerations ignored."""
    s_o, s_f = measurement_map(list(controller.input_labels))
    dl_cols = [OUTPUT_NAMES.index(f"dl_s_{c}") for c in CORNERS]
    lc = lag * c_w
    return np.linalg.solve(np.eye(4) - lc @ s_f, lc @ s_o[:, dl_cols])


def _static_matrix(controller: ct.StateSpace | None) -> np.ndarray:
    """``S`` (4x4, N/m): the controller's static delivered force ``F_RC = S Δl_s``.

    At equilibrium the accelerations are zero and the lag passes DC, so with
    the measurements ``y = S_o o + S_F F`` only the deflection rows and the
    force rows act: ``F = C(0)(S_dl Δl_s + S_F F)``.
    """
    if controller is None:
        return np.zeros((4, 4))
    return _stiffness_matrix(controller, _dc_gain(controller)).real


def static_stiffness(
    controller: ct.StateSpace | None, lep: LinearEquivalentParams | None = None
) -> dict[str, object]:
    """The controller's DC force per unit suspension deflection, per corner mode (N/m).

    For each mode pattern ``v`` (heave, pitch, roll, warp, corner
    deflections in compression): ``k = vᵀ S v / vᵀ v`` with ``F_RC = S Δl_s``
    the static delivered force (:func:`_static_matrix`; positive ``F_RC``
    extends, so a positive ``k`` adds to the spring, a negative one is a
    negative spring). Beside it the passive wheel rate ``vᵀ K_eq v / vᵀ v``.
    """
    lep = linear_equivalent() if lep is None else lep
    s = _static_matrix(controller)
    ax = np.array([0, 0, 1, 1])
    k_eq = np.diag(np.asarray(lep.k_eq_N_per_m)[ax])
    out: dict[str, object] = {}
    for m, v in _mode_vectors(lep).items():
        vv = float(v @ v)
        out[m] = {"controller_N_per_m": float(v @ s @ v / vv),
                  "passive_wheel_rate_N_per_m": float(v @ k_eq @ v / vv)}
    out["matrix_N_per_m"] = s.tolist()
    # The same force-per-deflection at low frequencies (real part; the lag and the
    # force loop included, accelerations ignored): where a negative spring shows.
    if controller is not None:
        dyn = {}
        fb = actuator_bandwidth_hz()
        for fhz in (0.01, 0.1, 1.0):
            w = 2.0 * math.pi * fhz
            sw = _stiffness_matrix(controller, _frf(controller, np.array([w]))[0],
                                   1.0 / (1.0 + 1j * w / (2.0 * math.pi * fb)))
            dyn[f"{fhz:g}Hz"] = {
                m: float((v @ sw @ v).real / (v @ v)) for m, v in _mode_vectors(lep).items()
            }
        out["low_frequency_N_per_m"] = dyn
    return out


def static_sag(
    controller: ct.StateSpace | None,
    lep: LinearEquivalentParams | None = None,
    payload_kg: float | None = None,
) -> dict[str, float]:
    """Static response to a payload at the centre of mass (linear, controller at DC).

    Solves ``[Eᵀ (K_s + S) E + Uᵀ K_t U] q = Q`` for the 7 positions ``q =
    [z_s, θ, φ, z_u1..4]`` with ``Q`` the payload weight on the body heave
    (``payload_kg`` default ``+0.11 M_nom`` = 297 kg; g from
    :data:`pals_mj.vehicle.params.G`). Returns the body drop ``sag_m`` (> 0 down),
    the pitch ``pitch_rad``, the mean suspension compression ``dl_s_mean_m``
    and the per-corner deflections and static forces.
    """
    from pals_mj.vehicle.params import G

    lep = linear_equivalent() if lep is None else lep
    dm = lep.mass_uncertainty * lep.sprung_mass_kg if payload_kg is None else payload_kg
    s = _static_matrix(controller)
    x, y = corner_geometry(lep)
    jac = np.column_stack([np.ones(4), -x, y])
    e = np.hstack([-jac, np.eye(4)])
    u = np.hstack([np.zeros((4, 3)), np.eye(4)])
    ax = np.array([0, 0, 1, 1])
    k_s = np.diag(np.asarray(lep.k_eq_N_per_m)[ax])
    k_t = lep.k_t_N_per_m * np.eye(4)
    q_force = np.zeros(7)
    q_force[0] = -dm * G
    # Static balance of the car's equations (v = 0): 0 = -Eᵀ(K_s + S) E q - Uᵀ K_t U q + Q.
    stiff = e.T @ (k_s + s) @ e + u.T @ k_t @ u
    q = np.linalg.solve(stiff, q_force)
    dl_s = e @ q
    return {
        "payload_kg": float(dm),
        "sag_m": float(-q[0]),
        "pitch_rad": float(q[1]),
        "dl_s_mean_m": float(dl_s.mean()),
        "dl_s_m": [float(v) for v in dl_s],
        "force_N": [float(v) for v in s @ dl_s],
    }


# ---------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------


def _closed_loop_stability(
    controller: ct.StateSpace, lep: LinearEquivalentParams, mass_scale: float,
    lag_hz: float | None,
) -> float:
    """Largest real part of the linear closed loop's poles (car + lag + controller)."""
    car = full_car(lep, mass_scale=mass_scale)
    s_o, s_f = measurement_map(list(controller.input_labels))
    fb = actuator_bandwidth_hz() if lag_hz is None else float(lag_hz)
    wl = 2.0 * math.pi * fb
    jf = [INPUT_NAMES.index(f"F_RC_{c}") for c in CORNERS]
    a, b, c, d = (np.asarray(m, dtype=float) for m in (car.A, car.B, car.C, car.D))
    bf, df = b[:, jf], d[:, jf]
    ak, bk, ck, dk = (np.asarray(m, dtype=float) for m in (controller.A, controller.B,
                                                           controller.C, controller.D))
    n, nk = a.shape[0], ak.shape[0]
    # states [x (car), f (lag, = delivered F), xk]; y = s_o (c x + df f) + s_f f
    cy_x, cy_f = s_o @ c, s_o @ df + s_f
    big = np.zeros((n + 4 + nk, n + 4 + nk))
    big[:n, :n] = a
    big[:n, n:n + 4] = bf
    # f' = wl (F_dem - f), F_dem = ck xk + dk y
    big[n:n + 4, :n] = wl * dk @ cy_x
    big[n:n + 4, n:n + 4] = wl * (dk @ cy_f - np.eye(4))
    big[n:n + 4, n + 4:] = wl * ck
    big[n + 4:, :n] = bk @ cy_x
    big[n + 4:, n:n + 4] = bk @ cy_f
    big[n + 4:, n + 4:] = ak
    lam = np.linalg.eigvals(big)
    # The road-warp integrator (an exact eigenvalue at 0 of the car) is not a loop mode.
    lam = lam[np.abs(lam) > 1e-9]
    return float(lam.real.max())


def ride_report(
    controllers: Mapping[str, ct.StateSpace],
    *,
    lep: LinearEquivalentParams | None = None,
    road: RoadSpec | None = None,
    lag_hz: float | None = None,
) -> dict[str, object]:
    """The whole report: the ride table, static stiffness and sag, loop stability."""
    lep = linear_equivalent() if lep is None else lep
    rep = ride_table(controllers, lep=lep, road=road, lag_hz=lag_hz)
    rep["passive_static_sag"] = static_sag(None, lep)
    rep["static"] = {}
    for name, sys in controllers.items():
        rep["static"][name] = {
            "stiffness": static_stiffness(sys, lep),
            "sag": static_sag(sys, lep),
            "max_pole_real": {
                (f"{dm:+g}" if dm else "0"): _closed_loop_stability(
                    sys, lep, 1.0 + lep.mass_uncertainty * dm, lag_hz
                )
                for dm in DELTA_M
            },
            "measurements": list(sys.input_labels),
        }
    return rep


def ride_markdown(rep: Mapping[str, object]) -> str:
    """The report as markdown tables."""
    road = rep["road"]
    lines = [
        "# Physical synthesis report (linear loop, weight-free)",
        "",
        f"ISO 8608 class {road['class']} at {road['speed_kmh']:g} km/h, {road['tracks']}; "
        f"rear delayed {road['rear_delay_s']:.4f} s (exact); actuator lag "
        f"{rep['actuator_lag_hz']:g} Hz. Figures are controlled vs passive: PSD change in dB "
        "(negative = less than passive), RMS over "
        f"{road['band_hz'][0]:g}–{road['band_hz'][1]:g} Hz as a ratio. Δl_t, Δl_s: worst corner.",
        "",
        "| controller | δM (kg) | output | 1 Hz dB | 4 Hz dB | 8 Hz dB | 3.5–4.5 Hz dB "
        "| RMS ratio |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, per in rep["controllers"].items():
        for dm, rec in per.items():
            for o in ("zdd_s", "thdd", "phdd", "dl_t_worst", "dl_s_worst"):
                r = rec[o]
                lab = o if "worst" not in o else f"{o[:4]} ({r['corner']})"
                lines.append(
                    f"| {name} | {dm} ({rec['mass_kg']:.0f}) | {lab} | {r['psd_db_1Hz']:+.2f} "
                    f"| {r['psd_db_4Hz']:+.2f} | {r['psd_db_8Hz']:+.2f} "
                    f"| {r['band_db_3.5-4.5Hz']:+.2f} | {r['rms_ratio']:.3f} |"
                )
    lines += [
        "",
        "Static stiffness of the controller (DC delivered force per unit suspension "
        "deflection, N/m; passive wheel rate beside) and sag under "
        f"+{rep['passive_static_sag']['payload_kg']:.0f} kg (passive "
        f"{1e3 * rep['passive_static_sag']['sag_m']:.2f} mm):",
        "",
        "| controller | heave | pitch | roll | warp | sag (mm) | max Re λ at δM −1/0/+1 "
        "(rad/s) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, st in rep["static"].items():
        k = st["stiffness"]
        mp = st["max_pole_real"]
        lines.append(
            f"| {name} | "
            + " | ".join(
                f"{k[m]['controller_N_per_m']:+.4g} ({k[m]['passive_wheel_rate_N_per_m']:.4g})"
                for m in MODES
            )
            + f" | {1e3 * st['sag']['sag_m']:.2f} | "
            + " / ".join(f"{v:.3g}" for v in mp.values())
            + " |"
        )
    return "\n".join(lines) + "\n"


def plot_ride(
    controllers: Mapping[str, ct.StateSpace],
    path: str | Path,
    *,
    lep: LinearEquivalentParams | None = None,
    road: RoadSpec | None = None,
    lag_hz: float | None = None,
) -> Path:
    """PNG of the z̈_s and Δl_t (sum of the 4 corners) PSD ratios vs passive, 0.3–30 Hz."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lep = linear_equivalent() if lep is None else lep
    road = RoadSpec() if road is None else road
    f = np.logspace(np.log10(0.3), np.log10(30.0), 600)
    jz = REPORT_OUTPUTS.index("zdd_s")
    jt = [REPORT_OUTPUTS.index(f"dl_t_{c}") for c in CORNERS]
    fig, axs = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    styles = {-1.0: ":", 0.0: "-", 1.0: "--"}
    for dm in DELTA_M:
        ms = 1.0 + lep.mass_uncertainty * dm
        pp = _ride_psds(lep, None, road, ms, f, lag_hz)[0]
        for i, (name, sys) in enumerate(controllers.items()):
            pc = _ride_psds(lep, sys, road, ms, f, lag_hz)[0]
            col = f"C{i}"
            lab = f"{name}, {lep.sprung_mass_kg * ms:.0f} kg"
            axs[0].semilogx(f, _db(pc[:, jz] / pp[:, jz]), color=col, ls=styles[dm], label=lab)
            axs[1].semilogx(f, _db(pc[:, jt].sum(1) / pp[:, jt].sum(1)), color=col,
                            ls=styles[dm], label=lab)
    for ax, t in zip(axs, ("z̈_s PSD vs passive (dB)", "Δl_t PSD (4 corners) vs passive (dB)"),
                     strict=True):
        ax.axhline(0.0, color="k", lw=0.8)
        ax.axvspan(*road.band_hz, color="0.9", zorder=0)
        ax.set_ylabel(t)
        ax.grid(True, which="both", alpha=0.3)
    axs[0].legend(fontsize=7, ncol=2)
    axs[1].set_xlabel("frequency (Hz)")
    axs[0].set_title(f"linear loop, ISO 8608 class {road.road_class}, {road.speed_kmh:g} km/h")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p


def write_ride_report(
    controllers: Mapping[str, ct.StateSpace],
    out_dir: str | Path,
    *,
    lep: LinearEquivalentParams | None = None,
    road: RoadSpec | None = None,
    stem: str = "ride_report",
) -> dict[str, Path]:
    """Write ``<stem>.md``, ``<stem>.json`` and ``<stem>.png`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rep = ride_report(controllers, lep=lep, road=road)
    paths = {"md": out / f"{stem}.md", "json": out / f"{stem}.json", "png": out / f"{stem}.png"}
    paths["md"].write_text(ride_markdown(rep))
    paths["json"].write_text(json.dumps(rep, indent=1, allow_nan=False) + "\n")
    plot_ride(controllers, paths["png"], lep=lep, road=road)
    return paths
