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

Cameras (:data:`CAMERAS`, ``pals render --camera NAME``): ``default`` (the
original three-quarter view), ``corner`` (close-up of one wheel, body
translucent), ``side`` (orthographic, along the axle line) and ``chase``. The
rocker torques are drawn as arrows on the rockers (:class:`TorqueMarkers`),
added to the scene as decor geoms after ``update_scene``. See docs/video.md.
"""

from __future__ import annotations

import os
import sys

if "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")

import copy  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from functools import lru_cache  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pals_mj.conventions import CORNERS  # noqa: E402
from pals_mj.sim.log import RunResult  # noqa: E402
from pals_mj.vehicle import names  # noqa: E402
from pals_mj.viz.replay import PoseReplay  # noqa: E402

__all__ = [
    "RENDER_PACKAGES",
    "PRESETS",
    "Preset",
    "CameraSpec",
    "CAMERAS",
    "camera_preset",
    "CameraRig",
    "render_model",
    "TORQUE_ARROW_M",
    "TORQUE_ARROW_WIDTH_M",
    "TORQUE_DISC_M",
    "torque_fraction",
    "torque_arrow_length",
    "torque_disc_radius",
    "torque_color",
    "TorqueMarkers",
    "check_same_road",
    "FrameSource",
    "render_frames",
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
    """A free camera that follows a target (the chassis, or one wheel centre).

    The look-at point keeps the target's x, y and a constant z (the target's
    height at the first frame), so heave, pitch and wheel travel show as motion in
    the frame. With ``follow_yaw`` the azimuth and the x-y offset turn with the
    chassis heading (a chase view stays behind a turning car); without it they
    are in world axes (the original behaviour).
    """

    name: str = "default"
    """Name shown in messages (the :data:`CAMERAS` key for a preset)."""
    target: str = "chassis"
    """``'chassis'``, or a corner ``'FL' 'FR' 'RL' 'RR'``: that wheel's centre site."""
    distance_m: float = 7.5
    """Distance from the look-at point (m); with ``orthographic`` it only places the
    camera (the picture's scale is ``fovy``)."""
    azimuth_deg: float = -125.0
    """MuJoCo azimuth of the view direction (deg): 0 looks along +x (from behind the
    car), -90 looks along -y, i.e. at the car's left side."""
    elevation_deg: float = -12.0
    """Elevation of the view direction (deg, negative looks down)."""
    lookat_offset_m: tuple[float, float, float] = (0.0, 0.0, -0.15)
    """Offset of the look-at point from the target (m; world axes, or heading axes
    with ``follow_yaw``)."""
    follow_yaw: bool = False
    """Turn the azimuth and the offset with the chassis yaw."""
    orthographic: bool = False
    """Parallel projection (MuJoCo ``mjvCamera.orthographic``)."""
    fovy: float | None = None
    """Vertical field of view: degrees for a perspective camera, the height of the
    view in metres for an orthographic one; None keeps the model's (45 deg)."""
    body_alpha: float = 1.0
    """Alpha of the chassis geoms (body shell, cabin) in the *render* model copy:
    below 1 the linkage behind the body shows. The physics model is never changed."""
    wheel_alpha: float = 1.0
    """Alpha of the wheel geoms (tire, rim) in the render model copy: below 1 the
    upright and the arms behind a tire show."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance_m) and 0.5 <= self.distance_m <= 100.0):
            raise ValueError(f"distance_m = {self.distance_m!r}; allowed range [0.5, 100]")
        if not -90.0 <= self.elevation_deg <= 90.0:
            raise ValueError(f"elevation_deg = {self.elevation_deg!r}; allowed range [-90, 90]")
        if self.target != "chassis" and self.target not in CORNERS:
            raise ValueError(f"target = {self.target!r}; allowed: chassis, {', '.join(CORNERS)}")
        for k in ("body_alpha", "wheel_alpha"):
            if not 0.0 <= getattr(self, k) <= 1.0:
                raise ValueError(f"{k} = {getattr(self, k)!r}; allowed range [0, 1]")
        if self.fovy is not None:
            lo, hi = (0.1, 100.0) if self.orthographic else (1.0, 170.0)
            if not (math.isfinite(self.fovy) and lo <= self.fovy <= hi):
                unit = "m (orthographic)" if self.orthographic else "deg"
                raise ValueError(f"fovy = {self.fovy!r}; allowed range [{lo:g}, {hi:g}] {unit}")


def _mirror_corner(spec: CameraSpec, corner: str) -> CameraSpec:
    """The front-left corner view moved to ``corner`` (mirrored left/right, front/rear)."""
    az = spec.azimuth_deg
    ox, oy, oz = spec.lookat_offset_m
    if corner in ("FR", "RR"):
        az, oy = -az, -oy
    if corner in ("RL", "RR"):
        az, ox = 180.0 - az, -ox
    az = (az + 180.0) % 360.0 - 180.0
    return dataclasses.replace(spec, target=corner, azimuth_deg=az, lookat_offset_m=(ox, oy, oz))


CAMERAS: dict[str, CameraSpec] = {
    # The original camera: front-left three-quarter view of the whole car, opaque body.
    "default": CameraSpec(),
    # Close-up of one corner from in front of the axle, inboard and above, looking back
    # and out at the wheel; body and wheels translucent: spring, rocker, pushrod, both
    # wishbones and the upright in front of the tire.
    "corner": CameraSpec(name="corner", target="FL", distance_m=1.6, azimuth_deg=145.0,
                         elevation_deg=-25.0, lookat_offset_m=(0.05, -0.15, 0.05),
                         follow_yaw=True, body_alpha=0.2, wheel_alpha=0.55),
    # Along the axle line from the car's left, low, orthographic (a 3.4 m tall view,
    # 4.5 m wide at 4:3: the wheelbase and both tires at one scale); body and wheels
    # translucent.
    "side": CameraSpec(name="side", distance_m=8.0, azimuth_deg=-90.0, elevation_deg=-3.0,
                       lookat_offset_m=(0.0, 0.0, 0.1), follow_yaw=True, orthographic=True,
                       fovy=3.4, body_alpha=0.3, wheel_alpha=0.4),
    # Behind, a little to the left and above; turns with the car.
    "chase": CameraSpec(name="chase", distance_m=8.0, azimuth_deg=-15.0, elevation_deg=-22.0,
                        lookat_offset_m=(0.0, 0.0, -0.1), follow_yaw=True),
}
"""Camera presets by name (``pals render --camera NAME``)."""


def camera_preset(name: str, *, corner: str | None = None) -> CameraSpec:
    """The :data:`CAMERAS` preset ``name``; ``corner`` picks the wheel of ``'corner'``.

    Raises
    ------
    ValueError
        An unknown name (the message lists the allowed ones) or corner.
    """
    try:
        spec = CAMERAS[name]
    except KeyError:
        raise ValueError(f"camera = {name!r}; allowed: {', '.join(CAMERAS)}") from None
    if corner is not None:
        if name != "corner":
            raise ValueError(f"corner = {corner!r} applies to camera 'corner' only, not {name!r}")
        if corner not in CORNERS:
            raise ValueError(f"corner = {corner!r}; allowed: {', '.join(CORNERS)}")
        if corner != "FL":
            spec = _mirror_corner(spec, corner)
    return spec


def _camera(camera: str | CameraSpec | None) -> CameraSpec:
    if camera is None:
        return CAMERAS["default"]
    if isinstance(camera, CameraSpec):
        return camera
    return camera_preset(camera)


def render_model(model: mujoco.MjModel, camera: str | CameraSpec | None = None) -> mujoco.MjModel:
    """A copy of ``model`` with the camera's visual changes: body alpha, free-camera fovy.

    The chassis geoms get ``rgba`` = their displayed colour (the material's where
    the geom sets none) with alpha ``camera.body_alpha``; ``model`` itself is left
    as it is, so a physics model passed in is never altered.
    """
    spec = _camera(camera)
    m = copy.copy(model)
    if spec.fovy is not None:
        m.vis.global_.fovy = spec.fovy
    m.vis.global_.orthographic = int(spec.orthographic)
    groups = ((spec.body_alpha, (names.CHASSIS,)), (spec.wheel_alpha, names.WHEEL_BODIES))
    for alpha, bodies in groups:
        if alpha >= 1.0:
            continue
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in bodies]
        for g in np.flatnonzero(np.isin(m.geom_bodyid, [i for i in ids if i >= 0])):
            rgba = _geom_color(m, int(g))
            rgba[3] = min(rgba[3], alpha)
            m.geom_rgba[g] = rgba
            m.geom_matid[g] = -1  # the rgba now carries the material's colour
    return m


_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)


def _geom_color(m: mujoco.MjModel, g: int) -> np.ndarray:
    """The colour MuJoCo draws geom ``g`` with: its material's unless it sets its own."""
    mat = int(m.geom_matid[g])
    if mat >= 0 and np.array_equal(m.geom_rgba[g], _DEFAULT_RGBA):
        return m.mat_rgba[mat].astype(np.float32).copy()
    return m.geom_rgba[g].astype(np.float32).copy()


