"""Synthetic observations: seeded noise of the right size, outliers, behind/outside flags."""

from __future__ import annotations

import numpy as np
import pytest

from calib.camera import Camera
from calib.observations import observe

CAMERA = Camera(alpha=900.0, beta=880.0, u0=384.0, v0=288.0, R_cam_world=np.eye(3),
                t_cam_world_mm=np.array([0.0, 0.0, 1000.0]))


def cloud_in_view(n: int, seed: int = 0) -> np.ndarray:
    """n points that all project inside the 768 x 576 image, in front of CAMERA."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-200.0, 200.0, n)
    depth = 1000.0 + z
    u = rng.uniform(20.0, 748.0, n)
    v = rng.uniform(20.0, 556.0, n)
    return np.column_stack([(u - 384.0) / 900.0 * depth, (v - 288.0) / 880.0 * depth, z])


def test_seeded_noise_is_reproducible_and_seed_dependent():
    X = cloud_in_view(50)
    a = observe(CAMERA, X, sigma_px=0.5, seed=3)
    b = observe(CAMERA, X, sigma_px=0.5, seed=3)
    c = observe(CAMERA, X, sigma_px=0.5, seed=4)
    assert np.array_equal(a.pixels_px, b.pixels_px)
    assert not np.allclose(a.pixels_px, c.pixels_px)
    rng_obs = observe(CAMERA, X, sigma_px=0.5, rng=np.random.default_rng(3))
    assert np.array_equal(rng_obs.pixels_px, a.pixels_px)


def test_noise_statistics():
    """Per coordinate: mean 0 and standard deviation sigma (n = 20000, so about 1% either way)."""
    n, sigma = 20_000, 0.7
    X = cloud_in_view(n)
    obs = observe(CAMERA, X, sigma_px=sigma, seed=11)
    e = obs.pixels_px - obs.ideal_px
    assert np.all(np.abs(e.mean(axis=0)) < 4 * sigma / np.sqrt(n))
    # sd of the sample standard deviation is sigma / sqrt(2 n): allow 4 of them.
    assert np.all(np.abs(e.std(axis=0) - sigma) < 4 * sigma / np.sqrt(2 * n))
    assert abs(np.corrcoef(e.T)[0, 1]) < 4 / np.sqrt(n)  # u and v noise independent
    assert np.array_equal(observe(CAMERA, X, sigma_px=0.0).pixels_px, obs.ideal_px)


def test_ideal_is_the_projection():
    X = cloud_in_view(30)
    obs = observe(CAMERA, X, sigma_px=0.0)
    assert np.allclose(obs.ideal_px, CAMERA.project(X)[0])
    assert np.allclose(obs.depth_mm, CAMERA.to_camera(X)[:, 2])


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.25, 1.0])
def test_outlier_fraction_and_size(fraction):
    X = cloud_in_view(200)
    obs = observe(CAMERA, X, sigma_px=0.0, seed=5, outlier_fraction=fraction,
                  outlier_px=(5.0, 50.0))
    assert obs.outlier.sum() == round(fraction * 200)
    err = np.linalg.norm(obs.pixels_px - obs.ideal_px, axis=1)
    assert np.all((err[obs.outlier] >= 5.0) & (err[obs.outlier] <= 50.0))
    assert np.all(err[~obs.outlier] == 0.0)


def test_outliers_only_among_visible_points():
    X = np.vstack([cloud_in_view(40), [[0.0, 0.0, -1500.0]] * 5, [[5000.0, 0.0, 0.0]] * 5])
    obs = observe(CAMERA, X, seed=2, outlier_fraction=0.5)
    assert obs.outlier.sum() == 20
    assert not np.any(obs.outlier & ~obs.visible)


def test_behind_and_outside_flags():
    X = np.array([[0.0, 0.0, 0.0],        # center of the image
                  [0.0, 0.0, -1000.0],    # in the camera's center plane: z = 0 counts as behind
                  [0.0, 0.0, -1500.0],    # behind
                  [2000.0, 0.0, 0.0],     # in front, far to the right: outside
                  [0.0, -1000.0, 0.0]])   # in front, above the image: outside
    obs = observe(CAMERA, X)
    assert obs.behind.tolist() == [False, True, True, False, False]
    assert obs.outside.tolist() == [False, False, False, True, True]
    assert obs.visible.tolist() == [True, False, False, False, False]
    assert np.isnan(obs.ideal_px[1:3]).all()
    assert obs.messages() == ["2 point(s) are behind the camera (z <= 0) and cannot be seen",
                              "2 point(s) project outside the image and are left out"]
    Xu, uvu = obs.used()
    assert Xu.tolist() == [[0.0, 0.0, 0.0]] and np.allclose(uvu, [[384.0, 288.0]])


def test_used_keeps_order_and_limit():
    X = cloud_in_view(30)
    obs = observe(CAMERA, X, sigma_px=0.1, seed=1)
    Xu, uvu = obs.used(max_points=10)
    assert np.array_equal(Xu, X[:10]) and np.array_equal(uvu, obs.pixels_px[:10])


def test_bad_arguments():
    X = cloud_in_view(5)
    with pytest.raises(ValueError, match="sigma_px"):
        observe(CAMERA, X, sigma_px=-1.0)
    with pytest.raises(ValueError, match="sigma_px"):
        observe(CAMERA, X, sigma_px=float("nan"))
    with pytest.raises(ValueError, match="outlier_fraction"):
        observe(CAMERA, X, outlier_fraction=1.5)


def test_dots_on_a_plate_facing_away_are_hidden_and_said():
    """From behind the rig (azimuth -135 deg) the two faces turn their backs: their dots are not
    seen.

    Truth: calib.photo.dot_visibility, the photograph's own test of which dots a camera sees.
    """
    from app.lab.cameras import true_camera
    from app.lab.state import LabState
    from calib.observations import observe
    from calib.photo import dot_visibility
    from scenes import load_scene

    rig = load_scene("corner")
    for az in (45.0, -135.0):
        cam = true_camera(LabState.from_scene("corner", azimuth_deg=az), rig)
        obs = observe(cam, rig.points_world_mm, normals_world=rig.normals_world)
        drawn = dot_visibility(cam, rig).drawn
        assert not np.any(obs.visible & ~drawn & obs.away)  # never seen through its plate
        assert np.all(obs.away <= ~drawn)  # a dot called hidden is one the photograph does not draw
    assert obs.away.any() and any("back of a plate" in m for m in obs.messages())
    plain = observe(cam, rig.points_world_mm)  # without normals: as before
    assert plain.away is None and plain.visible.sum() >= obs.visible.sum()
