"""Input checks: repeated points, degenerate rigs, and the evidence their errors carry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.errors import DegenerateRigError
from calib.validate import _first_repeated_pair, check_rig_geometry


def brute_force_first_repeat(X: np.ndarray):
    """The pair (i, j), i < j, of equal rows with the smallest j (the first repeat read
    top-down)."""
    for j in range(len(X)):
        for i in range(j):
            if np.all(X[i] == X[j]):
                return i, j
    return None


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 40), st.integers(0, 4))
def test_first_repeated_pair_is_the_first_repeat(seed, n, repeats):
    rng = np.random.default_rng(seed)
    X = rng.integers(-3, 4, (n, 3)).astype(float) * rng.choice([1.0, 0.5])  # ties in single columns
    for _ in range(repeats):
        X[rng.integers(n)] = X[rng.integers(n)]
    assert _first_repeated_pair(X) == brute_force_first_repeat(X)


def test_minus_zero_is_zero():
    X = np.array([[0.0, 1.0, 2.0], [5.0, 5.0, 5.0], [-0.0, 1.0, 2.0]])
    assert _first_repeated_pair(X) == (0, 2)


def test_planar_and_collinear_kinds():
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.uniform(0, 200, (30, 2)), np.zeros(30)])
    with pytest.raises(DegenerateRigError, match="the rig is planar") as info:
        check_rig_geometry(plane)
    assert info.value.evidence["kind"] == "planar"
    line = np.outer(np.linspace(0, 300, 12), [1.0, 2.0, 0.5])
    with pytest.raises(DegenerateRigError, match="the rig is collinear") as info:
        check_rig_geometry(line)
    assert info.value.evidence["kind"] == "collinear"
    np.testing.assert_allclose(info.value.evidence["rig_singular_values_relative"][0], 1.0)


def test_a_rig_with_depth_passes_and_returns_its_shape():
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 1, (50, 3)) * [200.0, 100.0, 50.0]
    rel = check_rig_geometry(X)
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    np.testing.assert_allclose(rel, s / s[0], rtol=1e-12)