class CameraRig:
    """Places a :class:`mujoco.MjvCamera` from a :class:`CameraSpec` and the current pose.

    Parameters
    ----------
    model : mujoco.MjModel
        The (render) model.
    spec : CameraSpec
        The camera.
    """

    def __init__(self, model: mujoco.MjModel, spec: CameraSpec):
        self.spec = spec
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.CHASSIS)
        self.chassis = cid if cid >= 0 else 1
        self.site = -1
        if spec.target != "chassis":
            self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE,
                                          f"{spec.target}_wheel_center")
            if self.site < 0:
                raise ValueError(f"the model has no site {spec.target}_wheel_center")
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.distance = spec.distance_m
        self.cam.elevation = spec.elevation_deg
        self.cam.orthographic = int(spec.orthographic)
        self.z0: float | None = None

    def target_pos(self, data: mujoco.MjData) -> np.ndarray:
        """World position of the target (chassis frame origin or wheel centre site)."""
        if self.site >= 0:
            return data.site_xpos[self.site].copy()
        return data.xpos[self.chassis].copy()

    def heading(self, data: mujoco.MjData) -> float:
        """Chassis yaw (rad) from its rotation matrix."""
        R = data.xmat[self.chassis]
        return math.atan2(R[3], R[0])

    def update(self, data: mujoco.MjData) -> mujoco.MjvCamera:
        """The camera for the pose in ``data``; the first call fixes the look-at height."""
        s = self.spec
        p = self.target_pos(data)
        if self.z0 is None:
            self.z0 = float(p[2])
        ox, oy, oz = s.lookat_offset_m
        az = s.azimuth_deg
        if s.follow_yaw:
            psi = self.heading(data)
            c, sn = math.cos(psi), math.sin(psi)
            ox, oy = c * ox - sn * oy, sn * ox + c * oy
            az += math.degrees(psi)
        self.cam.lookat[:] = (p[0] + ox, p[1] + oy, self.z0 + oz)
        self.cam.azimuth = az
        return self.cam


