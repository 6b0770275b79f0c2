"""A user's own controller: skyhook damping through the PALS (docs/controllers.md).

Run it like any built-in scheme::

    pals run --controller examples/skyhook.py:Skyhook --road iso8608

It sees only its :class:`~pals_mj.interface.Measurements` and writes only its
four rocker torques: the force at each corner opposes the vertical velocity
of the body above it, ``F_i = -c_sky (z_s' - x_i theta' + y_i phi')`` (ISO
signs: theta nose down, phi left up; F > 0 extends the suspension), converted
to rocker torque with the measured ``beta`` (``T = beta F``) and clipped at the
actuator's peak torque.

``SkyhookCompiled`` is the same law written once more as a C-callable numba
function, which lets the run go through the compiled loop
(:class:`pals_mj.interface.CompiledController`, docs/controllers.md): the same
run, bit for bit, at the built-in schemes' cost.
"""

from __future__ import annotations

import numba
import numpy as np

from pals_mj.conventions import MEAS_INDEX, N_MEAS
from pals_mj.interface import LAW_CTYPE, LAW_SIGNATURE, Measurements
from pals_mj.vehicle.params import VehicleParams


class Skyhook:
    """Skyhook damper per corner.

    Parameters
    ----------
    c_sky_Ns_per_m : float
        Skyhook damping per corner (N s/m at the wheel).
    vehicle : VehicleParams, optional
        For the corner positions and the torque limit (default: the paper's car).
    """

    name = "skyhook"

    def __init__(self, c_sky_Ns_per_m: float = 4000.0, vehicle: VehicleParams | None = None):
        if not (np.isfinite(c_sky_Ns_per_m) and c_sky_Ns_per_m >= 0):
            raise ValueError(f"c_sky_Ns_per_m = {c_sky_Ns_per_m!r} must be >= 0")
        vp = vehicle or VehicleParams()
        self.c = float(c_sky_Ns_per_m)
        af, ar = vp.front.cg_to_axle_m, vp.rear.cg_to_axle_m
        tf, tr = vp.front.track_m / 2, vp.rear.track_m / 2
        self.x = np.array([af, af, -ar, -ar])
        self.y = np.array([tf, -tf, tr, -tr])
        self.limit = vp.actuator.peak_torque_Nm

    def reset(self, control_period_s: float) -> None:
        pass

    def step(self, meas: Measurements) -> np.ndarray:
        v = meas.heave_vel - self.x * meas.pitch_rate + self.y * meas.roll_rate
        torque = np.asarray(meas.beta) * (-self.c * v)
        return np.clip(torque, -self.limit, self.limit)


_HVEL, _PRATE, _RRATE = (MEAS_INDEX["heave_vel"], MEAS_INDEX["pitch_rate"],
                         MEAS_INDEX["roll_rate"])
_BETA = MEAS_INDEX["beta"].start


# not cached: numba's cache of a file imported by path is tied to how it was imported
# (a module imported without a sys.modules entry leaves a cache that cannot be reloaded)
@numba.cfunc(LAW_SIGNATURE)
def skyhook_law(mv_p, f_p, i_p, out_p):
    """:meth:`Skyhook.step` on the measurement vector; ``f`` = [c_sky, limit, x(4), y(4)]."""
    mv = numba.carray(mv_p, N_MEAS)
    f = numba.carray(f_p, 10)
    out = numba.carray(out_p, 4)
    c, lim = f[0], f[1]
    for i in range(4):
        v = mv[_HVEL] - f[2 + i] * mv[_PRATE] + f[6 + i] * mv[_RRATE]
        t = mv[_BETA + i] * (-c * v)
        out[i] = min(max(t, -lim), lim)  # np.clip
    return 0


class _SkyhookLaw:
    """The compiled law's handle: the C function, its buffers; no state to store."""

    function = LAW_CTYPE(skyhook_law.address)

    def __init__(self, s: Skyhook):
        self.f = np.concatenate([[s.c, s.limit], s.x, s.y]).astype(float)
        self.i = np.zeros(1, dtype=np.int64)

    def store(self) -> None:
        pass


class SkyhookCompiled(Skyhook):
    """:class:`Skyhook` with its law compiled (runs in the compiled loop)."""

    name = "skyhook-compiled"

    def compiled_law(self) -> _SkyhookLaw:
        return _SkyhookLaw(self)
