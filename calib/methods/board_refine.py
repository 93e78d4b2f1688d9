"""The joint refinement of Zhang's method: one K, OpenCV's distortion, a pose per view.

The refine method (:mod:`calib.methods.refine`) generalised to many views of a
flat board. Its chain of small model functions is reused as it is: the rigid
motion X_c = R X + t (R = exp([w]_x)), :func:`calib.methods.refine.pinhole`,
then a distortion, then :func:`calib.methods.refine.to_pixels` p = c + K2 d,
and its fit, :func:`calib.methods.refine.least_squares_fit` (scipy's
Levenberg-Marquardt with the analytic Jacobian). What changes:

- every view j has its own pose (w_j, t_j); K and the distortion are shared;
- the distortion is OpenCV's (:func:`distort_opencv`): the *ideal* normalized
  point n = (x, y) is moved to d(n) = n (1 + k1 r^2 + k2 r^4 + k3 r^6) plus the
  tangential terms of p1, p2, so that the result compares one to one with
  ``cv2.calibrateCamera`` (the lecture's lambda goes the other way: it maps the
  observed point to the ideal one, :mod:`calib.opencv`);
- zero skew (theta = 90 deg) unless freed, as OpenCV.

Parameters: alpha, beta, theta, u0, v0, k1, k2, p1, p2, k3, then per view
rx, ry, rz, tx, ty, tz (named ``rx[<view>]`` ...).
"""

from __future__ import annotations

import numpy as np

from ..errors import CalibError
from ..rotation import cross_matrix, matrix_and_left_jacobian, rotvec_from_matrix
from ..sheets.zhang import SHEET
from ..uncertainty import covariance_from_jacobian, standard_deviations
from .refine import intrinsic_block, intrinsics_jacobian, least_squares_fit, pinhole
from .refine import pinhole_jacobian, to_pixels

__all__ = ["refine", "distort_opencv", "project_view", "model_and_jacobian", "INTRINSICS",
           "DISTORTION", "parameter_names"]

INTRINSICS = ("alpha", "beta", "theta", "u0", "v0")
DISTORTION = ("k1", "k2", "p1", "p2", "k3")
POSE = ("rx", "ry", "rz", "tx", "ty", "tz")
GROUPS = {"skew": ("theta",), "distortion": DISTORTION, "principal_point": ("u0", "v0")}
_SHARED = len(INTRINSICS) + len(DISTORTION)


def parameter_names(view_names) -> tuple[str, ...]:
    """The parameter vector's names: K's, the distortion's, then each view's pose."""
    return INTRINSICS + DISTORTION + tuple(f"{p}[{v}]" for v in view_names for p in POSE)


def distort_opencv(n: np.ndarray, dist, *, jacobian: bool = False):
    """OpenCV's distortion of ideal normalized points n (k, 2): d(n), and dd/dn, dd/dk.

    d = n (1 + k1 r^2 + k2 r^4 + k3 r^6) + (2 p1 x y + p2 (r^2 + 2 x^2),
    p1 (r^2 + 2 y^2) + 2 p2 x y), r^2 = x^2 + y^2. The Jacobians are (k, 2, 2) and (k, 2, 5)
    in the order k1, k2, p1, p2, k3.
    """
    k1, k2, p1, p2, k3 = (float(v) for v in dist)
    x, y = n[:, 0], n[:, 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    d = np.column_stack([x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                         y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y])
    if not jacobian:
        return d, None, None
    dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2)  # d radial / d(r^2)
    dd_dn = np.empty((len(n), 2, 2))
    dd_dn[:, 0, 0] = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x
    dd_dn[:, 0, 1] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    dd_dn[:, 1, 0] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    dd_dn[:, 1, 1] = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x
    dd_dk = np.empty((len(n), 2, 5))
    dd_dk[:, :, 0] = n * r2[:, None]
    dd_dk[:, :, 1] = n * (r2**2)[:, None]
    dd_dk[:, :, 2] = np.column_stack([2 * x * y, r2 + 2 * y * y])
    dd_dk[:, :, 3] = np.column_stack([r2 + 2 * x * x, 2 * x * y])
    dd_dk[:, :, 4] = n * (r2**3)[:, None]
    return d, dd_dn, dd_dk


