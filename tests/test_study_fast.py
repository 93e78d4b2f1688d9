"""The study's fast paths against the readable solvers they stand in for.

- the Gram-matrix null vector equals ``np.linalg.svd(P)``'s last right singular
  vector to 1e-8 up to sign, on random cameras and rigs, and on nearly planar
  rigs through its fall-back to the SVD;
- the batched m34 least squares equals ``np.linalg.lstsq``;
- the batched Levenberg-Marquardt (the lab's refine, and the Monte Carlo's on a stack of
  trials) equals :func:`calib.methods.refine.solve` (least_squares): random cameras, Oulu.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from calib.camera import Camera
from calib.methods import homogeneous, m34, refine
from calib.methods.homogeneous import design_matrix
from calib.rotation import pose_from_orbit
from calib.conditioning import MAX_FRACTION
from calib.errors import CalibError
from calib.study import batched_refine
from calib.study.batched import homogeneous_batch, m34_least_squares, refine_batch
from calib.study.fast_null_vector import null_vector, null_vectors
from calib.validate import homogeneous as to_h
from scenes import load_scene
from strategies import scenarios

EQUAL_M = 1e-8
PROPERTY = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def unit_up_to_sign(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, float).ravel() / np.linalg.norm(m)
    return m if m[np.argmax(np.abs(m))] > 0 else -m


def svd_m(points_h: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The readable path, written out here: the last right singular vector of P and the singular
    values."""
    _, s, Vt = np.linalg.svd(design_matrix(points_h, pixels_px))
    return unit_up_to_sign(Vt[-1]), s


@PROPERTY
@given(s=scenarios(), sigma_px=st.sampled_from([0.0, 0.3, 2.0]), seed=st.integers(0, 2**16))
def test_fast_null_vector_equals_svd(s, sigma_px, seed):
    Xh = to_h(s.points_world_mm)
    uv = s.pixels_px + sigma_px * np.random.default_rng(seed).standard_normal(s.pixels_px.shape)
    m, singular, _ = null_vector(Xh, uv)
    m_svd, s_svd = svd_m(Xh, uv)
    assert np.max(np.abs(unit_up_to_sign(m) - m_svd)) < EQUAL_M
    assert m[np.argmax(np.abs(m))] > 0  # the sign is fixed
    np.testing.assert_allclose(singular[:-1], s_svd[:-1], rtol=1e-6, atol=1e-9 * s_svd[0])
    assert abs(singular[-1] - s_svd[-1]) < 1e-8 * s_svd[0]


def thin_rig(thickness_mm: float, rng: np.random.Generator,
             n: int = 80) -> tuple[np.ndarray, Camera]:
    """n points over 200 x 200 mm and ``thickness_mm`` deep, and a camera looking at them
    obliquely."""
    X = np.column_stack([rng.uniform(0.0, 200.0, (n, 2)), rng.uniform(0.0, thickness_mm, n)])
    R, t = pose_from_orbit([100.0, 100.0, 0.0], rng.uniform(0.0, 360.0), rng.uniform(20.0, 70.0),
                           700.0)
    return X, Camera(alpha=1000.0, beta=990.0, u0=384.0, v0=288.0, R_cam_world=R, t_cam_world_mm=t)


@settings(max_examples=40, deadline=None)
@given(thickness_um=st.floats(0.3, 10.0), seed=st.integers(0, 2**16))
def test_thin_rigs_fall_back_to_the_svd(thickness_um, seed):
    """Rigs 0.3-10 um thick over 200 mm: the Gram path cannot match the SVD, sees it and takes the
    SVD."""
    X, camera = thin_rig(thickness_um * 1e-3, np.random.default_rng(seed))
    Xh, uv = to_h(X), camera.project(X)[0]
    m, _, path = null_vector(Xh, uv)
    assert path == "svd"
    assert np.max(np.abs(unit_up_to_sign(m) - svd_m(Xh, uv)[0])) < EQUAL_M


