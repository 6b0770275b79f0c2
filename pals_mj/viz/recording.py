"""Rerun recordings of a run: the car in 3D over the road, every signal on sim time.

Everything time-varying is sent in columns (:meth:`rerun.RecordingStream.send_columns`):
one call per signal and one per moving entity, never one ``log`` call per sample.
Static shapes are logged once. No wall-clock ``log_time`` or ``log_tick`` timeline
is written, and the recording id is derived from the data, so the same run gives
the same file. Entity layout and design choices: ``docs/inspection.md``.

Entity layout::

    /world                       ViewCoordinates RIGHT_HAND_Z_UP (static)
    /world/road                  Mesh3D of the heightfield (or a ground quad), static
    /world/car/<body>            Transform3D, world pose of the body, on ``sim_time``
    /world/car/<body>/<geom>     Boxes3D | Capsules3D | Cylinders3D | Ellipsoids3D, static
    /world/car/tendons/<tendon>  LineStrips3D between the tendon's sites, on ``sim_time``
    /signals/<name>              Scalars on ``sim_time`` (corner signals: 4 series FL FR RL RR)
    /meta                        TextDocument: the run's metadata as JSON (static)
"""

from __future__ import annotations

import hashlib
import json
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from pals_mj.sim.loop import RunResult
from pals_mj.vehicle.params import CORNERS
from pals_mj.viz.replay import PoseReplay

__all__ = [
    "TIMELINE",
    "DEFAULT_APP_ID",
    "record_run",
    "signal_entity",
    "body_entity",
    "geom_entity",
    "tendon_entity",
    "default_blueprint",
    "road_mesh",
]

TIMELINE = "sim_time"
"""Name of the rerun timeline (a duration, seconds of simulated time from t = 0)."""
DEFAULT_APP_ID = "pals_mj"
"""Application id of the recordings (the viewer groups recordings and blueprints by it)."""

_SKIP_SIGNALS = ("t", "t_pose", "qpos")
_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # MuJoCo's default geom/tendon rgba
_MAX_ROAD_VERTICES = 200_000


# ----------------------------------------------------------------- entity paths
def signal_entity(name: str) -> str:
    """Entity path of a logged signal, e.g. ``/signals/heave_acc``."""
    return f"/signals/{name}"


def body_entity(body: str) -> str:
    """Entity path of a body (it carries the body's world pose)."""
    return f"/world/car/{body}"


def geom_entity(body: str, geom: str) -> str:
    """Entity path of a geom's static shape under its body."""
    return f"/world/car/{body}/{geom}"


def tendon_entity(tendon: str) -> str:
    """Entity path of a tendon's line strip (world coordinates)."""
    return f"/world/car/tendons/{tendon}"


# ------------------------------------------------------------------- helpers
def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int, prefix: str) -> str:
    n = mujoco.mj_id2name(m, obj, i)
    return n if n else f"{prefix}{i}"


def _rgba(rgba: np.ndarray, matid: int, mat_rgba: np.ndarray) -> np.ndarray:
    """MuJoCo's colour rule: the material's rgba unless the element sets its own."""
    if matid >= 0 and np.allclose(rgba, _DEFAULT_RGBA):
        rgba = mat_rgba[matid]
    return np.clip(np.round(np.asarray(rgba) * 255.0), 0, 255).astype(np.uint8)


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions -> rerun (x, y, z, w); works on (..., 4)."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def _geom_shape(m: mujoco.MjModel, g: int) -> Any | None:
    """The rerun archetype of geom ``g`` in its body's frame (None if not drawable)."""
    gtype = int(m.geom_type[g])
    size = m.geom_size[g]
    pos = m.geom_pos[g]
    q = _xyzw(m.geom_quat[g])
    color = _rgba(m.geom_rgba[g], int(m.geom_matid[g]), m.mat_rgba)
    label = _name(m, mujoco.mjtObj.mjOBJ_GEOM, g, "geom_")
    T = mujoco.mjtGeom
    if gtype == T.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[q], colors=[color],
                          fill_mode="solid", labels=[label], show_labels=False)
    if gtype == T.mjGEOM_CAPSULE:
        # rerun's capsule runs from its translation along +z for `length`.
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, m.geom_quat[g])
        end = pos - R.reshape(3, 3)[:, 2] * size[1]
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[end],
                             quaternions=[q], colors=[color], fill_mode="solid",
                             labels=[label], show_labels=False)
    if gtype == T.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos],
                              quaternions=[q], colors=[color], fill_mode="solid",
                              labels=[label], show_labels=False)
    if gtype == T.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[color],
                               fill_mode="solid", labels=[label], show_labels=False)
    if gtype == T.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], centers=[pos], quaternions=[q],
                               colors=[color], fill_mode="solid", labels=[label],
                               show_labels=False)
    return None


