"""Linear ride prediction: the closed loop of the linear car with a controller, on an ISO road.

What a controller does to the car, from the linear model, in physical units
(no weights): the spectra of z_s'', theta'', phi'', the deflections and the
rocker torques on an ISO 8608 two-track road at a given speed, at any
payload/damping perturbation. This is what the weight search
(``tools/weight_search.py``) judges designs on, and what the MuJoCo ride tests
compare against (they agree within ~0.1-0.5 dB from 1 to 10 Hz).

Loop (per frequency, all four corners)::

    F_dem = MK(jw) y,   F_RC = L(jw) F_dem  (actuator torque lag, 25 Hz),
    y = [ e_F = -F_RC (delivered),  dl_s,  zdd_s, thdd, phdd ]  (by the controller's names)
    car: [zdd_s, thdd, phdd, dl_s, dl_t] = G_r zr' + G_F F_RC

Road: left and right tracks independent or exponentially coherent (the Scenario
default), rear wheel = front wheel delayed by
``wheelbase / v``; road velocity PSD ``(2 pi f)^2 G_d(n0) n0^2 v / f^2``
(one-sided, m^2/s^2/Hz), i.e. white, ``4 pi^2 G_d(n0) n0^2 v``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control as ct
import numpy as np

from pals_mj.controllers.synthesis.linear_model import CORNERS, full_car_perturbed
from pals_mj.vehicle.linear_equivalent import LinearEquivalentParams

__all__ = [
    "RideResponse",
    "ride_response",
    "road_velocity_psd",
    "two_track_psd",
    "band_mean",
    "band_db",
    "rms_in_band",
    "welch_expected",
    "RIDE_OUTPUTS",
]

RIDE_OUTPUTS: tuple[str, ...] = (
    ("zdd_s", "thdd", "phdd")
    + tuple(f"dl_s_{c}" for c in CORNERS)
    + tuple(f"dl_t_{c}" for c in CORNERS)
    + tuple(f"T_{c}" for c in CORNERS)
)
"""Outputs of :func:`ride_response`: car outputs then demanded rocker torques (N m)."""

_N0 = 0.1


def road_velocity_psd(road_class: str, speed_m_s: float) -> float:
    """One-sided PSD of one track's road vertical velocity ((m/s)^2/Hz), white."""
    from pals_mj.roads.iso8608 import iso8608_gd_n0

    return 4.0 * np.pi**2 * iso8608_gd_n0(road_class) * _N0**2 * float(speed_m_s)


