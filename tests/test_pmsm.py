"""The PMSM drive against its own physics: the torque loop is the paper's 25 Hz lag in
the small, power balances, the voltage and I^2 t limits act where the analysis says."""

import math

import numpy as np
import pytest

from pals_mj.actuator.lag import RockerActuators
from pals_mj.actuator.pmsm import PMSMDrive, drive_constants
from pals_mj.vehicle.params import ActuatorParams, ParameterError, PMSMParams

DT = 1e-3


def _run(drive, demand, rate, n):
    tq = np.zeros((n, 4))
    for k in range(n):
        drive.set_demand(demand)
        tq[k] = drive.step(rate)
    return tq


def test_torque_step_is_the_25_hz_lag_in_the_small():
    p = ActuatorParams()
    d = PMSMDrive(p, DT)
    n = 200
    tq = _run(d, [100.0, -50.0, 20.0, 0.0], np.zeros(4), n)
    assert np.max(np.abs(d.i_d)) < 1e-9  # zero d-axis current control
    wc = 2 * math.pi * p.torque_bandwidth_Hz
    t90 = math.log(10.0) / wc  # 14.7 ms
    k90 = int(np.argmax(tq[:, 0] >= 90.0))
    assert (k90 + 1) * DT <= t90 + 2 * DT
    assert tq[-1] == pytest.approx([100.0, -50.0, 20.0, 0.0], abs=1e-6)
    lag = RockerActuators(p, DT)
    ref = np.array([list(lag.step()) for _ in range(n) if not lag.set_demand([100, 0, 0, 0])])
    # same first-order response within 3 % of the step at every instant
    assert np.max(np.abs(tq[:, 0] - ref[:, 0])) < 3.0


def test_electrical_power_balances_at_constant_speed():
    """P_elec = copper loss + T_motor * w_motor in steady state (magnetic energy constant)."""
    p = ActuatorParams()
    c = drive_constants(p)
    d = PMSMDrive(p, DT)
    rate = np.array([2.0, -2.0, 0.5, 0.0])  # rocker rad/s
    _run(d, [150.0, 150.0, -80.0, 50.0], rate, 400)
    p_el = 1.5 * (d.v_d * d.i_d + d.v_q * d.i_q)
    p_mech = c["torque_constant_motor_Nm_per_A"] * d.i_q * rate * p.gear_ratio
    np.testing.assert_allclose(p_el, d.copper_loss_W + p_mech, rtol=1e-6, atol=1e-6)
    m = p.motor
    # battery: motoring through the converter loss, regenerating net of it
    expect = np.where(p_el >= 0, p_el / m.converter_efficiency, p_el * m.converter_efficiency)
    np.testing.assert_allclose(d.battery_power_W, expect, rtol=1e-9)
    # gearbox: motoring loses eta, back-driven the load sees 1/eta
    t_m = c["torque_constant_motor_Nm_per_A"] * d.i_q
    assert d.torque[0] == pytest.approx(p.gear_ratio * t_m[0] * m.gearbox_efficiency, rel=1e-6)
    assert d.torque[1] == pytest.approx(p.gear_ratio * t_m[1] / m.gearbox_efficiency, rel=1e-6)
    assert d.torque[3] == pytest.approx(p.gear_ratio * t_m[3], rel=1e-9)  # at rest


def test_non_regenerative_supply_never_takes_power_back():
    """A constant torque against a 2 Hz rocker motion motors half a cycle, regenerates
    the other half."""
    def battery_power(params):
        d = PMSMDrive(params, DT)
        pb = np.zeros((3000, 4))
        for k in range(3000):
            rate = 3.0 * math.sin(2 * math.pi * 2 * k * DT) * np.ones(4)
            d.set_demand([150.0] * 4)
            d.step(rate)
            pb[k] = d.battery_power_W
        return pb[500:]

    pb = battery_power(ActuatorParams(motor=PMSMParams(regenerative=False)))
    assert pb.min() == 0.0 and pb.max() > 100.0
    pb = battery_power(ActuatorParams())
    assert pb.min() < -100.0 and pb.max() > 100.0


