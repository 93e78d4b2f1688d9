"""The cross product of 3-vectors, the same numbers as ``np.cross`` without its generality.

``np.cross`` takes any axis and broadcasts (``moveaxis``, a result array and
three temporaries): 15 us for one pair of vectors, about 0.6 us here. A lab
update takes about ten (the orbit pose of :func:`calib.rotation.pose_from_orbit`,
eqs. 6 and 9 of the decomposition, eq. 14's and radial's), as many as a
model evaluation's worth of refine. Stacks of vectors go to ``np.cross``.

>>> cross(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
array([0., 0., 1.])
"""

from __future__ import annotations

import numpy as np

__all__ = ["cross"]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b = (a2 b3 - a3 b2, a3 b1 - a1 b3, a1 b2 - a2 b1), of two 3-vectors or two stacks (..., 3).

    Each component is one product minus another, rounded as ``np.cross``
    rounds it (no fused multiply-add): the result equals ``np.cross(a, b)``
    to the bit (``tests/test_vectors.py``).
    """
    if np.ndim(a) != 1 or np.ndim(b) != 1 or len(a) != 3 or len(b) != 3:
        return np.cross(a, b)
    (a1, a2, a3), (b1, b2, b3) = np.asarray(a, dtype=float).tolist(), np.asarray(b, dtype=float).tolist()
    return np.array([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1])
