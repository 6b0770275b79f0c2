"""Run metrics: RMS, peak-to-peak, Welch PSD and its value at 4 Hz (paper Sec. IV)."""

from __future__ import annotations

import numpy as np
from scipy import signal

from pals_mj.vehicle.params import CORNERS

__all__ = ["rms", "peak_to_peak", "welch_psd", "psd_at", "summary"]


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x * x)))


def peak_to_peak(x: np.ndarray) -> float:
    return float(np.ptp(np.asarray(x, float)))


def welch_psd(x: np.ndarray, dt: float, segment_s: float = 4.0):
    """One-sided Welch PSD (units^2/Hz) with Hann windows of ``segment_s`` seconds."""
    x = np.asarray(x, float)
    nper = min(len(x), max(16, int(round(segment_s / dt))))
    return signal.welch(x, fs=1.0 / dt, nperseg=nper, detrend="constant")


def psd_at(x: np.ndarray, dt: float, f_hz: float = 4.0, segment_s: float = 4.0) -> float:
    """Welch PSD interpolated at ``f_hz``."""
    f, p = welch_psd(x, dt, segment_s)
    return float(np.interp(f_hz, f, p))


def summary(signals: dict[str, np.ndarray]) -> dict:
    """The metrics written to metrics.json for one run."""
    t = signals["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    out: dict = {"duration_s": float(t[-1] - t[0]) if len(t) else 0.0}
    for k in ("heave_acc", "pitch_acc", "roll_acc", "pitch", "roll"):
        out[k] = {"rms": rms(signals[k]), "p2p": peak_to_peak(signals[k])}
        if len(t) > 64:
            out[k]["psd_4hz"] = psd_at(signals[k], dt)
    for k in ("tire_defl", "susp_defl", "rocker_torque", "tire_load"):
        out[k] = {
            c: {"rms": rms(signals[k][:, i] - signals[k][0, i] * (k == "tire_load")),
                "p2p": peak_to_peak(signals[k][:, i]),
                "min": float(signals[k][:, i].min()), "max": float(signals[k][:, i].max())}
            for i, c in enumerate(CORNERS)
        }
    out["loop_gap_max_m"] = float(np.max(signals["loop_gap"]))
    out["min_tire_load_N"] = float(np.min(signals["tire_load"]))
    return out
