"""The results table: short numbers, no meaningless relative errors, R's angles with sigma, the
influence list.

Truth: the synthetic camera (its t_x is zero up to rounding for the default
pose), the method's own residuals recomputed here, the outliers the lab drew.
"""

from __future__ import annotations

import re

import numpy as np

from app.lab.compute import compute
from app.lab.state import LabState
from app.lab.table import NEAR_ZERO, ParamRow
from app.views import influence_table
from app.views.results_table import render_html


def _cell(html: str, name: str, kind: str) -> str:
    m = re.search(rf'data-param="{name}" data-kind="{kind}"[^>]*>([^<]*)<', html)
    assert m, (name, kind)
    return m.group(1)


def test_relative_error_is_a_dash_where_the_truth_is_about_zero():
    r = compute(LabState.from_scene(method="refine"))
    tx = next(row for row in r.rows if row.name == "tx")
    t = np.linalg.norm(r.true_camera.t_cam_world_mm)
    assert abs(tx.true) < NEAR_ZERO * t  # the default pose: the world origin straight ahead in x
    html = render_html(r)
    assert _cell(html, "tx", "rel") == "–"
    assert _cell(html, "alpha", "rel").endswith("%")
    assert "e+1" not in html  # no 1.68e+16 %


def test_near_zero_is_measured_against_the_parameters_scale():
    assert ParamRow("tx", 0.2, 0.3, scale=500.0).rel_error is None
    assert abs(ParamRow("tx", 100.0, 101.0, scale=500.0).rel_error - 0.01) < 1e-12
    assert abs(ParamRow("alpha", 970.0, 979.7).rel_error - 0.01) < 1e-12


def test_refine_gives_r_angles_with_sigma_and_short_numbers():
    r = compute(LabState.from_scene(method="refine"))
    html = render_html(r)
    sigma = r.derivation.estimate.sigma
    for name in ("rx", "ry", "rz"):
        shown = float(_cell(html, name, "sigma"))
        assert abs(shown - np.degrees(sigma[name])) <= 0.05 * np.degrees(sigma[name])
    cells = re.findall(r'data-kind="(?:true|est|abs|sigma)"[^>]*>([^<]*)<', html)
    assert cells and max(len(c) for c in cells) <= 10  # short enough to fit a column


def test_influence_list_names_the_largest_residuals_and_the_outliers():
    r = compute(LabState.from_scene(outlier_fraction=0.05, seed=3))
    html = influence_table.render_html(r)
    residual = np.linalg.norm(r.observed_px - r.reprojected_px, axis=1)
    worst = int(np.argmax(residual))
    first = re.search(r'data-kind="residual" data-point="(\d+)"><td>([^<]*)<', html)
    assert int(first.group(1)) == worst
    outliers = np.flatnonzero(r.observations.outlier)
    assert (int(r.used_index[worst]) in outliers) == ("outlier" in first.group(2))
    assert "Largest influence" in html


def test_points_file_table_has_no_truth_and_no_influence_failure():
    from calib.pointsfile import parse_points

    s = LabState.from_scene(sigma_px=0.3)
    r0 = compute(s)
    text = "\n".join(" ".join(f"{x:.6f}" for x in (*X, *uv))
                     for X, uv in zip(r0.points_world_mm, r0.observed_px))
    r = compute(s.replace(use_file=True), parse_points(text, source="t.txt"))
    html = render_html(r)
    assert "Real data" in html and 'data-kind="true"' not in html
    assert "Largest residuals" in influence_table.render_html(r)


def test_the_influence_list_reads_the_results_diagnosis():
    import dataclasses

    from calib.influence import PointInfluence, diagnose

    r = compute(LabState.from_scene(sigma_px=0.5))
    # what compute stored, independently
    by_residual, by_influence = diagnose(r.derivation, r.points_world_mm, 5)
    assert [p.index for p in r.diagnosis[1]] == [p.index for p in by_influence]
    assert [p.index for p in r.diagnosis[0]] == [p.index for p in by_residual]
    planted = (PointInfluence(4, 2.5, 0.25),)
    html = influence_table.render_html(dataclasses.replace(r, diagnosis=(planted, planted)))
    assert re.findall(r'data-kind="(residual|influence)" data-point="(\d+)"', html) == [
        ("residual", "4"), ("influence", "4")]
    assert "Largest influence" not in influence_table.render_html(
        dataclasses.replace(r, diagnosis=None))


def test_radials_principal_point_is_said_to_be_assumed_not_recovered():
    from app.lab.compute import compute
    from app.lab.state import LabState
    from app.views.results_table import render_html

    radial = render_html(compute(LabState.from_scene(method="radial", radial_center="image")))
    for name in ("u0", "v0"):
        assert (f'data-param="{name}" data-kind="assumed"' in radial
                and "assumed: the image center" in radial)
        assert f'data-param="{name}" data-kind="rel"' not in radial
    # what radial does recover keeps its errors
    assert 'data-param="alpha" data-kind="rel"' in radial
    plain = render_html(compute(LabState.from_scene(method="homogeneous")))
    assert 'data-kind="assumed"' not in plain and 'data-param="u0" data-kind="rel"' in plain
