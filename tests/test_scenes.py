"""Stored rigs: every scene loads, has depth (except ``plane``), a valid body, and a default view
that sees it all."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from calib.errors import CalibError
from calib.methods import solve
from calib.observations import observe
from scenes import DEFAULT_SCENE, list_scenes, load_scene
from strategies import scene_camera

SCENES = list_scenes()


def test_the_scenes():
    assert SCENES == ["cloud", "corner", "plane", "two-faces"]
    assert DEFAULT_SCENE in SCENES


@pytest.mark.parametrize("name", SCENES)
def test_scene_loads(name):
    rig = load_scene(name)
    assert rig.name == name and rig.title and rig.description
    X, N = rig.points_world_mm, rig.normals_world
    assert X.ndim == 2 and X.shape[1] == 3 and len(X) >= 100 and np.isfinite(X).all()
    assert N.shape == X.shape
    norms = np.linalg.norm(N, axis=1)
    assert np.all((np.abs(norms - 1) < 1e-12) | (norms == 0))
    assert len(np.unique(X, axis=0)) == len(X)  # no fiducial twice
    with pytest.raises(ValueError):
        X[0, 0] = 1.0  # shared by every caller (cached): read-only


@pytest.mark.parametrize("name", SCENES)
def test_depth(name):
    """Relative singular values of the centered rig: only ``plane`` is flat."""
    X = load_scene(name).points_world_mm
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if name == "plane":
        assert s[2] / s[0] < 1e-12
    else:
        assert s[2] / s[0] > 0.2


@pytest.mark.parametrize("name", SCENES)
def test_mesh_is_a_valid_body(name):
    rig = load_scene(name)
    mesh = rig.mesh
    assert isinstance(mesh, trimesh.Trimesh)
    assert len(mesh.faces) > 0 and np.isfinite(mesh.vertices).all()
    assert mesh.is_winding_consistent
    for part in mesh.split(only_watertight=False):
        assert part.is_watertight and part.volume > 0
    # The dots are on the body's surface (or, for a cloud, inside its box).
    lo, hi = mesh.bounds
    X = rig.points_world_mm
    assert np.all((X >= lo - 1e-9) & (X <= hi + 1e-9))
    if np.any(rig.normals_world):
        # Distance to every triangle, brute force (trimesh.proximity needs rtree, not a dependency).
        tri = np.repeat(mesh.triangles[None], len(X), axis=0).reshape(-1, 3, 3)
        pts = np.repeat(X, len(mesh.triangles), axis=0)
        closest = trimesh.triangles.closest_point(tri, pts)
        distance = np.linalg.norm(closest - pts, axis=1).reshape(len(X), -1).min(axis=1)
        assert distance.max() < 1e-6


@pytest.mark.parametrize("name", SCENES)
def test_default_camera_sees_every_point(name):
    rig = load_scene(name)
    cam = scene_camera(name)
    obs = observe(cam, rig.points_world_mm)
    assert obs.visible.all()
    px = obs.ideal_px
    assert np.all((px >= 0) & (px <= [cam.width_px, cam.height_px]))
    # faces turned towards the camera: the dots are not seen from behind
    if np.any(rig.normals_world):
        to_camera = cam.center_world_mm - rig.points_world_mm
        assert np.all(np.sum(to_camera * rig.normals_world, axis=1) > 0)


@pytest.mark.parametrize("name", [n for n in SCENES if n != "plane"])
def test_default_view_calibrates(name):
    cam = scene_camera(name)
    X = np.array(load_scene(name).points_world_mm)
    est = solve("homogeneous", X, cam.project(X)[0]).estimate.camera
    assert est.alpha == pytest.approx(cam.alpha, rel=1e-8)


def test_unknown_scene():
    with pytest.raises(CalibError, match="unknown scene 'cube'; choose one of cloud, corner, "
                                         "plane, two-faces"):
        load_scene("cube")


@pytest.mark.parametrize("name", ["../scenes/data/two-faces", "../../../../tmp/x/evil",
                                  "/etc/passwd", "two-faces.json", "", "two-faces/../corner",
                                  None, 3])
def test_a_scene_is_a_shipped_name_never_a_path(name):
    """A browser can send any string as the scene: none of them reaches the file system."""
    with pytest.raises(CalibError, match=r"^unknown scene .*; choose one of .*two-faces"):
        load_scene(name)


def test_the_scene_cache_holds_only_shipped_scenes():
    from scenes.loader import _load

    for name in list_scenes():
        load_scene(name)
    for bad in ("a", "b", "../c"):
        with pytest.raises(CalibError):
            load_scene(bad)
    assert _load.cache_info().currsize <= len(list_scenes())