def road_mesh(
    m: mujoco.MjModel,
    *,
    x_range: tuple[float, float] = (-20.0, 200.0),
    max_vertices: int = _MAX_ROAD_VERTICES,
) -> rr.Mesh3D | None:
    """The road surface as a rerun mesh, in world coordinates.

    Parameters
    ----------
    m : mujoco.MjModel
        The run's model. Its geom ``road`` (a heightfield) is meshed; failing
        that, its plane ``ground`` becomes a quad over ``x_range``.
    x_range : (float, float)
        World x extent of the quad for a flat ground plane (m).
    max_vertices : int
        Heightfields with more vertices are decimated by an integer stride along
        each axis (the first and last row and column are always kept).

    Returns
    -------
    rerun.Mesh3D or None
        None if the model has neither geom.
    """
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "road")
    if gid >= 0 and m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_HFIELD:
        h = int(m.geom_dataid[gid])
        nrow, ncol = int(m.hfield_nrow[h]), int(m.hfield_ncol[h])
        rx, ry, top, _ = m.hfield_size[h]
        adr = int(m.hfield_adr[h])
        z = m.hfield_data[adr:adr + nrow * ncol].reshape(nrow, ncol) * top
        stride = max(1, int(np.ceil(np.sqrt(nrow * ncol / max_vertices))))
        rows = np.unique(np.r_[np.arange(0, nrow, stride), nrow - 1])
        cols = np.unique(np.r_[np.arange(0, ncol, stride), ncol - 1])
        z = z[np.ix_(rows, cols)]
        x = -rx + 2 * rx * cols / max(ncol - 1, 1)
        y = -ry + 2 * ry * rows / max(nrow - 1, 1)
        X, Y = np.meshgrid(x, y)
        local = np.stack([X, Y, z], axis=-1).reshape(-1, 3)
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, m.geom_quat[gid])
        verts = local @ R.reshape(3, 3).T + m.geom_pos[gid]
        nr, nc = len(rows), len(cols)
        idx = np.arange(nr * nc).reshape(nr, nc)
        a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
        c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
        tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
        # Shade by height so a bump or a rough road reads in the viewer.
        zz = verts[:, 2]
        span = max(float(np.ptp(zz)), 1e-6)
        base = _rgba(m.geom_rgba[gid], int(m.geom_matid[gid]), m.mat_rgba)[:3].astype(float)
        shade = 0.75 + 0.5 * (zz - zz.min()) / span
        colors = np.clip(base[None, :] * shade[:, None], 0, 255).astype(np.uint8)
        return rr.Mesh3D(vertex_positions=verts.astype(np.float32),
                         triangle_indices=tris.astype(np.uint32), vertex_colors=colors)
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    if gid >= 0:
        x0, x1 = x_range
        half_w = 3.0
        z = float(m.geom_pos[gid][2])
        verts = np.array([[x0, -half_w, z], [x1, -half_w, z], [x1, half_w, z], [x0, half_w, z]])
        color = _rgba(m.geom_rgba[gid], int(m.geom_matid[gid]), m.mat_rgba)
        return rr.Mesh3D(vertex_positions=verts, triangle_indices=[[0, 1, 2], [0, 2, 3]],
                         albedo_factor=color)
    return None


