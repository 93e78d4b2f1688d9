"""Every example in a docstring runs as written (a reader copies them): doctest over the library's modules."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import app.lab
import app.lessons
import calib
import scenes

PACKAGES = (calib, scenes, app.lab, app.lessons)


def _modules():
    for package in PACKAGES:
        yield package.__name__
        for info in pkgutil.walk_packages(package.__path__, prefix=package.__name__ + "."):
            yield info.name


@pytest.mark.parametrize("name", sorted(set(_modules())))
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} docstring examples in {name} failed"
