"""Static equilibrium: corner loads, ride height, payload sag (against hand values)."""

import numpy as np
import pytest

from helpers import settled_sim
from pals_mj.vehicle.linear_equivalent import linear_equivalent
from pals_mj.vehicle.params import G, VehicleParams


@pytest.fixture(scope="module")
def nominal():
    return settled_sim(VehicleParams())


def test_corner_loads_are_weight_shares(nominal):
    vp = nominal.vp
    loads = np.array(nominal.forces.normal_force)
    share = vp.total_mass_kg * G / 4  # 50/50, symmetric: each corner m*g/4
    np.testing.assert_allclose(loads, share, rtol=0.005)
    assert loads.sum() == pytest.approx(vp.total_mass_kg * G, rel=1e-4)


def test_ride_height_at_design(nominal):
    d = nominal.data
    assert abs(d.qpos[2] - nominal.vp.cg_height_m) < 1e-3
    m = nominal.measure()
    assert np.max(np.abs(m.susp_defl)) < 1e-3
    assert abs(m.pitch) < 1e-4 and abs(m.roll) < 1e-6


def test_payload_sag_equals_load_over_rates(nominal):
    heavy = settled_sim(VehicleParams(sprung_mass_kg=2997.0))
    light = settled_sim(VehicleParams(sprung_mass_kg=2403.0))
    lep = linear_equivalent()
    kt = lep.k_t_N_per_m
    for sim, dm in ((heavy, 297.0), (light, -297.0)):
        dF = dm * G / 4  # per corner: payload at the CoM, 50/50
        m = sim.measure()
        m0 = nominal.measure()
        # Suspension deflection of each axle: dF over that axle's wheel rate.
        for i in range(4):
            k = lep.k_eq_N_per_m[0 if i < 2 else 1]
            assert m.susp_defl[i] - m0.susp_defl[i] == pytest.approx(dF / k, rel=0.05)
        # Body sag: wheel rate and tire in series, mean of the axles.
        expect = np.mean([dF / k + dF / kt for k in lep.k_eq_N_per_m])
        sag = nominal.data.qpos[2] - sim.data.qpos[2]
        assert sag == pytest.approx(expect, rel=0.05)
