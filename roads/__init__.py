"""Road surfaces for pals-mj: ISO 8608 random roads, the paper's bump, flat, sine, CSV.

Pure data generators (no MuJoCo import): a :class:`RoadProfile` holds the left
and right wheel tracks along the distance, :func:`heightfield_from_profile`
lays it out as a MuJoCo :class:`Heightfield` along world +x, and
:meth:`Heightfield.height_and_slope` returns that heightfield's exact surface
for the tire force elements. :func:`pals_mj.terrain.add_heightfield` puts it
into an ``MjSpec``. See ``docs/roads.md``.
"""

from .heightfield import (
    DEFAULT_MAX_CELLS,
    Heightfield,
    HeightfieldSizeError,
    OutsideHeightfieldError,
    heightfield_from_profile,
)
from .iso8608 import (
    DEFAULT_BAND_CYCLES_PER_M,
    ISO8608_CLASSES,
    N0_CYCLES_PER_M,
    Coherence,
    Iso8608Road,
    exponential_coherence,
    iso8608_band_variance,
    iso8608_gd_n0,
    iso8608_profile,
    iso8608_psd,
)
from .profile import RoadError, RoadProfile, Track
from .shapes import (
    BumpTracks,
    bump_height,
    bump_profile,
    csv_profile,
    flat_profile,
    sine_profile,
)

__all__ = [
    "BumpTracks",
    "Coherence",
    "DEFAULT_BAND_CYCLES_PER_M",
    "DEFAULT_MAX_CELLS",
    "Heightfield",
    "HeightfieldSizeError",
    "ISO8608_CLASSES",
    "Iso8608Road",
    "N0_CYCLES_PER_M",
    "OutsideHeightfieldError",
    "RoadError",
    "RoadProfile",
    "Track",
    "bump_height",
    "bump_profile",
    "csv_profile",
    "exponential_coherence",
    "flat_profile",
    "heightfield_from_profile",
    "iso8608_band_variance",
    "iso8608_gd_n0",
    "iso8608_profile",
    "iso8608_psd",
    "sine_profile",
]