# ------------------------------------------------------------ torque marker
TORQUE_ARROW_M = 0.5
"""Length of the rocker-torque arrow at the actuator's peak torque (m)."""
TORQUE_ARROW_WIDTH_M = 0.018
"""Shaft radius of the rocker-torque arrow (m)."""
TORQUE_DISC_M = 0.15
"""Radius of the rocker-torque disc at the actuator's peak torque (m)."""
TORQUE_DISC_THICKNESS_M = 0.004
"""Half-thickness of the disc (m)."""


def torque_fraction(torque_Nm: float, peak_Nm: float) -> float:
    """``u = min(|T| / T_peak, 1)``: the marker's size and colour scale."""
    return min(abs(float(torque_Nm)) / float(peak_Nm), 1.0)


def torque_arrow_length(torque_Nm: float, peak_Nm: float) -> float:
    """Arrow length (m) for a rocker torque: ``TORQUE_ARROW_M * min(|T| / T_peak, 1)``."""
    return TORQUE_ARROW_M * torque_fraction(torque_Nm, peak_Nm)


def torque_disc_radius(torque_Nm: float, peak_Nm: float) -> float:
    """Disc radius (m) for a rocker torque: ``TORQUE_DISC_M * min(|T| / T_peak, 1)``."""
    return TORQUE_DISC_M * torque_fraction(torque_Nm, peak_Nm)


