"""Issue 24: near-degenerate rigs are answered right, or warned with their cause, or refused.

The cases: a 100 mm plane of points with 1 to 3 points raised 1 um to 10 mm, or a rig
0.3 um to 10 mm thick throughout, seen by a 1000 px camera from 250 to 600 mm, with 0 to
2 px of noise; every method, the linear ones with and without Hartley's normalization.
The truth is the camera the pixels were made with. Each case must be within 10 % of the
truth in alpha, beta, u0 and v0, or carry a warning that names its cause, or be refused
with one line; nothing else may raise. And no warning names a cause a check shows is not
there: every rig here is right-handed (so no mirror advice), and a principal point the
truth's Cramer-Rao bound resolves is not called unresolved.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calib.camera import Camera
from calib.conditioning import MAX_FRACTION, judgement, principal_point_sigma_px
from calib.errors import CalibError
from calib.methods import solve
from calib.rotation import pose_from_orbit

W, H = 768, 576
# Words of a warning that names why the points do not fix the camera (calib.methods.plausibility).
CAUSES = ("thick against", "off the plane of the others", "almost affinely", "depth varies",
          "points cover")
MIRROR_ADVICE = "pair through a mirror"
UNRESOLVED = "principal point is not resolved"
CONFIGS = [("homogeneous", {}), ("homogeneous", {"normalize": True}), ("m34", {}),
           ("m34", {"normalize": True}), ("radial", {"center_from": "image"}),
           ("radial", {"normalize": True}), ("refine", {}), ("refine", {"start": "m34"})]


def near_plane_case(kind, n_raised, log_height_mm, noise_px, az, el, distance_mm, seed):
    """(points, pixels, true camera): a plane with raised points, or a uniformly thin rig."""
    rng = np.random.default_rng(seed)
    g = np.linspace(-50.0, 50.0, 7)
    X = np.array([(x, y, 0.0) for x in g for y in g])
    height = 10.0**log_height_mm
    if kind == "raised":
        raised = rng.uniform(-40, 40, (n_raised, 3))
        raised[:, 2] = height
        X = np.vstack([X, raised])
    else:
        X[:, 2] = rng.uniform(-height / 2, height / 2, len(X))
    R, t = pose_from_orbit(np.zeros(3), az, el, distance_mm)
    cam = Camera(alpha=1000.0, beta=1000.0, u0=W / 2, v0=H / 2, R_cam_world=R,
                 t_cam_world_mm=t, width_px=W, height_px=H)
    uv = cam.project(X)[0] + noise_px * rng.standard_normal((len(X), 2))
    return X, uv, cam, noise_px


cases = st.builds(
    near_plane_case,
    kind=st.sampled_from(["raised", "thin"]),
    n_raised=st.integers(1, 3),
    log_height_mm=st.floats(-3.5, 1.0),  # 0.3 um to 10 mm
    noise_px=st.sampled_from([0.0, 0.1, 0.5, 1.0, 2.0]),
    az=st.floats(-60, 60),
    el=st.floats(15, 60),
    distance_mm=st.floats(250, 600),
    seed=st.integers(0, 2**32 - 1),
)


def verdict(method, options, X, uv, truth, noise_px):
    """(warnings, camera, error) of one solve, or (the refusal, None, None); raises nothing else."""
    try:
        d = solve(method, X, uv, image_size_px=(W, H), **options)
    except CalibError as exc:
        assert "\n" not in str(exc)
        return [str(exc)], None, None
    cam = d.estimate.camera
    error = max(abs(cam.alpha / truth.alpha - 1), abs(cam.beta / truth.beta - 1),
                abs(cam.u0 / truth.u0 - 1), abs(cam.v0 / truth.v0 - 1))
    return judgement(d, X), cam, error


def check_case(X, uv, truth, noise_px):
    sd_u0, sd_v0 = principal_point_sigma_px(truth, X, noise_px)
    resolved = max(sd_u0, sd_v0) < MAX_FRACTION * max(W, H) / 3
    for method, options in CONFIGS:
        said, cam, error = verdict(method, options, X, uv, truth, noise_px)
        if cam is None:
            continue  # refused with one line
        assert error <= 0.1 or any(c in w for w in said for c in CAUSES), (
            method, options, error, said)
        assert not any(MIRROR_ADVICE in w for w in said), (method, options, said)
        if resolved:
            assert not any(UNRESOLVED in w for w in said), (method, options, sd_u0, said)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases)
def test_near_degenerate_rigs_are_right_or_warned_with_their_cause(case):
    check_case(*case)


@pytest.mark.parametrize("kind,n_raised,log_height_mm,noise_px", [
    ("raised", 1, -1.0, 0.5),  # issue 24 case 1: a point raised 100 um, 0.5 px
    ("raised", 2, -3.0, 2.0),
    ("thin", 1, -3.5, 0.0),
    ("thin", 1, -1.95, 0.5),  # case 3: rigs 11-15 um thick
    ("thin", 1, 0.0, 0.5),  # case 3: a 1 mm rig with noise
])
def test_fixed_near_degenerate_rigs(kind, n_raised, log_height_mm, noise_px):
    check_case(*near_plane_case(kind, n_raised, log_height_mm, noise_px, 20.0, 30.0, 400.0, 1))
