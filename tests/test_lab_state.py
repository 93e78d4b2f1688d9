"""LabState: defaults from each scene's data file, replacing fields, slider ranges."""

from __future__ import annotations

import dataclasses
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.lab.boundary import check_state
from app.lab.state import IMAGE_SIZES, RANGES, LabState, Range
from scenes import list_scenes
from scenes.loader import DATA_DIR


@pytest.mark.parametrize("name", list_scenes())
def test_defaults_are_the_scene_files_view_and_intrinsics(name):
    spec = json.loads((DATA_DIR / f"{name}.json").read_text())
    s = LabState.from_scene(name)
    intr, view = spec["intrinsics"], spec["view"]
    assert (s.alpha, s.beta, s.theta_deg, s.u0, s.v0) == (intr["alpha"], intr["beta"],
                                                          intr["theta_deg"], intr["u0"], intr["v0"])
    assert (s.width_px, s.height_px) == (intr["width_px"], intr["height_px"])
    assert (s.azimuth_deg, s.elevation_deg, s.distance_mm) == (view["azimuth_deg"],
                                                               view["elevation_deg"],
                                                               view["distance_mm"])
    assert s.scene == name and s.kappa == ()


@pytest.mark.parametrize("name", list_scenes())
def test_every_default_lies_within_its_slider(name):
    s = LabState.from_scene(name)
    for field, r in RANGES.items():
        assert r.min <= getattr(s, field) <= r.max, field
    assert (s.width_px, s.height_px) in IMAGE_SIZES


def test_with_scene_resets_the_camera_and_keeps_noise_method_display():
    s = LabState.from_scene("two-faces").replace(alpha=1500.0, kappa1=0.2, sigma_px=2.0,
                                                 method="m34", residual_gain=50.0, seed=7)
    t = s.with_scene("cloud")
    assert t.scene == "cloud" and t.alpha == LabState.from_scene("cloud").alpha and t.kappa == ()
    assert (t.sigma_px, t.method, t.residual_gain, t.seed) == (2.0, "m34", 50.0, 7)


def test_state_is_a_frozen_value():
    s = LabState.from_scene()
    assert s.replace(alpha=1000.0) == LabState.from_scene(alpha=1000.0)
    assert s.replace() is s
    with pytest.raises(TypeError):
        s.replace(alfa=1.0)
    with pytest.raises(AttributeError):
        s.alpha = 3.0  # type: ignore[misc]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.0, 0.1, -0.25]), min_size=3, max_size=3))
def test_kappa_drops_trailing_zeros_only(k):
    s = LabState(kappa1=k[0], kappa2=k[1], kappa3=k[2])
    q = len(s.kappa)
    assert list(s.kappa) == k[:q]
    assert all(x == 0.0 for x in k[q:])
    assert q == 0 or s.kappa[-1] != 0.0


@settings(max_examples=60, deadline=None)
@given(st.floats(-1e6, 1e6), st.floats(-100, 100), st.floats(0.1, 100))
def test_clip_stays_inside_and_keeps_inside_values(x, lo, width):
    r = Range(lo, lo + width, 0.1)
    y = r.clip(x)
    assert r.min <= y <= r.max
    if r.min <= x <= r.max:
        assert y == x


def test_camera_sliders_span_the_parameters_limits():
    from calib.parameters import PARAMETERS

    # The state holds theta in degrees, the unit calib.parameters shows (and bounds) it in.
    fields = {"alpha": "alpha", "beta": "beta", "theta_deg": "theta", "u0": "u0", "v0": "v0",
              "kappa1": "kappa1", "kappa2": "kappa2", "kappa3": "kappa3"}
    assert PARAMETERS["theta"].unit == "deg"
    for field, name in fields.items():
        assert (RANGES[field].min, RANGES[field].max) == (PARAMETERS[name].low,
                                                          PARAMETERS[name].high), field


_FIELDS = [f.name for f in dataclasses.fields(LabState)]
_ANY_VALUE = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                       st.booleans(),
                       st.sampled_from(["v-up", "sideways", "refine", "two-faces", "../x", "",
                                        "given"]), st.none())


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(_FIELDS), _ANY_VALUE, max_size=4))
def test_replace_is_dataclasses_replace(changes):
    s = LabState.from_scene("corner")
    got, expected = s.replace(**changes), dataclasses.replace(s, **changes)
    assert got == expected and hash(got) == hash(expected) and type(got) is LabState
    assert s == LabState.from_scene("corner")  # the original is untouched


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_FIELDS), _ANY_VALUE, st.booleans())
def test_checking_only_the_changed_field_gives_what_checking_all_gives(name, value, has_data):
    old = LabState.from_scene("two-faces")
    asked = old.replace(**{name: value})
    assert (check_state(old, asked, has_data=has_data, fields=(name,))
            == check_state(old, asked, has_data=has_data))
