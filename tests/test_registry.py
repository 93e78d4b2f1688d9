"""The method registry: what each method takes, by name, and the refusal of what it does not."""

from __future__ import annotations

import importlib
import inspect

import numpy as np
import pytest

from calib.errors import CalibError
from calib.methods import METHODS, solve
from scenes import load_scene
from strategies import scene_camera


@pytest.mark.parametrize("name", list(METHODS))
def test_registry_matches_the_solve_it_names(name):
    """options are exactly solve's keyword-only parameters beyond labels and image size;
    min_points its module's."""
    method = METHODS[name]
    assert method.name == name
    params = inspect.signature(method.solve).parameters
    keyword_only = [n for n, p in params.items() if p.kind is p.KEYWORD_ONLY]
    assert list(method.options) == [n for n in keyword_only if n not in ("labels", "image_size_px")]
    module = importlib.import_module(method.solve.__module__)
    assert method.min_points == module.MIN_POINTS
    assert method.title and "\n" not in method.title and method.equations


def test_the_registry_lists_the_four_methods():
    assert list(METHODS) == ["homogeneous", "m34", "radial", "refine"]
    assert [METHODS[m].equations for m in METHODS] == ["1-9", "10-16", "17-28", "after 18"]


@pytest.mark.parametrize("name, option", [("homogeneous", "fix"), ("m34", "distortion_terms"),
                                          ("radial", "start"), ("refine", "normalize")])
def test_an_option_the_method_does_not_take(name, option):
    X = np.array(load_scene("two-faces").points_world_mm)
    uv = scene_camera("two-faces").project(X)[0]
    with pytest.raises(CalibError,
                       match=f"the {name} method does not take the parameter {option}") as info:
        solve(name, X, uv, **{option: 1})
    assert info.value.parameter == option
    assert "--" not in str(info.value)


def test_unknown_method_names_the_parameter():
    with pytest.raises(CalibError, match="unknown method 'dlt'") as info:
        solve("dlt", np.zeros((6, 3)), np.zeros((6, 2)))
    assert info.value.parameter == "method"
