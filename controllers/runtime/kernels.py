"""The built-in schemes as one compiled control law (the compiled control path).

:func:`builtin_law` runs passive, PALS-PID, an LTI controller (PALS-H-inf,
PALS-mu, a controller file) and the two blends on the measurement vector
(:data:`pals_mj.conventions.MEAS_INDEX`), with the same floating-point
operations, in the same order, as their Python ``step`` methods, so either
path gives the same run (tests/test_compiled_loop.py). One law for all
schemes, and the loop calls it through a C function pointer
(:func:`builtin_law_c`, :data:`LAW_SIGNATURE`: the measurement vector, a float
and an int buffer holding the parameters and state, the four demands), so the
compiled loop knows no controller and is compiled and cached once for every
law.

The controllers hand it to the loop through ``compiled_law()``
(:class:`pals_mj.interface.CompiledController`) as a :class:`PackedLaw`: the
buffers hold a copy of the controllers' state (the LTI state, the levelling
references), which :meth:`PackedLaw.store` writes back.
"""

from __future__ import annotations

import numba
import numpy as np

from pals_mj.controllers.runtime.lti import _lti_kernel
from pals_mj.conventions import MEAS_INDEX, N_MEAS
from pals_mj.interface import LAW_CTYPE, LAW_SIGNATURE

__all__ = [
    "LAW_PASSIVE", "LAW_PID", "LAW_LTI", "LAW_BLEND_TRACKED", "LAW_BLEND_FEEDFORWARD",
    "BAD_BETA", "builtin_law", "builtin_law_c", "PackedLaw",
]

LAW_PASSIVE, LAW_PID, LAW_LTI, LAW_BLEND_TRACKED, LAW_BLEND_FEEDFORWARD = range(5)
BAD_BETA = 1
"""Return code of :func:`builtin_law`: a beta that is not positive."""

# Scalar slots of params[0].
_CODE, _LEVELLING, _DT, _PID_LIM, _LTI_LIM = range(5)

_ACC = MEAS_INDEX["heave_acc"]  # heave, pitch, roll acc are consecutive
_PITCH, _ROLL = MEAS_INDEX["pitch"], MEAS_INDEX["roll"]
_PRATE, _RRATE = MEAS_INDEX["pitch_rate"], MEAS_INDEX["roll_rate"]
_PACC, _RACC = MEAS_INDEX["pitch_acc"], MEAS_INDEX["roll_acc"]
_SD = MEAS_INDEX["susp_defl"].start
_RT = MEAS_INDEX["rocker_torque"].start
_BETA = MEAS_INDEX["beta"].start


@numba.njit(cache=True)
def builtin_law(mv, params, out):
    """Torque demands (N m) of a built-in scheme into ``out``; 0, or :data:`BAD_BETA`."""
    sc, gains, ref, pattern, a, b, c, d, sel, x, y, u, xn, fref, tq = params
    code = int(sc[_CODE])
    if code == LAW_PASSIVE:
        for i in range(4):
            out[i] = 0.0
        return 0
    beta = mv[_BETA:_BETA + 4]
    if code != LAW_LTI:
        # PIDAttitudeController.torque_demand
        t_pitch = gains[0] * mv[_PRATE] + gains[1] * mv[_PITCH] + gains[2] * mv[_PACC]
        t_roll = gains[3] * mv[_RRATE] + gains[4] * mv[_ROLL] + gains[5] * mv[_RACC]
        lim = sc[_PID_LIM]
        if sc[_LEVELLING] != 0.0:
            ref[0] = min(lim, max(-lim, ref[0] + sc[_DT] * t_pitch))
            ref[1] = min(lim, max(-lim, ref[1] + sc[_DT] * t_roll))
            t_pitch, t_roll = ref[0], ref[1]
        for i in range(4):
            t = t_pitch * pattern[0, i] + t_roll * pattern[1, i]
            tq[i] = min(max(t, -lim), lim)  # np.clip
        if code == LAW_PID:
            for i in range(4):
                out[i] = tq[i]
            return 0
        for i in range(4):  # PIDAttitudeController.force_reference
            if not beta[i] > 0.0:
                return BAD_BETA
        for i in range(4):
            fref[i] = tq[i] / beta[i]
    else:
        for i in range(4):
            fref[i] = 0.0
    lim = sc[_LTI_LIM]
    bad = _lti_kernel(x, a, b, c, d, sel, mv[_RT:_RT + 4], beta, mv[_SD:_SD + 4],
                      mv[_ACC:_ACC + 3], fref, lim, y, u, xn, out)
    if bad >= 0:
        return BAD_BETA
    if code == LAW_BLEND_FEEDFORWARD:  # BlendedController.step, reference="feedforward"
        for i in range(4):
            t = beta[i] * (u[i] + fref[i])
            out[i] = min(max(t, -lim), lim)
    return 0


# Integer buffer: code, LTI states n, LTI inputs m, length of the float buffer, then
# the m input selectors. Float buffer: the blocks below, in this order.
_I_HEAD = 4


