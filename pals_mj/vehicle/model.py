"""Load the car (and its road) as a compiled MuJoCo model.

The design car (``build_mjcf``, identical to ``assets/suv_pals.xml`` for the
default parameters) is at M_nom. Payload is applied through ``mujoco.MjSpec``:
it sits at the sprung-mass centre, so the CoM does not move, and the chassis
inertia scales with the sprung mass (radii of gyration kept) — the same rule
the linear model's mass uncertainty uses (docs/model.md).

A process can keep the models it compiled (:func:`set_model_memo`; every batch
worker does): :func:`load_model` then compiles a parameter set and road once and
hands out copies (``mj_copyModel``, ~1 ms against 20-45 ms a compile), keyed on
everything the model is built from: the whole :class:`VehicleParams` (frozen, compared
field by field) and the heightfield's shape, size, position and elevations.
"""

from __future__ import annotations

import copy
import hashlib
from collections import OrderedDict
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from pals_mj.vehicle import names
from pals_mj.vehicle.mjcf import build_mjcf
from pals_mj.vehicle.params import VehicleParams

__all__ = ["asset_path", "car_spec", "scene_spec", "load_model", "apply_payload",
           "set_model_memo", "model_memo_stats"]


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


_MEMO: OrderedDict[tuple, mujoco.MjModel] = OrderedDict()
_MEMO_STATE = {"size": 0, "hits": 0, "misses": 0}


def set_model_memo(size: int) -> None:
    """Keep up to ``size`` compiled models in this process (least recently used dropped);
    0 turns the memo off and empties it. Off by default; batch workers turn it on."""
    if isinstance(size, bool) or not isinstance(size, int) or size < 0:
        raise ValueError(f"size = {size!r} must be an integer >= 0")
    _MEMO_STATE.update(size=size, hits=0, misses=0)
    while len(_MEMO) > size:
        _MEMO.popitem(last=False)


def model_memo_stats() -> dict[str, int]:
    """``{"size", "models", "hits", "misses"}`` of this process's model memo."""
    return {"size": _MEMO_STATE["size"], "models": len(_MEMO), "hits": _MEMO_STATE["hits"],
            "misses": _MEMO_STATE["misses"]}


def _model_key(vp: VehicleParams, heightfield) -> tuple:
    """Everything :func:`scene_spec` reads: the parameter set (hashable, compared exactly,
    every field) and the road heightfield's geometry and data (by SHA-256)."""
    if heightfield is None:
        return (vp, None)
    data = np.ascontiguousarray(heightfield.data)
    return (vp, (int(heightfield.nrow), int(heightfield.ncol), str(data.dtype),
                 tuple(float(v) for v in heightfield.size),
                 tuple(float(v) for v in heightfield.pos_m),
                 hashlib.sha256(data.tobytes()).hexdigest()))


def load_model(vp: VehicleParams | None = None, heightfield=None) -> mujoco.MjModel:
    """Compile :func:`scene_spec` (the exact model a simulation runs).

    With the memo on (:func:`set_model_memo`), a model compiled before for the same
    parameters and heightfield is copied instead; the copy is the caller's to change
    (a simulation sets its time step), the memo's own model is never handed out.
    """
    vp = vp or VehicleParams()
    if not _MEMO_STATE["size"]:
        return scene_spec(vp, heightfield).compile()
    key = _model_key(vp, heightfield)
    model = _MEMO.get(key)
    if model is None:
        _MEMO_STATE["misses"] += 1
        model = scene_spec(vp, heightfield).compile()
        _MEMO[key] = model
        while len(_MEMO) > _MEMO_STATE["size"]:
            _MEMO.popitem(last=False)
    else:
        _MEMO_STATE["hits"] += 1
        _MEMO.move_to_end(key)
    return copy.copy(model)  # mj_copyModel: a model of its own
