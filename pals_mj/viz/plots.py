"""PNG summary of one run (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pals_mj.sim.loop import RunResult
from pals_mj.vehicle.params import CORNERS

__all__ = ["plot_run"]


def plot_run(result: RunResult, path: str | Path, title: str | None = None) -> Path:
    """Six panels: heave acc, pitch/roll, suspension and tire deflections, tire loads,
    rocker torques. Returns the written path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.signals
    t = s["t"]
    fig, ax = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    ax[0, 0].plot(t, s["heave_acc"], lw=0.8)
    ax[0, 0].set_ylabel("heave acc z̈_s (m/s²)")
    ax[0, 1].plot(t, np.degrees(s["pitch"]), label="pitch θ", lw=0.8)
    ax[0, 1].plot(t, np.degrees(s["roll"]), label="roll φ", lw=0.8)
    ax[0, 1].set_ylabel("angle (deg)")
    ax[0, 1].legend(loc="upper right")
    for j, (key, label, scale) in enumerate(
        [("susp_defl", "suspension defl. Δl_s (mm)", 1e3), ("tire_defl", "tire defl. Δl_t (mm)",
                                                            1e3),
         ("tire_load", "tire load (kN)", 1e-3), ("rocker_torque", "rocker torque (N m)", 1.0)]
    ):
        a = ax[1 + j // 2, j % 2]
        for i, c in enumerate(CORNERS):
            a.plot(t, s[key][:, i] * scale, lw=0.8, label=c)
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
