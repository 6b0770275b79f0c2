"""The shipped PALS-H-inf / PALS-mu in the MuJoCo car, against the ride bars of docs/weights.md.

Class C at 100 km/h, 30 s, road seeds 0, 1, 2 (PSDs averaged over the seeds,
Welch 4 s Hann segments); bump 0.05 x 2 m at 20 km/h. Figures are measured, not
stored: every assertion recomputes them from fresh runs (module fixtures share
the runs). Where the shipped controllers miss a bar, what they deliver is a
hard floor and the bar itself a strict ``xfail`` (it must fail today; an XPASS
fails the suite) with the reason and the trade-off in docs/weights.md -- the
bar is never lowered. (Since the second weight search no bar here is an xfail.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from pals_mj.analysis.comfort import comfort_metrics
from pals_mj.analysis.metrics import band_db
from pals_mj.controllers.io import load_controller
from pals_mj.controllers.runtime.registry import controller_file_path, make_controller
from pals_mj.controllers.synthesis.ride import ride_response, welch_expected
from pals_mj.scenario import Scenario
from pals_mj.sim.loop import Simulation
from pals_mj.vehicle import names
from pals_mj.vehicle.linear_equivalent import linear_equivalent
from pals_mj.vehicle.seats import SeatPoints

MASSES = (2403.0, 2700.0, 2997.0)
WITNESS = str(Path(__file__).resolve().parents[1] / "tools" / "data" / "convex_witness.json")
"""tools/convex_design.py --db4 12.5: an LTI controller on the same three body
accelerometers, the witness that the dl_t bar (docs/weights.md) is not a limit of the car."""
SEEDS = (0, 1, 2)
T_ROAD = 30.0
FS = 1000.0
COMFORT_SKIP_S = 2.0
"""The W_k filter's start-up left out of every comfort statistic (docs/comfort.md)."""
COMFORT_KEYS = ("aw_wk_cg", "aw_wk_band_4_8_cg", "aw_wk_band_8_12_cg",
                *(f"dtlc_{c}" for c in ("FL", "FR", "RL", "RR")))


def _run(controller: str, mass: float, **kw):
    """A run on the default actuator (the PMSM drive) unless ``actuator`` is given."""
    sc = Scenario(sprung_mass_kg=mass, controller=controller, **kw)
    sim = Simulation(sc.vehicle(), make_controller(controller), sc.sim_config(),
                     heightfield=sc.heightfield())
    r = sim.run()
    return r, sim


def _lca_margin(r, sim) -> float:
    """Smallest distance (rad) of any lower-arm hinge from its joint limit (bump stop)."""
    m = sim.model
    out = np.inf
    for j in names.LCA_JOINTS:
        jid = m.joint(j).id
        lo, hi = m.jnt_range[jid]
        q = r["qpos"][:, m.jnt_qposadr[jid]]
        out = min(out, float(np.min(q - lo)), float(np.min(hi - q)))
    return out


def _road_figures(controller: str, mass: float, **kw) -> dict:
    psd, rms_z, dlt, sat, margin, tq, comfort = [], [], [], [], [], [], []
    for s in SEEDS:
        r, sim = _run(controller, mass, road="iso8608", road_class="C", speed_kmh=100.0,
                      duration_s=T_ROAD, seed=s, **kw)
        f, p = signal.welch(r["heave_acc"], fs=FS, nperseg=int(4 * FS), detrend="constant")
        psd.append(p)
        rms_z.append(float(np.sqrt(np.mean(r["heave_acc"] ** 2))))
        dlt.append(np.std(r["tire_defl"], axis=0))
        sat.append(float(np.mean(np.abs(r["torque_demand"]) >= 273.0 - 1e-6)))
        tq.append(float(np.sqrt(np.mean(r["rocker_torque"] ** 2))))
        margin.append(_lca_margin(r, sim))
        comfort.append(comfort_metrics(r, 1.0 / FS, SeatPoints(), skip_s=COMFORT_SKIP_S))
    # seeds pooled as mean squares: the RMS of the three records together
    pooled = {k: float(np.sqrt(np.mean([c[k] ** 2 for c in comfort]))) for k in COMFORT_KEYS}
    return {"f": f, "psd": np.mean(psd, axis=0), "rms_z": np.array(rms_z),
            "dlt": np.array(dlt), "sat": float(np.mean(sat)), "margin": min(margin),
            "torque": float(np.mean(tq)), **pooled}