def default_blueprint(signal_names: list[str] | None = None) -> rrb.Blueprint:
    """The layout the viewer opens on: the 3D car beside the key plots.

    Parameters
    ----------
    signal_names : list of str, optional
        Signals present in the recording; plots of absent signals are left out.

    Returns
    -------
    rerun.blueprint.Blueprint
        A "ride" tab (3D view, heave acceleration, pitch and roll, tire
        deflections, rocker torques) and an "all signals" tab.
    """
    have = set(signal_names) if signal_names is not None else None

    def present(*names: str) -> list[str]:
        return [signal_entity(n) for n in names if have is None or n in have]

    plots = []
    for title, names in (
        ("heave acceleration (m/s²)", ("heave_acc",)),
        ("pitch, roll (rad)", ("pitch", "roll")),
        ("tire deflection (m)", ("tire_defl",)),
        ("rocker torque, demand (N m)", ("rocker_torque", "torque_demand")),
    ):
        contents = present(*names)
        if contents:
            plots.append(rrb.TimeSeriesView(name=title, origin="/signals", contents=contents))
    ride = rrb.Horizontal(
        rrb.Spatial3DView(name="car", origin="/world"),
        rrb.Vertical(*plots),
        column_shares=[3, 2],
        name="ride",
    )
    every = rrb.Grid(
        *(rrb.TimeSeriesView(name=n, origin=signal_entity(n))
          for n in (sorted(have) if have is not None else [])),
        name="all signals",
    )
    return rrb.Blueprint(
        rrb.Tabs(ride, every, active_tab=0) if have else ride,
        rrb.TimePanel(timeline=TIMELINE, state="expanded"),
        collapse_panels=False,
    )


