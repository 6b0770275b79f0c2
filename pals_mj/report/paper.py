"""The paper's quoted numbers (its Section IV: Figs. 5-10 and the text around them) and where each
is found in a batch table.

Each :class:`PaperNumber` is one number of the paper's result table, with the
table column and the case (road group, scheme, sprung mass) that gives ours,
or ``None`` where our simulation does not produce it yet (the manoeuvres and
the battery model are other issues).
"""

from __future__ import annotations

from dataclasses import dataclass

from pals_mj.vehicle.params import PAYLOAD_SWEEP_KG, SPRUNG_MASS_NOMINAL_KG

__all__ = ["PaperNumber", "PAPER_NUMBERS", "QUALITATIVE", "BANDS", "MANOEUVRE_CASES"]

M_MIN, M_NOM, M_MAX = PAYLOAD_SWEEP_KG[0], SPRUNG_MASS_NOMINAL_KG, PAYLOAD_SWEEP_KG[-1]

#: What we call a reproduction, per unit: |ours - paper| within this band.
BANDS = {"dB": 3.0, "%": 15.0, "kW": 0.15, "m/s^2": 1.0, "deg": 0.3}
#: A comparison claim ("X loses more than Y") holds only where the two figures differ by
#: more than this (dB, 1 dB ~ 26 % in power): a smaller difference is no difference.
CLAIM_RESOLUTION_DB = 1.0
#: Manoeuvre groups (Scenario.manoeuvre) a PaperNumber's ``road`` may name.
MANOEUVRE_CASES = ("steady-cornering", "step-steer", "brake-in-turn")


@dataclass(frozen=True)
class PaperNumber:
    case: str
    scheme: str
    mass: str
    paper: float
    unit: str
    road: str | None = None
    """'iso8608' (class C, 100 km/h), 'bump' (0.05 x 2 m, 20 km/h) or a manoeuvre of
    :data:`MANOEUVRE_CASES`; None: not simulated."""
    column: str | None = None
    sprung_mass_kg: float | None = None
    missing: str = ""
    """Why ours is not there yet."""
    scale: float = 1.0
    """Table column times this = the number in ``unit`` (W -> kW: 1e-3)."""
    absolute: bool = False
    """Compare magnitudes (the paper's sign convention differs from ours)."""
    differs: str = ""
    """Why ours differs, where it does (a measured reason and where it is shown); the
    report's note for a number outside the band."""


#: Measured reasons (the report's note where ours is outside the band).
_WHY_PSD = ("our controllers are designed for ISO 2631 a_w first (the balanced weight set: "
            "a_w 39 % below passive, the W_k 4-8 and 8-12 Hz bands below passive, the section "
            "'Comfort as the riders feel it'), with a 4 Hz emphasis that holds this figure "
            "above 10 dB at every payload inside the tire-load, torque and bump bars "
            "(docs/weights.md, 'The 4 Hz emphasis'); more here costs tire load or a stable "
            "controller, and the passive car has little at 4.5 Hz, where front and rear road "
            "inputs cancel in heave")
WHY_HINF_OFF = ("the paper's H-inf loses its gain off M_nom, ours keeps it: measured over "
                 "2403-2997 kg (tests/test_ride_performance.py, docs/weights.md)")
_WHY_POWER_BUMP = ("same order; our motor (R, L, bus, gearbox) is chosen, the paper gives no "
                   "datasheet (docs/actuator.md), and our controllers differ")
_WHY_ROLL = ("our car's roll centres (150 / 200 mm) and anti-roll bars are chosen from SUV "
             "ranges, not the paper's (docs/car_in_turns.md); the rockers at peak torque give "
             "6.1 kN m of roll moment")
_WHY_LEVEL = ("levelling needs M (h - h_rc) + K_phi phi_t of roll moment per m/s^2; on our car "
              "(roll centres 150 / 200 mm, 35 kN m/rad bars) four rockers at peak torque run "
              "out at 3.17 m/s^2; the paper's 4 would need roll centres of ~0.34 m "
              "(docs/car_in_turns.md)")
_WHY_POWER_STEER = ("less roll moment to add at our car's adhesion limit (the roll row) and our "
                    "chosen motor (docs/handling.md, docs/actuator.md)")


def _psd(scheme, mass_name, m, paper, differs=""):
    return PaperNumber("random road C, 100 km/h: z_s'' PSD reduction at 4 Hz", scheme, mass_name,
                       paper, "dB", "iso8608", "heave_acc_psd4hz_impr_db", m, differs=differs)