def test_batched_null_vectors_fall_back_per_trial():
    """In a stack, only the trials the Gram path cannot solve go to the SVD; all equal the SVD."""
    rng = np.random.default_rng(4)
    X, camera = thin_rig(1.0, rng)  # 1 mm thick: the Gram path holds
    ideal = camera.project(X)[0]
    uv = np.stack([ideal + 0.3 * rng.standard_normal(ideal.shape) for _ in range(4)])
    Xh = to_h(X)
    m, _, by_svd = null_vectors(Xh, uv)
    assert not by_svd.any()
    X_thin = X.copy()
    X_thin[:, 2] *= 1e-3  # 1 um: below rounding for P^T P
    uv_thin = camera.project(X_thin)[0]
    m_thin, _, by_svd_thin = null_vectors(to_h(X_thin), uv_thin[None])
    assert by_svd_thin.all()
    for k in range(len(uv)):
        assert np.max(np.abs(m[k] - svd_m(Xh, uv[k])[0])) < EQUAL_M
    assert np.max(np.abs(m_thin[0] - svd_m(to_h(X_thin), uv_thin)[0])) < EQUAL_M


@PROPERTY
@given(s=scenarios(skew=False), sigma_px=st.sampled_from([0.0, 0.5, 2.0]),
       seed=st.integers(0, 2**16))
def test_batched_m34_least_squares_equals_lstsq(s, sigma_px, seed):
    """m of eq. (12) equals numpy.linalg.lstsq(K, U): to rounding on unit columns, to cond(K) eps
    raw."""
    Xh = to_h(s.points_world_mm)
    rng = np.random.default_rng(seed)
    uv = s.pixels_px + sigma_px * rng.standard_normal((2,) + s.pixels_px.shape)
    m = m34_least_squares(Xh, uv)
    for k in range(len(uv)):
        K, U = m34.design_matrix(Xh, uv[k])
        D = np.linalg.norm(K, axis=0)
        scaled = np.linalg.lstsq(K / D, U, rcond=None)[0]
        np.testing.assert_allclose(m[k] * D, scaled, rtol=1e-9, atol=1e-9 * np.abs(scaled).max())
        raw = np.linalg.lstsq(K, U, rcond=None)[0]
        np.testing.assert_allclose(m[k], raw, rtol=1e-6, atol=1e-8 * np.abs(raw).max())


# The fast refine and the plain one reach the same optimum: 1e-8 relative to each of alpha,
# beta, u0, v0; to |t| for t's entries; to one radian for the angles (theta, the rotation vector)
# and to one for kappa (dimensionless, of size ~0.1). On a small, ill-conditioned rig a direction
# the data hardly fix (kappa against the focal length and t_z, 12 points 1 m away) moves the cost
# by 1e-14 of itself over 1e-7 of a parameter (sigma of u0 16 px): there two optimizers stopped
# at their tolerances agree to EQUAL_REFINE_SIGMA of its standard deviation instead.
EQUAL_REFINE = 1e-8
EQUAL_REFINE_SIGMA = 1e-4


def _refine_scale(x: np.ndarray) -> np.ndarray:
    scale = np.ones_like(x)
    scale[[0, 1, 3, 4]] = np.abs(x[[0, 1, 3, 4]])
    scale[8:11] = np.linalg.norm(x[8:11])
    return scale


def _assert_same_refine(fast, plain, q, *, sigma_too: bool = True):
    x_fast = refine.params_from_camera(fast.estimate.camera, q)
    x_plain = refine.params_from_camera(plain.estimate.camera, q)
    allowed = EQUAL_REFINE * _refine_scale(x_plain)
    if sigma_too:
        sigma = np.array([plain.estimate.sigma.get(k, 0.0) for k in refine.parameter_names(q)])
        allowed = np.maximum(allowed, EQUAL_REFINE_SIGMA * sigma)
    np.testing.assert_array_less(np.abs(x_fast - x_plain), allowed)
    assert fast.estimate.rms_px == pytest.approx(plain.estimate.rms_px, rel=1e-10)
    assert fast.estimate.sigma_names == plain.estimate.sigma_names
    for name in plain.estimate.sigma_names:
        assert fast.estimate.sigma[name] == pytest.approx(plain.estimate.sigma[name], rel=1e-4)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(s=scenarios(min_points=20),
       kappa=st.sampled_from([(), (-0.2,), (-0.25, 0.08), (0.1, -0.05, 0.01)]),
       fix=st.sampled_from([(), ("theta",), ("u0", "v0")]),
       sigma_px=st.sampled_from([0.05, 0.1, 0.3]),
       seed=st.integers(0, 2**16))
