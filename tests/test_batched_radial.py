"""The batched radial method of the Monte Carlo study against radial.solve, trial by trial."""

from __future__ import annotations

import numpy as np
import pytest

from calib.decompose_radial import decompose_radial, radial_parameters
from calib.errors import CalibError
from calib.methods import radial
from calib.observations import observe
from calib.study.batched_radial import radial_batch
from scenes import load_scene

REL = 1e-6


def _trials(kappa, T=10, sigma_px=0.5, seed=3):
    """T noisy images of the two-faces rig, with three that radial.solve refuses appended."""
    rig = load_scene("two-faces")
    truth = rig.default_camera(kappa=kappa)
    truth = truth.replace(center_px=(truth.u0, truth.v0))
    X, ideal = observe(truth, rig.points_world_mm).used()
    uv = ideal + sigma_px * np.random.default_rng(seed).standard_normal((T,) + ideal.shape)
    c = np.array(truth.center_px)
    flipped = uv[0].copy()  # v up: a left-handed image, rho <= 0 at the start of eq. (27)
    flipped[:, 1] = truth.height_px - flipped[:, 1]
    reflected = uv[1].copy()  # far points reflected through the center: behind the recovered camera
    far = np.argsort(np.linalg.norm(reflected - c, axis=1))[-5:]
    reflected[far] = 2 * c - reflected[far]
    missing = uv[2].copy()
    missing[7, 0] = np.nan
    return truth, X, np.concatenate([uv, [flipped, reflected, missing]])


@pytest.mark.parametrize("sigma_px", [0.5, 3.0])
@pytest.mark.parametrize("kappa", [(), (-0.2, 0.05)], ids=["pinhole", "distorted"])
@pytest.mark.parametrize("q", [1, 2, 3])
def test_batch_equals_radial_solve_trial_by_trial(q, kappa, sigma_px):
    truth, X, uv = _trials(kappa, sigma_px=sigma_px)
    size = (truth.width_px, truth.height_px)
    batch = radial_batch(X, uv, image_size_px=size, distortion_terms=q, center_px=truth.center_px)
    assert batch["R"].shape == (len(uv), 3, 3) and batch["t"].shape == (len(uv), 3)
    assert batch["kappa"].shape == (len(uv), q)
    failed = 0
    for k in range(len(uv)):
        try:
            cam = radial.solve(X, uv[k], distortion_terms=q, center=truth.center_px,
                               image_size_px=size)
        except CalibError:
            failed += 1
            assert all(np.isnan(v[k]).all() for v in batch.values()), k
            continue
        est = cam.estimate.camera
        for name in ("alpha", "beta", "theta", "u0", "v0"):
            assert batch[name][k] == pytest.approx(getattr(est, name), rel=REL), (k, name)
        np.testing.assert_allclose(batch["R"][k], est.R_cam_world, rtol=0, atol=REL)
        np.testing.assert_allclose(batch["t"][k], est.t_cam_world_mm, rtol=0,
                                   atol=REL * np.linalg.norm(est.t_cam_world_mm))
        # kappa_p by its effect at the farthest point's radius d (a kappa_3 there moves a point by
        # kappa_3 d^6 of its radius), relative to the effect of the whole model there.
        d_max = np.sqrt(np.max(np.sum((uv[k] - truth.center_px) ** 2, axis=1))) / est.alpha
        effect = d_max ** (2 * np.arange(1, q + 1))
        np.testing.assert_allclose(batch["kappa"][k] * effect, np.array(est.kappa) * effect, rtol=0,
                                   atol=REL * max(np.sum(np.abs(est.kappa) * effect), 1e-3))
    assert failed == 3  # the three appended images, and only those


def test_a_rig_the_method_refuses_fails_every_trial():
    rig = load_scene("plane")
    truth = rig.default_camera()
    X, ideal = observe(truth, rig.points_world_mm).used()
    with pytest.raises(CalibError):
        radial.solve(X, ideal, center=(truth.u0, truth.v0))
    batch = radial_batch(X, np.stack([ideal, ideal]),
                         image_size_px=(truth.width_px, truth.height_px),
                         distortion_terms=2, center_px=(truth.u0, truth.v0))
    assert all(np.isnan(v).all() for v in batch.values())


def test_bad_options_are_errors_naming_the_parameter():
    truth, X, uv = _trials(())
    size = (truth.width_px, truth.height_px)
    with pytest.raises(CalibError) as info:
        radial_batch(X, uv, image_size_px=size, distortion_terms=4, center_px=truth.center_px)
    assert info.value.parameter == "distortion_terms"
    with pytest.raises(CalibError) as info:
        radial_batch(X, uv, image_size_px=size, distortion_terms=2, center_px=(np.nan, 1.0))
    assert info.value.parameter == "center"


def test_eqs_22_to_26_on_a_stack_are_those_of_each_decomposition():
    """radial_parameters on a stack of m1, m2 gives, row by row, what decompose_radial shows."""
    rng = np.random.default_rng(5)
    m12 = rng.standard_normal((6, 2, 4))
    eps = rng.choice([-1, 1], 6)
    stacked = radial_parameters(m12, eps)
    for k in range(6):
        dec = decompose_radial(m12[k])
        chosen = dec.candidates[int(eps[k])]
        assert (stacked["theta"][k] == dec.theta
                and stacked["alpha_over_rho"][k] == dec.alpha_over_rho)
        assert stacked["beta_over_alpha"][k] == dec.beta_over_alpha
        np.testing.assert_array_equal(stacked["R"][k], chosen["R"])
        assert (stacked["tx"][k], stacked["ty"][k]) == (chosen["tx"], chosen["ty"])