def torque_color(torque_Nm: float, peak_Nm: float, alpha: float = 1.0) -> np.ndarray:
    """RGBA of the marker: yellow ``(1, 0.9, 0)`` at 0, red ``(1, 0, 0)`` at the peak,
    green linear in between: ``(1, 0.9 (1 - u), 0, alpha)``."""
    u = torque_fraction(torque_Nm, peak_Nm)
    return np.array([1.0, 0.9 * (1.0 - u), 0.0, alpha], dtype=np.float32)


class TorqueMarkers:
    """Rocker-torque markers added to a :class:`mujoco.MjvScene` each frame.

    Per corner, at the rocker's hinge anchor: an **arrow** along the hinge axis in
    the direction of the torque vector (right-hand rule: a positive torque, which
    extends the suspension, points along the joint axis), of length
    :func:`torque_arrow_length`, and a translucent **disc** in the rocker's plane of
    rotation (normal to the axis) of radius :func:`torque_disc_radius`, so the
    torque reads in views along the axis too (the arrow is then end-on). Both are
    coloured by :func:`torque_color`. The peak torque is the rocker motor's
    ``forcerange`` in the model (273 N m by default). Torques are the logged
    ``rocker_torque`` signal, interpolated linearly to the frame time.
    """

    DISC_ALPHA = 0.55

    def __init__(self, model: mujoco.MjModel, signals) -> None:
        self.joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                       for j in names.ROCKER_JOINTS]
        acts = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
                for a in names.ROCKER_MOTORS]
        if min(self.joints) < 0 or min(acts) < 0:
            raise ValueError("the model has no rocker joints/motors to draw torques on")
        from pals_mj.vehicle.params import ActuatorParams

        default_peak = ActuatorParams().peak_torque_Nm  # where the motor has no forcerange
        self.peak = np.array([float(np.max(np.abs(model.actuator_forcerange[a]))) or default_peak
                              for a in acts])
        self.t = np.asarray(signals["t"], dtype=float)
        self.torque = np.asarray(signals["rocker_torque"], dtype=float).reshape(len(self.t), -1)

    def torques(self, t: float) -> np.ndarray:
        """Rocker torques at time ``t`` (N m), linear between logged samples."""
        return np.array([np.interp(t, self.t, self.torque[:, c]) for c in range(4)])

    def add(self, scene: mujoco.MjvScene, data: mujoco.MjData, t: float) -> int:
        """Append the markers for time ``t`` to ``scene``; returns how many geoms were added."""
        added = 0
        for c, (j, tq) in enumerate(zip(self.joints, self.torques(t), strict=True)):
            peak = self.peak[c]
            length = torque_arrow_length(tq, peak)
            if length <= 1e-6:
                continue
            a = data.xanchor[j].copy()
            axis = data.xaxis[j].copy()
            h = TORQUE_DISC_THICKNESS_M
            for typ, width, p0, p1, alpha in (
                (mujoco.mjtGeom.mjGEOM_ARROW, TORQUE_ARROW_WIDTH_M, a,
                 a + math.copysign(length, tq) * axis, 1.0),
                (mujoco.mjtGeom.mjGEOM_CYLINDER, torque_disc_radius(tq, peak), a - h * axis,
                 a + h * axis, self.DISC_ALPHA),
            ):
                if scene.ngeom >= scene.maxgeom:
                    return added
                g = scene.geoms[scene.ngeom]
                mujoco.mjv_initGeom(g, typ, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                    torque_color(tq, peak, alpha))
                mujoco.mjv_connector(g, typ, width, p0, p1)
                g.category = mujoco.mjtCatBit.mjCAT_DECOR
                scene.ngeom += 1
                added += 1
        return added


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


#: Scenario fields that define the road a car sees (per road kind), compared by
#: :func:`check_same_road` before two runs are shown side by side.
_ROAD_KEYS = {
    "flat": (),
    "bump": ("bump_height_m", "bump_length_m", "bump_start_m", "road_dx_m"),
    "iso8608": ("road_class", "seed", "road_coherence", "road_dx_m"),
}


