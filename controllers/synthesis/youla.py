"""Youla (Q) parameterization of every stabilizing controller of the stable linear car.

The passive linear car with the actuator torque lag is stable, so every LTI
controller ``F_dem = K y`` that stabilizes it is ``K = Q (I + G_yu Q)^-1`` with
``Q`` stable (Youla, Jabr & Bongiorno 1976; Boyd & Barratt, *Linear Controller
Design: Limits of Performance*, 1991, ch. 7), and the nominal closed loop is
*affine* in ``Q``: the demand is ``F_dem = Q y_0`` with ``y_0`` the passive car's
measurement. Convex specifications on the nominal loop (RMS on an ISO road, band
PSDs) are then convex in ``Q``. At a perturbed car ``G_d`` the demand is
``(I + Q dG)^-1 Q y_0,d`` with ``dG = G_yu - G_yu,d`` (not affine; its derivative
in ``Q`` is exact and used by ``tools/convex_design.py``).

``Q`` is a finite sum of Laguerre functions (orthonormal in H2, complete):
``phi_k(s) = sqrt(2a)/(s+a) ((s-a)/(s+a))^k`` for a few poles ``a``, plus a
constant. Used to bound what *any* LTI controller with the given measurements
can do to the linear car (docs/weights.md, "What a linear controller can do").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control as ct
import numpy as np

from pals_mj.controllers.synthesis.linear_model import CORNERS, OUTPUT_NAMES, full_car_perturbed
from pals_mj.vehicle.linear_equivalent import LinearEquivalentParams

__all__ = ["laguerre_basis", "QDesign", "q_system", "car_force_to_outputs", "controller_from_q"]

_FORCE_INPUTS = slice(6, 10)
"""Columns of :func:`full_car_perturbed`'s inputs that are the delivered forces F_RC."""


def laguerre_basis(omega: np.ndarray, poles_hz: Sequence[float], n_each: int) -> np.ndarray:
    """``(len(omega), 1 + len(poles_hz) * n_each)`` values: 1, then each pole's chain."""
    if n_each < 1 or not poles_hz or min(poles_hz) <= 0:
        raise ValueError(f"need n_each >= 1 and poles_hz > 0, got {n_each}, {poles_hz}")
    s = 1j * np.asarray(omega, dtype=float)
    cols = [np.ones_like(s)]
    for p in poles_hz:
        a = 2 * np.pi * float(p)
        for k in range(n_each):
            cols.append(np.sqrt(2 * a) / (s + a) * ((s - a) / (s + a)) ** k)
    return np.array(cols).T


@dataclass(frozen=True)
class QDesign:
    """``Q(s) = sum_k X[:, :, k] phi_k(s)`` (4 demands x measurements).

    Attributes
    ----------
    X : ndarray
        ``(4, n_meas, 1 + len(poles_hz) * n_each)`` coefficients (N per measurement unit).
    poles_hz : tuple of float
    n_each : int
    meas : tuple of str
        Measured car outputs (names of :data:`OUTPUT_NAMES`, e.g. ``"zdd_s"``).
    """

    X: np.ndarray
    poles_hz: tuple[float, ...]
    n_each: int
    meas: tuple[str, ...]

    def __post_init__(self):
        nb = 1 + len(self.poles_hz) * self.n_each
        if self.X.shape != (4, len(self.meas), nb):
            raise ValueError(f"X has shape {self.X.shape}, expected {(4, len(self.meas), nb)}")
        bad = [m for m in self.meas if m not in OUTPUT_NAMES]
        if bad:
            raise ValueError(f"meas {bad} not among the car outputs {OUTPUT_NAMES}")

    def response(self, omega: np.ndarray) -> np.ndarray:
        """``(len(omega), 4, n_meas)`` values of ``Q(j omega)``."""
        return np.einsum("amk,fk->fam", self.X, laguerre_basis(omega, self.poles_hz, self.n_each))


def _chain(p_hz: float, n: int) -> ct.StateSpace:
    """One input, ``n`` outputs: the Laguerre functions of pole ``p_hz`` (n states)."""
    a = 2 * np.pi * p_hz
    # x_0 = u/(s+a), x_k = (s-a)/(s+a) x_{k-1}  <=>  x_k' = -a x_k - 2a sum_{j<k} x_j + u
    A = -a * np.eye(n) - 2 * a * np.tril(np.ones((n, n)), -1)
    return ct.ss(A, np.ones((n, 1)), np.sqrt(2 * a) * np.eye(n), np.zeros((n, 1)))


def q_system(q: QDesign) -> ct.StateSpace:
    """A state-space realization of ``Q`` (``n_meas * len(poles) * n_each`` states)."""
    chains = [_chain(p, q.n_each) for p in q.poles_hz]
    blocks = [c for _m in q.meas for c in chains]
    big = ct.append(*blocks)
    ny, ng, ne = len(q.meas), len(chains), q.n_each
    b_in = np.zeros((ny * ng, ny))
    c_out = np.zeros((4, ny * ng * ne))
    for m in range(ny):
        for g in range(ng):
            b_in[m * ng + g, m] = 1.0
            for k in range(ne):
                c_out[:, (m * ng + g) * ne + k] = q.X[:, m, 1 + g * ne + k]
    return ct.ss(big.A, big.B @ b_in, c_out @ big.C, c_out @ big.D @ b_in + q.X[:, :, 0])


def car_force_to_outputs(
    lep: LinearEquivalentParams,
    outputs: Sequence[str],
    delta: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    actuator_lag: bool = True,
) -> ct.StateSpace:
    """Demanded forces ``F_dem`` (N, 4) -> car ``outputs``, through the torque lag."""
    car = full_car_perturbed(lep, *delta, warp_leak=1e-6)
    rows = [OUTPUT_NAMES.index(o) for o in outputs]
    g = ct.ss(car.A, car.B[:, _FORCE_INPUTS], car.C[rows], car.D[rows][:, _FORCE_INPUTS])
    if not actuator_lag:
        return g
    from pals_mj.controllers.synthesis.plant import actuator_lag as lag_of

    return g * ct.append(*([lag_of(lep)] * 4))


def controller_from_q(lep: LinearEquivalentParams, q: QDesign) -> ct.StateSpace:
    """``K = Q (I + G_yu Q)^-1`` for the nominal car, inputs ``y_<meas>``, outputs
    ``F_RC_dem_<corner>`` (N) as the runtime's controller files."""
    g = car_force_to_outputs(lep, q.meas)
    k = ct.feedback(q_system(q), g, sign=-1)
    k = ct.minreal(k, tol=1e-7, verbose=False)
    return ct.ss(k.A, k.B, k.C, k.D, inputs=[f"y_{m}" for m in q.meas],
                 outputs=[f"F_RC_dem_{c}" for c in CORNERS])
