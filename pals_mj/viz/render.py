"""Offscreen MP4 of a run: saved poses replayed through :class:`mujoco.Renderer`.

Rendering replays the ``qpos`` a run saved (``t_pose``); it never re-simulates.
Frames are streamed to :class:`mediapy.VideoWriter` (ffmpeg), so a long run never
sits in memory. On a machine without a display the OpenGL context comes from EGL
(``MUJOCO_GL=egl``; on a CPU, Mesa's llvmpipe): this module sets ``MUJOCO_GL=egl``
when the variable is unset, *before* it imports mujoco, and turns a missing EGL
into :class:`RenderBackendError`, whose message names the Debian packages.

Two presets (measured in ``docs/bench_inspection.md``):

``fast``
    no shadows, reflections, skybox or multisampling: well above 30 fps at
    640x480 on llvmpipe.
``pretty``
    shadows, a reflective chequered road, a skybox and 4x multisampling.
"""

from __future__ import annotations

import os
import sys

if "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from functools import lru_cache  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pals_mj.sim.log import RunResult  # noqa: E402
from pals_mj.viz.replay import PoseReplay

__all__ = [
    "RENDER_PACKAGES",
    "PRESETS",
    "Preset",
    "CameraSpec",
    "RenderBackendError",
    "RenderInfo",
    "render_run",
    "scene_model",
    "frame_times",
    "open_renderer",
]

RENDER_PACKAGES = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "ffmpeg")
"""Debian packages offscreen rendering needs (EGL, Mesa's llvmpipe driver, the encoder)."""


class RenderBackendError(RuntimeError):
    """No usable OpenGL context (EGL missing or unusable) or no video encoder."""


def _backend_help(detail: str) -> str:
    return (
        f"offscreen rendering is not available: {detail}\n"
        f"  pals render needs an OpenGL context from EGL (set MUJOCO_GL=egl before Python "
        f"imports mujoco; now MUJOCO_GL={os.environ.get('MUJOCO_GL', '<unset>')!r}) and ffmpeg.\n"
        f"  On Debian/Ubuntu install: apt-get install -y {' '.join(RENDER_PACKAGES)}\n"
        f"  (Mesa's llvmpipe renders on the CPU; no GPU is needed.)"
    )


@dataclass(frozen=True, kw_only=True)
class Preset:
    """Look of a video: what the renderer draws and how."""

    name: str
    shadows: bool
    """Shadow maps from the scene lights."""
    reflection: bool
    """Reflections on reflective materials (the road)."""
    skybox: bool
    """A gradient skybox instead of a black background."""
    multisamples: int
    """Offscreen multisampling (MuJoCo ``offsamples``), 0 = off."""
    encoder_preset: str
    """libx264 speed preset (``ultrafast`` ... ``veryslow``)."""


