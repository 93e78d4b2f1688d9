"""The bench section "board" runs, registered, and its two solvers agree (no timing asserted)."""

from __future__ import annotations

from app.bench import SECTIONS


def test_board_section_compares_with_opencv_on_the_same_corners():
    rows = SECTIONS["board"](True)
    solves = [r for r in rows if r["case"].startswith("zhang on")]
    assert any("synthetic" in r["case"] for r in solves)
    for r in solves:
        assert abs(r["d_rms_px"]) < 1e-3 and r["max_d_fx_fy_cx_cy_px"] < 0.05
        assert r["zhang_s"] > 0 and r["opencv_s"] > 0
    detections = [r for r in rows if r["case"].startswith("detect ")]
    assert all(r["found"] for r in detections)