@pytest.fixture(scope="module")
def road():
    """The bars on the default actuator (the PMSM drive); the comparisons with linear
    designs (the witness, the linear prediction) on the lag, the actuator those designs
    model (docs/actuator.md)."""
    out = {}
    for m in MASSES:
        out[("passive", m)] = _road_figures("passive", m)
        out[("mu", m)] = _road_figures("mu", m)
        out[("passive-lag", m)] = _road_figures("passive", m, actuator="lag")
        out[("witness-lag", m)] = _road_figures(WITNESS, m, actuator="lag")
        out[("hinf", m)] = _road_figures("hinf", m)
    out[("mu-lag", 2700.0)] = _road_figures("mu", 2700.0, actuator="lag")
    return out


def _band_db(fig_c, fig_p, lo=3.5, hi=4.5) -> float:
    """The batch's band statistic (pals_mj.analysis.metrics.band_db, docs/control.md)."""
    return float(band_db(fig_p["f"], fig_c["psd"], fig_p["psd"], (lo, hi)))


CASES = [(k, m) for k in ("mu", "hinf") for m in MASSES]
IDS = [f"{c}-{m:.0f}" for c, m in CASES]


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_aw_at_the_cg_at_least_30_percent_below_passive(road, case):
    """ISO 2631-1 a_w (W_k, CG), the figure the occupants feel (issue 20). Measured
    (``balanced`` with the 4 Hz emphasis): H-inf and mu -39.3 / -38.9 / -38.8 % (the
    first ``balanced``: -34 to -35 %; the second search's set: -9 to -15 % on the linear
    car)."""
    ratio = road[case]["aw_wk_cg"] / road[("passive", case[1])]["aw_wk_cg"]
    assert ratio <= 0.70, f"{case}: a_w (W_k, CG) / passive = {ratio:.3f}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("band", ["4_8", "8_12"])
def test_wk_weighted_4_8_and_8_12_hz_not_above_passive(road, case, band):
    """Where people are most sensitive: the controllers may not buy the headline by
    amplifying these bands (the second search's default did, by 31-41 % and 12-16 %).
    Measured: 4-8 Hz 0.62 / 0.66 / 0.69, 8-12 Hz 0.77 / 0.79 / 0.81 x passive."""
    key = f"aw_wk_band_{band}_cg"
    ratio = road[case][key] / road[("passive", case[1])][key]
    assert ratio <= 1.0, f"{case}: W_k RMS {band.replace('_', '-')} Hz / passive = {ratio:.3f}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_dynamic_tire_load_within_15_percent_of_passive(road, case):
    """RMS dynamic tire load / static load per corner against passive's (issue 20 moves the
    road-holding bar from 1.05 x passive tire deflection to this, on purpose: passive's
    coefficient is ~0.2, so 1.15 x stays far inside the one-third contact criterion).
    Measured: worst corner 1.132 / 1.102 / 1.075."""
    fig, p = road[case], road[("passive", case[1])]
    ratio = {c: fig[f"dtlc_{c}"] / p[f"dtlc_{c}"] for c in ("FL", "FR", "RL", "RR")}
    assert max(ratio.values()) <= 1.15, f"{case}: dynamic tire load / passive {ratio}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_4hz_band_at_least_10_db_below_passive(road, case):
    """The paper's headline, read as the batch reads it (Welch, 4 s Hann: a 3-5 Hz kernel,
    docs/h2_bound.md). Measured (``balanced``: a second emphasis, 2.5 x at 4 Hz, on the
    heave comfort weight, docs/weights.md): H-inf 11.70 / 11.04 / 10.42 dB, mu 11.68 /
    11.02 / 10.41 dB at 2403 / 2700 / 2997 kg (the first ``balanced``: 5.0-6.0 dB)."""
    db = _band_db(road[case], road[("passive", case[1])])
    assert db >= 10.0, f"{case}: 3.5-4.5 Hz z_s'' PSD only {db:.2f} dB below passive"


