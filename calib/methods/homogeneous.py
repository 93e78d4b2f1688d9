"""The homogeneous method (eqs. 1-9): P m = 0 solved for the unit vector m.

Each point gives two rows of the 2n x 12 matrix P of eq. (2),

    ( P_i^T   0^T    -u_i P_i^T )
    ( 0^T     P_i^T  -v_i P_i^T )

and the unit vector m minimising |P m|^2 is P's right singular vector of the
smallest singular value. M (3 x 4, |M| = 1) is then decomposed by eqs. (5)-(9)
(:func:`calib.decompose.decompose_homogeneous`).

Examples
--------
>>> import numpy as np
>>> from calib.methods import homogeneous
>>> from calib.camera import Camera
>>> rng = np.random.default_rng(0)
>>> X = rng.uniform(-100, 100, (20, 3))
>>> cam = Camera(alpha=900., beta=880., u0=380., v0=290., R_cam_world=np.eye(3),
...              t_cam_world_mm=np.array([0., 0., 800.]))
>>> d = homogeneous.solve(X, cam.project(X)[0])
>>> round(d.estimate.camera.alpha, 6), d.estimate.rms_px < 1e-9
(900.0, True)
"""

from __future__ import annotations

import numpy as np

from .. import normalization as hartley
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import decompose_homogeneous
from ..derivation import Derivation, Step
from ..errors import CalibError
from ..validate import check_correspondences, homogeneous
from ._linear import estimate_from

__all__ = ["solve", "design_matrix", "null_vector", "MIN_POINTS"]

MIN_POINTS = 6

TYPO_NOTE = (
    "The lecture's first listing of eq. (2) ends with the row (0^T 0^T -v_n P_n^T): a typo. "
    "Every v-row is (0^T P_i^T -v_i P_i^T), as the full listing on the next slide shows."
)


def design_matrix(points_h: np.ndarray, pixels_px: np.ndarray) -> np.ndarray:
    """The 2n x 12 matrix P of eq. (2), rows interleaved (u-row, v-row) per point."""
    X = np.asarray(points_h, dtype=float)
    u, v = pixels_px[:, :1], pixels_px[:, 1:2]
    P = np.zeros((2 * len(X), 12))
    P[0::2, 0:4] = X
    P[0::2, 8:12] = -u * X
    P[1::2, 4:8] = X
    P[1::2, 8:12] = -v * X
    return P


def _gram(points_t: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """P^T P from the 4 x 4 blocks X^T X, X^T U X, X^T V X and X^T (U^2 + V^2) X.

    ``points_t`` is (4, n), the homogeneous points as rows (contiguous: BLAS
    runs several times faster on long rows than on n rows of 4). One
    (4 x n) (n x 16) product; the 2n x 12 matrix P is never formed.
    """
    Xt = points_t
    Z = np.empty((16, Xt.shape[1]))
    Z[0:4] = Xt
    np.multiply(u, Xt, out=Z[4:8])
    np.multiply(v, Xt, out=Z[8:12])
    np.multiply(u * u + v * v, Xt, out=Z[12:16])
    S = Xt @ Z.T
    XX, XUX, XVX, XWX = S[:, 0:4], S[:, 4:8], S[:, 8:12], S[:, 12:16]
    G = np.zeros((12, 12))
    G[0:4, 0:4] = G[4:8, 4:8] = XX
    G[0:4, 8:12] = -XUX
    G[8:12, 0:4] = -XUX.T
    G[4:8, 8:12] = -XVX
    G[8:12, 4:8] = -XVX.T
    G[8:12, 8:12] = XWX
    return G


def _PtP_times(points_t, u, v, m) -> tuple[np.ndarray, float]:
    """(P^T P m, |P m|^2) evaluated through P m, which keeps P's own accuracy; points as (4, n) rows."""
    x = m.reshape(3, 4) @ points_t  # rows m1 . P_i, m2 . P_i, m3 . P_i
    E = np.empty_like(x)
    E[0] = x[0] - u * x[2]  # the u-rows of P m
    E[1] = x[1] - v * x[2]  # the v-rows
    E[2] = -(u * E[0] + v * E[1])
    g = (E @ points_t.T).ravel()
    return g, float(E[0] @ E[0] + E[1] @ E[1])


# Below this, sigma_11 / sigma_1 of P with unit columns is rounding: a second exact null vector.
# Rigs with depth measure 1e-2 or more (Oulu 0.04); one face plus a point, 1e-8.
_UNIQUE_TOL = 1e-7


def _check_unique(G: np.ndarray) -> None:
    """Fail when P m = 0 has more than one independent solution.

    A planar rig is caught earlier (:func:`calib.validate.check_rig_geometry`);
    this catches the rest, e.g. all points but one on a plane. The test is on
    P with its columns scaled to unit norm, so that the units of X and u, v
    do not matter: its Gram matrix is D^-1/2 G D^-1/2 with D = diag(G).
    """
    diag = np.diag(G)
    d = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))  # an all-zero column (Z = 0 on a plane) stays zero
    w = np.linalg.eigvalsh(G * d[:, None] * d[None, :])
    ratio = np.sqrt(max(w[1], 0.0) / w[-1])
    if ratio < _UNIQUE_TOL:
        raise CalibError(
            f"the points do not fix the camera: P m = 0 (eq. 2) has a second null vector (sigma_11 / sigma_1 = "
            f"{ratio:.1e} with unit columns), so m is not unique; e.g. all points but one lie on a plane: "
            "spread the points over two or more faces"
        )


