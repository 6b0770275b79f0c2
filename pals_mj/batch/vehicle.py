"""Vehicle-parameter overrides of a batch run: dotted paths into
:class:`~pals_mj.vehicle.params.VehicleParams`, and damper scales.

* ``"front.damper.c_low_Ns_per_m" = 3000.0``, ``"tire.stiffness_N_per_m" = 3.1e5``,
  ``"actuator.peak_torque_Nm" = 300.0``: any field, however deep (the parameter
  set validates the value and names the field);
* ``front_damper_scale``, ``rear_damper_scale``: multiply both slopes of that
  axle's damper curve (its nominal linear slope scales with them);
  ``damper_scale`` both axles.

``sprung_mass_kg`` is a Scenario field, not an override here.
"""

from __future__ import annotations

import dataclasses

from pals_mj.vehicle.params import ParameterError, VehicleParams

__all__ = ["SCALES", "apply_overrides", "check_path"]

SCALES = ("damper_scale", "front_damper_scale", "rear_damper_scale")


def check_path(path: str, base: VehicleParams | None = None) -> type:
    """The type of the field at ``path`` (float, int, str, bool), or ValueError naming it."""
    if path in SCALES:
        return float
    obj = base or VehicleParams()
    parts = path.split(".")
    for i, part in enumerate(parts):
        if not dataclasses.is_dataclass(obj) or part not in {f.name for f in
                                                             dataclasses.fields(obj)}:
            where = ".".join(parts[:i]) or "VehicleParams"
            raise ValueError(f"{path}: {where} has no field {part!r}")
        obj = getattr(obj, part)
    if dataclasses.is_dataclass(obj):
        raise ValueError(f"{path}: is a group of parameters, not one value")
    if path == "sprung_mass_kg":
        raise ValueError(f"{path}: set it as the Scenario field sprung_mass_kg")
    return type(obj)


def _replace_path(obj, parts: list[str], value):
    if len(parts) == 1:
        return dataclasses.replace(obj, **{parts[0]: value})
    child = getattr(obj, parts[0])
    return dataclasses.replace(obj, **{parts[0]: _replace_path(child, parts[1:], value)})


def _scale_damper(vp: VehicleParams, axle: str, k: float) -> VehicleParams:
    if not (isinstance(k, float) and 0.0 < k <= 10.0):
        raise ParameterError(f"{axle}_damper_scale = {k!r} is outside the allowed range (0, 10]")
    a = getattr(vp, axle)
    d = dataclasses.replace(a.damper, c_low_Ns_per_m=a.damper.c_low_Ns_per_m * k,
                            c_high_Ns_per_m=a.damper.c_high_Ns_per_m * k)
    return dataclasses.replace(vp, **{axle: dataclasses.replace(a, damper=d)})


def apply_overrides(overrides: dict, base: VehicleParams | None = None) -> VehicleParams:
    """``base`` (default the paper's car) with the overrides applied (paths first, then the
    damper scales). Raises :class:`ParameterError` (named field) on a bad value."""
    vp = base or VehicleParams()
    for path, value in sorted(overrides.items()):
        if path not in SCALES:
            vp = _replace_path(vp, path.split("."), value)
    for key, axles in (("damper_scale", ("front", "rear")), ("front_damper_scale", ("front",)),
                       ("rear_damper_scale", ("rear",))):
        if key in overrides:
            for a in axles:
                vp = _scale_damper(vp, a, overrides[key])
    return vp
