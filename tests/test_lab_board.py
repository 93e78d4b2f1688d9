"""The board lab's model without a browser: synthetic scenes, the rank cases, photographs."""

from __future__ import annotations

import numpy as np

from app.lab.board import TRUE_K, BoardSetting, compute_board
from app.views.board_tab import render_derivation, render_image, render_status


def test_a_board_in_five_poses_is_calibrated_and_shown():
    r = compute_board(BoardSetting(n_views=5, noise_px=0.0, k1=-0.2))
    assert r.error == "" and r.derivation is not None
    assert np.allclose(r.derivation.estimate.K, TRUE_K, rtol=1e-8)
    assert 'data-worst="view' in render_status(r)
    assert 'data-view="view 1"' in render_image(r, {})
    assert render_derivation(r).count('class="cl-step"') == len(r.derivation.steps)


def test_one_view_fails_with_the_rank_and_its_steps_shown():
    r = compute_board(BoardSetting(n_views=1))
    assert r.derivation is None and "rank 2" in r.error
    html = render_derivation(r)
    assert 'data-failed="true"' in html and 'data-eq="Z9"' in html
    assert "rank 2" in render_status(r)


def test_two_views_say_zero_skew_and_parallel_boards_fail():
    r = compute_board(BoardSetting(n_views=2))
    assert any("zero skew" in w for w in r.derivation.warnings)
    r = compute_board(BoardSetting(n_views=6, parallel=True, noise_px=0.0, k1=0.0))
    assert r.derivation is None and "parallel" in r.error
    # With noise and distortion V keeps full rank, but b is no camera's: one line, tilt more.
    r = compute_board(BoardSetting(n_views=6, parallel=True))
    assert r.derivation is None and "tilt the board" in r.error


def test_photographs_mode_without_photographs_says_what_to_do():
    r = compute_board(BoardSetting(mode="photographs"))
    assert r.derivation is None and "upload" in r.error
    assert render_image(r, {}).count("<svg") == 0


class _Node:
    removed = False

    def remove(self):
        self.removed = True


class _Scene:
    def __init__(self):
        self.meshes, self.frustums = {}, []

    def add_frame(self, name, **kw):
        return _Node()

    def add_camera_frustum(self, name, **kw):
        self.frustums.append(name)
        return _Node()

    def add_mesh_simple(self, name, vertices, faces, **kw):
        self.meshes[name] = vertices
        return _Node()


def test_the_3d_view_has_the_camera_and_every_pose_true_and_estimated():
    from types import SimpleNamespace

    from app.views.board_tab import BoardTab, _render_3d

    scene = _Scene()
    tab = BoardTab({"show3d": SimpleNamespace(value=True)}, None, None, None, scene)
    r = compute_board(BoardSetting(n_views=4, noise_px=0.0))
    _render_3d(tab, r)
    assert scene.frustums == ["/board/camera"] and len(scene.meshes) == 8
    for k in range(4):  # noise-free: each estimated board lies on its true one
        assert np.allclose(scene.meshes[f"/board/est_{k}"], scene.meshes[f"/board/true_{k + 4}"],
                           atol=1e-9)
    old = list(tab.nodes)
    tab.controls["show3d"].value = False
    _render_3d(tab, r)
    assert all(n.removed for n in old) and not tab.nodes
