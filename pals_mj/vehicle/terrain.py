"""Put a :class:`pals_mj.roads.Heightfield` into a MuJoCo model (the only MuJoCo-aware road code).

The road generators in :mod:`pals_mj.roads` are pure data; this module adds
their heightfield to an :class:`mujoco.MjSpec` as an ``hfield`` asset and a
static world geom. The geom has ``contype = conaffinity = 0``: tires are force
elements that read the road through :meth:`Heightfield.height_and_slope`,
which returns exactly this geom's surface, so MuJoCo contacts are not needed.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco

from pals_mj.roads import Heightfield

__all__ = ["add_heightfield"]


def add_heightfield(
    spec: mujoco.MjSpec,
    hf: Heightfield,
    name: str = "road",
    rgba: Sequence[float] = (0.42, 0.42, 0.40, 1.0),
    group: int = 0,
) -> None:
    """Add ``hf`` as an hfield asset named ``name`` and a world geom of the same name.

    Parameters
    ----------
    spec : mujoco.MjSpec
        The model being built; modified in place.
    hf : Heightfield
        Elevations (already normalised to [0, 1], MuJoCo's row-major order),
        size and geom position.
    name : str
        Name of both the hfield asset and the geom.
    rgba : sequence of 4 floats
        Geom colour.
    group : int
        Geom group (visibility in viewers and ``mj_ray``'s group filter), 0..5.

    Examples
    --------
    >>> import mujoco
    >>> from pals_mj.roads import bump_profile, heightfield_from_profile
    >>> spec = mujoco.MjSpec()
    >>> add_heightfield(spec, heightfield_from_profile(bump_profile()))
    >>> spec.compile().nhfield
    1
    """
    if len(rgba) != 4:
        raise ValueError(f"rgba = {rgba!r}; allowed: four values in [0, 1]")
    if not 0 <= group <= 5:
        raise ValueError(f"group = {group!r}; allowed range [0, 5]")
    spec.add_hfield(
        name=name,
        size=list(hf.size),
        nrow=hf.nrow,
        ncol=hf.ncol,
        userdata=hf.data.ravel(),  # the array itself: a list would cost 32 B a cell
    )
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=name,
        pos=list(hf.pos_m),
        contype=0,
        conaffinity=0,
        group=group,
        rgba=list(rgba),
    )