def _bump(what, column, scheme, mass_name, m, paper):
    return PaperNumber(f"bump 0.05 x 2 m, 20 km/h: peak-to-peak reduction of {what}", scheme,
                       mass_name, paper, "%", "bump", column, m,
                       differs=WHY_HINF_OFF if scheme == "hinf" and mass_name != "M_nom"
                       else "")


_NO_POWER = "battery power needs actuator = 'pmsm' in the batch's bump runs"
_NO_MANOEUVRE = "the manoeuvre's figure could not be formed from the run"

PAPER_NUMBERS: tuple[PaperNumber, ...] = (
    _psd("hinf", "M_nom", M_NOM, 14.1, _WHY_PSD), _psd("mu", "M_nom", M_NOM, 12.4, _WHY_PSD),
    _psd("hinf", "M_min", M_MIN, 4.8, WHY_HINF_OFF),
    _psd("hinf", "M_max", M_MAX, 4.5, WHY_HINF_OFF),
    _psd("mu", "M_min", M_MIN, 12.3, _WHY_PSD), _psd("mu", "M_max", M_MAX, 12.4, _WHY_PSD),
    *[_bump(w, c, s, mn, m, v) for s, vals in (("hinf", ((70, 41), (28, 17), (22, 18))),
                                               ("mu", ((71, 39), (73, 40), (69, 38))))
      for (mn, m), (vz, vt) in zip((("M_nom", M_NOM), ("M_min", M_MIN), ("M_max", M_MAX)),
                                    vals, strict=True)
      for w, c, v in (("z_s''", "heave_acc_p2p_impr_pct", vz),
                      ("Delta l_t1 (FL tire)", "tire_defl_FL_p2p_impr_pct", vt))],
    *[PaperNumber("bump 0.05 x 2 m, 20 km/h: RMS battery power", s, mn, v, "kW", "bump",
                  "battery_power_rms_W", m, missing=_NO_POWER, scale=1e-3,
                  differs=_WHY_POWER_BUMP)
      for s, vals in (("hinf", (0.39, 0.51, 0.30)), ("mu", (0.58, 0.51, 0.59)))
      for (mn, m), v in zip((("M_min", M_MIN), ("M_nom", M_NOM), ("M_max", M_MAX)), vals,
                            strict=True)],
    PaperNumber("steady-state cornering 100 km/h (ISO 4138): chassis levelled up to a_y "
                "(ours: the a_y where |roll|, 1 s mean, first exceeds 0.1 deg)", "pid",
                "M_nom", 4.0, "m/s^2", "steady-cornering", "hd_levelled_to_lateral_acc_mps2",
                M_NOM, missing=_NO_MANOEUVRE, differs=_WHY_LEVEL),
    *[PaperNumber(f"step steer to a_y = 8 m/s^2 (ISO 7401): roll reduction ({what})", s,
                  "M_nom", v, "%", "step-steer", column, M_NOM, missing=_NO_MANOEUVRE,
                  differs=_WHY_ROLL)
      for what, column in (("the paper's metric: RMS roll from the step to the end",
                            "hd_roll_rms_rad_impr_pct"),
                           ("ours beside it: steady roll, the mean of the last 2 s",
                            "hd_roll_steady_rad_impr_pct"))
      for s, v in (("pid", 42.0), ("pid-hinf", 40.0), ("pid-mu", 41.9))],
    *[PaperNumber("step steer to a_y = 8 m/s^2 (ISO 7401): peak battery power", s, "M_nom", v,
                  "kW", "step-steer", "battery_power_max_W", M_NOM, missing=_NO_POWER,
                  scale=1e-3, differs=_WHY_POWER_STEER)
      for s, v in (("pid", 2.5), ("pid-hinf", 1.5), ("pid-mu", 2.0))],
    PaperNumber("brake in a turn (ISO 7975): magnitude of the mean pitch (paper: passive "
                "-1.5 deg -> -0.4 deg; our pitch is positive nose down)", "pid", "M_nom", 0.4,
                "deg", "brake-in-turn", "hd_mean_pitch_rad", M_NOM, missing=_NO_MANOEUVRE,
                scale=180.0 / 3.141592653589793, absolute=True),
)

#: The paper's qualitative claims (its Section IV discussion and conclusions).
QUALITATIVE: tuple[str, ...] = (
    "mu keeps its gains across payload",
    "H-inf loses most of its gains off nominal",
    "PID-mu ~ mu at high frequency while levelling at low frequency",
    "PID-H-inf loses more",
)