def check_same_road(a: RunResult, b: RunResult) -> None:
    """Raise :class:`ValueError` unless two runs drive the same road at the same speed.

    Compared from the runs' scenarios: ``road``, ``speed_kmh``, ``manoeuvre`` and
    the fields of that road kind (:data:`_ROAD_KEYS`). Duration, controller,
    payload and actuator may differ: that is what a comparison is for. (The road
    generators give the same road prefix whatever the run length.) Runs without a
    scenario are not checked.
    """
    sa, sb = a.meta.get("scenario") or {}, b.meta.get("scenario") or {}
    if not sa or not sb:
        return
    road = sa.get("road")
    keys = ("road", "speed_kmh", "manoeuvre") + _ROAD_KEYS.get(
        road, tuple(k for k in sa if k.startswith(("road", "bump")) or k == "seed"))
    diff = [f"{k}: {sa.get(k)!r} vs {sb.get(k)!r}" for k in keys if sa.get(k) != sb.get(k)]
    if diff:
        raise ValueError(
            "the two runs are not on the same road at the same speed (" + "; ".join(diff)
            + "): side by side compares one road; pass same_road=False (pals render "
            "--any-road) to show them anyway")


def _check_size(width, height, fps) -> None:
    for name, v in (("width", width), ("height", height)):
        if not (isinstance(v, int) and 16 <= v <= 4096 and v % 2 == 0):
            raise ValueError(f"{name} = {v!r}; allowed: an even integer in [16, 4096]")
    if not (math.isfinite(fps) and 1.0 <= fps <= 240.0):
        raise ValueError(f"fps = {fps!r}; allowed range [1, 240]")


