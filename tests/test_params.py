"""Parameter set: Table I values, derived quantities, and errors at the edge."""

import dataclasses

import pytest

from pals_mj.scenario import Scenario
from pals_mj.sim.loop import SimConfig
from pals_mj.vehicle.linear_equivalent import linear_equivalent
from pals_mj.vehicle.params import (
    ActuatorParams,
    DamperCurve,
    G,
    ParameterError,
    TireParams,
    VehicleParams,
)


def test_table_one_values():
    vp = VehicleParams()
    assert vp.sprung_mass_kg == 2700 and vp.cg_height_m == 0.71
    assert vp.total_mass_kg == pytest.approx(2950.0)  # Table I: total 2950 kg
    assert vp.front.spring_rate_N_per_m == 150e3 and vp.rear.spring_rate_N_per_m == 200e3
    assert vp.wheelbase_m == pytest.approx(3.076)
    # Each static tire load is its share of m*g (50/50 distribution).
    assert sum(vp.static_tire_load_N(i) for i in range(4)) == pytest.approx(2950 * G)


def test_linear_equivalent_from_geometry():
    lep = linear_equivalent()
    # k_eq = k * IR^2 with the kinematic IR: 150e3*0.58^2 = 50.46 kN/m, 200e3*0.5^2 = 50 kN/m.
    assert lep.k_eq_N_per_m[0] == pytest.approx(150e3 * 0.58**2, rel=0.01)
    assert lep.k_eq_N_per_m[1] == pytest.approx(200e3 * 0.50**2, rel=0.01)
    # Nominal damping at the wheel is Table I's 2355 / 2002 N s/m.
    assert lep.c_eq_Ns_per_m[0] == pytest.approx(2355.0, rel=0.01)
    assert lep.c_eq_Ns_per_m[1] == pytest.approx(2002.0, rel=0.01)
    # Rotor inerter J*G^2/beta^2: 5e-5*66^2/0.15^2 = 9.68 kg (+ the rocker link).
    assert lep.inerter_kg[0] == pytest.approx(5e-5 * 66**2 / lep.beta_m_per_rad[0] ** 2, rel=0.01)
    # Peak torque over beta is close to the paper's W_ref = 1800 N.
    assert 273.0 / lep.beta_m_per_rad[0] == pytest.approx(1800.0, rel=0.03)


def test_damper_curve_is_digressive_with_nominal_secant():
    c = DamperCurve.from_nominal(7000.0)
    assert c.force(0.05) == pytest.approx(1.3 * 7000 * 0.05)
    assert c.force(-0.05) == pytest.approx(-1.3 * 7000 * 0.05)
    # Secant at twice the knee equals the nominal slope.
    assert c.force(0.2) / 0.2 == pytest.approx(7000.0)
    # Slope above the knee is 0.7 c_nom.
    assert (c.force(0.5) - c.force(0.4)) / 0.1 == pytest.approx(0.7 * 7000)


@pytest.mark.parametrize(
    "make, field, rng",
    [
        (lambda: VehicleParams(sprung_mass_kg=3500.0), "sprung_mass_kg", "[2403.0, 2997.0]"),
        (lambda: VehicleParams().with_payload(2000), "sprung_mass_kg", "[2403.0, 2997.0]"),
        (lambda: TireParams(stiffness_N_per_m=-5.0), "stiffness_N_per_m", "[10000.0"),
        (lambda: ActuatorParams(peak_torque_Nm=100.0), "peak_torque_Nm", "[166.0"),
        (lambda: DamperCurve(c_low_Ns_per_m=1.0, c_high_Ns_per_m=1.0, v_knee_m_per_s=0.0),
         "v_knee_m_per_s", "(0.0, 5.0]"),
        (lambda: dataclasses.replace(VehicleParams().front, installation_ratio=2.0),
         "installation_ratio", "[0.1, 1.5]"),
        (lambda: SimConfig(physics_dt_s=0.1), "physics_dt_s", "[1e-05, 0.005]"),
        (lambda: SimConfig(control_dt_s=0.0015, log_dt_s=0.003, pose_dt_s=0.03), "control_dt_s",
         "integer multiple"),
        (lambda: Scenario(road="gravel"), "road", "flat, bump, iso8608"),
        (lambda: Scenario(road_class="Z"), "road_class", "A, B, C"),
        (lambda: Scenario(speed_kmh=400.0), "speed_kmh", "[0.0, 250.0]"),
    ],
)
def test_bad_parameters_name_field_and_range(make, field, rng):
    with pytest.raises(ParameterError) as e:
        make()
    assert field in str(e.value) and rng in str(e.value)