def test_voltage_limit_caps_motoring_torque_at_speed():
    p = ActuatorParams()
    c = drive_constants(p)
    # rocker speed at which the back-EMF amplitude equals the inverter limit
    w_rocker = c["phase_voltage_limit_V"] / (p.motor.pole_pairs * c["flux_linkage_Wb"]
                                             * p.gear_ratio)
    d = PMSMDrive(p, DT)
    rate = np.array([0.3, 0.9, 1.1, 1.5]) * w_rocker
    _run(d, [200.0] * 4, rate, 500)
    vmag = np.hypot(d.v_d, d.v_q)
    assert np.all(vmag <= c["phase_voltage_limit_V"] * (1 + 1e-9))
    assert d.torque[0] == pytest.approx(200 * p.motor.gearbox_efficiency, rel=0.01)
    assert d.torque[2] < 0.2 * 200 and d.torque[3] <= 0.0  # no motoring torque left
    # braking against the motion: full rated torque, never more; with the voltage
    # saturated (0.9 of base speed and up) the current is the windings' and may pass
    # the peak current (docs/actuator.md: 63.2 A at 0.9), the torque stays at the rating
    d2 = PMSMDrive(p, DT)
    _run(d2, [-273.0] * 4, rate, 500)
    assert d2.torque[0] == pytest.approx(-p.peak_torque_Nm, rel=1e-3)
    assert np.all(np.abs(d2.torque) <= p.peak_torque_Nm)


def test_i2t_folds_the_limit_back_to_continuous_torque_on_time():
    p = ActuatorParams()
    c = drive_constants(p)
    d = PMSMDrive(p, DT)
    ip, ic, tau = c["peak_current_A"], c["continuous_current_A"], p.motor.thermal_time_constant_s
    t_fold = -tau * math.log(1.0 - (ic / ip) ** 2)  # x(t) = ip^2 (1 - e^{-t/tau}) = ic^2
    n = int(round((t_fold + 2.0) / DT))
    tq = _run(d, [p.peak_torque_Nm] * 4, np.zeros(4), n)
    k = 200 + int(np.argmax(tq[200:, 0] < 0.5 * (p.peak_torque_Nm + p.continuous_torque_Nm)))
    assert k * DT == pytest.approx(t_fold, abs=0.05)
    assert tq[-1, 0] == pytest.approx(p.continuous_torque_Nm, rel=1e-3)


def test_parameters_are_validated():
    with pytest.raises(ParameterError, match="bus_voltage_V"):
        PMSMParams(bus_voltage_V=0.0)
    with pytest.raises(ParameterError, match="drive = 'magic'"):
        ActuatorParams(drive="magic")


@pytest.fixture(scope="module")
def bump_runs():
    from pals_mj.scenario import Scenario, run_scenario

    sc = Scenario(road="bump", speed_kmh=20.0, duration_s=4.0)
    return {(c, a): run_scenario(sc.replace(controller=c, actuator=a))
            for c in ("passive", "hinf") for a in ("lag", "pmsm")}


def test_in_the_car_zero_demand_is_the_passive_car(bump_runs):
    a, b = bump_runs["passive", "lag"], bump_runs["passive", "pmsm"]
    for k in ("heave_acc", "tire_defl", "rocker_torque", "susp_defl"):
        np.testing.assert_array_equal(a[k], b[k])
    assert np.all(np.isnan(a["battery_power"])) and np.all(b["battery_power"] == 0.0)


def test_in_the_car_battery_energy_covers_the_rocker_work_plus_losses(bump_runs):
    r = bump_runs["hinf", "pmsm"]
    t = r["t"]
    dt = float(t[1] - t[0])
    w = np.gradient(r["rocker_angle"], dt, axis=0)  # rocker rad/s
    p_mech = np.sum(r["rocker_torque"] * w, axis=1)
    p_batt = np.sum(r["battery_power"], axis=1)
    e_batt, e_mech = p_batt.sum() * dt, p_mech.sum() * dt
    throughput = np.abs(p_mech).sum() * dt
    losses = e_batt - e_mech
    assert throughput > 20.0  # J: the controller really works on the bump
    assert losses > 0.0, (e_batt, e_mech, throughput)  # the drive only ever loses
    # the drive follows the lag's torque within the gearbox efficiency band (eta_g = 0.9:
    # the delivered torque is 0.9x motoring, 1.11x back-driven)
    lag = bump_runs["hinf", "lag"]
    eta = ActuatorParams().motor.gearbox_efficiency
    assert np.ptp(r["heave_acc"]) == pytest.approx(np.ptp(lag["heave_acc"]), rel=1 / eta - 1)


