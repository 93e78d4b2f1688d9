"""The 3D view's geometry of a result is computed once for every browser that shows it (a class's
followers).

Two scenes (two real viser servers, as two browsers) show the same result:
each gets the pyramids back-projected from the cameras independently of the
view (the pinhole model, numerically), the back-projection runs once per
camera, and a result computed afresh is computed afresh.
"""

from __future__ import annotations

import numpy as np
import pytest
import viser

from app.lab.compute import compute
from app.lab.state import LabState
from app.views import scene3d


@pytest.fixture()
def scenes():
    servers = [viser.ViserServer(host="127.0.0.1", port=0, verbose=False) for _ in range(2)]
    try:
        yield [scene3d.build(s.scene) for s in servers]
    finally:
        for s in servers:
            s.stop()


def _project(cam, X_world_mm: np.ndarray) -> np.ndarray:
    """Pixels of world points: u ~ K (R X + t), the pinhole model written out here."""
    Xc = X_world_mm @ cam.R_cam_world.T + cam.t_cam_world_mm
    uvw = Xc @ cam.K.T
    return uvw[:, :2] / uvw[:, 2:3]


def test_two_browsers_share_one_geometry_of_a_result(scenes, monkeypatch):
    calls = []
    real = scene3d.pyramid_segments
    monkeypatch.setattr(scene3d, "pyramid_segments",
                        lambda cam, depth: calls.append(depth) or real(cam, depth))
    result = compute(LabState.from_scene("two-faces", use_file=False))
    for h in scenes:
        scene3d.update(h, result)
    n_cameras = 1 + (result.derivation is not None)
    assert len(calls) == n_cameras  # once per camera, not once per browser
    a, b = (h.nodes["pyramid_true"].points for h in scenes)
    assert np.array_equal(a, b)
    # The base's corners (the ends of segments 0-3) project to the image's corners.
    cam = result.true_camera
    corners = np.asarray(a, float)[:4, 1] / scene3d.MM
    W, H = cam.width_px, cam.height_px
    assert np.allclose(_project(cam, corners), [[0, 0], [W, 0], [W, H], [0, H]], atol=1e-3)
    scene3d.update(scenes[0], compute(LabState.from_scene("two-faces", use_file=False)
                                      .replace(alpha=cam.alpha + 50)))
    assert len(calls) == 2 * n_cameras  # a new result: its own geometry