def _recording_id(result: RunResult) -> str:
    """A UUID derived from the run's data, so that re-recording a run is reproducible."""
    h = hashlib.sha256()
    for k in sorted(result.signals):
        a = np.ascontiguousarray(result.signals[k])
        h.update(k.encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    h.update(json.dumps(result.meta, sort_keys=True, default=str).encode())
    return str(uuid.UUID(bytes=h.digest()[:16], version=4))


def _plot_signals(signals: Mapping[str, np.ndarray]) -> list[str]:
    n = len(signals["t"])
    out = []
    for k, v in signals.items():
        a = np.asarray(v)
        if k in _SKIP_SIGNALS or a.ndim not in (1, 2) or a.shape[0] != n:
            continue
        if not np.issubdtype(a.dtype, np.number):
            continue
        if a.size and np.all(np.isnan(a)):  # a signal the run's models do not produce
            continue
        out.append(k)
    return out


# ------------------------------------------------------------------- record
def record_run(
    result: RunResult,
    path: str | Path,
    model: mujoco.MjModel,
    *,
    pose_rate_hz: float = 50.0,
    app_id: str = DEFAULT_APP_ID,
    recording_id: str | None = None,
    blueprint: rrb.Blueprint | None = None,
) -> Path:
    """Write a rerun recording (``.rrd``) of a finished run.

    Parameters
    ----------
    result : RunResult
        The run (``Simulation.run()`` or :func:`pals_mj.outputs.load_run`). Every
        numeric signal with one value (or one row) per log time ``t`` is
        plotted; ``qpos`` at ``t_pose`` drives the 3D scene.
    path : str or Path
        Output file; its folder is created.
    model : mujoco.MjModel
        The model the run used (same ``nq``): its geoms, tendons and road are drawn.
    pose_rate_hz : float
        Rate of the 3D poses (display rate); the saved poses are decimated by
        an integer stride, never interpolated. Capped by the saved pose rate.
    app_id : str
        Rerun application id.
    recording_id : str, optional
        Rerun recording id; by default a UUID hashed from the run's data, so
        the same run always gives the same id.
    blueprint : rerun.blueprint.Blueprint, optional
        Viewer layout; default :func:`default_blueprint`.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ValueError
        If ``model`` does not match the run's ``qpos`` or ``pose_rate_hz`` is not positive.

    Examples
    --------
    >>> from pals_mj.controllers.runtime.passive import PassiveController
    >>> from pals_mj.sim import SimConfig, Simulation
    >>> sim = Simulation(controller=PassiveController(),
    ...                  config=SimConfig(duration_s=0.2, settle_s=0.1))
    >>> p = record_run(sim.run(), "/tmp/doc_run.rrd", model=sim.model)
    >>> p.suffix
    '.rrd'
    """
    s = result.signals
    qpos = np.asarray(s["qpos"])
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(
            f"result qpos has shape {qpos.shape}; the model expects (n_pose, {model.nq})"
        )
    if not (np.isfinite(pose_rate_hz) and pose_rate_hz > 0):
        raise ValueError(f"pose_rate_hz = {pose_rate_hz!r} must be > 0")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = _plot_signals(s)
    rec = rr.RecordingStream(app_id, recording_id=recording_id or _recording_id(result),
                             send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(str(path), default_blueprint=blueprint or default_blueprint(names))
    try:
        _log_static(rec, result, model)
        _log_poses(rec, s, model, pose_rate_hz)
        _log_signals(rec, s, names)
        rec.flush()
    finally:
        rec.disconnect()
    return path


def _log_static(rec: rr.RecordingStream, result: RunResult, m: mujoco.MjModel) -> None:
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    x = np.asarray(result.signals.get("x", [0.0]))
    mesh = road_mesh(m, x_range=(float(np.min(x)) - 10.0, float(np.max(x)) + 10.0))
    if mesh is not None:
        rec.log("/world/road", mesh, static=True)
    rec.log("/meta", rr.TextDocument(json.dumps(result.meta, indent=2, default=str),
                                     media_type="text/markdown"), static=True)
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        if b == 0:
            continue  # world geoms: the road, drawn as a mesh above
        shape = _geom_shape(m, g)
        if shape is None:
            continue
        body = _name(m, mujoco.mjtObj.mjOBJ_BODY, b, "body_")
        rec.log(geom_entity(body, _name(m, mujoco.mjtObj.mjOBJ_GEOM, g, "geom_")), shape,
                static=True)


def _moving_bodies(m: mujoco.MjModel) -> list[int]:
    return sorted({int(b) for b in m.geom_bodyid if b != 0})


def _tendon_sites(m: mujoco.MjModel, t: int) -> list[int]:
    adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
    return [int(m.wrap_objid[j]) for j in range(adr, adr + num)
            if m.wrap_type[j] == mujoco.mjtWrap.mjWRAP_SITE]


def _log_poses(rec: rr.RecordingStream, s: Mapping[str, np.ndarray], m: mujoco.MjModel,
               pose_rate_hz: float) -> None:
    t_pose = np.asarray(s["t_pose"], dtype=float)
    dt = float(np.median(np.diff(t_pose))) if len(t_pose) > 1 else 1.0
    stride = max(1, int(round(1.0 / (pose_rate_hz * dt))))
    idx = np.arange(0, len(t_pose), stride)
    bodies = _moving_bodies(m)
    tendons = [(t, _tendon_sites(m, t)) for t in range(m.ntendon)]
    tendons = [(t, sites) for t, sites in tendons if len(sites) >= 2]
    pos = np.empty((len(idx), len(bodies), 3))
    quat = np.empty((len(idx), len(bodies), 4))
    strips = [np.empty((len(idx), len(sites), 3)) for _, sites in tendons]
    replay = PoseReplay(m, s)
    for k, i in enumerate(idx):
        d = replay.set_index(int(i))
        pos[k] = d.xpos[bodies]
        quat[k] = d.xquat[bodies]
        for j, (_, sites) in enumerate(tendons):
            strips[j][k] = d.site_xpos[sites]
    times = rr.TimeColumn(TIMELINE, duration=t_pose[idx])
    for j, b in enumerate(bodies):
        rec.send_columns(
            body_entity(_name(m, mujoco.mjtObj.mjOBJ_BODY, b, "body_")),
            indexes=[times],
            columns=rr.Transform3D.columns(translation=pos[:, j], quaternion=_xyzw(quat[:, j])),
        )
    for j, (t, _sites) in enumerate(tendons):
        entity = tendon_entity(_name(m, mujoco.mjtObj.mjOBJ_TENDON, t, "tendon_"))
        color = _rgba(m.tendon_rgba[t], int(m.tendon_matid[t]), m.mat_rgba)
        rec.log(entity, rr.LineStrips3D.from_fields(radii=[float(m.tendon_width[t])],
                                                    colors=[color]), static=True)
        rec.send_columns(
            entity,
            indexes=[times],
            columns=rr.LineStrips3D.columns(strips=strips[j]),  # (n, k, 3): numpy fast path
        )


def _log_signals(rec: rr.RecordingStream, s: Mapping[str, np.ndarray],
                 names: list[str]) -> None:
    times = rr.TimeColumn(TIMELINE, duration=np.asarray(s["t"], dtype=float))
    for k in names:
        a = np.asarray(s[k], dtype=float)
        entity = signal_entity(k)
        if a.ndim == 1:
            rec.log(entity, rr.SeriesLines(names=[k]), static=True)
            rec.send_columns(entity, indexes=[times], columns=rr.Scalars.columns(scalars=a))
        else:
            width = a.shape[1]
            labels = list(CORNERS) if width == 4 else [str(i) for i in range(width)]
            rec.log(entity, rr.SeriesLines(names=[f"{k} {c}" for c in labels]), static=True)
            rec.send_columns(
                entity,
                indexes=[times],
                columns=rr.Scalars.columns(scalars=a.ravel()).partition([width] * a.shape[0]),
            )