PRESETS: dict[str, Preset] = {
    "fast": Preset(name="fast", shadows=False, reflection=False, skybox=False, multisamples=0,
                   encoder_preset="veryfast"),
    "pretty": Preset(name="pretty", shadows=True, reflection=True, skybox=True, multisamples=4,
                     encoder_preset="medium"),
}


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    """A camera that follows the chassis in x and y at a fixed height of its target.

    The look-at point keeps the chassis' x, y and a constant z (its height at the
    first frame), so heave and pitch show as motion of the car in the frame.
    """

    distance_m: float = 7.5
    """Distance from the look-at point (m)."""
    azimuth_deg: float = -125.0
    """MuJoCo azimuth of the view direction (deg); -90 looks at the car's left side."""
    elevation_deg: float = -12.0
    """Elevation of the view direction (deg, negative looks down)."""
    lookat_offset_m: tuple[float, float, float] = (0.0, 0.0, -0.15)
    """Offset of the look-at point from the chassis (m, world axes)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance_m) and 0.5 <= self.distance_m <= 100.0):
            raise ValueError(f"distance_m = {self.distance_m!r}; allowed range [0.5, 100]")
        if not -90.0 <= self.elevation_deg <= 90.0:
            raise ValueError(f"elevation_deg = {self.elevation_deg!r}; allowed range [-90, 90]")


@dataclass(frozen=True)
class RenderInfo:
    """What :func:`render_run` wrote."""

    path: Path
    frames: int
    width: int
    """Width of the video in pixels (twice the pane width side by side)."""
    height: int
    fps: float
    wall_s: float
    """Wall time spent rendering and encoding (s)."""

    @property
    def render_fps(self) -> float:
        """Frames written per wall-clock second."""
        return self.frames / self.wall_s if self.wall_s > 0 else float("inf")


# -------------------------------------------------------------------- scene
def _scenario(run: RunResult):
    from pals_mj.scenario import Scenario

    sc = run.meta.get("scenario") or {}
    if not sc:
        raise ValueError(
            "the run carries no scenario (run.json 'scenario'); pass model= with the "
            "MjModel the run used, or render a run folder written by `pals run`"
        )
    fields = {f.name for f in dataclasses.fields(Scenario)}
    return Scenario(**{k: v for k, v in sc.items() if k in fields})


def _dress(spec: mujoco.MjSpec, preset: Preset, width: int, height: int) -> None:
    """Lights, road texture, skybox and offscreen buffer size (visual only)."""
    g = spec.visual.global_
    g.offwidth = max(int(g.offwidth), width)
    g.offheight = max(int(g.offheight), height)
    spec.visual.quality.offsamples = preset.multisamples
    spec.visual.quality.shadowsize = 2048 if preset.shadows else 1024
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.visual.map.znear = 0.02
    light = spec.worldbody.add_light()
    light.name = "render_sun"
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.dir = [0.3, 0.5, -1.0]
    light.diffuse = [0.5, 0.5, 0.5]
    light.castshadow = preset.shadows
    # A chequered road: without texture, a uniform road makes a moving car look parked.
    tex = spec.add_texture()
    tex.name = "render_road"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1 = [0.42, 0.42, 0.40]
    tex.rgb2 = [0.30, 0.30, 0.29]
    tex.width = tex.height = 256
    mat = spec.add_material()
    mat.name = "render_road"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "render_road"
    mat.texuniform = True
    mat.texrepeat = [1.0, 1.0]
    mat.reflectance = 0.15 if preset.reflection else 0.0
    for geom in spec.geoms:
        if geom.name in ("road", "ground"):
            geom.material = "render_road"
            geom.rgba = [1.0, 1.0, 1.0, 1.0]
    if preset.skybox:
        sky = spec.add_texture()
        sky.name = "render_sky"
        sky.type = mujoco.mjtTexture.mjTEXTURE_SKYBOX
        sky.builtin = mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
        sky.rgb1 = [0.62, 0.62, 0.60]
        sky.rgb2 = [0.12, 0.12, 0.12]
        sky.width = sky.height = 256


def scene_model(run: RunResult, preset: str | Preset = "fast", *, width: int = 640,
                height: int = 480) -> mujoco.MjModel:
    """The model a run used, dressed for rendering (lights, road texture, sky).

    The spec :func:`pals_mj.vehicle.model.load_model` compiles (same car at the run's
    payload, same road from the run's scenario) plus visual-only elements, so
    the saved ``qpos`` replays exactly.

    Parameters
    ----------
    run : RunResult
        A run whose ``meta['scenario']`` holds the scenario (run folders do).
    preset : str or Preset
        ``'fast'``, ``'pretty'`` or a :class:`Preset`.
    width, height : int
        Frame size; the model's offscreen buffer is enlarged to fit it.

    Returns
    -------
    mujoco.MjModel
    """
    from pals_mj.vehicle.model import scene_spec

    p = _preset(preset)
    sc = _scenario(run)
    spec = scene_spec(sc.vehicle(), sc.heightfield())
    _dress(spec, p, width, height)
    return spec.compile()


def _preset(preset: str | Preset) -> Preset:
    if isinstance(preset, Preset):
        return preset
    try:
        return PRESETS[preset]
    except KeyError:
        raise ValueError(f"preset = {preset!r}; allowed: {', '.join(PRESETS)}") from None


# ----------------------------------------------------------------- renderer
_WINDOWED = ("", "glfw", "glx", "enable", "enabled", "on", "true", "1")


def _check_backend() -> None:
    """Make sure mujoco renders offscreen; fail early and clearly where it cannot.

    mujoco picks its GL backend from ``MUJOCO_GL`` when it is first imported. If
    it was imported before this module with a windowed backend on a machine
    without a display, and PyOpenGL is not loaded yet, the EGL context class is
    swapped in (what ``MUJOCO_GL=egl`` would have chosen); otherwise this raises.
    """
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # pragma: no cover - layout of other mujoco versions
        return
    chosen = getattr(gl_context, "_MUJOCO_GL", None)
    cls = getattr(gl_context, "GLContext", None)
    if cls is not None and cls.__name__ == "_MissingGLContext":
        err = getattr(gl_context, "_import_error", "unknown import error")
        raise RenderBackendError(_backend_help(
            f"mujoco could not load its OpenGL backend (MUJOCO_GL={chosen!r}): {err}"))
    if cls is not None and cls.__module__.startswith(("mujoco.egl", "mujoco.osmesa")):
        return
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if not (headless and chosen in _WINDOWED):
        return
    if "OpenGL" not in sys.modules and os.environ.get("PYOPENGL_PLATFORM", "egl") == "egl":
        try:
            from mujoco.egl import GLContext as EGLContext
        except Exception as e:  # libEGL missing or unusable
            raise RenderBackendError(_backend_help(f"{type(e).__name__}: {e}")) from None
        gl_context.GLContext = EGLContext
        return
    raise RenderBackendError(_backend_help(
        f"mujoco was imported with MUJOCO_GL={chosen or '<unset>'!r} (a windowed backend) "
        "on a machine without a display; export MUJOCO_GL=egl before starting Python"))


def open_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A :class:`mujoco.Renderer`, or :class:`RenderBackendError` with what to install.

    The caller must ``close()`` it (or use it as a context manager).

    Parameters
    ----------
    model : mujoco.MjModel
        The scene; its ``offwidth``/``offheight`` must fit the frame.
    width, height : int
        Frame size in pixels.

    Returns
    -------
    mujoco.Renderer
    """
    _check_backend()
    gw, gh = model.vis.global_.offwidth, model.vis.global_.offheight
    if width > gw or height > gh:
        raise ValueError(
            f"frame {width}x{height} exceeds the model's offscreen buffer {gw}x{gh} "
            "(<visual><global offwidth offheight>)"
        )
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # EGL/GL failures come as ImportError, RuntimeError, GLError...
        raise RenderBackendError(_backend_help(f"{type(e).__name__}: {e}")) from None


# ------------------------------------------------------------------ overlay
@lru_cache(maxsize=4)
def _font(px: int):
    from matplotlib import font_manager
    from matplotlib.ft2font import FT2Font

    f = FT2Font(font_manager.findfont("DejaVu Sans Mono"))
    f.set_size(px, 72)
    return f


def _draw_text(frame: np.ndarray, text: str, x: int, y: int, px: int) -> None:
    """Alpha-blend white ``text`` on a dark box into ``frame`` (in place) at (x, y)."""
    f = _font(px)
    f.set_text(text, 0.0)
    f.draw_glyphs_to_bitmap(antialiased=True)
    glyphs = np.asarray(f.get_image(), dtype=np.float32) / 255.0
    h, w = glyphs.shape
    pad = max(2, px // 4)
    y0, x0 = max(0, y - pad), max(0, x - pad)
    y1, x1 = min(frame.shape[0], y + h + pad), min(frame.shape[1], x + w + pad)
    box = frame[y0:y1, x0:x1].astype(np.float32)
    box *= 0.45
    gh, gw = min(h, frame.shape[0] - y), min(w, frame.shape[1] - x)
    if gh > 0 and gw > 0:
        a = glyphs[:gh, :gw, None]
        sub = box[y - y0:y - y0 + gh, x - x0:x - x0 + gw]
        sub[:] = sub * (1.0 - a) + 255.0 * a
    frame[y0:y1, x0:x1] = box.astype(np.uint8)


# ------------------------------------------------------------------- replay
def frame_times(t_pose: np.ndarray, fps: float, t_end: float | None = None) -> np.ndarray:
    """Times of the video frames: ``k / fps`` from the first saved pose to the last.

    Parameters
    ----------
    t_pose : ndarray
        Times of the saved poses (s).
    fps : float
        Frame rate.
    t_end : float, optional
        Last time to show (s); default the last saved pose.

    Returns
    -------
    ndarray
        ``floor((t_end - t0) * fps) + 1`` times.
    """
    t0 = float(t_pose[0])
    t1 = float(t_pose[-1]) if t_end is None else min(float(t_end), float(t_pose[-1]))
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(n) / fps


def _label(run: RunResult) -> str:
    sc = run.meta.get("scenario") or {}
    ctrl = run.meta.get("controller") or sc.get("controller") or "?"
    parts = [str(ctrl)]
    if sc.get("road"):
        road = sc["road"] + (f" {sc.get('road_class')}" if sc["road"] == "iso8608" else "")
        parts.append(f"{road}, {sc.get('speed_kmh', 0):g} km/h")
    if run.meta.get("sprung_mass_kg"):
        parts.append(f"{run.meta['sprung_mass_kg']:g} kg")
    return "  |  ".join(parts)


def _as_run(run: RunResult | str | Path) -> RunResult:
    if isinstance(run, RunResult):
        return run
    from pals_mj.outputs import load_run

    p = Path(run)
    if not (p / "timeseries.npz").is_file():
        raise FileNotFoundError(f"{p} is not a run folder (no timeseries.npz); write one with "
                                "`pals run --out DIR`")
    return load_run(p)


def render_run(
    run: RunResult | str | Path,
    out_mp4: str | Path,
    *,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    preset: str | Preset = "fast",
    side_by_side_with: RunResult | str | Path | None = None,
    camera: CameraSpec | None = None,
    t_end: float | None = None,
    model: mujoco.MjModel | None = None,
    other_model: mujoco.MjModel | None = None,
    labels: tuple[str, str] | None = None,
    crf: float = 20.0,
) -> RenderInfo:
    """Render a run (or two runs side by side) to an H.264 MP4, offscreen.

    Parameters
    ----------
    run : RunResult, str or Path
        A run folder written by ``pals run`` or a loaded/returned :class:`RunResult`.
    out_mp4 : str or Path
        Output file; its folder is created.
    width, height : int
        Size of one pane in pixels (even numbers, for the H.264 encoder).
    fps : float
        Video frame rate; poses are interpolated from the saved ones at frame times.
    preset : str or Preset
        ``'fast'`` or ``'pretty'`` (see the module docstring).
    side_by_side_with : RunResult, str or Path, optional
        A second run, shown to the right of the first on its own road (normally
        the same road, another controller); the video is ``2 * width`` wide and
        as long as the shorter run.
    camera : CameraSpec, optional
        The tracking camera; default :class:`CameraSpec()`.
    t_end : float, optional
        Stop at this time (s); default the end of the run.
    model, other_model : mujoco.MjModel, optional
        The models to render with, where a run carries no scenario; by default
        :func:`scene_model` rebuilds them from each run's scenario.
    labels : (str, str), optional
        Overlay captions of the two panes; default controller, road, speed, payload.
    crf : float
        H.264 constant rate factor (lower is better quality).

    Returns
    -------
    RenderInfo

    Raises
    ------
    RenderBackendError
        No EGL/OpenGL context could be made, or ffmpeg is missing; the message
        names the Debian packages and ``MUJOCO_GL``.
    ValueError
        Bad sizes, frame rate or preset, or a run that cannot be rebuilt.
    """
    import mediapy

    p = _preset(preset)
    for name, v in (("width", width), ("height", height)):
        if not (isinstance(v, int) and 16 <= v <= 4096 and v % 2 == 0):
            raise ValueError(f"{name} = {v!r}; allowed: an even integer in [16, 4096]")
    if not (math.isfinite(fps) and 1.0 <= fps <= 240.0):
        raise ValueError(f"fps = {fps!r}; allowed range [1, 240]")
    cam_spec = camera or CameraSpec()
    runs = [_as_run(run)]
    models = [model]
    if side_by_side_with is not None:
        runs.append(_as_run(side_by_side_with))
        models.append(other_model)
    models = [m if m is not None else scene_model(r, p, width=width, height=height)
              for r, m in zip(runs, models, strict=True)]
    if any(m.vis.global_.offwidth < width or m.vis.global_.offheight < height for m in models):
        raise ValueError(f"frame {width}x{height} exceeds a given model's offscreen buffer "
                         "(<visual><global offwidth offheight>)")
    replays = [PoseReplay(m, r.signals) for m, r in zip(models, runs, strict=True)]
    caps = list(labels) if labels is not None else [_label(r) for r in runs]
    t_last = min(float(r.t[-1]) for r in replays)
    times = frame_times(replays[0].t, fps, t_last if t_end is None else min(t_end, t_last))
    out = Path(out_mp4)
    out.parent.mkdir(parents=True, exist_ok=True)
    px = max(9, height // 32)
    opt = mujoco.MjvOption()
    frame = np.zeros((height, width * len(runs), 3), dtype=np.uint8)
    renderers: list[mujoco.Renderer] = []
    t0 = time.perf_counter()
    try:
        for m in models:
            renderers.append(open_renderer(m, width, height))
        cams = []
        for ren, rp in zip(renderers, replays, strict=True):
            f = ren.scene.flags
            f[mujoco.mjtRndFlag.mjRND_SHADOW] = p.shadows
            f[mujoco.mjtRndFlag.mjRND_REFLECTION] = p.reflection
            f[mujoco.mjtRndFlag.mjRND_SKYBOX] = p.skybox
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.distance = cam_spec.distance_m
            cam.azimuth = cam_spec.azimuth_deg
            cam.elevation = cam_spec.elevation_deg
            rp.set(float(times[0]))
            z_look = float(rp.data.xpos[rp.chassis][2])
            cams.append((cam, z_look))
        try:
            writer = mediapy.VideoWriter(out, shape=frame.shape[:2], fps=fps, crf=crf,
                                         ffmpeg_args=["-preset", p.encoder_preset])
            writer.__enter__()
        except Exception as e:
            raise RenderBackendError(_backend_help(f"video encoder: {e}")) from None
        try:
            for t in times:
                for k, (ren, rp, (cam, z_look)) in enumerate(zip(renderers, replays, cams,
                                                                 strict=True)):
                    rp.set(float(t))
                    c = rp.data.xpos[rp.chassis]
                    off = cam_spec.lookat_offset_m
                    cam.lookat[:] = (c[0] + off[0], c[1] + off[1], z_look + off[2])
                    ren.update_scene(rp.data, camera=cam, scene_option=opt)
                    pane = frame[:, k * width:(k + 1) * width]
                    pane[:] = ren.render()
                    _draw_text(pane, caps[k], px // 2 + 2, px // 2 + 2, px)
                    if k == 0:
                        _draw_text(pane, f"t = {t:6.2f} s", px // 2 + 2,
                                   height - 2 * px - 2, px)
                writer.add_image(frame)
        finally:
            writer.__exit__(None, None, None)
    finally:
        for ren in renderers:
            ren.close()
    return RenderInfo(path=out, frames=len(times), width=frame.shape[1], height=height,
                      fps=fps, wall_s=time.perf_counter() - t0)