def null_vector(points_h: np.ndarray, pixels_px: np.ndarray, *, require_unique: bool = True
                ) -> tuple[np.ndarray, np.ndarray]:
    """The unit m minimising |P m| (eq. 2) and P's singular values, descending.

    With ``require_unique`` (the default) a second null vector of P is a
    :class:`CalibError`; without, the singular values can show a student
    how they collapse.

    Notes
    -----
    A full SVD of the 2n x 12 matrix costs O(n 12^2) with a large constant.
    Here P^T P is formed from one n x 12 matrix product and diagonalised
    (12 x 12). Forming P^T P alone squares the condition number, so the
    eigenvector is then corrected by two steps of inverse-free refinement:
    with r = P^T (P m) - lambda m evaluated through P m (as accurate as P
    itself), m <- m - sum_k v_k (v_k . r) / (w_k - lambda) over the other
    eigenpairs. Each step gains the digits the Gram matrix lost; the result
    agrees with the SVD's singular vector to rounding (tested, and compared
    in ``calib-lab bench``). The smallest singular value is |P m|; the others
    come from the eigenvalues.
    """
    X = np.ascontiguousarray(np.asarray(points_h, dtype=float).T)  # (4, n): no copy for homogeneous()'s layout
    u, v = np.ascontiguousarray(pixels_px[:, 0], float), np.ascontiguousarray(pixels_px[:, 1], float)
    G = _gram(X, u, v)
    if require_unique:
        _check_unique(G)
    w, V = np.linalg.eigh(G)
    m = V[:, 0]
    for _ in range(2):
        g, lam = _PtP_times(X, u, v, m)
        r = g - lam * m
        coeffs = (V[:, 1:].T @ r) / (w[1:] - lam)
        m = m - V[:, 1:] @ coeffs
        m /= np.linalg.norm(m)
    _, lam = _PtP_times(X, u, v, m)
    singular = np.sqrt(np.maximum(w[::-1], 0.0))
    singular[-1] = np.sqrt(lam)
    if m[np.argmax(np.abs(m))] < 0:  # a fixed sign makes m reproducible
        m = -m
    return m, singular


