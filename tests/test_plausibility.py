"""Radial and refine are never silently wrong: checked against the truth and held-out points.

The cases are issue 28's fuzz (noise-free; focal 10 to 1e6 px; rigs 0.3 um to 10 m;
6 to 12 points; 20 % mirrored, one world axis negated; kappa up to near the limit
of invertibility at the image corners). Truth: the camera the pixels were made
with, and 30 more rig points it projects, held out of the fit. A camera is wrong
when alpha is off by more than 10 % or the held-out points by more than 1 px; on
a mirrored rig every returned camera is wrong (no rotation maps it). Wrong must
come with a warning; a mirror warning only where the rig is mirrored, and none
once it is flipped back; well-posed cases get none of these warnings at all.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from strategies import scenarios

from calib.camera import Camera
from calib.conventions import WORLD_AXES, mirror_world
from calib.errors import CalibError
from calib.methods import METHODS, solve
from calib.rotation import pose_from_orbit

W, H = 768, 576
N_HELD_OUT = 30
MIRROR_WORDS = "with one world axis negated"  # the plausibility check's mirror verdict


def make_case(
    n, log_size_mm, log_alpha, aspect, az, el, far, kappa_fraction, kappa_sign, mirrored, axis, seed
):
    """(rig points, pixels, held-out points, their pixels, true camera, mirrored); None: not imaged.

    The first n points are fitted, N_HELD_OUT more are held out.
    """
    rng = np.random.default_rng(seed)
    size = 10.0**log_size_mm
    alpha = 10.0**log_alpha
    beta = alpha * aspect
    X = rng.uniform(-size / 2, size / 2, (n + N_HELD_OUT, 3))
    r = np.linalg.norm(X, axis=1).max()
    q = 0.8 * min(W / 2 / alpha, H / 2 / beta)  # every point inside the image, with a margin
    R, t = pose_from_orbit(np.zeros(3), az, el, r * (1 + 1 / q) * far)
    plain = Camera(
        alpha=alpha,
        beta=beta,
        u0=W / 2,
        v0=H / 2,
        R_cam_world=R,
        t_cam_world_mm=t,
        width_px=W,
        height_px=H,
    )
    limit = 1.0 / (
        3 * plain.corner_radius() ** 2
    )  # kappa1 = -limit: f(r) stops increasing at the corner
    camera = plain.replace(
        kappa=(kappa_fraction * limit * (-1 if kappa_sign else 0.5),), center_px=(W / 2, H / 2)
    )
    try:
        uv = camera.project(X)[0]
    except CalibError:
        return None
    if mirrored:
        X = mirror_world(X, axis)
    return X[:n], uv[:n], X[n:], uv[n:], camera, bool(mirrored)


def random_case_args(rng, *, max_log_alpha: float = 6.0, mirrored_share: float = 0.2) -> tuple:
    """make_case's arguments drawn as the issue's fuzz drew them (numpy, for fixed sweeps)."""
    return (int(rng.integers(6, 13)), rng.uniform(np.log10(3e-4), 4), rng.uniform(1, max_log_alpha),
            rng.uniform(0.9, 1.1), rng.uniform(-180, 180), rng.uniform(-60, 60),
            rng.uniform(1.05, 3), rng.uniform(0, 0.95), rng.random() < 0.7,
            rng.random() < mirrored_share, WORLD_AXES[int(rng.integers(3))],
            int(rng.integers(2**32)))


def judge(derivation, X_held, uv_held, truth) -> tuple[float, float]:
    """(relative error of alpha, held-out points' RMS in px: inf where they do not project)."""
    cam = derivation.estimate.camera
    try:
        held = cam.project(X_held)[0]
    except CalibError:
        return abs(cam.alpha / truth.alpha - 1), np.inf
    return abs(cam.alpha / truth.alpha - 1), float(
        np.sqrt(np.mean(np.sum((held - uv_held) ** 2, axis=1)))
    )


cases = st.builds(
    make_case,
    n=st.integers(6, 12),
    log_size_mm=st.floats(np.log10(3e-4), 4.0),
    log_alpha=st.floats(1.0, 6.0),
    aspect=st.floats(0.9, 1.1),
    az=st.floats(-180, 180),
    el=st.floats(-60, 60),
    far=st.floats(1.05, 3.0),
    kappa_fraction=st.floats(0.0, 0.95),
    kappa_sign=st.booleans(),
    mirrored=st.integers(0, 4).map(lambda k: k == 0),
    axis=st.sampled_from(WORLD_AXES),
    seed=st.integers(0, 2**32 - 1),
)


def _outcome(method, case):
    """(derivation or None where refused, wrong, mirrored) for one case."""
    X, uv, X_held, uv_held, truth, mirrored = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # overflow on the way to a refusal
        try:
            d = solve(method, X, uv, image_size_px=(W, H))
        except CalibError:
            return None, False, mirrored
    alpha_error, held_px = judge(d, X_held, uv_held, truth)
    return d, mirrored or alpha_error > 0.1 or held_px > 1.0, mirrored


# Cases a sweep of 3000 found silently wrong before the check (make_case's arguments): radial on
# three mirrored rigs (alpha 3e11 to 1e12 times the truth, held-out points within 0.2 px: a far
# camera), refine in three wrong minima (alpha 24 to 42 % off).
SILENTLY_WRONG = [
    (
        8,
        -3.4214002424893,
        5.996690273061412,
        1.0910532786252118,
        64.26025662852567,
        -36.382222214810504,
        2.3308197152314296,
        0.18071435515181097,
        True,
        True,
        "Z",
        375954529,
    ),
    (
        12,
        -1.9051763790583633,
        5.943735870841274,
        0.9698666560341959,
        120.82459199662725,
        2.728875769487857,
        2.5721390295656485,
        0.8220503720924043,
        False,
        True,
        "Z",
        3827761387,
    ),
    (
        12,
        0.2024315008226485,
        5.828958556505086,
        1.002039625390452,
        15.100823659873782,
        34.750318142190395,
        1.3068953894672695,
        0.2833373264138625,
        False,
        True,
        "Y",
        3694576004,
    ),
    (
        8,
        -0.7214752440782752,
        3.4743565296856747,
        0.9134128236558238,
        -176.70479464607402,
        10.21826583951173,
        1.6092790585136452,
        0.730878699549727,
        False,
        False,
        "X",
        3745900618,
    ),
    (
        8,
        -0.2189560444223746,
        3.6554214542015786,
        1.0523344948847695,
        -82.70577923592568,
        -21.103499327525064,
        1.4510939519150714,
        0.9461753903536555,
        False,
        False,
        "X",
        1130507879,
    ),
    (
        8,
        2.229161592207114,
        4.177213534904337,
        1.0089102453599554,
        -69.30414433380874,
        49.79384507396301,
        1.5259072805551885,
        0.30525131987371884,
        False,
        False,
        "Z",
        2294027946,
    ),
]


def _with_examples(test):
    for args in SILENTLY_WRONG:
        test = example(case=make_case(*args))(test)
    return test


@pytest.mark.parametrize("method", ["radial", "refine"])
@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@_with_examples
@given(case=cases.filter(lambda c: c is not None))
def test_no_wrong_camera_without_a_warning(method, case):
    d, wrong, mirrored = _outcome(method, case)
    if d is None:
        return
    assert d.warnings or not wrong, (method, d.estimate.camera.alpha, case[4].alpha)
    mirror_said = any(MIRROR_WORDS in w for w in d.warnings)
    assert mirrored or not mirror_said, d.warnings  # a mirror named only where there is one
    if mirror_said:
        # Flipped back (negating any one axis makes the rig right-handed): no mirror is named.
        X, uv = case[0], case[1]
        try:
            again = solve(method, mirror_world(X, "Z"), uv, image_size_px=(W, H)).warnings
        except CalibError:
            again = ()
        assert not any(MIRROR_WORDS in w for w in again), again


def test_the_warnings_are_not_on_everything():
    """Over 50 fuzzed cases per method, some results are warned and some are not (stated below)."""
    rng = np.random.default_rng(11)
    counts = {m: [0, 0] for m in ("radial", "refine")}  # [returned, warned]
    made = 0
    while made < 50:
        case = make_case(*random_case_args(rng))
        if case is None:
            continue
        made += 1
        for method, tally in counts.items():
            d, wrong, _ = _outcome(method, case)
            if d is not None:
                tally[0] += 1
                tally[1] += bool(d.warnings)
                assert d.warnings or not wrong
    for method, (returned, warned) in counts.items():
        assert warned < returned, (method, returned, warned)
    assert (
        counts["refine"][1] > 0
    )  # radial is warned in about 2 % (mirrored rigs): maybe none of 50


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(
    scenario=scenarios(min_points=30, max_points=80, skew=False),
    kappa=st.floats(-0.2, 0.1),
    noise=st.floats(0.0, 0.5),
    seed=st.integers(0, 1000),
)
def test_well_posed_cases_get_no_plausibility_warning(scenario, kappa, noise, seed):
    """A realistic camera, 30-80 points, mild distortion, noise to 0.5 px: nothing added.

    Well-posed: the points fix the camera (the Cramer-Rao bound at the truth, refine's model,
    below 1.5 % of alpha and of the image's half-size for u0 and v0, well inside the check's 4 %,
    which issue 24's 10 % truth test sets; a narrow view of a small rig can leave alpha at 14 %
    with 30 points, and the check rightly says so), and the method itself has nothing to say.
    """
    from calib.methods.refine import jacobian_at
    from calib.uncertainty import predicted_covariance

    cam = scenario.camera.replace(
        kappa=(kappa,), center_px=(scenario.camera.u0, scenario.camera.v0)
    )
    X = scenario.points_world_mm
    bound = predicted_covariance(jacobian_at(cam.replace(kappa=(kappa, 0.0)), X, 2), noise)
    sd = np.sqrt(np.diag(bound))  # refine's order: alpha, beta, theta, u0, v0, ...
    assume(sd[0] < 0.015 * cam.alpha and sd[1] < 0.015 * cam.beta)
    assume(sd[3] < 0.015 * cam.width_px / 2 and sd[4] < 0.015 * cam.height_px / 2)
    uv = cam.project(X)[0] + noise * np.random.default_rng(seed).standard_normal((len(X), 2))
    for method in ("radial", "refine"):
        raw = METHODS[method].solve(X, uv, image_size_px=(cam.width_px, cam.height_px))
        assume(not raw.warnings)
        reviewed = solve(method, X, uv, image_size_px=(cam.width_px, cam.height_px))
        assert reviewed.warnings == raw.warnings, reviewed.warnings[len(raw.warnings) :]
        assert reviewed.estimate.rms_px == raw.estimate.rms_px


@pytest.mark.oulu
def test_oulu_gets_no_plausibility_warning(oulu):
    for method in ("radial", "refine"):
        raw = METHODS[method].solve(oulu.points_world_mm, oulu.pixels_px)
        assert solve(method, oulu.points_world_mm, oulu.pixels_px).warnings == raw.warnings


def test_refine_in_a_wrong_minimum_is_restarted_and_says_so():
    """The first case of a fixed sweep where refine from the DLT is silently off by over 10 %."""
    X, uv, X_held, uv_held, truth, _ = _a_wrong_minimum()
    raw = METHODS["refine"].solve(X, uv, image_size_px=(W, H))
    assert (
        judge(raw, X_held, uv_held, truth)[0] > 0.1 and not raw.warnings
    )  # the silent wrong camera
    d = solve("refine", X, uv, image_size_px=(W, H))
    assert any("wrong minimum" in w and "restarted" in w for w in d.warnings), d.warnings
    alpha_error, held_px = judge(d, X_held, uv_held, truth)
    assert alpha_error < 1e-6 and held_px < 1e-6


def _a_wrong_minimum():
    """The first case of a fixed sweep where refine from the homogeneous start is off by > 10 %."""
    rng = np.random.default_rng(3)
    for _ in range(400):
        args = random_case_args(rng, max_log_alpha=4.0, mirrored_share=0.0)
        case = make_case(*args)
        if case is None or len(case[0]) < 8:
            continue
        try:
            raw = METHODS["refine"].solve(case[0], case[1], image_size_px=(W, H))
        except CalibError:
            continue
        if judge(raw, case[2], case[3], case[4])[0] > 0.1 and not raw.warnings:
            return case
    pytest.fail("no wrong minimum in the sweep")
