"""Energy balance of the multibody car (MuJoCo's energy + the tire springs)."""

import mujoco
import numpy as np

from helpers import settled_sim
from pals_mj.physics.forces import ForceOptions


def energy_trace(forces: ForceOptions, duration_s: float = 2.0):
    sim = settled_sim(forces=forces, settle_s=0.0)
    m, d = sim.model, sim.data
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    mujoco.mj_resetDataKeyframe(m, d, 0)
    # Excite heave, pitch and roll of the body from the static pose.
    d.qvel[2], d.qvel[3], d.qvel[4] = 0.15, 0.08, 0.05
    mujoco.mj_forward(m, d)
    sim.forces.reset()
    n = int(duration_s / sim.cfg.physics_dt_s)
    e = np.empty(n)
    kin0 = float(d.energy[1])
    for k in range(n):
        mujoco.mj_step1(m, d)  # computes energy of the current state
        sim.forces.apply(d, sim.cfg.physics_dt_s)
        e[k] = d.energy[0] + d.energy[1] + sim.forces.tire_potential_energy()
        for a in sim.rocker_act:
            d.ctrl[a] = 0.0
        mujoco.mj_step2(m, d)
    return e, kin0


def test_conservative_car_keeps_its_energy():
    e, kin0 = energy_trace(ForceOptions(dampers=False, tire_damping=False, slip_forces=False,
                                        rolling_resistance=0.0))
    # Drift of the total mechanical energy relative to the energy put in (< 1 %).
    assert kin0 > 10.0
    assert np.max(np.abs(e - e[0])) < 0.01 * kin0


def test_damped_car_only_loses_energy():
    e, kin0 = energy_trace(ForceOptions(slip_forces=False, rolling_resistance=0.0))
    # Never gains more than the integrator's 1 % ripple, and loses most of it.
    running_min = np.minimum.accumulate(e)
    assert np.max(e - running_min) < 0.01 * kin0
    assert e[-1] - e.min() < 0.01 * kin0
    assert e[0] - e[-1] > 0.8 * kin0