@pytest.mark.parametrize("mass", MASSES)
def test_a_body_sensor_lti_controller_meets_every_ride_bar(road, mass):
    """An independent design meets the bars too (it showed, while the shipped H-inf
    missed the dl_t bar, that the bar is no limit of the car): the
    convex-design witness (same measurements z_s'', theta'', phi'') meets every bar at
    once in MuJoCo (measured: 10.3 / 11.0 / 10.4 dB, -39 / -40 / -41 %, worst dl_t
    0.99 / 0.96 / 0.93, saturated <= 0.12 %; docs/weights.md), on the lag actuator it
    was designed for. Floors, not the figures: a regression of the design or of the
    car fails it."""
    fig, p = road[("witness-lag", mass)], road[("passive-lag", mass)]
    db = _band_db(fig, p)
    red = 1 - fig["rms_z"].mean() / p["rms_z"].mean()
    ratio = fig["dlt"].mean(axis=0) / p["dlt"].mean(axis=0)
    assert db >= 10.0, f"{mass:.0f} kg: 4 Hz band only {db:.2f} dB below passive"
    assert red >= 0.30, f"{mass:.0f} kg: RMS z_s'' only {100 * red:.1f} % below passive"
    assert ratio.max() <= 1.0, f"{mass:.0f} kg: RMS dl_t / passive {np.round(ratio, 3)}"
    assert fig["sat"] < 0.01 and fig["margin"] > 0.0, (fig["sat"], fig["margin"])


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_saturation_under_1_percent_and_no_bump_stop(road, case):
    fig = road[case]
    assert fig["sat"] < 0.01, f"{case}: torque saturated {100 * fig['sat']:.2f} % of the time"
    assert fig["margin"] > 0.0, f"{case}: lower arm reached its bump stop"


def _linear_vs_mujoco(road) -> tuple[float, int]:
    """Worst 1-Hz band (1-10 Hz) difference of the reduction vs passive, linear loop vs
    MuJoCo (PALS-mu, 2700 kg, the lag actuator the linear model has), dB, and where."""
    lep = linear_equivalent()
    k = load_controller(controller_file_path("mu")).sys
    # The linear PSDs as the MuJoCo side's estimator sees them: the Welch average
    # (4 s Hann segments) has expectation S * K, which fills the controlled loop's
    # 4-5 Hz notch by ~0.45 dB (tests/test_ride_report.py checks the formula).
    f = np.arange(0.005, 40.0, 0.005)
    lin_c = welch_expected(f, ride_response(lep, k, f).psd("zdd_s"), FS, int(4 * FS))
    lin_p = welch_expected(f, ride_response(lep, None, f).psd("zdd_s"), FS, int(4 * FS))
    mc, mp = road[("mu-lag", 2700.0)], road[("passive-lag", 2700.0)]
    worst, at = 0.0, 0
    for lo in range(1, 10):
        band = (lo, lo + 1)  # one band statistic on both sides
        lin = float(band_db(f, lin_c, lin_p, band))
        mj = _band_db(mc, mp, *band)
        if abs(lin - mj) > worst:
            worst, at = abs(lin - mj), lo
    return worst, at


