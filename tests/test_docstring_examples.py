"""Every example in a docstring runs as written (a reader copies them): doctest over the library's
modules."""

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


def _modules_with_examples():
    """The modules (by name) whose docstrings hold at least one example."""
    finder = doctest.DocTestFinder()
    for package in PACKAGES:
        names = [package.__name__] + [i.name for i in pkgutil.walk_packages(
            package.__path__, prefix=package.__name__ + ".")]
        for name in names:
            if any(t.examples for t in finder.find(importlib.import_module(name))):
                yield name


@pytest.mark.parametrize("name", sorted(set(_modules_with_examples())))
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             verbose=False)
    assert result.failed == 0, (f"{result.failed} of {result.attempted} docstring examples in "
                                f"{name} failed")
