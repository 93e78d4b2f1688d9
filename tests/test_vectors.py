"""calib.vectors.cross against np.cross: the same numbers to the bit, for vectors and stacks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from calib.vectors import cross

finite = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False, allow_subnormal=True)


@settings(max_examples=400, deadline=None)
@given(arrays(np.float64, 3, elements=finite), arrays(np.float64, 3, elements=finite))
def test_one_pair_of_vectors_gives_np_cross_to_the_bit(a, b):
    got = cross(a, b)
    assert got.shape == (3,) and got.dtype == np.float64
    np.testing.assert_array_equal(got.view(np.int64), np.cross(a, b).view(np.int64))  # signed zeros too


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 6).flatmap(lambda n: st.tuples(arrays(np.float64, (n, 3), elements=finite),
                                                     arrays(np.float64, (n, 3), elements=finite))))
def test_stacks_give_np_cross(pair):
    a, b = pair
    np.testing.assert_array_equal(cross(a, b), np.cross(a, b), strict=True)


def test_the_right_hand_rule_and_a_vector_with_itself():
    x, y, z = np.eye(3)
    np.testing.assert_array_equal(cross(x, y), z)
    np.testing.assert_array_equal(cross(y, x), -z)
    np.testing.assert_array_equal(cross(z, x), y)
    v = np.array([0.3, -2.0, 7.5])
    np.testing.assert_array_equal(cross(v, v), np.zeros(3))
