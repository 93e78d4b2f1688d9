"""The refine model's fast path (calib.study.batched_refine) gives the plain model's numbers.

- a stack of trials gives each trial's pixels and Jacobian to the last bit, whatever the others do
  (a tiny rotation, points behind the camera, a kappa that cannot produce the points, no kappa),
  and those of the plain model (:func:`calib.methods.refine.model_and_jacobian`) to rounding;
- the concave branch of the positivity test never claims f' > 0 where f' has a root.
"""

from __future__ import annotations

import numpy as np

from calib.distortion import _positive_on_unit_interval, max_invertible_radius
from calib.methods import refine
from calib.study import batched_refine


def _stack(rng: np.random.Generator, q: int) -> np.ndarray:
    x = np.tile([900.0, 890.0, np.pi / 2 + 0.01, 380.0, 290.0, 0.3, -0.2, 0.1, 5.0, -3.0, 700.0],
                (5, 1))
    x = np.hstack([x, np.tile([-0.2, 0.05, 0.01][:q], (5, 1))])
    x[:, 5:8] *= rng.uniform(0.5, 1.5, (5, 1))
    x[1, 5:8] = [3e-4, -2e-4, 1e-4]  # below the series' angle
    x[2, 10] = 60.0  # some points behind the camera
    if q:
        x[3, 10], x[3, 11:] = 300.0, 0.0
        x[3, 11] = -4.0  # f' = 1 - 12 r^2 turns before the points' radius: distort decides (NaN)
        x[4, 11:] = 0.0  # a pinhole trial
    return x


def test_a_stack_of_trials_equals_each_trial_alone_and_the_plain_model():
    rng = np.random.default_rng(7)
    X = rng.uniform(-100.0, 100.0, (40, 3))
    for q in range(4):
        x = _stack(rng, q)
        pixels, J = batched_refine.model_and_jacobian(x, X, q)
        assert np.isnan(pixels[2]).any() and not np.isnan(pixels[0]).any()
        assert np.isnan(pixels[3]).all() == (q > 0)
        for k in range(len(x)):
            alone, J_alone = batched_refine.model_and_jacobian(x[k:k + 1], X, q)
            np.testing.assert_array_equal(pixels[k], alone[0])
            np.testing.assert_array_equal(J[k], J_alone[0])
            plain, J_plain = refine.model_and_jacobian(x[k], X, q)
            np.testing.assert_array_equal(np.isnan(plain), np.isnan(pixels[k]))
            np.testing.assert_allclose(pixels[k], plain, rtol=1e-13, atol=1e-10)
            if not np.isnan(plain).any():
                scale = np.abs(J_plain).max(axis=(0, 1))
                np.testing.assert_allclose(J[k], J_plain, rtol=0, atol=1e-12 * scale.max())
        np.testing.assert_array_equal(
            batched_refine.model_and_jacobian(x, X, q, jacobian=False)[0], pixels)


def test_the_concave_positivity_branch_never_hides_a_root():
    """kappa_1 > 0 against a large negative kappa_2 (and a kappa_3 of either sign): the value
    at the end decides."""
    rng = np.random.default_rng(9)
    x = np.linspace(0.0, 1.0, 20001)
    claimed = 0
    for _ in range(3000):
        coeffs = [1.0, rng.uniform(0.0, 3.0), -rng.uniform(0.0, 6.0),
                  rng.uniform(-1.0, 1.0)][:rng.integers(3, 5)]
        if _positive_on_unit_interval(coeffs):
            claimed += 1
            assert np.polyval(coeffs[::-1], x).min() > 0, coeffs
    assert claimed > 500
    # In max_invertible_radius: the whole range, without a root finder, where f' stays positive.
    assert max_invertible_radius((1.6, -26.4), 0.3135) == 0.3135
