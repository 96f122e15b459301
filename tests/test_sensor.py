"""The Kinect v1 sensor model (scene/sensor.py) against the formulas it implements.

The formulas are written out again here (not imported) so that the tests check the model
against the papers' numbers, not against itself:
- axial noise, Nguyen, Izadi and Lovell 2012:
  sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2 m;
- lateral noise, same paper: 0.8 + 0.035 theta / (pi/2 - theta) pixels;
- disparity quantisation, Khoshelham and Elberink 2012: 1/8 pixel of disparity f b / z;
- the projector's shadow: f b (1/z_near - 1/z_far) pixels beside a near object's left edge.
"""

import math

import numpy as np
import pytest

from scene.scenario import CameraSpec, KinectSpec
from scene.sensor import KinectSensor, make_sensor, projector_shadow, quantise

H, W = 480, 640
F = 240 / math.tan(math.radians(21.5))
K = np.array([[F, 0, W / 2 - 0.5], [0, F, H / 2 - 0.5], [0, 0, 1.0]])
FB = F * 0.075


def nguyen_axial(z, theta):
    return 0.0012 + 0.0019 * (z - 0.4) ** 2 + 0.0001 / np.sqrt(z) * theta ** 2 / (np.pi / 2 - theta) ** 2


def rays():
    u = (np.arange(W) - K[0, 2]) / K[0, 0]
    v = (np.arange(H) - K[1, 2]) / K[1, 1]
    return np.meshgrid(u, v)


def plane_depth(z0, tilt_deg):
    """Depth image of a plane through (0, 0, z0) whose normal is tilted by `tilt_deg` about the
    camera's y axis, and every pixel's incidence angle."""
    U, V = rays()
    t = math.radians(tilt_deg)
    n = np.array([math.sin(t), 0.0, -math.cos(t)])      # facing the camera
    z = (n[2] * z0) / (n[0] * U + n[2])
    ray = np.stack([U, V, np.ones_like(U)], -1)
    cos = np.abs(ray @ n) / np.linalg.norm(ray, axis=-1)
    return z.astype(np.float32), np.arccos(cos)


