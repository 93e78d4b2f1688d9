"""The radial method (eqs. 17-28) for many trials of one rig at once: the Monte Carlo's fast path.

:func:`calib.methods.radial.solve` is the method a student reads; this is the
same arithmetic over a stack of T noisy images of one rig, batched with numpy
across the trials, for a given distortion center and without normalization:

- stage 1, eqs. (19)-(20): Q of every trial (:func:`calib.methods.radial.design_matrix`
  on the stack), one stacked ``np.linalg.svd`` of the (T, n, 8) Q, the last
  right singular vectors;
- eqs. (22)-(26) and the sign epsilon per trial:
  :func:`calib.decompose_radial.radial_parameters` and
  :func:`calib.decompose_radial.radial_signs`, the very functions the single
  decomposition uses;
- stage 2, eqs. (27)-(28): the start of eq. (27) with kappa = 0 by a stacked
  least squares, then rho and t_z by a batched Gauss-Newton with kappa
  projected out (variable projection), and kappa by a stacked least squares.

Stage 2 in the batched form
---------------------------
With D = rho^2 d^2 = |u a2 - v a1|^2 / |a1 x a2|^2 (eq. 28, free of rho), the
residual of eq. (27) divided by m3 . P is B kappa - y with
B[:, p] = d^(2p) (u, v) = rho^(-2p) B0[:, p], B0[:, p] = D^p (u, v), and
y = epsilon rho (m1 . P, m2 . P) / (r3 . P + t_z) - (u, v). B spans the columns
of B0 whatever rho is, so the best kappa leaves the residual
r(rho, t_z) = (I - P0) y with P0 the projection onto B0's columns (one thin QR
per trial, once), and kappa_p = rho^(2p) (B0^+ y)_p. The Jacobian of r over
(rho, t_z) is (I - P0) (g / z, -rho g / z^2), g = epsilon (m1 . P, m2 . P), z =
r3 . P + t_z: exact, and every product Gauss-Newton needs is a sum over the
points of a constant times a power of 1 / z (:func:`_fit_rho_tz`), so an
iteration is a few (T, n) products. It minimises the same sum of squares as
the single solve's least squares over (rho, t_z, kappa), so both reach the same minimum.

A trial fails, and its row is NaN, exactly where :func:`calib.methods.radial.solve`
raises a :class:`calib.errors.CalibError`: non-finite or absurd pixels, a start
scale rho <= 0 (a left-handed image), points behind the recovered camera, or a
kappa that cannot produce the points. A rig that fails the method's checks
(too few points, planar) fails every trial.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..decompose_radial import radial_parameters, radial_signs
from ..errors import CalibError
from ..methods.radial import MIN_POINTS, check_center, design_matrix, reproject
from ..parameters import check_distortion_terms
from ..validate import MAX_ABS_COORD, check_correspondences, homogeneous

__all__ = ["radial_batch"]

# Gauss-Newton over t_z (rho solved exactly at each) stops once a step moves t_z by less than this,
# relative. It converges linearly here by a factor of 100 or more per step, so what is left is
# below 1e-13.
_STEP_TOL = 1e-11
_MAX_ITERATIONS = 50


def radial_batch(
    points_world_mm, pixels_px, *, image_size_px, distortion_terms, center_px
) -> dict[str, np.ndarray]:
    """The radial method on T trials of one rig, as :func:`calib.methods.radial.solve` with
    ``center=center_px``.

    Parameters
    ----------
    points_world_mm : (n, 3) array_like
        The rig.
    pixels_px : (T, n, 2) array_like
        T observed images of it.
    image_size_px : (int, int)
        Width and height (the image corners bound the distortion model).
    distortion_terms : int
        q = 1, 2 or 3.
    center_px : (float, float)
        The distortion center, the same for every trial.

    Returns
    -------
    dict of ndarray
        ``alpha``, ``beta``, ``theta``, ``u0``, ``v0`` (T,), ``R`` (T, 3, 3),
        ``t`` (T, 3), ``kappa`` (T, q); NaN in the rows of failed trials.

    Raises
    ------
    CalibError
        A bad ``distortion_terms`` or ``center_px`` (the same for every trial).
    """
    q = check_distortion_terms(distortion_terms, minimum=1)
    c = check_center(center_px)
    X = np.asarray(points_world_mm, dtype=float)
    uv = np.asarray(pixels_px, dtype=float)
    if uv.ndim != 3 or uv.shape[2] != 2 or uv.shape[1] != len(X):
        raise CalibError(
            f"pixels must be a (T, n, 2) array of the {len(X)} rig points, got shape {uv.shape}"
        )
    T = len(uv)
    out = {
        "alpha": np.full(T, np.nan),
        "beta": np.full(T, np.nan),
        "theta": np.full(T, np.nan),
        "u0": np.full(T, np.nan),
        "v0": np.full(T, np.nan),
        "R": np.full((T, 3, 3), np.nan),
        "t": np.full((T, 3), np.nan),
        "kappa": np.full((T, q), np.nan),
    }
    try:
        check_correspondences(
            X, np.zeros((len(X), 2)), min_points=MIN_POINTS, method="radial", why="eq. (20)"
        )
    except CalibError:
        return out  # the rig fails, whatever the pixels
    good = np.isfinite(uv).all(axis=(1, 2)) & (np.abs(np.nan_to_num(uv)) <= MAX_ABS_COORD).all(
        axis=(1, 2)
    )
    trials = np.flatnonzero(good)
    if not trials.size:
        return out
    with np.errstate(all="ignore"):  # a failing trial may divide by zero on its way to NaN
        fit = _solve(X, uv[trials] - c, q)
        ok = fit.pop("ok") & _camera_works(fit, X, c, image_size_px)
    rows = trials[ok]
    for name, value in fit.items():
        out[name][rows] = value[ok]
    out["u0"][rows], out["v0"][rows] = c
    return out


def _solve(X: np.ndarray, x: np.ndarray, q: int) -> dict[str, np.ndarray]:
    """Both stages for the centered pixels x (T, n, 2); ``ok`` marks the trials radial.solve would
    keep."""
    Xh = homogeneous(X)
    # Eqs. (19)-(20): the last right singular vector of each Q.
    Q = design_matrix(Xh, x)
    _, _, Vt = np.linalg.svd(Q, full_matrices=False)
    m12 = Vt[:, -1].reshape(-1, 2, 4)
    # Eqs. (22)-(26), with the sign epsilon that puts the ideal points on the observed side.
    eps = radial_signs(m12, Xh, x)
    p = radial_parameters(m12, eps)
    R = p["R"]
    # Eqs. (27)-(28).
    rho, tz, kappa, ok = _stage2(m12, R, eps, Xh, x, q)
    depth = Xh[:, :3] @ np.swapaxes(R[:, 2:3, :], -1, -2)  # (T, n, 1): r3 . P
    ok &= np.all(depth[..., 0] + tz[:, None] > 0, axis=1)  # every point in front (check_in_front)
    t = np.column_stack([p["tx"], p["ty"], tz])
    return {
        "alpha": rho * p["alpha_over_rho"],
        "beta": rho * p["beta_over_rho"],
        "theta": p["theta"],
        "R": R,
        "t": t,
        "kappa": kappa,
        "ok": ok,
    }


def _stage2(m12, R, eps, Xh, x, q) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """rho, t_z, kappa per trial by variable projection (module docstring); ``ok``: the start has
    rho > 0."""
    T, n = x.shape[:2]
    # epsilon (m1 . P, m2 . P)
    g = (eps[:, None, None] * (Xh @ np.swapaxes(m12, -1, -2))).reshape(T, 2 * n)
    r3P = (Xh[:, :3] @ R[:, 2, :, None])[..., 0]  # (T, n)
    xf = x.reshape(T, 2 * n)
    # Eq. (27) with kappa = 0: u (r3 . P + t_z) = epsilon rho m1 . P, and v with m2, linear in (rho,
    # t_z).
    A = np.stack([g, -xf], axis=1)  # (T, 2, 2n): the two columns as rows
    rhs = (x * r3P[..., None]).reshape(T, 2 * n)
    # tz0 starts the search; rho0 only says whether the rig is ahead
    rho0, tz0 = _least_squares_2(A, rhs)
    ok = np.isfinite(rho0) & (rho0 > 0)
    # B0 (eq. 28 with rho^2 d^2) and the projection onto the complement of its columns.
    a1, a2 = m12[:, 0, :3], m12[:, 1, :3]
    cross2 = np.sum(np.cross(a1, a2) ** 2, axis=-1)
    # |u a2 - v a1|^2 = u^2 |a2|^2 - 2 u v a1 . a2 + v^2 |a1|^2, per trial's a1, a2.
    n11, n12, n22 = (
        np.vecdot(p, r)[:, None] / cross2[:, None] for p, r in ((a1, a1), (a1, a2), (a2, a2))
    )
    u, v = x[..., 0], x[..., 1]
    D = u * u * n22 - 2.0 * u * v * n12 + v * v * n11
    # (T, q, 2n)
    B0 = np.stack([((D**p)[..., None] * x).reshape(T, 2 * n) for p in range(1, q + 1)], axis=1)
    QbT, Rb, scale = _orthonormal_columns(B0)  # B0 = diag(scale) Rb^T QbT, as rows
    fit = _fit_rho_tz(g.reshape(T, n, 2), xf, r3P, QbT, tz0, ok)
    # kappa = diag(rho^(2p)) B0^+ y at the optimum; Qb^T y = rho Qb^T a - Qb^T x.
    k0 = (
        np.linalg.solve(Rb, (fit["rho"][:, None] * fit["Qa"] - fit["Qx"])[..., None])[..., 0]
        / scale
    )
    kappa = k0 * fit["rho"][:, None] ** (2 * np.arange(1, q + 1))
    return fit["rho"], fit["tz"], kappa, ok


def _fit_rho_tz(g, xf, r3P, QbT, tz0, ok) -> dict[str, np.ndarray]:
    """min over (rho, t_z) of |(I - P0) y|^2, y = rho g / (r3 . P + t_z) - x, by Gauss-Newton per
    trial.

    ``g`` (T, n, 2) is epsilon (m1 . P, m2 . P), ``xf`` (T, 2n) the centered
    pixels, ``r3P`` (T, n), ``QbT`` (T, q, 2n) an orthonormal basis of B0's
    columns (P0 = Qb Qb^T). With a = g w, w = 1 / (r3 . P + t_z) per point, the
    residual is r = rho Pa - Px (P = I - P0), so every product Gauss-Newton
    needs is a sum over the points of a constant times a power of w: the
    constants (g . Px, |g|^2 and Qb^T g per point) are formed once, and an
    iteration costs a few (T, n) products. rho enters r linearly and is
    solved exactly for each t_z (rho = <a, Px> / |Pa|^2, so <Pa, r> = 0); the
    Gauss-Newton step over (rho, t_z) then moves t_z, at most half way to the
    nearest point's depth. Trials not ``ok`` are carried along and ignored.

    Returns ``rho``, ``tz``, ``Qa`` = Qb^T a and ``Qx`` = Qb^T x at the optimum.
    """
    T, n = r3P.shape
    Qx = np.vecdot(QbT, xf[:, None, :])  # (T, q)
    Px = xf - (Qx[:, None, :] @ QbT)[:, 0]
    c = np.vecdot(g, Px.reshape(T, n, 2))  # g_i . (Px)_i
    gg = np.vecdot(g, g)  # |g_i|^2
    h = np.vecdot(QbT.reshape(T, -1, n, 2), g[:, None])  # (T, q, n): Qb^T a = sum_i h_i w_i
    tz = np.where(ok, tz0, 1.0)
    active = ok.copy()
    for _ in range(_MAX_ITERATIONS):
        w = 1.0 / (r3P + tz[:, None])
        w2 = w * w
        N, N2 = np.vecdot(c, w), np.vecdot(c, w2)  # <a, Px>, -<da/dt_z, Px>
        Qa, Qa2 = np.vecdot(h, w[:, None]), np.vecdot(h, w2[:, None])
        Paa = np.vecdot(gg, w2) - np.vecdot(Qa, Qa)  # |Pa|^2
        rho = N / Paa
        if not active.any():
            break
        # b = dy / dt_z = -rho a w: <Pa, Pb>, |Pb|^2 and <Pb, r> = rho (<Pa, Pb> + sum c w^2).
        Qb_b = -rho[:, None] * Qa2
        Pab = -rho * np.vecdot(gg, w2 * w) - np.vecdot(Qa, Qb_b)
        Pbb = rho**2 * np.vecdot(gg, w2 * w2) - np.vecdot(Qb_b, Qb_b)
        Jtr_tz = rho * (Pab + N2)
        step = -Paa * Jtr_tz / (Paa * Pbb - Pab**2)  # the t_z row of -(J^T J)^-1 (0, <Pb, r>)
        limit = 0.5 * np.min(np.abs(r3P + tz[:, None]), axis=1)
        step = np.where(active, np.clip(step, -limit, limit), 0.0)
        tz = tz + step
        active &= np.isfinite(step) & (np.abs(step) > _STEP_TOL * np.abs(tz))
    return {"rho": rho, "tz": tz, "Qa": Qa, "Qx": Qx}


def _orthonormal_columns(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A thin QR of a stack of a few columns, given as rows A (T, k, m), k <= 3: A^T = Q^T R
    diag(scale).

    Gram-Schmidt applied twice ("twice is enough": orthogonal to rounding, as
    Householder QR), after scaling each column to unit length. For a handful
    of columns it is a few vector products over the stack, far cheaper than a
    LAPACK QR per trial. Returns Q as rows (T, k, m), R (T, k, k) upper
    triangular, and the column scales (T, k).
    """
    T, k, m = A.shape
    scale = np.sqrt(np.vecdot(A, A))
    scale[scale == 0] = 1.0  # a zero column (every point at the center) stays zero
    Q = np.empty((T, k, m))
    R = np.zeros((T, k, k))
    for j in range(k):
        v = A[:, j] / scale[:, j, None]
        for _ in range(2):
            c = np.vecdot(Q[:, :j], v[:, None, :])  # (T, j)
            v = v - (c[:, None, :] @ Q[:, :j])[:, 0]
            R[:, :j, j] += c
        R[:, j, j] = np.sqrt(np.vecdot(v, v))
        Q[:, j] = v / np.where(R[:, j, j] > 0, R[:, j, j], 1.0)[:, None]
    return Q, R, scale