def _car_energy(scenario):
    """Run with the PMSM drive; the drive's energy accounts and the rocker work from the log."""
    from pals_mj.controllers.runtime.registry import make_controller
    from pals_mj.sim.loop import Simulation

    sim = Simulation(scenario.vehicle(), make_controller(scenario.controller),
                     scenario.sim_config(settle_s=0.0), heightfield=scenario.heightfield())
    r = sim.run()
    e = sim.actuators.energy_J()
    dt = float(r["t"][1] - r["t"][0])
    w = np.diff(r["rocker_angle"], axis=0) / dt  # mean rocker rate over each step
    work = float(np.sum(r["rocker_torque"][1:] * w) * dt)  # torque held over the step
    return {k: float(v.sum()) for k, v in e.items()}, work, r


@pytest.mark.parametrize("road", ["bump", "iso8608"])
def test_battery_energy_is_rocker_work_plus_modelled_losses(road):
    from pals_mj.scenario import Scenario

    sc = Scenario(road=road, speed_kmh=20.0 if road == "bump" else 100.0, duration_s=4.0,
                  controller="hinf", actuator="pmsm")
    e, work, r = _car_energy(sc)
    assert np.abs(r["rocker_torque"]).max() <= 273.0 * (1 + 1e-6)  # the rating holds
    losses = e["copper"] + e["converter"] + e["gearbox"]
    assert min(e["copper"], e["converter"], e["gearbox"]) > 0.0
    scale = abs(e["shaft"]) + losses
    # the drive's own books close
    assert e["battery"] == pytest.approx(e["shaft"] + losses + e["magnetic"], abs=1e-3 * scale)
    # and its shaft work is the work MuJoCo's rockers received
    assert e["battery"] == pytest.approx(work + losses + e["magnetic"], abs=0.01 * scale)


def test_pmsm_moves_the_mu_4hz_result_by_less_than_1_db():
    """The drive's gearbox losses and limits against the 25 Hz lag, class C 100 km/h."""
    from pals_mj.analysis.metrics import welch_psd
    from pals_mj.scenario import Scenario, run_scenario

    band = {}
    for a in ("lag", "pmsm"):
        r = run_scenario(Scenario(road="iso8608", speed_kmh=100.0, duration_s=20.0, seed=1,
                                  controller="mu", actuator=a))
        f, p = welch_psd(r["heave_acc"], float(r["t"][1] - r["t"][0]))
        band[a] = p[(f >= 3.5) & (f <= 4.5)].mean()
    assert abs(10 * np.log10(band["pmsm"] / band["lag"])) < 1.0



def test_saturated_hold_does_not_ring_at_the_step_rate():
    """ISO 7401 step steer with PALS-PID: the demand sits at the 273 N m limit while the
    rockers hold the roll. With the gearbox's direction blend too sharp for the 1 ms
    step the delivered torque alternated 246 <-> 273 N m every step (6.6 N m RMS
    above 100 Hz, 0.5 kW of battery-power chatter); the blend's speed scale is now
    set from the step (docs/actuator.md). Above 100 Hz nothing but the road's and
    the car's own content may remain (< 0.1 N m here: the road is flat)."""
    from scipy import signal

    from pals_mj.scenario import Scenario, run_scenario

    r = run_scenario(Scenario(road="flat", manoeuvre="step-steer", speed_kmh=100.0,
                              duration_s=6.0, controller="pid", actuator="pmsm"))
    t = r["t"]
    hold = t > 1.0
    assert np.mean(np.abs(r["torque_demand"][hold]) >= 273.0 - 1e-6) > 0.5  # really saturated
    b, a = signal.butter(4, 100.0, "high", fs=1.0 / float(t[1] - t[0]))
    hf = signal.filtfilt(b, a, r["rocker_torque"], axis=0)[hold]
    assert hf.std(axis=0).max() < 0.1, hf.std(axis=0)
    hp = signal.filtfilt(b, a, r["battery_power"], axis=0)[hold]
    assert hp.std(axis=0).max() < 1.0, hp.std(axis=0)  # W