def _float_layout(n: int, m: int) -> list[tuple[str, tuple[int, ...]]]:
    return [("sc", (5,)), ("gains", (6,)), ("ref", (2,)), ("pattern", (2, 4)), ("a", (n, n)),
            ("b", (n, m)), ("c", (4, n)), ("d", (4, m)), ("x", (n,)), ("y", (m,)), ("u", (4,)),
            ("xn", (n,)), ("fref", (4,)), ("tq", (4,))]


@numba.cfunc(LAW_SIGNATURE, cache=True)
def builtin_law_c(mv_p, f_p, i_p, out_p):
    """:func:`builtin_law` behind the C signature: the params are the two buffers."""
    head = numba.carray(i_p, _I_HEAD)
    n, m, nf = head[1], head[2], head[3]
    iv = numba.carray(i_p, _I_HEAD + m)
    f = numba.carray(f_p, nf)
    mv = numba.carray(mv_p, N_MEAS)
    out = numba.carray(out_p, 4)
    o = 0
    sc = f[o:o + 5]
    o += 5
    gains = f[o:o + 6]
    o += 6
    ref = f[o:o + 2]
    o += 2
    pattern = f[o:o + 8].reshape((2, 4))
    o += 8
    # the matrices are stored in Fortran order (the transposes, row-major)
    a = f[o:o + n * n].reshape((n, n)).T
    o += n * n
    b = f[o:o + n * m].reshape((m, n)).T
    o += n * m
    c = f[o:o + 4 * n].reshape((n, 4)).T
    o += 4 * n
    d = f[o:o + 4 * m].reshape((m, 4)).T
    o += 4 * m
    x = f[o:o + n]
    o += n
    y = f[o:o + m]
    o += m
    u = f[o:o + 4]
    o += 4
    xn = f[o:o + n]
    o += n
    fref = f[o:o + 4]
    o += 4
    tq = f[o:o + 4]
    sel = iv[_I_HEAD:_I_HEAD + m]
    return builtin_law(mv, (sc, gains, ref, pattern, a, b, c, d, sel, x, y, u, xn, fref, tq),
                       out)


class PackedLaw:
    """A built-in scheme as a compiled law (:class:`pals_mj.interface.CompiledController`).

    ``function`` is :func:`builtin_law_c` (a ctypes function), ``f`` and ``i`` its
    buffers, holding a copy of the controllers' state; :meth:`store` writes the state
    back (the LTI state, the levelling references), so ``step`` continues where the
    compiled law stopped.
    """

    function = None  # set once, below

    def __init__(self, code: int, pid=None, lti=None):
        from pals_mj.controllers.runtime.pid import PITCH_PATTERN, ROLL_PATTERN

        self._pid, self._lti = pid, lti
        n = lti._abcd[0].shape[0] if lti is not None else 0
        m = len(lti._sel) if lti is not None else 0
        blocks: dict[str, np.ndarray] = {}
        sc = np.zeros(5)
        sc[_CODE] = code
        blocks["sc"] = sc
        if pid is not None:
            g = pid.gains
            blocks["gains"] = np.array([g.pitch_kp, g.pitch_ki, g.pitch_kd, g.roll_kp,
                                        g.roll_ki, g.roll_kd], dtype=float)
            sc[_LEVELLING] = 1.0 if pid.form == "levelling" else 0.0
            sc[_DT] = pid._dt
            sc[_PID_LIM] = pid.torque_limit_Nm
            blocks["ref"] = pid._ref
        blocks["pattern"] = np.vstack([PITCH_PATTERN, ROLL_PATTERN])
        if lti is not None:
            a, b, c, d = lti._abcd
            sc[_LTI_LIM] = lti.torque_limit_Nm
            blocks.update(a=a, b=b, c=c, d=d, x=lti._x)
        layout = _float_layout(n, m)
        self._slices: dict[str, slice] = {}
        parts, o = [], 0
        for name, shape in layout:
            size = int(np.prod(shape))
            self._slices[name] = slice(o, o + size)
            v = blocks.get(name)
            if v is None:
                parts.append(np.zeros(size))
            else:  # matrices in Fortran order (builtin_law_c reads the transposes)
                order = "F" if name in ("a", "b", "c", "d") else "C"
                parts.append(np.asarray(v, dtype=float).reshape(-1, order=order))
            o += size
        self.f = np.ascontiguousarray(np.concatenate(parts))
        sel = np.asarray(lti._sel, dtype=np.int64) if lti is not None else np.zeros(0, np.int64)
        self.i = np.concatenate([np.array([code, n, m, self.f.size], dtype=np.int64), sel])

    def store(self) -> None:
        """Write the compiled law's state back into the controllers."""
        if self._pid is not None:
            self._pid._ref[:] = self.f[self._slices["ref"]]
        if self._lti is not None:
            self._lti._x[:] = self.f[self._slices["x"]]


PackedLaw.function = LAW_CTYPE(builtin_law_c.address)
