"""Load the car (and its road) as a compiled MuJoCo model.

The design car (``build_mjcf``, identical to ``assets/suv_pals.xml`` for the
default parameters) is at M_nom. Payload is applied through ``mujoco.MjSpec``:
it sits at the sprung-mass centre, so the CoM does not move, and the chassis
inertia scales with the sprung mass (radii of gyration kept) — the same rule
the linear model's mass uncertainty uses (docs/model.md).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from pals_mj.vehicle import names
from pals_mj.vehicle.mjcf import build_mjcf
from pals_mj.vehicle.params import VehicleParams

__all__ = ["asset_path", "car_spec", "scene_spec", "load_model", "apply_payload"]


def asset_path(name: str) -> Path:
    """Path of a shipped asset (works from a checkout and from an installed wheel)."""
    p = resources.files("pals_mj.assets").joinpath(name)
    if not p.is_file():
        raise FileNotFoundError(f"asset {name!r} not found in pals_mj.assets")
    return Path(str(p))


def car_spec(vp: VehicleParams | None = None) -> mujoco.MjSpec:
    """MjSpec of the design car for a parameter set."""
    return mujoco.MjSpec.from_string(build_mjcf(vp or VehicleParams()))


def apply_payload(spec: mujoco.MjSpec, vp: VehicleParams) -> None:
    """Set the chassis mass and inertia for ``vp.sprung_mass_kg`` (payload at the CoM)."""
    body = spec.body(names.CHASSIS)
    dm = vp.sprung_mass_kg - vp.sprung_mass_nominal_kg
    body.mass = float(body.mass + dm)
    s = vp.mass_scale
    body.inertia = np.array(
        [vp.roll_inertia_kgm2 * s, vp.pitch_inertia_kgm2 * s, vp.yaw_inertia_kgm2 * s]
    )


def add_flat_ground(spec: mujoco.MjSpec) -> None:
    """Visual ground plane at z = 0 (tires read height from the road query)."""
    g = spec.worldbody.add_geom()
    g.name = "ground"
    g.type = mujoco.mjtGeom.mjGEOM_PLANE
    g.size = [0.0, 0.0, 0.05]
    g.rgba = [0.35, 0.37, 0.35, 1.0]
    g.contype = 0
    g.conaffinity = 0
    light = spec.worldbody.add_light()
    light.name = "sun"
    light.pos = [0.0, 0.0, 30.0]
    light.dir = [0.2, 0.3, -1.0]


def scene_spec(vp: VehicleParams | None = None, heightfield=None) -> mujoco.MjSpec:
    """MjSpec of the car at ``vp``'s payload on flat ground or on a road heightfield.

    ``heightfield`` is a :class:`pals_mj.roads.Heightfield` (pure data) or None.
    Renderers add visual-only elements to this spec before compiling.
    """
    vp = vp or VehicleParams()
    spec = car_spec(vp)
    apply_payload(spec, vp)
    if heightfield is None:
        add_flat_ground(spec)
    else:
        from pals_mj.vehicle.terrain import add_heightfield

        add_heightfield(spec, heightfield)
        light = spec.worldbody.add_light()
        light.name = "sun"
        light.pos = [0.0, 0.0, 30.0]
        light.dir = [0.2, 0.3, -1.0]
    return spec


def load_model(vp: VehicleParams | None = None, heightfield=None) -> mujoco.MjModel:
    """Compile :func:`scene_spec` (the exact model a simulation runs)."""
    return scene_spec(vp, heightfield).compile()
