"""Zhang's method on synthetic boards: exact recovery, the rank argument, sigma against spread."""

from __future__ import annotations

import numpy as np
import pytest

from calib.errors import CalibError, DegenerateRigError
from calib.methods import board_refine, zhang
from calib.rotation import matrix_from_rotvec

K_TRUE = np.array([[800.0, 0.0, 330.0], [0.0, 790.0, 245.0], [0.0, 0.0, 1.0]])
DIST_TRUE = np.array([-0.2, 0.05, 0.001, -0.0005, 0.01])
BOARD = zhang.board_points((9, 6), 25.0)


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("n_views", [3, 5, 13])
def test_noise_free_views_recover_K_distortion_and_poses(n_views):
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=n_views, tilt_deg=30.0,
                                  distortion=DIST_TRUE)
    d = zhang.solve(BOARD, views)
    est = d.estimate
    assert _rel(est.K, K_TRUE) < 1e-8
    assert np.max(np.abs(est.distortion - DIST_TRUE)) < 1e-8
    assert est.rms_px < 1e-8
    rvecs, tvecs = zhang.synthetic_poses(K_TRUE, BOARD, n_views=n_views, tilt_deg=30.0)
    for w, w_true in zip(est.rvecs, rvecs):
        assert np.abs(matrix_from_rotvec(w) - matrix_from_rotvec(w_true)).max() < 1e-8
    assert _rel(est.tvecs, tvecs) < 1e-8
    assert not d.warnings


def test_linear_K_is_exact_without_distortion_and_printed_as_a_step():
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=4, tilt_deg=25.0)
    d = zhang.solve(BOARD, views, refine=False)
    assert _rel(d.estimate.linear_K, K_TRUE) < 1e-8
    step = next(s for s in d.steps if "closed form" in s.title)
    assert _rel(step.values["K"], K_TRUE) < 1e-8
    # V b = 0 has six singular values, the last zero: b is its null vector.
    s = d.value("singular_values_relative")
    assert len(s) == 6 and s[-1] < 1e-9 < s[-2]
    assert d.value("rank_V") == 5


def test_one_view_is_refused_with_the_rank_explained():
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=1)
    with pytest.raises(DegenerateRigError, match="one view.*rank 2") as info:
        zhang.solve(BOARD, views)
    assert info.value.evidence["kind"] == "one-view"
    assert info.value.evidence["rank"] == 2
    assert any(s.eq == "Z9" for s in info.value.steps)  # the derivation as far as it went


def test_two_views_are_solved_with_zero_skew_assumed_and_said_so():
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=2, tilt_deg=30.0, distortion=DIST_TRUE)
    d = zhang.solve(BOARD, views)
    assert d.value("zero_skew_assumed") is True and d.options["zero_skew_assumed"]
    assert any("zero skew" in w for w in d.warnings)
    assert "zero skew" in d.step("Z9").note
    assert d.estimate.linear_K[0, 1] == 0.0
    assert _rel(d.estimate.K, K_TRUE) < 1e-8
    lin = zhang.solve(BOARD, zhang.synthetic_views(K_TRUE, BOARD, n_views=2), refine=False)
    assert _rel(lin.estimate.linear_K, K_TRUE) < 1e-8


def test_three_views_need_no_zero_skew_and_find_a_skew():
    K = K_TRUE.copy()
    K[0, 1] = 4.0
    views = zhang.synthetic_views(K, BOARD, n_views=3, tilt_deg=30.0)
    d = zhang.solve(BOARD, views, refine=False)
    assert d.value("zero_skew_assumed") is False
    assert _rel(d.estimate.linear_K, K) < 1e-8
    # Freed in the refinement too, the skew stays.
    assert _rel(zhang.solve(BOARD, views, fix=()).estimate.K, K) < 1e-8


def test_parallel_boards_are_refused_by_the_rank_of_V():
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=4, parallel=True)
    with pytest.raises(DegenerateRigError, match="rank 2 < 5.*parallel") as info:
        zhang.solve(BOARD, views)
    assert info.value.evidence["kind"] == "parallel"


def test_boards_nearly_parallel_warn():
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=3, tilt_deg=0.3)
    d = zhang.solve(BOARD, views, refine=False)
    assert any("nearly rank deficient" in w for w in d.warnings)