@pytest.mark.parametrize("z", [0.5, 0.7, 1.0, 1.5, 2.0, 3.0])
def test_axial_sigma_on_a_flat_plane_matches_nguyen_within_10_percent(z):
    depth, theta = plane_depth(z, 0.0)
    out = KinectSensor(KinectSpec(), seed=1).depth(depth, K, np.random.default_rng(7))
    centre = (slice(H // 2 - 100, H // 2 + 100), slice(W // 2 - 100, W // 2 + 100))   # theta < 10 degrees
    err = (out - depth)[centre]
    assert np.isfinite(err).all()                        # a plane facing the camera: no holes
    model = nguyen_axial(z, theta[centre]).mean()
    assert abs(err.std() / model - 1) < 0.10, (z, err.std(), model)
    assert abs(err.mean()) < 0.2 * model


@pytest.mark.parametrize("tilt", [45.0, 65.0, 72.0])
def test_axial_sigma_rises_at_steep_angles_as_nguyen(tilt):
    depth, theta = plane_depth(1.0, tilt)
    out = KinectSensor(KinectSpec(), seed=2).depth(depth, K, np.random.default_rng(3))
    band = (slice(0, H), slice(W // 2 - 60, W // 2 + 60))
    err, th, z = (out - depth)[band], theta[band], depth[band]
    ok = np.isfinite(err)
    assert ok.mean() > 0.8
    r = err[ok] / nguyen_axial(z[ok], th[ok])           # normalised by the local sigma
    assert abs(r.std() - 1) < 0.10, (tilt, r.std())
    base = 0.0012 + 0.0019 * (1.0 - 0.4) ** 2
    if tilt >= 65:                                        # the angle term is now a real part of it
        assert np.abs(err[ok]).std() > 1.25 * base * 0.6


def test_disparity_quantisation_steps_are_khoshelhams():
    spec = KinectSpec()
    z = np.linspace(0.5, 3.3, 20001, dtype=np.float32)[None, :]
    q = quantise(z, F, spec)[0]
    levels = np.unique(q)
    for z0 in (0.7, 1.0, 2.0, 3.0):
        i = np.searchsorted(levels, z0)
        step = levels[i] - levels[i - 1]
        expected = z0 ** 2 * 0.125 / FB                   # dz = z^2 / (f b) * 1/8 px
        assert abs(step / expected - 1) < 0.03, (z0, step, expected)
    assert abs(levels[np.searchsorted(levels, 1.0)] - levels[np.searchsorted(levels, 1.0) - 1] - 0.0027) < 0.0003


def step_scene(z_near=0.7, z_far=1.0, c0=300, c1=400):
    d = np.full((H, W), z_far, np.float32)
    d[:, c0:c1] = z_near
    return d


def test_projector_shadow_is_the_geometric_band_left_of_a_near_object():
    d = step_scene()
    sh = projector_shadow(d, K, 0.075)
    width = FB * (1 / 0.7 - 1 / 1.0)                      # 19.6 px
    cols = np.flatnonzero(sh[240])
    expected = np.arange(int(math.ceil(300 - width)), 300)
    assert np.array_equal(cols, expected), (cols, expected)
    assert not sh[:, 300:].any()                          # the near object and its right side are lit
    # no baseline, no shadow; a wider baseline, a wider band
    assert not projector_shadow(d, K, 0.0).any()
    assert projector_shadow(d, K, 0.15)[240].sum() == pytest.approx(2 * width, abs=1.5)


def test_a_thin_object_casts_a_thin_displaced_shadow():
    d = step_scene(0.7, 1.0, 300, 302)                    # a 2-pixel straw
    cols = np.flatnonzero(projector_shadow(d, K, 0.075)[240])
    width = FB * (1 / 0.7 - 1 / 1.0)
    # the straw covers projector columns [300 - fb/z_n, 301 - fb/z_n]; the far pixels there
    lo, hi = 300 - width, 301 - width
    assert len(cols) in (1, 2) and all(lo - 1e-6 <= c <= hi + 1e-6 for c in cols), cols


def test_sensor_loses_the_shadow_band_and_keeps_the_rest():
    d = step_scene()
    out = KinectSensor(KinectSpec(), seed=0).depth(d, K, np.random.default_rng(0))
    lost = ~np.isfinite(out)
    width = FB * (1 / 0.7 - 1 / 1.0)
    frac = lost[:, 250:300].sum(axis=1).mean()
    assert abs(frac - width) < 1.5                       # the band, give or take the ragged edge
    assert lost[:, :250].mean() < 0.001 and lost[:, 310:390].mean() < 0.001


def test_lateral_noise_moves_edges_by_nguyens_sigma():
    d = step_scene(0.7, 1.0, 0, 320)                      # near on the left: no shadow on the far side
    spec = KinectSpec()
    out = KinectSensor(spec, seed=0).depth(d, K, np.random.default_rng(11))
    # the first far pixel takes the near depth when its offset is <= -0.5 px, the second at <= -1.5 px
    near = np.abs(out - 0.7) < 0.05
    theta = math.atan(abs(320 - K[0, 2]) / F)             # incidence angle of the far plane there
    s = spec.lateral_px + spec.lateral_angle * theta / (math.pi / 2 - theta)
    p1 = 0.5 * math.erfc(0.5 / s / math.sqrt(2))
    p2 = 0.5 * math.erfc(1.5 / s / math.sqrt(2))
    rows = slice(20, H - 20)
    assert near[rows, 320].mean() == pytest.approx(p1, abs=0.04)
    assert near[rows, 321].mean() == pytest.approx(p2, abs=0.02)
    assert near[rows, 324:].mean() < 0.001
    # away from edges the surface is not disturbed
    assert np.all(np.abs(out[rows, 100:300] - 0.7) < 0.02)


def test_grazing_surfaces_give_no_return():
    depth, theta = plane_depth(1.0, 75.0)
    out = KinectSensor(KinectSpec(), seed=0).depth(depth, K, np.random.default_rng(0))
    lost = ~np.isfinite(out)
    seen = (depth > 0.5) & (depth < 3.5)                 # in front of the camera and in range
    steep = seen & (theta > math.radians(85))
    mild = seen & (theta < math.radians(70))
    assert steep.sum() > 1000 and mild.sum() > 1000
    assert lost[steep].mean() > 0.95
    assert lost[mild].mean() < 0.01


def test_same_seed_and_time_same_bits_whatever_the_order():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    d = step_scene()
    a, b = KinectSensor(KinectSpec(), 5), KinectSensor(KinectSpec(), 5)
    r1 = a.apply(rgb, d, K, 0.25)
    a.apply(rgb, d, K, 1.0)
    r2 = a.apply(rgb, d, K, 0.25)
    r3 = b.apply(rgb, d, K, 0.25)
    for x, y in ((r1, r2), (r1, r3)):
        assert np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1])
    other_time = a.apply(rgb, d, K, 0.5)
    other_seed = KinectSensor(KinectSpec(), 6).apply(rgb, d, K, 0.25)
    for o in (other_time, other_seed):
        assert not np.array_equal(o[0], r1[0]) and not np.array_equal(o[1], r1[1], equal_nan=True)


def test_colour_noise_exposure_and_white_balance():
    grey = np.full((H, W, 3), 128, np.uint8)
    spec = KinectSpec(exposure=0.0, exposure_jitter=0.0, white_balance=0.0, white_balance_jitter=0.0)
    out = KinectSensor(spec, 0).colour(grey, np.random.default_rng(0)).astype(float)
    lin = ((128 / 255 + 0.055) / 1.055) ** 2.4
    sd_lin = math.sqrt(spec.shot_noise * lin + spec.read_noise ** 2)
    slope = 255 * 1.055 / 2.4 * lin ** (1 / 2.4 - 1)      # d sRGB / d linear
    assert out.std() == pytest.approx(sd_lin * slope, rel=0.10)
    assert abs(out.mean() - 128) < 0.2
    sensors = [KinectSensor(KinectSpec(), s) for s in range(40)]
    gains = np.array([s.exposure for s in sensors])
    assert gains.min() >= 0.85 and gains.max() <= 1.15 and gains.std() > 0.05
    wb = np.array([s.white_balance for s in sensors])
    assert np.all(wb[:, 1] == 1.0) and np.all(np.abs(wb[:, [0, 2]] - 1) <= 0.05)
    bright = KinectSensor(KinectSpec(), 0)
    bright.exposure = 1.1
    bright.white_balance = np.array([1.0, 1.0, 1.0])
    m = bright.colour(grey, np.random.default_rng(1)).astype(float).mean()
    lin_out = lin * 1.1
    assert m == pytest.approx(255 * (1.055 * lin_out ** (1 / 2.4) - 0.055), abs=2.0)


def test_make_sensor_follows_the_scenario():
    assert make_sensor(CameraSpec(noise="none"), 0) is None
    assert isinstance(make_sensor(CameraSpec(), 0), KinectSensor)


def test_sessions_and_calibration_record_the_camera_model_alike():
    from sessions.calibrate import describe_sensor, scene_yaml
    from scene.sensor import describe

    spec = KinectSpec(baseline_m=0.08)
    meta = KinectSensor(spec, 3).to_json()             # a session's /meta.sensor
    assert meta["model"] == "kinect" and meta["parameters"]["baseline_m"] == 0.08
    assert {k: meta[k] for k in ("model", "parameters")} == describe("kinect", spec)
    assert describe_sensor("kinect") == describe("kinect", KinectSpec())
    assert describe_sensor("none") == {"model": "none"}
    import yaml

    for noise in ("kinect", "none"):                     # the trial scenes use that camera model
        text, _ = scene_yaml(0, "dirty", 0, noise)
        assert yaml.safe_load(text)["camera"]["noise"] == noise