def _view_model(intrinsics, dist, pose, board, jacobian: bool):
    """One view: pixels (n, 2) and d pixels / d(intrinsics, distortion, pose) (n, 2, 16)."""
    alpha, beta, theta, u0, v0 = intrinsics
    R, J_left = matrix_and_left_jacobian(pose[:3])
    RX = board @ R.T
    Xc = RX + pose[3:]
    n = pinhole(Xc)
    d, dd_dn, dd_dk = distort_opencv(n, dist, jacobian=jacobian)
    pixels = to_pixels(d, alpha, beta, theta, u0, v0)
    if not jacobian:
        return pixels, None
    K2 = intrinsic_block(alpha, beta, theta)
    dp_dXc = K2 @ dd_dn @ pinhole_jacobian(Xc)
    J = np.concatenate([intrinsics_jacobian(d, alpha, beta, theta), K2 @ dd_dk,
                        dp_dXc @ (-cross_matrix(RX) @ J_left), dp_dXc], axis=-1)
    return pixels, J


def model_and_jacobian(params, board_mm, n_views: int, *, jacobian: bool = True):
    """Every view's pixels, stacked (N n, 2), and the Jacobian (N n, 2, 10 + 6 N).

    A view's rows have zeros in the other views' pose columns.
    """
    x = np.asarray(params, float)
    board = np.column_stack([np.asarray(board_mm, float)[:, :2], np.zeros(len(board_mm))])
    n = len(board)
    pixels = np.empty((n_views * n, 2))
    J = np.zeros((n_views * n, 2, len(x))) if jacobian else None
    for j in range(n_views):
        pose = x[_SHARED + 6 * j:_SHARED + 6 * j + 6]
        p, Jv = _view_model(x[:5], x[5:_SHARED], pose, board, jacobian)
        rows = slice(j * n, (j + 1) * n)
        pixels[rows] = p
        if jacobian:
            J[rows, :, :_SHARED] = Jv[:, :, :_SHARED]
            J[rows, :, _SHARED + 6 * j:_SHARED + 6 * j + 6] = Jv[:, :, _SHARED:]
    return pixels, J


def project_view(board_mm, K, dist, rvec, tvec) -> np.ndarray:
    """The pixels of the board in one pose, through the same model (K's skew from K[0, 1])."""
    K = np.asarray(K, float)
    alpha, theta = K[0, 0], np.arctan2(K[0, 0], -K[0, 1])  # K[0, 1] = -alpha cot theta
    intrinsics = (alpha, K[1, 1] * np.sin(theta), theta, K[0, 2], K[1, 2])
    board = np.column_stack([np.asarray(board_mm, float)[:, :2], np.zeros(len(board_mm))])
    pose = np.concatenate([rvec, tvec]).astype(float)
    return _view_model(intrinsics, np.asarray(dist, float), pose, board, False)[0]


def _free_mask(fix, names) -> np.ndarray:
    free = np.ones(len(names), dtype=bool)
    for item in fix:
        item = str(item).strip()
        if not item:
            continue
        members = GROUPS.get(item, (item,))
        for name in members:
            if name not in INTRINSICS + DISTORTION:
                raise CalibError(f"cannot fix {item!r}: choose from "
                                 f"{', '.join(INTRINSICS + DISTORTION + tuple(GROUPS))}",
                                 parameter="fix")
            free[names.index(name)] = False
    return free


def _start(K, R, t, skew_fixed: bool) -> np.ndarray:
    alpha = K[0, 0]
    theta = np.pi / 2 if skew_fixed else float(np.arctan2(alpha, -K[0, 1]))
    intrinsics = [alpha, K[1, 1] * np.sin(theta), theta, K[0, 2], K[1, 2]]
    poses = [np.concatenate([rotvec_from_matrix(Rj), tj]) for Rj, tj in zip(R, t)]
    return np.concatenate([intrinsics, np.zeros(5), *poses])