def solve(
    points_world_mm,
    pixels_px,
    *,
    labels=None,
    image_size_px: tuple[int, int] = (DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX),
    normalize: bool = False,
) -> Derivation:
    """Calibrate by the homogeneous linear method of eqs. (1)-(9).

    Parameters
    ----------
    points_world_mm : (N, 3) array_like
        Rig points, N >= 6, not coplanar.
    pixels_px : (N, 2) array_like
        Their observed pixels (frame: :mod:`calib.conventions`).
    labels : sequence of str, optional
        Names of the points for messages (e.g. file line numbers).
    image_size_px : (int, int)
        Width and height, carried into the estimated camera.
    normalize : bool
        Solve eq. (2) in Hartley's frame (:mod:`calib.normalization`) and map
        M back; adds a step with the condition before and after.

    Returns
    -------
    Derivation
        Steps (2) build, (2) solve, (3), (5)-(9), t, checks, RMS.

    Raises
    ------
    CalibError
        Too few points, non-finite values, repeated points, a planar or
        collinear rig, or points behind the camera.
    """
    X3, uv = check_correspondences(points_world_mm, pixels_px, min_points=MIN_POINTS, method="homogeneous",
                                   why="2n equations for the 11 degrees of freedom of M up to scale", labels=labels)
    Xh = homogeneous(X3)
    n = len(Xh)
    steps = [Step("1", "Projection: each point gives two equations", r"u = \frac{\mathbf{m}_1\cdot\mathbf{P}}{\mathbf{m}_3\cdot\mathbf{P}},\quad v = \frac{\mathbf{m}_2\cdot\mathbf{P}}{\mathbf{m}_3\cdot\mathbf{P}}\ \Rightarrow\ (\mathbf{m}_1 - u_i\mathbf{m}_3)\cdot\mathbf{P}_i = 0,\ (\mathbf{m}_2 - v_i\mathbf{m}_3)\cdot\mathbf{P}_i = 0",
                  {"n_points": n})]
    steps.append(Step("2", f"Stack them: the {2 * n} x 12 system P m = 0",
                      r"\begin{pmatrix}\mathbf{P}_1^T & \mathbf{0}^T & -u_1\mathbf{P}_1^T\\ \mathbf{0}^T & \mathbf{P}_1^T & -v_1\mathbf{P}_1^T\\ \vdots & \vdots & \vdots\\ \mathbf{P}_n^T & \mathbf{0}^T & -u_n\mathbf{P}_n^T\\ \mathbf{0}^T & \mathbf{P}_n^T & -v_n\mathbf{P}_n^T\end{pmatrix}\begin{pmatrix}\mathbf{m}_1\\ \mathbf{m}_2\\ \mathbf{m}_3\end{pmatrix} = \mathbf{0}",
                      {"shape": [2 * n, 12], "first_rows": design_matrix(Xh[:2], uv[:2])}, note=TYPO_NOTE))
    if normalize:
        m, singular, norm_values = _solve_normalized(X3, uv, Xh, steps)
    else:
        m, singular = null_vector(Xh, uv)
        norm_values = {}
    M = m.reshape(3, 4)
    steps.append(Step("2", "Unit m minimising |P m|^2: the right singular vector of the smallest singular value",
                      r"\min_{|\mathbf{m}|=1}|\mathcal{P}\mathbf{m}|^2\ \Rightarrow\ \mathbf{m} = \mathbf{v}_{12},\quad \mathcal{P} = U\Sigma V^T",
                      {"singular_values": singular, "smallest_singular_value": float(singular[-1]),
                       "condition_sigma1_over_sigma11": float(singular[0] / singular[-2]),
                       "m": m, "residual_norm_Pm": float(singular[-1]), "M": M, **norm_values},
                      note="The smallest singular value is |P m|: zero for exact data, the noise level otherwise. "
                           "A second one near zero would mean m is not unique."))
    dec = decompose_homogeneous(M, Xh)
    steps.extend(dec.steps)
    estimate, rms_step = estimate_from(M, dec, Xh, uv, labels, image_size_px)
    steps.append(rms_step)
    options = {"n_points": n, "normalize": True} if normalize else {"n_points": n}
    return Derivation("homogeneous", tuple(steps), estimate, dec.warnings, options)


def _solve_normalized(X3, uv, Xh, steps) -> tuple[np.ndarray, np.ndarray, dict]:
    """Eq. (2) in Hartley's frame: m of the original frames (unit, sign as :func:`null_vector`),
    the normalized system's singular values, and m' for the derivation; appends the step."""
    norm = hartley.normalize(X3, uv)
    before = hartley.condition_number(design_matrix(Xh, uv), rank=11)
    after = hartley.condition_number(design_matrix(norm.points_h, norm.pixels), rank=11)
    steps.append(hartley.normalization_step(norm, before, after, system="P (eq. 2)"))
    m_normalized, singular = null_vector(norm.points_h, norm.pixels)
    m = hartley.denormalize(m_normalized.reshape(3, 4), norm.T_px, norm.T_world).reshape(-1)
    m /= np.linalg.norm(m)
    if m[np.argmax(np.abs(m))] < 0:
        m = -m
    return m, singular, {"m_normalized": m_normalized}
