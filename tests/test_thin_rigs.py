"""Nearly planar rigs (issue 8): the homogeneous method recovers alpha or refuses the rig in one
line.

A noise-free rig a few micrometres thick over 200 mm has depth, but only
just: the plane's three near-null vectors of P (eq. 2) crowd the camera's m.
Whatever the thickness, the method must either recover alpha to 1e-3
relative or refuse the rig as (nearly) planar with a one-line CalibError:
never a silently wrong camera, never a numpy warning, never the misleading
"left-handed image frame" warning.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calib.camera import Camera
from calib.errors import CalibError, DegenerateRigError
from calib.methods import solve
from calib.pointsfile import format_points, parse_points
from calib.rotation import matrix_from_rotvec, pose_from_orbit
from strategies import intrinsics

ALPHA_REL = 1e-3
RIG_SIZE_MM = 200.0
PROPERTY = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def thin_rig(rng: np.random.Generator, thickness_mm: float, n: int) -> np.ndarray:
    """n points in a slab RIG_SIZE_MM across and ``thickness_mm`` thick, turned and moved at
    random."""
    half = RIG_SIZE_MM / 2
    local = np.column_stack([rng.uniform(-half, half, (n, 2)),
                             rng.uniform(-thickness_mm / 2, thickness_mm / 2, n)])
    axis = rng.standard_normal(3)
    R = matrix_from_rotvec(axis / np.linalg.norm(axis) * rng.uniform(0, np.pi))
    return local @ R.T + rng.uniform(-50.0, 50.0, 3)


@st.composite
def thin_scenarios(draw, thickness_um: tuple[float, float]):
    """(camera, points, exact pixels): a thin rig seen whole by a camera of real intrinsics."""
    log_um = draw(st.floats(np.log10(thickness_um[0]), np.log10(thickness_um[1])))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    X = thin_rig(rng, 10.0**log_um * 1e-3, draw(st.integers(12, 120)))
    k = draw(intrinsics(skew=True))
    centroid = X.mean(axis=0)
    radius = max(float(np.max(np.linalg.norm(X - centroid, axis=1))),
                 float(np.linalg.norm(centroid)))
    cot, sin = abs(np.cos(k["theta"]) / np.sin(k["theta"])), np.sin(k["theta"])
    half_u, half_v = min(k["u0"], k["width_px"] - k["u0"]), min(k["v0"], k["height_px"] - k["v0"])
    q = 0.8 * min(half_u / (k["alpha"] * (1.0 + cot)), half_v / (k["beta"] / sin))
    R, t = pose_from_orbit(centroid, azimuth_deg=draw(st.floats(0.0, 360.0)),
                           elevation_deg=draw(st.floats(-75.0, 75.0)),
                           distance_mm=radius * (1.0 + 1.0 / q),
                           roll_deg=draw(st.floats(-180.0, 180.0)))
    camera = Camera(R_cam_world=R, t_cam_world_mm=t, **k)
    return camera, X, camera.project(X)[0]


def through_a_file(X: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points as ``calib-lab solve`` reads them back from a points file (9 significant
    digits)."""
    data = parse_points(format_points(X, uv))
    return data.points_world_mm, data.pixels_px


def assert_recovers_or_refuses(camera: Camera, X: np.ndarray, uv: np.ndarray) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning (e.g. divide by zero) fails the test
        with np.errstate(divide="raise", over="raise", invalid="raise"):
            try:
                d = solve("homogeneous", X, uv)
            except CalibError as exc:
                assert isinstance(exc, DegenerateRigError), exc
                assert exc.evidence["kind"] in ("planar", "not-unique")
                assert "\n" not in str(exc)
                return
    assert abs(d.estimate.camera.alpha / camera.alpha - 1) < ALPHA_REL
    assert not any("left-handed" in w for w in d.warnings), d.warnings


@PROPERTY
@given(thin_scenarios((0.3, 10.0)))
def test_thin_rig_recovers_alpha_or_is_refused(scenario):
    assert_recovers_or_refuses(*scenario)


@PROPERTY
@given(thin_scenarios((0.3, 300.0)))
def test_thin_rig_read_from_a_file_recovers_alpha_or_is_refused(scenario):
    """A file's 9 digits are noise of ~1e-9 relative: the thinnest rigs lose alpha to it, so they
    are refused."""
    camera, X, uv = scenario
    assert_recovers_or_refuses(camera, *through_a_file(X, uv))


@PROPERTY
@given(thin_scenarios((0.3, 10.0)))
def test_a_refused_thin_rig_carries_the_singular_values_of_P(scenario):
    camera, X, uv = scenario
    with pytest.raises(DegenerateRigError) as info:
        solve("homogeneous", X, uv)
    relative = info.value.evidence["singular_values_relative"]
    assert relative[0] == 1.0 and np.all(np.diff(relative) <= 0)
    # The plane's three near-null vectors beside the camera's: four small singular values in
    # Hartley's frame.
    assert relative[-4] < 1e-3 < relative[-5]
    assert [s.eq for s in info.value.steps] == ["1", "2", "2"]


@pytest.mark.parametrize("thickness_um", [0.3, 1.0, 3.0, 10.0])
def test_cli_on_a_thin_rig(thickness_um, tmp_path):
    """``calib-lab solve FILE``: exit 0 with alpha right, or exit 2 with one ``error:`` line; no
    numpy warning."""
    rng = np.random.default_rng(int(thickness_um * 10))
    X = thin_rig(rng, thickness_um * 1e-3, 60)
    R, t = pose_from_orbit(X.mean(axis=0), azimuth_deg=30.0, elevation_deg=40.0, distance_mm=900.0,
                           roll_deg=10.0)
    camera = Camera(alpha=1000.0, beta=990.0, u0=384.0, v0=288.0, R_cam_world=R, t_cam_world_mm=t)
    path = tmp_path / "thin.txt"
    path.write_text(format_points(X, camera.project(X)[0]))
    proc = subprocess.run([sys.executable, "-m", "app.cli.main", "solve", str(path), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert "Traceback" not in proc.stderr and "Warning" not in proc.stderr, proc.stderr
    if proc.returncode == 0:
        assert proc.stderr == ""
        out = json.loads(proc.stdout)
        assert abs(out["alpha"] / camera.alpha - 1) < ALPHA_REL
        assert not any("left-handed" in w for w in out["warnings"])
    else:
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: the rig is planar"), proc.stderr