def _K(x) -> np.ndarray:
    alpha, beta, theta, u0, v0 = x[:5]
    K = np.eye(3)
    K[:2, :2] = intrinsic_block(alpha, beta, theta)
    K[:2, 2] = (u0, v0)
    return K


def refine(board_mm, views_px, K, R, t, *, fix=("skew",), view_names=None) -> dict:
    """Least squares over K, the distortion and every pose, from the closed-form estimate.

    Returns a dict: ``steps`` (model, lm, covariance, sigma), ``K``, ``distortion`` (5,),
    ``rvecs``, ``tvecs`` (N, 3), ``reprojected`` (per view), ``sigma``, ``covariance``,
    ``sigma_names`` and ``warnings``.
    """
    fix = tuple(fix.split(",")) if isinstance(fix, str) else tuple(fix)
    n_views = len(views_px)
    view_names = (list(view_names) if view_names is not None
                  else [f"{j + 1}" for j in range(n_views)])
    names = parameter_names(view_names)
    free = _free_mask(fix, names)
    uv = np.concatenate([np.asarray(v, float) for v in views_px])
    if uv.size <= free.sum():
        raise CalibError(f"the joint refinement needs more than {free.sum()} equations for "
                         f"{free.sum()} free parameters; the views give {uv.size}")
    x0 = _start(np.asarray(K, float), R, t, not free[names.index("theta")])

    def model(x, jacobian):
        return model_and_jacobian(x, board_mm, n_views, jacobian=jacobian)

    fit = least_squares_fit(model, x0, free, uv, "linear", 1.0)
    x = fit["x"]
    n = len(uv)
    costs = np.array(fit["costs"])
    steps = [SHEET.step("model", {"free": [k for k, f in zip(names[:_SHARED], free) if f],
                                  "fixed": [k for k, f in zip(names[:_SHARED], free) if not f],
                                  "n_views": n_views, "n_points": n}),
             SHEET.step("lm", {"iterations": int(len(costs) - 1), "cost_per_iteration": costs,
                               "rms_px_per_iteration": np.sqrt(2.0 * costs / n),
                               "function_evaluations": fit["evaluations"],
                               "converged": fit["converged"]},
                        n_views=n_views, n_free=int(free.sum()))]
    # Covariance: Sigma = s^2 (J^T J)^-1, s^2 = sum r^2 / (2n - p).
    cov = covariance_from_jacobian(fit["J"][:, free], fit["residuals"])
    free_names = tuple(k for k, f in zip(names, free) if f)
    shared = [k for k in free_names if k in INTRINSICS + DISTORTION]
    # Standard deviations: sigma_j = sqrt(Sigma_jj), K's and the distortion's listed.
    sigma_all = standard_deviations(cov.covariance, free_names)
    sigma = {k: sigma_all[k] for k in shared + (["theta_deg"] if "theta_deg" in sigma_all
                                                 else [])}
    steps += [SHEET.step("covariance", {"sigma_px": cov.sigma_px, "dof": cov.dof,
                                        "rank": cov.rank, "n_free": len(free_names)}),
              SHEET.step("sigma", {"estimate": {k: float(x[names.index(k)]) for k in shared},
                                   "sigma": sigma})]
    warnings = []
    if not fit["converged"]:
        warnings.append("Levenberg-Marquardt stopped before converging "
                        f"({fit['evaluations']} evaluations)")
    if cov.rank < len(free_names):
        warnings.append(f"the Jacobian has rank {cov.rank} < {len(free_names)} free parameters:"
                        " the views do not determine every parameter (fix some distortion "
                        "terms, or add views)")
    K = _K(x)
    if not free[names.index("theta")]:
        K[0, 1] = 0.0  # theta = pi/2 exactly: remove cot's round-off
    poses = x[_SHARED:].reshape(n_views, 6)
    reprojected = np.split(fit["pixels"], n_views)
    return {"steps": steps, "K": K, "distortion": x[5:_SHARED].copy(),
            "rvecs": poses[:, :3].copy(), "tvecs": poses[:, 3:].copy(),
            "reprojected": reprojected, "sigma": sigma, "covariance": cov.covariance,
            "sigma_names": free_names, "warnings": warnings}
