"""Regenerate assets/suv_pals.xml from the default parameter set.

    python tools/generate_mjcf.py

tests/test_mjcf.py fails if the shipped file differs from this output.
"""

from __future__ import annotations

from pathlib import Path

from pals_mj.vehicle.mjcf import build_mjcf

ASSET = Path(__file__).resolve().parents[1] / "assets" / "suv_pals.xml"

if __name__ == "__main__":
    ASSET.write_text(build_mjcf())
    print(f"wrote {ASSET}")
