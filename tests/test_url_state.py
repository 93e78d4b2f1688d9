"""The setting's text: every state survives encode -> decode -> apply; bad text is one line, never a
traceback."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.lab.boundary import check_state
from app.lab.cameras import random_camera
from app.lab.state import LabState
from app.url_state import apply, decode, encode, restore_html, store_html
from calib.errors import CalibError
from scenes import list_scenes


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from(list_scenes()),
       st.sampled_from(["homogeneous", "m34", "radial"]),
       st.floats(0.0, 5.0), st.sampled_from(["image", "linear", "given"]), st.booleans())
def test_every_setting_survives_the_round_trip(seed, scene, method, sigma, center, rays):
    s = random_camera(LabState.from_scene(scene), np.random.default_rng(seed)).replace(
        method=method, sigma_px=sigma, radial_center=center, show_rays=rays, seed=seed % 1000)
    back = apply(LabState(), decode(encode(s)))
    assert back == s


def test_a_link_is_read_after_its_question_mark():
    s = LabState.from_scene(kappa1=-0.2, method="radial")
    assert apply(LabState(), decode("http://lab:8080/?" + encode(s))) == s


@pytest.mark.parametrize("text, words", [
    ("alpha=many", "'many' is not a float"),
    ("wings=2", "'wings' is not a control"),
    ("show_rays=maybe", "is not a bool"),
    ("x" * 3000, "is not a setting"),
    ("justtext", "not a control"),
    ("&&", "holds no"),
])
def test_bad_settings_are_one_line(text, words):
    with pytest.raises(CalibError) as err:
        decode(text)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_out_of_range_values_meet_the_boundary():
    old = LabState()
    new, notes = check_state(old, apply(old, decode("sigma_px=-3&method=magic")))
    assert (new.sigma_px == 0.0 and new.method == old.method
            and {n.field for n in notes} == {"sigma_px", "method"})


def test_the_page_snippets_carry_the_text_escaped():
    html = store_html('scene=a&alpha=1"><script>')
    assert "<script>" not in html and "&quot;" in html
    assert "location.search" in restore_html()


@pytest.mark.parametrize("view", [{}, {"present": True}, {"stage": "derivation"},
                                  {"present": True, "stage": "3d"},
                                  {"present": False, "stage": None}])
def test_the_pages_part_travels_beside_the_labs(view):
    from app.url_state import split_view

    s = LabState.from_scene(alpha=1001.0, method="m34")
    text = encode(s, view)
    lab, page = split_view(decode(text))
    # the lab ignores the page's part
    assert apply(LabState(), lab) == s and apply(LabState(), decode(text)) == s
    # only what differs from the defaults is written
    assert page == {k: v for k, v in view.items() if v}


def test_a_stage_that_is_not_one_is_refused_by_the_page_not_the_parser():
    from app.url_state import split_view
    from app.views import stage

    assert split_view(decode("stage=ceiling"))[1] == {"stage": "ceiling"}
    assert not stage.known("ceiling") and all(stage.known(s.key) for s in stage.STAGES)
