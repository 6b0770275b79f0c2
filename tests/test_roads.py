"""Roads: ISO 8608 statistics, shapes, heightfield layout and the exact surface query.

References are the ISO 8608 formula (G_d(n) = G_d(n0) (n/n0)^-w, n0 = 0.1
cycles/m, class C G_d(n0) = 256e-6 m^3) and MuJoCo's own surface, probed with
``mujoco.mj_ray`` straight down onto the hfield geom.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.signal import coherence, welch

from pals_mj.roads import (
    HeightfieldSizeError,
    Iso8608Road,
    OutsideHeightfieldError,
    RoadError,
    bump_height,
    bump_profile,
    csv_profile,
    exponential_coherence,
    flat_profile,
    heightfield_from_profile,
    iso8608_band_variance,
    iso8608_gd_n0,
    iso8608_profile,
)
from pals_mj.vehicle.terrain import add_heightfield

CLASS_C_GD_N0_M3 = 256e-6  # ISO 8608 Table 1 / annex, class C geometric mean
FRONT_TRACK_M, REAR_TRACK_M, WHEELBASE_M = 1.677, 1.696, 3.076


def _octave_errors(h: np.ndarray, dx: float, band: tuple[float, float]) -> list[float]:
    """Relative error of Welch band power vs the ISO integral, per octave inside the band."""
    f, psd = welch(h, fs=1.0 / dx, nperseg=2**14)
    df = f[1] - f[0]
    errors, lo = [], band[0]
    while 2.0 * lo <= band[1] * (1 + 1e-9):
        sel = (f >= lo) & (f < 2.0 * lo)
        est = psd[sel].sum() * df
        ref = iso8608_band_variance(CLASS_C_GD_N0_M3, 2.0, f[sel][0] - df / 2, f[sel][-1] + df / 2)
        errors.append(est / ref - 1.0)
        lo *= 2.0
    return errors


@pytest.fixture(scope="module")
def class_c() -> object:
    return iso8608_profile("C", seed=2024, length_m=20_000.0, dx_m=0.05)


def test_class_c_psd_matches_iso_formula_in_every_octave(class_c) -> None:
    band = class_c.band_cycles_per_m
    assert band == (0.011, 2.83)
    for track in (class_c.left_m, class_c.right_m):
        errors = _octave_errors(track, 0.05, band)
        assert len(errors) == 8  # 0.011..2.816 cycles/m
        assert max(abs(e) for e in errors) < 0.15, errors


def test_class_c_rms_matches_analytic_integral(class_c) -> None:
    # Closed form for w = 2: integral of G0 (n/n0)^-2 dn = G0 n0^2 (1/n_min - 1/n_max).
    rms_ref = math.sqrt(CLASS_C_GD_N0_M3 * 0.1**2 * (1.0 / 0.011 - 1.0 / 2.83))
    assert rms_ref == pytest.approx(0.015226, abs=1e-6)  # the brief's "RMS ~ 15 mm"
    lib = math.sqrt(iso8608_band_variance(CLASS_C_GD_N0_M3, 2.0, 0.011, 2.83))
    assert lib == pytest.approx(rms_ref, rel=1e-12)
    for track in (class_c.left_m, class_c.right_m):
        assert np.sqrt(np.mean(track**2)) == pytest.approx(rms_ref, rel=0.03)


def test_classes_scale_by_four_per_class() -> None:
    assert iso8608_gd_n0("C") == pytest.approx(CLASS_C_GD_N0_M3, rel=1e-15)
    psd = []
    for k, cls in enumerate("ABCDEFGH"):
        assert iso8608_gd_n0(cls) == pytest.approx(16e-6 * 4.0**k, rel=1e-15)
        p = iso8608_profile(cls, seed=7, length_m=2000.0, dx_m=0.05)
        f, pxx = welch(p.left_m, fs=20.0, nperseg=2**13)
        psd.append(pxx[(f > 0.011) & (f < 2.83)].mean())
    ratios = np.array(psd[1:]) / np.array(psd[:-1])
    np.testing.assert_allclose(ratios, 4.0, rtol=1e-9)


def test_seed_determinism_and_generator() -> None:
    a = iso8608_profile("C", seed=11, length_m=300.0, dx_m=0.05)
    b = iso8608_profile("C", seed=11, length_m=300.0, dx_m=0.05)
    c = iso8608_profile("C", seed=12, length_m=300.0, dx_m=0.05)
    g = iso8608_profile("C", seed=np.random.default_rng(11), length_m=300.0, dx_m=0.05)
    assert np.array_equal(a.left_m, b.left_m) and np.array_equal(a.right_m, b.right_m)
    assert np.array_equal(a.left_m, g.left_m)
    assert a.seed == 11 and g.seed is None
    assert np.max(np.abs(a.left_m - c.left_m)) > 1e-3
    assert not np.allclose(a.left_m, a.right_m)


def test_left_right_coherence(class_c) -> None:
    lo, hi = class_c.band_cycles_per_m
    f, coh = coherence(class_c.left_m, class_c.right_m, fs=20.0, nperseg=2048)
    sel = (f >= lo) & (f <= hi)
    assert coh[sel].mean() < 0.1
    # The optional model is honoured: a constant 0.5 and the exponential model.
    road = Iso8608Road(road_class="C", length_m=20_000.0, dx_m=0.05, coherence=0.5)
    p = road.generate(seed=5)
    f, coh = coherence(p.left_m, p.right_m, fs=20.0, nperseg=2048)
    assert coh[sel].mean() == pytest.approx(0.5, abs=0.05)
    model = exponential_coherence(track_m=1.69, decay=1.0)
    p = Iso8608Road(length_m=20_000.0, dx_m=0.05, coherence=model).generate(seed=5)
    f, coh = coherence(p.left_m, p.right_m, fs=20.0, nperseg=2048)
    low = (f > 0.05) & (f < 0.15)
    assert coh[low].mean() == pytest.approx(model(f[low]).mean(), abs=0.07)


def test_nyquist_clamps_default_band_and_rejects_explicit() -> None:
    road = Iso8608Road(length_m=100.0, dx_m=0.25)
    assert road.band_cycles_per_m == (0.011, 2.0)
    with pytest.raises(RoadError, match=r"n_max_cycles_per_m = 2.83.*Nyquist"):
        Iso8608Road(length_m=100.0, dx_m=0.25, n_max_cycles_per_m=2.83)


def test_bump_equals_formula_to_machine_precision() -> None:
    p = bump_profile(height_m=0.05, bump_length_m=2.0, bump_start_m=10.0, dx_m=0.01)
    x = p.x_m
    on = (x >= 10.0) & (x <= 12.0)
    ref = np.where(on, 0.025 * (1.0 - np.cos(np.pi * (x - 10.0))), 0.0)
    assert np.max(np.abs(p.left_m - ref)) <= 1e-16
    assert np.array_equal(p.left_m, p.right_m)
    assert p.height(11.0, "left") == pytest.approx(0.05, abs=1e-15)
    assert np.max(p.left_m) == pytest.approx(0.05, abs=1e-15)
    # Through the heightfield at its nodes: equal up to float32 quantisation of the data.
    hf = heightfield_from_profile(p, dx_m=0.01)
    xs = np.linspace(p.x_start_m, p.x_end_m, hf.ncol)
    for y in (0.8385, -0.848):
        z = hf.height(xs, np.full_like(xs, y))
        assert np.max(np.abs(z - bump_height(xs))) <= 0.05 * 2.0**-24
    one = bump_profile(tracks="left", dx_m=0.05)
    assert one.right_m.max() == 0.0 and one.left_m.max() == pytest.approx(0.05)


@pytest.fixture(scope="module")
def scene():
    p = iso8608_profile("D", seed=9, length_m=40.0, dx_m=0.01, x_start_m=-10.0)
    hf = heightfield_from_profile(p, dx_m=0.05)
    spec = mujoco.MjSpec()
    add_heightfield(spec, hf, name="road")
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return p, hf, model, data


def _ray_down(model, data, x: float, y: float) -> tuple[float, np.ndarray, int]:
    geomid = np.zeros(1, np.int32)
    normal = np.zeros(3)
    top = 1.0
    dist = mujoco.mj_ray(
        model, data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid, normal
    )
    return top - dist, normal, int(geomid[0])


def test_height_query_matches_mujoco_surface(scene) -> None:
    _, hf, model, data = scene
    assert np.array_equal(model.hfield_data, hf.data.ravel())  # MuJoCo kept our float32
    rng = np.random.default_rng(0)
    xs = rng.uniform(*hf.x_range_m, 1000)
    ys = rng.uniform(*hf.y_range_m, 1000)
    road_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "road")
    z_ray = np.empty(1000)
    n_ray = np.empty((1000, 3))
    for i, (x, y) in enumerate(zip(xs, ys, strict=True)):
        z_ray[i], n_ray[i], gid = _ray_down(model, data, float(x), float(y))
        assert gid == road_id
    z, gx, gy = hf.height_and_slope(xs, ys)
    assert np.max(np.abs(z - z_ray)) < 0.5e-3
    assert np.max(np.abs(z - z_ray)) < 1e-9  # in fact exact up to round-off
    normal = np.stack([-gx, -gy, np.ones_like(gx)], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.max(np.abs(normal - n_ray)) < 1e-9
    z_scalar = [hf.height_and_slope(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
    np.testing.assert_array_equal(np.array(z_scalar), np.stack([z, gx, gy], axis=1))


def test_tracks_and_rear_delay_by_geometry(scene) -> None:
    p, hf, _, _ = scene
    x = np.linspace(-5.0, 25.0, 301)
    for half in (FRONT_TRACK_M / 2, REAR_TRACK_M / 2, 0.8, 0.88):
        left = hf.height(x, np.full_like(x, half))
        right = hf.height(x, np.full_like(x, -half))
        quant = hf.size[2] * 2.0**-24
        # A 5 cm column spacing linearly interpolates the 1 cm profile between columns.
        xc = np.linspace(p.x_start_m, p.x_end_m, hf.ncol)
        assert np.max(np.abs(left - np.interp(x, xc, p.height(xc, "left")))) <= quant
        assert np.max(np.abs(right - np.interp(x, xc, p.height(xc, "right")))) <= quant
    # A car at 20 km/h: the rear wheel, one wheelbase behind on the same band,
    # reads at t + wheelbase/v what the front wheel read at t (0.554 s delay).
    v = 20.0 / 3.6
    t = np.linspace(0.0, 3.0, 301)
    x_front = -2.0 + v * t
    delay = WHEELBASE_M / v
    assert delay == pytest.approx(0.554, abs=1e-3)
    for side in (1.0, -1.0):
        front = hf.height(x_front, np.full_like(t, side * FRONT_TRACK_M / 2))
        rear = hf.height(
            -2.0 + v * (t + delay) - WHEELBASE_M, np.full_like(t, side * REAR_TRACK_M / 2)
        )
        np.testing.assert_allclose(rear, front, rtol=0, atol=1e-12)


def test_outside_points_raise(scene) -> None:
    _, hf, _, _ = scene
    with pytest.raises(OutsideHeightfieldError, match=r"x_m allowed range \[-10.0, 30.0\]"):
        hf.height(30.5, 0.0)
    with pytest.raises(OutsideHeightfieldError, match=r"y_m allowed range \[-1.5, 1.5\]"):
        hf.height(np.array([0.0]), np.array([1.6]))


def test_flat_heightfield_is_flat() -> None:
    hf = heightfield_from_profile(flat_profile(length_m=20.0, height_m=0.02))
    spec = mujoco.MjSpec()
    add_heightfield(spec, hf)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    z, _, _ = _ray_down(model, data, 3.3, 0.84)
    assert z == pytest.approx(0.02, abs=1e-12)
    assert hf.height(3.3, 0.84) == pytest.approx(0.02, abs=1e-12)


def test_clear_errors() -> None:
    with pytest.raises(RoadError, match=r"road_class = 'Z'; allowed: one of A, B, C"):
        iso8608_profile("Z", seed=0)
    with pytest.raises(RoadError, match=r"length_m = -1.0; allowed range \(0, inf\)"):
        iso8608_profile("C", seed=0, length_m=-1.0)
    with pytest.raises(RoadError, match=r"dx_m = 0.0; allowed range \(0, 1.0\]"):
        iso8608_profile("C", seed=0, dx_m=0.0)
    with pytest.raises(RoadError, match=r"dx_m = -0.01; allowed range"):
        bump_profile(dx_m=-0.01)
    with pytest.raises(RoadError, match=r"seed = None; allowed: an int or"):
        iso8608_profile("C", seed=None)
    p = iso8608_profile("C", seed=0, length_m=1000.0, dx_m=0.05)
    with pytest.raises(HeightfieldSizeError, match=r"exceeds max_cells = 100000; allowed range"):
        heightfield_from_profile(p, dx_m=0.01, max_cells=100_000)


def test_csv_profile_and_its_errors(tmp_path) -> None:
    good = tmp_path / "good.csv"
    good.write_text("distance_m,left_m,right_m,note\n0,0.0,0.01,a\n1.5,0.02,0.0,b\n3,0.0,0.0,c\n")
    p = csv_profile(good)
    assert p.kind == "csv" and p.height(0.75, "left") == pytest.approx(0.01)
    assert p.height(0.75, "right") == pytest.approx(0.005)
    cases = {
        "distance_m,left,right_m\n0,0,0\n1,0,0\n": r"left_column = 'left_m' not in the header",
        "distance_m,left_m,right_m\n0,0,0\n1,x,0\n": r"line 3: column 'left_m' = 'x' is not a num",
        "distance_m,left_m,right_m\n0,0,0\n1,nan,0\n": r"line 3: column 'left_m' = 'nan'.*no NaN",
        "distance_m,left_m,right_m\n0,0,0\n2,0,0\n1,0,0\n": r"'distance_m' must strictly increase",
        "distance_m,left_m,right_m\n0,0,0\n": r"1 data rows; allowed: at least 2",
    }
    for i, (text, message) in enumerate(cases.items()):
        bad = tmp_path / f"bad{i}.csv"
        bad.write_text(text)
        with pytest.raises(RoadError, match=message):
            csv_profile(bad)