def _freq_resp(sys: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """Frequency response (len(omega), ny, nu) by a Hessenberg-free direct solve."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    out = np.empty((omega.size, c.shape[0], b.shape[1]), dtype=complex)
    if n == 0:
        out[:] = d
        return out
    # eigen-decomposition when diagonalizable and well conditioned, else direct solves
    lam, v = np.linalg.eig(a)
    if np.linalg.cond(v) < 1e8:
        cv = c @ v
        vb = np.linalg.solve(v, b)
        for k, w in enumerate(omega):
            out[k] = (cv / (1j * w - lam)) @ vb + d
        return out
    eye = np.eye(n)
    for k, w in enumerate(omega):
        out[k] = c @ np.linalg.solve(1j * w * eye - a, b) + d
    return out


@dataclass(frozen=True)
class RideResponse:
    """Closed-loop responses from the 4 road velocities, on a frequency grid.

    Attributes
    ----------
    f_hz : ndarray
        Frequencies (Hz).
    H : ndarray
        ``(len(f), len(RIDE_OUTPUTS), 4)`` complex responses to ``zr'`` (FL, FR, RL, RR).
    wheelbase_m : float
    """

    f_hz: np.ndarray
    H: np.ndarray
    wheelbase_m: float

    def index(self, name: str) -> int:
        return RIDE_OUTPUTS.index(name)

    def psd(self, name: str, road_class: str = "C", speed_kmh: float = 100.0,
            coherence: str = "exponential", track_m: float | None = None) -> np.ndarray:
        """One-sided PSD of output ``name`` on the ISO road (units^2/Hz).

        ``coherence``: ``"exponential"`` (the Scenario default, magnitude-squared
        coherence ``C(n) = exp(-2 n track)``, in phase: cross spectrum
        ``sqrt(C) S``) or ``"none"`` (independent tracks); ``track_m`` defaults to
        the car's mean track (:func:`pals_mj.scenario.road_track_m`).
        """
        v = speed_kmh / 3.6
        return two_track_psd(self.H[:, self.index(name), :], self.f_hz, self.wheelbase_m / v,
                             road_velocity_psd(road_class, v), speed_m_s=v,
                             coherence=coherence, track_m=track_m)


def two_track_psd(
    h: np.ndarray,
    f_hz: np.ndarray,
    tau_s: float,
    gv: float,
    *,
    speed_m_s: float,
    coherence: str = "exponential",
    track_m: float | None = None,
) -> np.ndarray:
    """One-sided PSDs of responses ``h`` (``(nf, ..., 4)``, from each corner's zr' in
    corner order FL, FR, RL, RR) on a two-track road of velocity PSD ``gv`` per track.

    The rear wheel sees its front wheel's road ``tau_s`` later (``e^{-j w tau}``,
    exact); left and right tracks are exponentially coherent
    (``C(n) = exp(-2 n track)``, ``n = f / V``, as the Scenario's road,
    docs/roads.md) or independent (``coherence="none"``). The one formula for the
    weight search, the ``--report`` tables and the MuJoCo comparisons.
    """
    f = np.asarray(f_hz, dtype=float)
    ph = np.exp(-2j * np.pi * f * tau_s).reshape((-1,) + (1,) * (h.ndim - 2))
    left = h[..., 0] + h[..., 2] * ph
    right = h[..., 1] + h[..., 3] * ph
    if coherence == "exponential":
        if track_m is None:
            from pals_mj.scenario import road_track_m

            track_m = road_track_m()
        c = np.exp(-2.0 * (f / float(speed_m_s)) * float(track_m))
    elif coherence == "none":
        c = np.zeros_like(f)
    else:
        raise ValueError(f"coherence = {coherence!r} must be 'exponential' or 'none'")
    c = c.reshape(ph.shape)
    cross = 2.0 * np.sqrt(c) * np.real(left * np.conj(right))
    return gv * (np.abs(left) ** 2 + np.abs(right) ** 2 + cross)


def ride_response(
    lep: LinearEquivalentParams,
    controller: ct.StateSpace | None,
    f_hz: np.ndarray,
    *,
    delta: Sequence[float] = (0.0, 0.0, 0.0),
    actuator_lag: bool = True,
    acc_delay_s: float = 0.0,
) -> RideResponse:
    """Closed-loop road responses of the linear car with ``controller`` (None: passive).

    Parameters
    ----------
    lep : LinearEquivalentParams
    controller : control.StateSpace or None
        The implemented controller (``M K``), inputs named as in
        :data:`pals_mj.controllers.plant.MEAS_NAMES` (any subset), 4 force outputs (N).
    f_hz : ndarray
        Frequencies (Hz), > 0.
    delta : (dM, dcf, dcr)
        Normalized perturbation in [-1, 1] (dM = -1, 0, 1 are 2403, 2700, 2997 kg).
    actuator_lag : bool
        Include the actuator torque lag (as in the MuJoCo car).
    acc_delay_s : float
        Pure delay on the acceleration measurements (s); the MuJoCo car's
        accelerometers are one physics step (1 ms) old.
    """
    f = np.asarray(f_hz, dtype=float)
    om = 2 * np.pi * f
    car = full_car_perturbed(lep, *delta, warp_leak=1e-6)
    g = _freq_resp(car, om)  # (nf, 11, 10)
    gr, gf = g[:, :, 0:4], g[:, :, 6:10]
    beta = np.array([lep.beta_m_per_rad[lep.corner(i)] for i in range(4)])
    nf = f.size
    H = np.zeros((nf, len(RIDE_OUTPUTS), 4), dtype=complex)
    if controller is None:
        H[:, :11, :] = gr
        return RideResponse(f, H, lep.a_f_m + lep.a_r_m)
    names = list(controller.input_labels)
    k = _freq_resp(controller, om)  # (nf, 4, ny)
    lag = (
        1.0 / (1j * om / (2 * np.pi * lep.torque_bandwidth_Hz) + 1.0)
        if actuator_lag
        else np.ones(nf)
    )
    # y = Sy car_out + Se F_RC
    car_names = (
        ["y_zdd_s", "y_thdd", "y_phdd"]
        + [f"y_dl_s_{c}" for c in CORNERS]
        + [f"y_dl_t_{c}" for c in CORNERS]
    )
    sy = np.zeros((len(names), 11))
    se = np.zeros((len(names), 4))
    acc_rows = []
    for i, n in enumerate(names):
        if n.startswith("e_F_"):
            se[i, CORNERS.index(n[4:])] = -1.0
        elif n in car_names:
            sy[i, car_names.index(n)] = 1.0
            if car_names.index(n) < 3:
                acc_rows.append(i)
        else:
            raise ValueError(f"controller input {n!r} is not a known measurement")
    eye = np.eye(4)
    for j in range(nf):
        kj = k[j]
        if acc_delay_s and acc_rows:
            kj = kj.copy()
            kj[:, acc_rows] *= np.exp(-1j * om[j] * acc_delay_s)
        # F = lag * K (Sy (gr zr + gf F) + Se F)  ->  (I - lag K (Sy gf + Se)) F = lag K Sy gr zr
        a = eye - lag[j] * kj @ (sy @ gf[j] + se)
        tf_f = np.linalg.solve(a, lag[j] * kj @ sy @ gr[j])  # F_RC per zr'
        H[j, :11, :] = gr[j] + gf[j] @ tf_f
        fdem = tf_f / lag[j]
        H[j, 11:, :] = beta[:, None] * fdem
    return RideResponse(f, H, lep.a_f_m + lep.a_r_m)


def band_mean(f: np.ndarray, p: np.ndarray, lo: float, hi: float) -> float:
    """Mean of a PSD over ``[lo, hi]`` Hz (trapezoid / width)."""
    m = (f >= lo) & (f <= hi)
    return float(np.trapezoid(p[m], f[m]) / (f[m][-1] - f[m][0]))


def band_db(f: np.ndarray, p_ctrl: np.ndarray, p_ref: np.ndarray, lo: float = 3.5,
            hi: float = 4.5) -> float:
    """Reduction (dB, positive = better) of the band-mean PSD against a reference."""
    return 10.0 * np.log10(band_mean(f, p_ref, lo, hi) / band_mean(f, p_ctrl, lo, hi))


def rms_in_band(f: np.ndarray, p: np.ndarray, lo: float, hi: float) -> float:
    """RMS of a signal from its one-sided PSD over ``[lo, hi]`` Hz."""
    m = (f >= lo) & (f <= hi)
    return float(np.sqrt(np.trapezoid(p[m], f[m])))


def welch_expected(
    f_hz: np.ndarray,
    psd: np.ndarray,
    fs_hz: float,
    nperseg: int,
    window: str = "hann",
    span_hz: float = 3.0,
) -> np.ndarray:
    """What a Welch estimate of a process with PSD ``psd`` returns on average.

    A Welch average of windowed periodograms has expectation ``S * K``: the true
    PSD convolved with the window's spectral kernel
    ``K(nu) = |sum_n w_n exp(-j 2 pi nu n / fs)|^2 / (fs sum_n w_n^2)``, which
    integrates to 1 (Welch 1967; Bendat & Piersol, *Random Data*, 11.5). A
    notch narrower than the kernel (a 4 s Hann segment: main lobe +-0.5 Hz) is
    filled in by it; compare a MuJoCo Welch PSD with this, not with ``psd``.

    Parameters
    ----------
    f_hz : ndarray
        Uniform grid (Hz), ascending, starting near 0 (the kernel is truncated at
        the grid's ends).
    psd : ndarray
        One-sided PSD on ``f_hz``.
    fs_hz, nperseg, window
        The Welch estimator's sample rate, segment length and window
        (``scipy.signal.get_window`` name).
    span_hz : float
        Half-width of the kernel kept (its tails beyond are < 1e-6 of the peak for Hann
        at 4 s segments).
    """
    from scipy import signal

    f = np.asarray(f_hz, dtype=float)
    df = np.diff(f)
    if f.size < 3 or not np.allclose(df, df[0], rtol=1e-6, atol=0.0):
        raise ValueError("f_hz must be a uniform grid of at least 3 points")
    step = float(df[0])
    nu = np.arange(-span_hz, span_hz + 0.5 * step, step)
    w = signal.get_window(window, int(nperseg))
    n = np.arange(int(nperseg)) / float(fs_hz)
    kern = np.abs(np.exp(-2j * np.pi * np.outer(nu, n)) @ w) ** 2
    kern /= kern.sum() * step
    return np.convolve(np.asarray(psd, dtype=float), kern * step, mode="same")
