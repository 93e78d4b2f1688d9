"""The Results tab's OpenCV panel: the download read back by cv2.FileStorage, the refusals, the
comparison.

Truth: the lab's own estimate (what the file must carry), cv2.projectPoints on
the file's numbers against the lecture's reprojection, and the synthetic
camera that OpenCV and the lab both recover at noise 0.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.lab.compute import compute
from app.lab.state import LabState
from app.views import opencv_panel
from calib.errors import CalibError
from calib.opencv import read_opencv


def _cells(html: str, kind: str) -> dict[str, float]:
    rows = re.findall(r'<tr data-row="([^"]+)"><td>[^<]*</td><td data-kind="lab">([^<]*)</td>'
                      r'<td data-kind="opencv">([^<]*)</td>', html)
    col = 1 if kind == "lab" else 2
    return {r[0]: (np.nan if r[col] == "–" else float(r[col])) for r in rows}


def test_the_download_is_the_estimate_in_opencvs_layout(tmp_path):
    import cv2

    result = compute(LabState.from_scene(method="refine", kappa1=-0.2, sigma_px=0.2))
    name, content, words = opencv_panel.export(result)
    assert name.endswith(".yml")
    path = tmp_path / name
    path.write_bytes(content)
    cal = read_opencv(path)
    cam = result.derivation.estimate.camera
    assert np.allclose(cal["camera_matrix"], cam.K, rtol=1e-12)
    assert cal["rms"] == pytest.approx(result.rms_px, rel=1e-12)
    # OpenCV's projection of the rig with the file's numbers lands on the lab's reprojection.
    uv, _ = cv2.projectPoints(result.points_world_mm.reshape(-1, 1, 3), cal["rvec"], cal["tvec"],
                              cal["camera_matrix"], cal["distortion_coefficients"])
    gap = np.max(np.linalg.norm(uv[:, 0] - result.reprojected_px, axis=1))
    mismatch = float(re.search(r'data-mismatch="([^"]+)"', words).group(1))
    assert gap <= mismatch + 1e-6 and mismatch < 0.5
    k1 = cal["distortion_coefficients"].ravel()[0]
    assert f"k1 = {k1:.6g}" in words and "Largest mismatch" in words


@pytest.mark.parametrize("changes, words", [(dict(scene="plane"), "method failed"),
                                            (dict(image_axes="v-up"), "pair through a mirror")])
def test_a_failed_method_or_a_mirrored_camera_is_refused_in_one_line(changes, words):
    result = compute(LabState.from_scene(**{k: v for k, v in changes.items() if k == "scene"})
                     .replace(**{k: v for k, v in changes.items() if k != "scene"}))
    for action in (opencv_panel.export, opencv_panel.compare):
        with pytest.raises(CalibError, match=words) as info:
            action(result)
        assert "\n" not in str(info.value)


def test_compare_shows_opencv_beside_the_lab_and_both_find_the_camera():
    result = compute(LabState.from_scene(method="refine", sigma_px=0.0, theta_deg=90.0,
                                         distortion_terms=1))
    true = result.true_camera
    html = opencv_panel.compare(result)
    lab, cv = _cells(html, "lab"), _cells(html, "opencv")
    for name, (i, j) in {"fx = K11": (0, 0), "fy = K22": (1, 1), "cx = K13": (0, 2),
                         "cy = K23": (1, 2)}.items():
        assert cv[name] == pytest.approx(true.K[i, j], abs=1e-3)
        assert lab[name] == pytest.approx(true.K[i, j], abs=1e-3)
    assert cv["RMS (px)"] < 1e-4 and lab["RMS (px)"] < 1e-4
    assert cv["k2"] == 0.0 and cv["k3"] == 0.0  # one distortion term: k2, k3 held
    assert "homogeneous method's K" in html