def test_the_worst_view_is_named_with_the_rms_without_it():
    rng = np.random.default_rng(3)
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=5, noise_px=0.2, rng=rng)
    views[3] = views[3] + rng.normal(0, 2.0, views[3].shape)
    d = zhang.solve(BOARD, views, view_names=list("abcde"))
    assert d.estimate.worst_view == "d"
    rms = d.estimate.view_rms_px
    others = np.concatenate([r for j, r in enumerate(d.estimate.residuals_px) if j != 3])
    assert d.value("rms_without_worst_px") == pytest.approx(
        np.sqrt(np.mean(np.sum(others**2, axis=1))))
    assert rms[3] > 3 * np.delete(rms, 3).max()
    assert len(d.value("point_residual_px")[3]) == len(BOARD)
    assert d.summary()["worst_view"] == "d"


def test_bad_boards_and_views_are_one_line():
    with pytest.raises(CalibError, match="collinear"):
        zhang.solve(np.column_stack([np.arange(6.0), np.zeros(6)]), [np.zeros((6, 2))] * 3)
    with pytest.raises(CalibError, match="view 2: 54 finite pixels"):
        zhang.solve(BOARD, [np.zeros((54, 2)), np.zeros((53, 2))])
    with pytest.raises(CalibError, match="cannot fix 'k9'"):
        zhang.solve(BOARD, zhang.synthetic_views(K_TRUE, BOARD, n_views=3), fix=("k9",))


def test_fixing_the_distortion_holds_it_at_zero():
    views = zhang.synthetic_views(K_TRUE, BOARD, n_views=4)
    d = zhang.solve(BOARD, views, fix=("skew", "distortion"))
    assert np.all(d.estimate.distortion == 0)
    assert set(d.estimate.sigma) == {"alpha", "beta", "u0", "v0"}


def test_the_analytic_jacobian_equals_central_differences():
    rng = np.random.default_rng(0)
    n_views = 3
    x = np.concatenate([[800.0, 790.0, 1.5, 330.0, 245.0], DIST_TRUE * 3,
                        *[np.concatenate([rng.normal(0, 0.3, 3), [-100, -60, 600]])
                          for _ in range(n_views)]])
    _, J = board_refine.model_and_jacobian(x, BOARD, n_views)
    J_num = np.empty_like(J)
    for k in range(len(x)):
        h = 1e-6 * max(1.0, abs(x[k]))
        up, down = x.copy(), x.copy()
        up[k] += h
        down[k] -= h
        J_num[:, :, k] = (board_refine.model_and_jacobian(up, BOARD, n_views, jacobian=False)[0]
                          - board_refine.model_and_jacobian(down, BOARD, n_views,
                                                            jacobian=False)[0]) / (2 * h)
    assert np.max(np.abs(J - J_num)) < 1e-5 * np.max(np.abs(J))


def test_sigma_matches_the_spread_of_a_monte_carlo():
    """400 noisy repeats of 4 views (35 points each): sigma of the covariance against the
    standard deviation of the estimates, per parameter, within 15 % (the spread of 400 is
    itself known to about 3.5 %)."""
    board = zhang.board_points((7, 5), 30.0)
    clean = zhang.synthetic_views(K_TRUE, board, n_views=4, tilt_deg=35.0,
                                  distortion=(-0.2, 0.05, 0, 0, 0))
    rng = np.random.default_rng(0)
    names = ("alpha", "beta", "u0", "v0", "k1", "k2")
    estimates, sigmas = [], []
    for _ in range(400):
        d = zhang.solve(board, [v + rng.normal(0, 0.5, v.shape) for v in clean],
                        fix=("skew", "p1", "p2", "k3"))
        e = d.estimate
        estimates.append([e.K[0, 0], e.K[1, 1], e.K[0, 2], e.K[1, 2], *e.distortion[:2]])
        sigmas.append([e.sigma[k] for k in names])
    ratio = np.std(estimates, axis=0, ddof=1) / np.mean(sigmas, axis=0)
    assert np.all((ratio > 0.85) & (ratio < 1.15)), dict(zip(names, ratio.round(3)))
