"""ComputePool: the computation in worker processes gives what compute() gives in this process.

The truth is the in-process :func:`app.lab.compute.compute` of the same state
(itself tested against synthetic ground truth in test_lab_compute.py): the
estimate, the views' HTML rendered in the worker, and the objects restored on
this side (the rig) must all match it.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.bench.lab import rig_with
from app.lab.compute import compute
from app.lab.pool import ComputePool
from app.lab.state import LabState
from app.views import pages
from calib.camera import Camera
from calib.pointsfile import parse_points


@pytest.fixture(scope="module")
def pool():
    p = ComputePool(1, prerender=pages.prerender)
    yield p
    p.close()


def test_a_worker_computes_what_this_process_computes(pool):
    rig = rig_with(1000)  # not a stored scene (a denser grid on both faces): sent to the worker
                          # once, then named by its key
    for alpha in (900.0, 1234.5):
        state = LabState.from_scene("two-faces", alpha=alpha, sigma_px=0.3, seed=4)
        here, there = compute(state, rig=rig), pool.compute(state, rig=rig)
        assert there.rig is rig and there.error is None
        np.testing.assert_allclose(there.derivation.estimate.camera.K,
                                   here.derivation.estimate.camera.K, rtol=1e-12)
        np.testing.assert_array_equal(there.observed_px, here.observed_px)
        # The HTML came from the worker and is what the views would render here.
        assert set(there.prerendered) == {"image", "status", "derivation", "results", "influence",
                                          "instruments"}
        assert there.prerendered == pages.prerender(here)
        assert f'data-value="{alpha:.10g}"' in there.prerendered["results"]


def test_a_draft_is_the_full_result_without_the_diagnosis_and_the_instruments(pool):
    state = LabState.from_scene("two-faces", method="refine", alpha=1010.0, sigma_px=0.4, seed=2,
                                kappa1=-0.1)
    full, draft = pool.compute(state), pool.compute(state, draft=True)
    assert not full.draft and draft.draft
    assert full.diagnosis is not None and draft.diagnosis is None
    np.testing.assert_array_equal(draft.derivation.estimate.camera.K,
                                  full.derivation.estimate.camera.K)
    assert [s.values.keys() for s in draft.derivation.steps] == [s.values.keys()
                                                                 for s in full.derivation.steps]
    assert draft.moments == full.moments and draft.rows == full.rows
    # What the eye follows is the full result's; the held views are not rendered at all.
    assert set(draft.prerendered) == {"image", "status", "derivation", "results"}
    for name in ("status", "derivation", "results"):
        assert draft.prerendered[name] == full.prerendered[name]


def test_a_stored_scene_and_a_points_file(pool):
    state = LabState.from_scene("corner", alpha=1100.0)
    r = pool.compute(state)
    assert r.rig is not None and r.rig.name == "corner" and r.derivation is not None
    cam = Camera(alpha=800.0, beta=790.0, u0=320.0, v0=240.0, R_cam_world=np.eye(3),
                 t_cam_world_mm=np.array([0.0, 0.0, 1000.0]), width_px=640, height_px=480)
    X = np.random.default_rng(1).uniform(-200, 200, (30, 3))
    uv, _ = cam.project(X)
    rows = np.hstack([X, uv])
    data = parse_points("\n".join(" ".join(f"{float(v):.9f}" for v in row) for row in rows),
                        source="f.txt")
    state = LabState.from_scene("two-faces", use_file=True)
    for _ in range(2):  # the file is sent once, then named
        r = pool.compute(state, data)
        assert r.rig is None and r.source == "points file f.txt"
        assert abs(r.derivation.estimate.camera.alpha - 800.0) < 1e-4


def test_a_closed_pool_computes_in_this_process():
    p = ComputePool(1)
    p.close()
    state = LabState.from_scene("two-faces", alpha=1000.0)
    r = p.compute(state)
    assert (r.prerendered == {}
            and abs(r.derivation.estimate.camera.alpha
                    - compute(state).derivation.estimate.camera.alpha) < 1e-9)
