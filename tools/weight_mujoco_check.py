"""MuJoCo ride-bar rows of comfort-family weight points (docs/weights.md, "The 4 Hz emphasis").

Each point (``weights.comfort_family`` parameters, JSON) is synthesized as the shipped sets
are (H-inf on the nominal plant, the set normalized by its own gamma rounded to 0.1, as
``COMFORT_GAMMAS``), written as a controller file and run on the ride test's scenario and
statistics (``tests/test_ride_performance.py``: class C, 100 km/h, 30 s x seeds 0-2, the
default PMSM drive; the bump 0.05 x 2 m at 20 km/h) at 2403 / 2700 / 2997 kg.

Run::

    .venv/bin/python tools/weight_mujoco_check.py '{"boost2": 3.0}' [more points ...]
        [--base balanced] [--out-dir /tmp/wcheck]

A point is applied on top of ``--base`` (a ``COMFORT_POINTS`` name). Prints one markdown
row per point and payload: 3.5-4.5 Hz dB, a_w CG / driver / rear against passive, W_k
4-8 and 8-12 Hz against passive, worst-corner dynamic tire load against passive, saturated
share, smallest bump-stop margin (rad), RMS torque (N m), bump PTP z_s'' against passive,
and the controller's largest pole real part.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests")]

import test_ride_performance as trp  # noqa: E402

from pals_mj.controllers.io import save_controller  # noqa: E402
from pals_mj.controllers.synthesis import weights as W  # noqa: E402
from pals_mj.controllers.synthesis.hinf import hinf_synthesis  # noqa: E402
from pals_mj.controllers.synthesis.pipeline import synthesize_hinf_controller  # noqa: E402
from pals_mj.controllers.synthesis.plant import generalized_plant  # noqa: E402
from pals_mj.vehicle.linear_equivalent import linear_equivalent  # noqa: E402

SEATS = ("aw_wk_driver", "aw_wk_rear")


def normalized_set(point: dict) -> tuple[W.Weights, float]:
    """The comfort-family set of ``point`` divided by its gamma (rounded to 0.1)."""
    p, st = generalized_plant(linear_equivalent(), weights=W.comfort_family(**point))
    gamma = hinf_synthesis(p, st.nmeas, st.ncon)[2]
    return W.comfort_family(**point, scale=1.0 / round(gamma, 1)), gamma


def figures(controller: str, mass: float) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unstable controller file warns
        r = trp._road_figures(controller, mass)
        r["bump"] = trp._bump_ptp(controller, mass, 0.0)
    return r


def row(label: str, mass: float, r: dict, p: dict, max_re: float) -> str:
    tire = max(r[f"dtlc_{c}"] / p[f"dtlc_{c}"] for c in ("FL", "FR", "RL", "RR"))
    aw = " / ".join(f"{100 * (r[k] / p[k] - 1):+.1f}" for k in ("aw_wk_cg", *SEATS))
    return (f"| {label} | {mass:.0f} | {trp._band_db(r, p):.2f} | {aw} % | "
            f"{r['aw_wk_band_4_8_cg'] / p['aw_wk_band_4_8_cg']:.3f} | "
            f"{r['aw_wk_band_8_12_cg'] / p['aw_wk_band_8_12_cg']:.3f} | {tire:.3f} | "
            f"{100 * r['sat']:.2f} % | {r['margin']:.3f} | {r['torque']:.1f} | "
            f"{100 * (r['bump'] / p['bump'] - 1):+.1f} % | {max_re:+.3g} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", nargs="+", help="JSON objects of comfort_family parameters")
    ap.add_argument("--base", default="balanced", choices=sorted(W.COMFORT_POINTS),
                    help="the named point the parameters are applied to")
    ap.add_argument("--out-dir", type=Path, default=Path("."), help="controller files go here")
    a = ap.parse_args(argv)
    trp.COMFORT_KEYS = (*trp.COMFORT_KEYS, *SEATS)
    a.out_dir.mkdir(parents=True, exist_ok=True)
    passive = {m: figures("passive", m) for m in trp.MASSES}
    print("| point | M_s (kg) | 3.5-4.5 Hz dB | a_w CG / driver / rear | W_k 4-8 | 8-12 | tire "
          "load | saturated | stop margin | RMS torque | bump PTP | K max Re |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |", flush=True)
    for i, text in enumerate(a.points):
        upd = json.loads(text)
        point = {**W.COMFORT_POINTS[a.base], **upd}
        w, gamma = normalized_set(point)
        cf, _ = synthesize_hinf_controller(weights=w)
        path = a.out_dir / f"point{i}_hinf.json"
        save_controller(path, cf)
        max_re = float(np.linalg.eigvals(np.asarray(cf.sys.A)).real.max())
        label = f"{json.dumps(upd)} (gamma {gamma:.1f})"
        for m in trp.MASSES:
            print(row(label, m, figures(str(path), m), passive[m], max_re), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
