"""PNG summary of one run (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pals_mj.sim.loop import RunResult
from pals_mj.vehicle.params import CORNERS

__all__ = ["plot_run", "envelope", "PLOT_MAX_POINTS"]

#: A line with more samples than this is drawn as its min/max envelope over
#: PLOT_MAX_POINTS / 2 equal buckets (several per pixel column of a panel, so
#: the picture is the same), which keeps the plot's memory independent of the
#: run's length; runs up to 20 s at the 1 kHz log rate are drawn sample by sample.
PLOT_MAX_POINTS = 20_000


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = PLOT_MAX_POINTS
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` itself if it has at most ``max_points`` samples, else the samples at
    each bucket's minimum and maximum, in time order (at most ``max_points``)."""
    n = len(y)
    if n <= max_points:
        return t, y
    b = -(-n // (max_points // 2))  # samples per bucket
    nb = n // b
    head = y[: nb * b].reshape(nb, b)
    base = np.arange(nb) * b
    idx = [base + np.argmin(head, axis=1), base + np.argmax(head, axis=1)]
    if nb * b < n:
        tail = y[nb * b:]
        idx.append(np.array([nb * b + np.argmin(tail), nb * b + np.argmax(tail)]))
    i = np.unique(np.concatenate(idx))
    return t[i], y[i]


def plot_run(result: RunResult, path: str | Path, title: str | None = None) -> Path:
    """Six panels: heave acc, pitch/roll, suspension and tire deflections, tire loads,
    rocker torques. Returns the written path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.signals
    t = s["t"]

    def line(y):  # the envelope of a long record; the positive scale factors come after
        return envelope(t, y)

    fig, ax = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    ax[0, 0].plot(*line(s["heave_acc"]), lw=0.8)
    ax[0, 0].set_ylabel("heave acc z̈_s (m/s²)")
    tp, yp = line(s["pitch"])
    ax[0, 1].plot(tp, np.degrees(yp), label="pitch θ", lw=0.8)
    tr, yr = line(s["roll"])
    ax[0, 1].plot(tr, np.degrees(yr), label="roll φ", lw=0.8)
    ax[0, 1].set_ylabel("angle (deg)")
    ax[0, 1].legend(loc="upper right")
    for j, (key, label, scale) in enumerate(
        [("susp_defl", "suspension defl. Δl_s (mm)", 1e3), ("tire_defl", "tire defl. Δl_t (mm)",
                                                            1e3),
         ("tire_load", "tire load (kN)", 1e-3), ("rocker_torque", "rocker torque (N m)", 1.0)]
    ):
        a = ax[1 + j // 2, j % 2]
        for i, c in enumerate(CORNERS):
            tc, yc = line(s[key][:, i])
            a.plot(tc, yc * scale, lw=0.8, label=c)
        a.set_ylabel(label)
    ax[1, 0].legend(loc="upper right", ncol=4)
    for a in ax[2]:
        a.set_xlabel("time (s)")
    for a in ax.flat:
        a.grid(alpha=0.3)
    meta = result.meta
    fig.suptitle(title or f"{meta.get('controller', '')}, M_s = {meta.get('sprung_mass_kg')} kg")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