def test_the_labs_refine_equals_the_plain_one_on_random_cameras(s, kappa, fix, sigma_px, seed):
    """batched_refine.solve (the lab's path) and refine.solve (least_squares) on one noisy image.

    Where the plain fit is a proper one (RMS within twice the noise: the minimum near the truth,
    not a far local one, which two optimizers need not share) and kappa is determined.
    """
    camera = s.camera.replace(kappa=kappa)
    q = len(kappa)
    try:
        uv = camera.project(s.points_world_mm)[0]
    except CalibError:  # this kappa is not invertible over this camera's image
        return
    uv = uv + sigma_px * np.random.default_rng(seed).standard_normal(uv.shape)
    try:
        plain = refine.solve(s.points_world_mm, uv, distortion_terms=q, fix=fix)
    except CalibError:
        return
    assume(plain.estimate.rms_px < 2.0 * np.sqrt(2.0) * sigma_px)
    # kappa seen at all: a far, long-focal camera sees the rig within d^2 ~ 1e-3, where kappa's
    # valley is flat over whole units and Levenberg-Marquardt creeps (either may stop early).
    assume(all(plain.estimate.sigma.get(f"kappa{p}", 0.0) < 0.1 for p in range(1, q + 1)))
    # ... and the principal point a measurement (calib.conditioning's bound: sigma within 2 % of
    # the image), not a valley over tens of pixels traded against the rotation.
    width = s.camera.width_px
    assume(all(plain.estimate.sigma.get(k, 0.0) < MAX_FRACTION * width for k in ("u0", "v0")))
    fast = batched_refine.solve("refine", s.points_world_mm, uv, distortion_terms=q, fix=fix)
    _assert_same_refine(fast, plain, q)


@pytest.mark.oulu
@pytest.mark.parametrize("q, fix", [(0, ("theta",)), (1, ()), (2, ()), (3, ()), (2, ("u0", "v0"))])
def test_the_labs_refine_equals_the_plain_one_on_oulu(oulu, q, fix):
    X, uv = oulu.points_world_mm, oulu.pixels_px
    plain = refine.solve(X, uv, distortion_terms=q, fix=fix)
    fast = batched_refine.solve("refine", X, uv, distortion_terms=q, fix=fix)
    _assert_same_refine(fast, plain, q, sigma_too=False)  # 491 points: 1e-8 relative, no less


@pytest.mark.parametrize("kappa, fix", [((), ()), ((-0.2,), ()), ((), ("theta",)),
                                        ((-0.2, 0.05), ("u0", "v0"))])
def test_refine_batch_equals_refine_solve(kappa, fix):
    """The batched Levenberg-Marquardt on a stack of trials reaches refine.solve's optimum on
    each."""
    rig = load_scene("corner")
    camera = rig.default_camera(kappa=kappa)
    X = rig.points_world_mm
    q = len(kappa)
    uv = camera.project(X)[0] + 0.8 * np.random.default_rng(3).standard_normal((6, len(X), 2))
    starts = np.stack([refine.params_from_camera(homogeneous.solve(X, pixels).estimate.camera, q)
                       for pixels in uv])
    free = refine.free_mask(fix, q)
    if "theta" in fix:
        starts[:, 2] = np.pi / 2
    x, ok = refine_batch(starts, X, uv, q, free)
    assert ok.all()
    for k, pixels in enumerate(uv):
        d = refine.solve(X, pixels, distortion_terms=q, fix=fix)
        xs = refine.params_from_camera(d.estimate.camera, q)
        sigma = np.array([d.estimate.sigma.get(name, 0.0) for name in refine.parameter_names(q)])
        allowed = np.maximum(EQUAL_REFINE * _refine_scale(xs), EQUAL_REFINE_SIGMA * sigma)
        np.testing.assert_array_less(np.abs(x[k] - xs), allowed)
        np.testing.assert_array_equal(x[k, ~free], xs[~free])


def test_homogeneous_batch_counts_its_svd_fallbacks():
    rng = np.random.default_rng(8)
    X, camera = thin_rig(1e-3, rng)
    uv = camera.project(X)[0][None] + np.zeros((3, 1, 1))
    p = homogeneous_batch(to_h(X), uv)
    assert p["svd_fallbacks"] == 3
    np.testing.assert_allclose(p["alpha"], camera.alpha, rtol=1e-3)
