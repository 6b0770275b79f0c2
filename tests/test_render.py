"""Offscreen video: frame count and size, moving frames, the car in view, clear EGL errors."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import mediapy
import mujoco
import numpy as np
import pytest

from pals_mj.controllers.runtime.passive import PassiveController
from pals_mj.outputs import load_run, save_run
from pals_mj.scenario import Scenario
from pals_mj.sim.loop import Simulation
from pals_mj.vehicle.model import load_model
from pals_mj.viz import render

W, H, FPS = 160, 120, 20.0
DURATION_S = 1.0
TEXT_ROWS = 24  # overlay captions sit in the top and bottom 24 rows of a 120-row pane


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A saved 1 s run over the bump (front wheels reach it at ~0.6 s)."""
    sc = Scenario(duration_s=DURATION_S, bump_start_m=4.8)
    sim = Simulation(sc.vehicle(), PassiveController(), sc.sim_config(settle_s=0.5),
                     heightfield=sc.heightfield())
    out = tmp_path_factory.mktemp("run")
    save_run(sim.run(), out, scenario=dataclasses.asdict(sc))
    return out


@pytest.fixture(scope="module")
def video(run_dir):
    info = render.render_run(run_dir, run_dir / "v.mp4", width=W, height=H, fps=FPS)
    return info, mediapy.read_video(str(info.path))


def _blue_fraction(img: np.ndarray) -> float:
    """Share of pixels with the body paint's hue (rgba 0.12 0.35 0.72: blue >> red)."""
    f = img.astype(float)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    return float(np.mean((b > 60) & (b > 1.6 * r) & (b > 1.15 * g)))


def _ffprobe(path) -> dict:
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-select_streams", "v:0", "-count_frames", "-show_entries",
         "stream=nb_read_frames,width,height,codec_name", "-of", "json", str(path)],
        capture_output=True, text=True, check=True, timeout=60,
    )
    return json.loads(out.stdout)["streams"][0]


def test_frame_count_and_size(video):
    info, frames = video
    n = int(np.floor(DURATION_S * FPS)) + 1  # frames at k / fps from 0 to 1 s inclusive
    assert info.frames == n == 21
    probe = _ffprobe(info.path)
    assert (int(probe["nb_read_frames"]), probe["width"], probe["height"]) == (n, W, H)
    assert probe["codec_name"] == "h264"
    assert frames.shape == (n, H, W, 3)


def test_frames_change_over_time(video):
    _, frames = video
    scene = frames[:, TEXT_ROWS:H - TEXT_ROWS].astype(float)
    step = np.abs(np.diff(scene, axis=0)).mean(axis=(1, 2, 3))
    assert np.all(step > 0.2), step  # the road slides under the tracked car every frame
    assert np.abs(scene[-1] - scene[0]).mean() > 2.0


def test_car_in_view_every_frame(video):
    _, frames = video
    centre = frames[:, H // 4:3 * H // 4, W // 4:3 * W // 4]
    fractions = [_blue_fraction(f) for f in centre]
    assert min(fractions) > 0.15, fractions
    # ...and the paint is the car, not the scene: the edges of the frame hold little of it.
    border = np.concatenate([frames[:, :, :W // 8], frames[:, :, -W // 8:]], axis=2)
    assert max(_blue_fraction(f) for f in border) < min(fractions)


def test_side_by_side_two_panes(run_dir, tmp_path):
    other = load_run(run_dir)
    other.meta["controller"] = "other"
    info = render.render_run(run_dir, tmp_path / "sbs.mp4", width=W, height=H, fps=10.0,
                             side_by_side_with=other, t_end=0.5)
    frames = mediapy.read_video(str(info.path))
    assert frames.shape == (6, H, 2 * W, 3)
    for pane in (frames[:, :, :W], frames[:, :, W:]):
        assert min(_blue_fraction(f[H // 4:3 * H // 4, W // 4:3 * W // 4]) for f in pane) > 0.15
    # Identical runs: the two panes differ only in their captions.
    body = frames[:, TEXT_ROWS:H - TEXT_ROWS].astype(float)
    assert np.abs(body[:, :, :W] - body[:, :, W:]).mean() < 1.0


def test_scene_model_replays_the_run_model(run_dir):
    """The dressed render model has the run's bodies, joints and road, so qpos replays."""
    run = load_run(run_dir)
    sc = Scenario(**run.meta["scenario"])
    ref = load_model(sc.vehicle(), sc.heightfield())
    for preset in render.PRESETS:
        m = render.scene_model(run, preset)
        assert (m.nq, m.nbody, m.njnt, m.ntendon) == (ref.nq, ref.nbody, ref.njnt, ref.ntendon)
        np.testing.assert_array_equal(m.body_mass, ref.body_mass)
        np.testing.assert_array_equal(m.hfield_data, ref.hfield_data)


def test_bad_arguments_are_named(run_dir, tmp_path):
    with pytest.raises(ValueError, match="width"):
        render.render_run(run_dir, tmp_path / "x.mp4", width=161)
    with pytest.raises(ValueError, match="preset"):
        render.render_run(run_dir, tmp_path / "x.mp4", preset="cinematic")


def test_failing_gl_context_gives_the_packages(monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("eglInitialize failed")

    monkeypatch.setattr(render.mujoco, "Renderer", broken)
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    with pytest.raises(render.RenderBackendError) as e:
        render.open_renderer(m, 64, 48)
    msg = str(e.value)
    for needed in ("MUJOCO_GL", "libegl1", "libegl-mesa0", "libgl1-mesa-dri", "ffmpeg",
                   "eglInitialize failed"):
        assert needed in msg


def test_missing_egl_driver_cli_message(run_dir, tmp_path):
    """`pals render` with EGL present but no usable driver: a message, no traceback."""
    env = dict(os.environ, MUJOCO_GL="egl",
               __EGL_VENDOR_LIBRARY_FILENAMES=str(tmp_path / "no_such_vendor.json"))
    env.pop("DISPLAY", None)
    p = subprocess.run(
        [sys.executable, "-m", "pals_mj.cli", "render", str(run_dir), "--out",
         str(tmp_path / "x.mp4"), "--width", "64", "--height", "48", "--quiet"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert p.returncode == 3, p.stderr
    assert "Traceback" not in p.stderr
    assert "MUJOCO_GL" in p.stderr and "libegl-mesa0" in p.stderr
    assert not (tmp_path / "x.mp4").exists()
