"""The lab's instruments: rig depth, radial's distortion center, a mirrored file's axis, the
photograph."""

from __future__ import annotations

import numpy as np
import pytest

from app.lab.boundary import check_state
from app.lab.compute import compute
from app.lab.state import LabState
from calib.conventions import mirror_world
from calib.pointsfile import PointsFile
from scenes import load_scene


def test_flattening_the_rig_collapses_the_smallest_singular_values():
    """Depth 1 -> 0: the three singular values of eq. (2) beside the camera's fall toward zero,
    then it fails."""
    tails = []
    for depth in (1.0, 0.3, 0.1, 0.01):
        r = compute(LabState.from_scene("two-faces", rig_depth=depth, sigma_px=0.0, normalize=True))
        assert r.error is None
        s = np.asarray(r.derivation.value("singular_values"))
        tails.append(s[-2] / s[0])
    assert all(a > b for a, b in zip(tails, tails[1:]))
    assert tails[-1] < 0.02 * tails[0]
    flat = compute(LabState.from_scene("two-faces", rig_depth=0.0))
    assert flat.error is not None and "planar" in flat.error
    assert any(step.eq == "2" for step in flat.failed_steps)


def test_flattened_rig_keeps_its_size_and_centroid():
    rig = load_scene("corner")
    flat = rig.with_depth(0.0)
    X, F = rig.points_world_mm, flat.points_world_mm
    np.testing.assert_allclose(F.mean(axis=0), X.mean(axis=0), atol=1e-9)
    assert np.linalg.svd(F - F.mean(axis=0), compute_uv=False)[-1] < 1e-9
    assert rig.with_depth(1.0) is rig


def test_radial_with_the_linear_center_recovers_alpha():
    """The default camera's principal point (372, 277) is off the image center; the linear (u0,
    v0) finds it."""
    state = LabState.from_scene("two-faces", method="radial", radial_center="linear", sigma_px=0.5)
    r = compute(state)
    assert r.error is None and r.options["center_from"] == "linear"
    assert r.derivation.estimate.camera.alpha == pytest.approx(state.alpha, rel=5e-3)
    image_center = compute(state.replace(radial_center="image"))
    assert abs(image_center.derivation.estimate.camera.alpha / state.alpha - 1) > 0.01


def test_radial_about_the_true_center_recovers_kappa_the_linear_center_does_not():
    """With distortion the linear (u0, v0) is itself biased: radial then needs the true center."""
    state = LabState.from_scene("two-faces", method="radial", kappa1=-0.2, sigma_px=0.5,
                                distortion_terms=1)
    given = compute(state.replace(radial_center="given", radial_center_u=state.u0,
                                  radial_center_v=state.v0))
    assert given.options["center"] == (state.u0, state.v0)
    assert given.derivation.estimate.camera.alpha == pytest.approx(state.alpha, rel=5e-3)
    assert given.derivation.estimate.camera.kappa[0] == pytest.approx(-0.2, abs=0.01)
    linear = compute(state.replace(radial_center="linear"))
    assert abs(linear.derivation.estimate.camera.alpha / state.alpha - 1) > 0.01


def test_mirrored_world_axis_gives_the_unmirrored_camera():
    """A rig measured with Z into it (left-handed) calibrates, once mirrored back, as the true
    camera."""
    state = LabState.from_scene("two-faces", sigma_px=0.0)
    truth = compute(state)
    X, uv = truth.points_world_mm, truth.observed_px
    data = PointsFile(mirror_world(X, "Z"), uv, tuple(range(1, len(X) + 1)), "left-handed.txt")
    mirrored = compute(state.replace(use_file=True), data)
    fixed = compute(state.replace(use_file=True, mirror_world="Z"), data)
    assert fixed.error is None
    cam, ref = fixed.derivation.estimate.camera, truth.derivation.estimate.camera
    np.testing.assert_allclose([cam.alpha, cam.beta, cam.u0, cam.v0],
                               [ref.alpha, ref.beta, ref.u0, ref.v0], rtol=1e-8)
    np.testing.assert_allclose(cam.R_cam_world, ref.R_cam_world, atol=1e-8)
    # the mirror is said, never silent
    assert mirrored.derivation is None or mirrored.derivation.warnings


def test_the_photograph_gives_the_method_detected_dots_and_their_bias():
    state = LabState.from_scene("two-faces", points_source="photo", method="refine")
    r = compute(state)
    assert r.error is None and r.photo is not None
    assert r.photo.image.shape == (state.height_px, state.width_px)
    assert len(r.photo.used) > 400 and len(r.points_world_mm) == len(r.photo.used)
    # The bias is real (sub-pixel, not zero) and the calibration from the photo is close to the
    # truth.
    n = np.linalg.norm(r.photo.bias_px, axis=1)
    assert 0.005 < np.median(n) < 0.5
    assert r.derivation.estimate.camera.alpha == pytest.approx(state.alpha, rel=2e-3)
    assert any("centroid of a dot's image" in m for m in r.moments)


@pytest.mark.parametrize("field, value", [("rig_depth", 2.0), ("rig_depth", float("nan")),
                                          ("radial_center", "moon"),
                                          ("mirror_world", "W"), ("points_source", "x-ray"),
                                          ("radial_center_u", -5.0)])
def test_the_boundary_checks_the_new_controls(field, value):
    old = LabState.from_scene()
    new, notes = check_state(old, old.replace(**{field: value}))
    assert [n.field for n in notes] == [field]
    checked = getattr(new, field)
    assert checked == getattr(old, field) or (isinstance(checked, float) and np.isfinite(checked))


def test_the_pool_returns_the_flattened_rig_it_computed_with():
    """The worker drops the rig (its mesh) from the result; the server puts back the one compute
    used."""
    from app.lab.pool import ComputePool

    state = LabState.from_scene("two-faces", rig_depth=0.3)
    pool = ComputePool(workers=1)
    try:
        r = pool.compute(state)
    finally:
        pool.close()
    np.testing.assert_allclose(r.rig.points_world_mm, compute(state).rig.points_world_mm)
    assert r.rig is load_scene("two-faces").with_depth(0.3)  # one flattening per depth, kept
