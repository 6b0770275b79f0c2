"""A scenario: road, speed, payload, duration, controller. Validated at the edge."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .params import ISO_ROAD_CLASSES, ParameterError, VehicleParams, check_range
from .simulation import SimConfig

__all__ = ["Scenario", "ROAD_KINDS"]

ROAD_KINDS = ("flat", "bump", "iso8608")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One run. The car's CoM starts at x = 0 and drives along +x."""

    road: str = "bump"
    """One of 'flat', 'bump' (0.05 m x 2 m raised cosine, paper eq. 20), 'iso8608'."""
    road_class: str = "C"
    """ISO 8608 class A-H (road='iso8608')."""
    bump_height_m: float = 0.05
    bump_length_m: float = 2.0
    bump_start_m: float = 8.0
    """World x where the bump begins (m); the front axle starts at x = a_f."""
    speed_kmh: float = 20.0
    sprung_mass_kg: float = 2700.0
    duration_s: float = 5.0
    seed: int = 0
    """Road seed (iso8608)."""
    controller: str = "passive"
    physics_dt_s: float = 0.001
    control_dt_s: float = 0.001
    road_dx_m: float = 0.05
    """Heightfield spacing along the track (m)."""

    def __post_init__(self) -> None:
        if self.road not in ROAD_KINDS:
            raise ParameterError(f"road = {self.road!r} must be one of {', '.join(ROAD_KINDS)}")
        if self.road_class not in ISO_ROAD_CLASSES:
            raise ParameterError(
                f"road_class = {self.road_class!r} must be one of {', '.join(ISO_ROAD_CLASSES)}"
            )

        def check(name, lo, hi):
            check_range(name, getattr(self, name), lo, hi)

        check("bump_height_m", 0.0, 0.3)
        check("bump_length_m", 0.1, 20.0)
        check("bump_start_m", 2.0, 1e4)
        check("speed_kmh", 0.0, 250.0)
        check("duration_s", 1e-3, 3600.0)
        check("road_dx_m", 0.005, 0.05)
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed = {self.seed!r} must be an integer >= 0")
        VehicleParams().with_payload(self.sprung_mass_kg)  # validates the payload range

    def vehicle(self, base: VehicleParams | None = None) -> VehicleParams:
        return (base or VehicleParams()).with_payload(self.sprung_mass_kg)

    def sim_config(self, **overrides) -> SimConfig:
        kw = dict(
            duration_s=self.duration_s,
            speed_kmh=self.speed_kmh,
            physics_dt_s=self.physics_dt_s,
            control_dt_s=self.control_dt_s,
        )
        kw.update(overrides)
        return SimConfig(**kw)

    def heightfield(self):
        """The road as a heightfield (None for flat), long enough for the run."""
        if self.road == "flat":
            return None
        from .roads import bump_profile, heightfield_from_profile, iso8608_profile

        v = self.speed_kmh / 3.6
        x0, x1 = -10.0, v * self.duration_s + 20.0
        if self.road == "bump":
            prof = bump_profile(
                height_m=self.bump_height_m,
                bump_length_m=self.bump_length_m,
                bump_start_m=self.bump_start_m,
                length_m=max(x1, self.bump_start_m + self.bump_length_m + 10.0) - x0,
                dx_m=min(0.01, self.road_dx_m),
                x_start_m=x0,
            )
        else:
            prof = iso8608_profile(
                self.road_class, seed=self.seed, length_m=x1 - x0, dx_m=self.road_dx_m / 2,
                x_start_m=x0,
            )
        return heightfield_from_profile(prof, dx_m=self.road_dx_m)

    def replace(self, **kw) -> Scenario:
        return dataclasses.replace(self, **kw)