class FrameSource:
    """The frames of a video (one run, or two side by side), before encoding.

    Validates everything and builds the render models at construction;
    :meth:`frames` opens the renderers, yields ``(height, n_panes * width, 3)``
    uint8 frames and closes them. :func:`render_run` streams these into the
    encoder; tests and notebooks take single frames with :meth:`frames`.
    Parameters are those of :func:`render_run`.
    """

    def __init__(self, run, *, width=640, height=480, fps=30.0, preset="fast",
                 side_by_side_with=None, camera=None, t_end=None, model=None,
                 other_model=None, labels=None, torque_marker=True, same_road=True):
        self.preset = p = _preset(preset)
        _check_size(width, height, fps)
        self.width, self.height, self.fps = width, height, fps
        self.camera = _camera(camera)
        self.runs = [_as_run(run)]
        base = [model]
        if side_by_side_with is not None:
            self.runs.append(_as_run(side_by_side_with))
            base.append(other_model)
            if same_road:
                check_same_road(*self.runs)
        base = [m if m is not None else scene_model(r, p, width=width, height=height)
                for r, m in zip(self.runs, base, strict=True)]
        if any(m.vis.global_.offwidth < width or m.vis.global_.offheight < height
               for m in base):
            raise ValueError(f"frame {width}x{height} exceeds a given model's offscreen buffer "
                             "(<visual><global offwidth offheight>)")
        self.models = [render_model(m, self.camera) for m in base]
        self.replays = [PoseReplay(m, r.signals) for m, r in zip(self.models, self.runs,
                                                                  strict=True)]
        self.markers = [TorqueMarkers(m, r.signals) if torque_marker else None
                        for m, r in zip(self.models, self.runs, strict=True)]
        self.captions = list(labels) if labels is not None else [_label(r) for r in self.runs]
        # Common time span: from the later first pose to the earlier last pose.
        t_first = max(float(rp.t[0]) for rp in self.replays)
        t_last = min(float(rp.t[-1]) for rp in self.replays)
        if t_end is not None:
            t_last = min(t_last, float(t_end))
        if t_last < t_first:
            raise ValueError(f"no common time span: the runs' poses overlap on no time "
                             f"(t_end or the runs' starts/ends give [{t_first:g}, {t_last:g}] s)")
        self.times = frame_times(np.array([t_first, t_last]), fps)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Frame shape ``(height, n_panes * width, 3)``."""
        return (self.height, self.width * len(self.runs), 3)

    def frames(self, times=None):
        """Yield the frames at ``times`` (default :attr:`times`), renderers closed after."""
        p, width, height = self.preset, self.width, self.height
        times = self.times if times is None else np.atleast_1d(np.asarray(times, dtype=float))
        px = max(9, height // 32)
        opt = mujoco.MjvOption()
        renderers: list[mujoco.Renderer] = []
        try:
            for m in self.models:
                renderers.append(open_renderer(m, width, height))
            rigs = []
            for ren, rp, m in zip(renderers, self.replays, self.models, strict=True):
                f = ren.scene.flags
                f[mujoco.mjtRndFlag.mjRND_SHADOW] = p.shadows
                f[mujoco.mjtRndFlag.mjRND_REFLECTION] = p.reflection
                f[mujoco.mjtRndFlag.mjRND_SKYBOX] = p.skybox
                rig = CameraRig(m, self.camera)
                rig.update(rp.set(float(self.times[0])))  # look-at height of the first frame
                rigs.append(rig)
            for t in times:
                frame = np.zeros(self.shape, dtype=np.uint8)
                for k, (ren, rp, rig, mk) in enumerate(zip(renderers, self.replays, rigs,
                                                           self.markers, strict=True)):
                    d = rp.set(float(t))
                    ren.update_scene(d, camera=rig.update(d), scene_option=opt)
                    if mk is not None:
                        mk.add(ren.scene, d, float(t))
                    pane = frame[:, k * width:(k + 1) * width]
                    pane[:] = ren.render()
                    _draw_text(pane, self.captions[k], px // 2 + 2, px // 2 + 2, px)
                    _draw_text(pane, f"t = {t:6.2f} s", px // 2 + 2, height - 2 * px - 2, px)
                yield frame
        finally:
            for ren in renderers:
                ren.close()


def render_frames(run, times, **kwargs) -> np.ndarray:
    """Frames at ``times`` as one ``(n, height, n_panes * width, 3)`` array, not encoded.

    Keyword arguments are those of :func:`render_run` (less ``out_mp4``, ``crf``).
    """
    src = FrameSource(run, **kwargs)
    return np.stack(list(src.frames(times)))


def render_run(
    run: RunResult | str | Path,
    out_mp4: str | Path,
    *,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    preset: str | Preset = "fast",
    side_by_side_with: RunResult | str | Path | None = None,
    camera: str | CameraSpec | None = None,
    t_end: float | None = None,
    model: mujoco.MjModel | None = None,
    other_model: mujoco.MjModel | None = None,
    labels: tuple[str, str] | None = None,
    torque_marker: bool = True,
    same_road: bool = True,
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
        A second run, shown to the right of the first on its own road; the video is
        ``2 * width`` wide, both panes at the same frame times over the runs'
        common time span. The runs must share road and speed (:func:`check_same_road`)
        unless ``same_road=False``.
    camera : str or CameraSpec, optional
        A :data:`CAMERAS` name (``default``, ``corner``, ``side``, ``chase``) or a
        :class:`CameraSpec`; default ``'default'``.
    t_end : float, optional
        Stop at this time (s); default the end of the (shorter) run.
    model, other_model : mujoco.MjModel, optional
        The models to render with, where a run carries no scenario; by default
        :func:`scene_model` rebuilds them from each run's scenario. They are
        copied (:func:`render_model`), never changed.
    labels : (str, str), optional
        Overlay captions of the two panes; default controller, road, speed, payload.
    torque_marker : bool
        Draw the rocker-torque arrows (:class:`TorqueMarkers`); default True.
    same_road : bool
        Refuse two runs on different roads or speeds (default True).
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
        Bad sizes, frame rate, preset or camera, a run that cannot be rebuilt, or
        two runs on different roads.
    """
    import mediapy

    src = FrameSource(run, width=width, height=height, fps=fps, preset=preset,
                      side_by_side_with=side_by_side_with, camera=camera, t_end=t_end,
                      model=model, other_model=other_model, labels=labels,
                      torque_marker=torque_marker, same_road=same_road)
    out = Path(out_mp4)
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    frames = src.frames()
    first = next(frames)  # opens the renderers: a missing EGL fails before the encoder starts
    try:
        writer = mediapy.VideoWriter(out, shape=src.shape[:2], fps=fps, crf=crf,
                                     ffmpeg_args=["-preset", src.preset.encoder_preset])
        writer.__enter__()
    except Exception as e:
        frames.close()
        raise RenderBackendError(_backend_help(f"video encoder: {e}")) from None
    try:
        writer.add_image(first)
        for frame in frames:
            writer.add_image(frame)
    finally:
        frames.close()
        writer.__exit__(None, None, None)
    return RenderInfo(path=out, frames=len(src.times), width=src.shape[1], height=height,
                      fps=fps, wall_s=time.perf_counter() - t0)