def test_linear_prediction_matches_mujoco_1_to_10_hz(road):
    """Measured (mu, 2700 kg): worst band 0.72 dB (4-5 Hz); compared
    with the exact linear PSD instead of its Welch expectation the 4-5 Hz notch
    differs by 1.14 dB (docs/weights.md)."""
    worst, at = _linear_vs_mujoco(road)
    assert worst <= 1.0, f"linear vs MuJoCo differ by {worst:.2f} dB at {at}-{at + 1} Hz"


# ---------------------------------------------------------------- bump, switch-on


def _bump_ptp(controller: str, mass: float, pre_roll_s: float) -> float:
    v = 20.0 / 3.6
    start = 8.0 + v * pre_roll_s
    r, _ = _run(controller, mass, road="bump", speed_kmh=20.0, duration_s=5.0 + pre_roll_s,
                bump_start_m=start)
    t = r["t"]
    w = t >= pre_roll_s
    return float(np.ptp(r["heave_acc"][w]))


@pytest.fixture(scope="module")
def bump():
    out = {}
    for m in MASSES:
        out[("passive", m, 0.0)] = _bump_ptp("passive", m, 0.0)
        out[("mu", m, 0.0)] = _bump_ptp("mu", m, 0.0)
        out[("mu", m, 60.0)] = _bump_ptp("mu", m, 60.0)
        out[("hinf", m, 0.0)] = _bump_ptp("hinf", m, 0.0)
        out[("witness", m, 0.0)] = _bump_ptp(WITNESS, m, 0.0)
    return out


@pytest.mark.parametrize("mass", MASSES)
def test_bump_ptp_halved_and_independent_of_run_length(bump, mass):
    p = bump[("passive", mass, 0.0)]
    short, long_ = bump[("mu", mass, 0.0)], bump[("mu", mass, 60.0)]
    gain = 1 - short / p
    assert gain >= 0.50, f"{mass:.0f} kg: PTP z_s'' only {100 * gain:.0f} % lower"
    assert abs(long_ - short) <= 0.01 * short, (
        f"{mass:.0f} kg: bump PTP after 60 s pre-roll {long_:.4g} vs 5 s run {short:.4g}"
    )


@pytest.mark.parametrize("mass", MASSES)
def test_hinf_halves_the_bump_too(bump, mass):
    gain = 1 - bump[("hinf", mass, 0.0)] / bump[("passive", mass, 0.0)]
    assert gain >= 0.50, f"{mass:.0f} kg: PTP z_s'' only {100 * gain:.0f} % lower"


@pytest.mark.xfail(strict=True, reason="the witness was designed for the first car (roll "
                   "centres 30 mm, no anti-roll bars) and is not regenerated: on the car in "
                   "turns it halves the bump no longer (docs/car_in_turns.md)")
@pytest.mark.parametrize("mass", MASSES)
def test_the_witness_halves_the_bump_too(bump, mass):
    """Measured on the first car 52 / 51 / 51 % (PALS-mu 71 / 70 / 69 %); on the car in
    turns 49 / 47 / 48 %: it is designed to the class C bars, and the bump is where it pays
    for them."""
    gain = 1 - bump[("witness", mass, 0.0)] / bump[("passive", mass, 0.0)]
    assert gain >= 0.50, f"{mass:.0f} kg: PTP z_s'' only {100 * gain:.0f} % lower"


# ---------------------------------------------------------------- stability, low frequency


@pytest.mark.parametrize("kind", ["hinf", "mu"])
def test_shipped_controllers_stable_and_measure_no_deflection(kind):
    cf = load_controller(controller_file_path(kind))
    poles = np.linalg.eigvals(np.asarray(cf.sys.A))
    assert poles.real.max() < 0, f"{kind}: controller pole at {poles[np.argmax(poles.real)]}"
    # no Delta l_s input: a payload's static deflection cannot make a static torque
    assert not any(n.startswith("y_dl_s") for n in cf.sys.input_labels)
    # and the force loop drives the static force to zero: DC gain from accelerations
    # (zero at rest) is all there is; at rest every input is zero.
    assert cf.report["weights"]["measurements"] == "no_dl_s"