def _least_squares_2(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """min |A^T x - b| per trial for the two columns of A given as rows (T, 2, m)."""
    QT, R, scale = _orthonormal_columns(A)
    x = np.linalg.solve(R, np.vecdot(QT, b[:, None, :])[..., None])[..., 0] / scale
    return x[:, 0], x[:, 1]


def _camera_works(fit: dict, X: np.ndarray, c: np.ndarray, image_size_px) -> np.ndarray:
    """Whether the fitted kappa can produce every point, as radial.solve's reprojection needs.

    When f(r) = r lambda(r^2) provably increases up to the image corner
    (1 - sum_p (2p + 1) |kappa_p| r_corner^(2p) > 0) and reaches the farthest
    ideal point there, :meth:`Camera.project` succeeds; the other trials (rare:
    a strong kappa) are checked by :func:`calib.methods.radial.reproject` itself.
    """
    alpha, beta, theta, R, t, kappa = (
        fit[k] for k in ("alpha", "beta", "theta", "R", "t", "kappa")
    )
    T, q = kappa.shape
    ok = np.isfinite(alpha) & np.isfinite(beta) & np.isfinite(kappa).all(axis=1)
    # The normalized radius of the image corners (eq. 18 about c) and of the ideal points.
    width, height = image_size_px
    corners = np.array([[0, 0], [width, 0], [0, height], [width, height]], float) - c  # (4, 2)
    cos_t = np.cos(theta)[:, None]
    d2_corner = (
        corners[:, 0] ** 2 / alpha[:, None] ** 2
        + corners[:, 1] ** 2 / beta[:, None] ** 2
        + 2.0 * corners[:, 0] * corners[:, 1] * cos_t / (alpha * beta)[:, None]
    )
    s_corner = d2_corner.max(axis=1)
    Xc = X @ np.swapaxes(R, -1, -2) + t[:, None, :]
    s_ideal = (np.sum(Xc[..., :2] ** 2, axis=-1) / Xc[..., 2] ** 2).max(axis=1)
    powers = s_corner[:, None] ** np.arange(1, q + 1)
    increasing = 1.0 - np.sum((2 * np.arange(1, q + 1) + 1) * np.abs(kappa) * powers, axis=1) > 0
    f_corner = np.sqrt(s_corner) * (1.0 + np.sum(kappa * powers, axis=1))
    sure = ok & increasing & (np.sqrt(s_ideal) <= f_corner)
    for k in np.flatnonzero(ok & ~sure):
        camera = Camera(
            alpha=alpha[k],
            beta=beta[k],
            theta=theta[k],
            u0=c[0],
            v0=c[1],
            R_cam_world=R[k],
            t_cam_world_mm=t[k],
            kappa=tuple(kappa[k]),
            center_px=(c[0], c[1]),
            width_px=int(width),
            height_px=int(height),
        )
        try:
            reproject(camera, X)
        except CalibError:
            ok[k] = False
    return ok
