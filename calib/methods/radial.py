"""The radial method (eqs. 17-28): calibration with radial distortion, in two stages.

With pixels measured from the distortion center c (the lecture takes it as
the principal point, u0 = v0 = 0), the model of eq. (17) is

    lambda (u, v) = (m1 . P / m3 . P, m2 . P / m3 . P),
    lambda = 1 + sum_{p=1}^{q} kappa_p d^(2p),  d^2 of the observed point (18).

Stage 1 (linear). lambda scales both coordinates alike, so the observed point
lies on the line from c through the ideal one: the radial alignment
constraint v (m1 . P) - u (m2 . P) = 0 (eq. 19), one equation per point, free
of lambda, t_z and the scale. Stacked, Q n = 0 with n = (m1, m2) (eq. 20,
n >= 8), solved by SVD; eqs. (21)-(26) then give theta, beta / alpha, R
(up to the sign epsilon) and t_x, t_y
(:func:`calib.decompose_radial.decompose_radial`).

Stage 2 (nonlinear). What is left, the scale rho (equivalently alpha), t_z and
kappa_1..kappa_q, enters eq. (27), (m1 - lambda u m3) . P = 0, with d^2 from
eq. (28); it is solved by nonlinear least squares in (rho, t_z, kappa)
(``scipy.optimize.least_squares``, :class:`Eq27`) from the start kappa = 0,
where eq. (27) is linear in (rho, t_z).

Examples
--------
>>> import numpy as np
>>> from calib.camera import Camera
>>> from calib.methods import radial
>>> from scenes import load_scene
>>> X = load_scene("corner").points_world_mm
>>> from calib.rotation import pose_from_orbit
>>> R, t = pose_from_orbit([80, 80, 80], 45, 35, 650)
>>> cam = Camera(alpha=900., beta=880., u0=384., v0=288., R_cam_world=R, t_cam_world_mm=t,
...              kappa=(0.1,), center_px=(384., 288.))
>>> d = radial.solve(X, cam.project(X)[0], distortion_terms=1)
>>> round(d.estimate.camera.kappa[0], 9), round(d.estimate.camera.alpha, 6)
(0.1, 900.0)
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .. import normalization as hartley
from ..camera import Camera
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import MIRRORED_PAIRING
from ..decompose_radial import RadialDecomposition, decompose_radial
from ..derivation import Derivation, Estimate, Step, reprojection, residual_summary
from ..distortion import distort
from ..errors import CalibError
from ..parameters import MAX_KAPPA_TERMS, check_distortion_terms
from ..sheets.radial import NORMALIZATION_NOTE, SHEET
from ..validate import MAX_ABS_COORD, check_correspondences, check_in_front, homogeneous

__all__ = ["solve", "design_matrix", "check_center", "reproject", "Eq27", "CENTERS", "MIN_POINTS",
           "MAX_TERMS"]

MIN_POINTS = 8  # eq. (20): n equations for the 8 entries of m1, m2; overconstrained from n = 8 on
MAX_TERMS = MAX_KAPPA_TERMS
CENTERS = ("image", "linear")
# Stage 2 is a small, smooth problem; tight tolerances let noise-free data come back to
# rounding, and cost only a few more iterations.
_TOL = 1e-15
# A fit of a rig that eq. (27) fits at all converges in 5-30 evaluations (99 % of the lab's within
# 120); every one seen beyond 200 ran off to a degenerate scale (rho -> 0 or -> 1e8) at an RMS of
# hundreds of pixels, and the 2000 it was once given cost 110 ms for the same refusal.
_MAX_NFEV = 200


def design_matrix(points_h: np.ndarray, centered_px: np.ndarray) -> np.ndarray:
    """The n x 8 matrix Q of eq. (20): rows (v_i P_i^T, -u_i P_i^T), pixels centered on c.

    Each row is eq. (19), v (m1 . P) - u (m2 . P) = 0, for one point.
    ``centered_px`` may be a stack (..., n, 2) of trials of the rig; Q is then (..., n, 8).
    """
    X = np.asarray(points_h, dtype=float)
    x = np.asarray(centered_px, dtype=float)
    return np.concatenate(np.broadcast_arrays(x[..., 1:2] * X, -x[..., 0:1] * X), axis=-1)


def check_center(center) -> np.ndarray:
    """A given distortion center (u, v) as a (2,) array.

    Raises
    ------
    CalibError
        Naming the parameter ``center``: not two finite numbers, or beyond
        :data:`calib.validate.MAX_ABS_COORD` (as for the pixels: beyond it, Q of eq. 20 overflows).
    """
    c = np.asarray(center, dtype=float).reshape(-1)
    if c.shape != (2,) or not np.isfinite(c).all():
        raise CalibError("the distortion center must be two finite numbers (u, v) in pixels, got "
                         f"{center!r}",
                         parameter="center")
    if np.abs(c).max() > MAX_ABS_COORD:
        raise CalibError(f"the distortion center must lie within {MAX_ABS_COORD:g} px, got "
                         f"{center!r}",
                         parameter="center")
    return c


def _center(center, center_from, X3, uv, labels, image_size_px,
            normalize) -> tuple[np.ndarray, Step]:
    """The distortion center c and the step saying where it came from."""
    if center is not None and center_from is not None:
        raise CalibError("give either a distortion center or where it comes from (center_from), "
                         "not both",
                         parameter="center")
    if center is not None:
        c = check_center(center)
        return c, SHEET.step("center-given", {"center_px": c})
    center_from = "image" if center_from is None else center_from
    if center_from == "image":
        width, height = image_size_px
        c = np.array([width / 2.0, height / 2.0])
        return c, SHEET.step("center-image", {"center_px": c,
                                              "image_size_px": [int(width), int(height)]})
    if center_from == "linear":
        from . import homogeneous  # the linear estimate's (u0, v0), eq. (5), computed once there

        lin = homogeneous.solve(X3, uv, labels=labels, image_size_px=image_size_px,
                                normalize=normalize)
        c = np.array([lin.estimate.camera.u0, lin.estimate.camera.v0])
        return c, SHEET.step("center-linear", {"center_px": c, "linear_rms_px": lin.estimate.rms_px,
                                               "linear_alpha": lin.estimate.camera.alpha,
                                               "linear_beta": lin.estimate.camera.beta})
    raise CalibError(f"the distortion center comes from one of {', '.join(CENTERS)}, got "
                     f"{center_from!r}",
                     parameter="center_from")


def _null_vector(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit n minimising |Q n| (eq. 20), the last right singular vector, and Q's singular values."""
    _, singular, Vt = np.linalg.svd(Q, full_matrices=False)
    n = Vt[-1]
    if n[np.argmax(np.abs(n))] < 0:  # a fixed sign makes n reproducible; epsilon absorbs it
        n = -n
    return n, singular


def _stage1(Xh, x_px, normalize) -> tuple[np.ndarray, list[Step]]:
    """m1, m2 (2 x 4, unit norm) from Q n = 0 (eqs. 19-20), in the original frames."""
    steps = []
    Q = design_matrix(Xh, x_px)  # Eq. (20).
    if normalize:  # the same system in Hartley's frame; n is mapped back below
        norm = hartley.normalize(Xh[:, :3], x_px, translate_pixels=False)
        Qn = design_matrix(norm.points_h, norm.pixels)
        steps.append(hartley.normalization_step(
            norm, hartley.condition_number(Q, rank=7), hartley.condition_number(Qn, rank=7),
            system="Q (eq. 20)", note=NORMALIZATION_NOTE))
        n_norm, singular = _null_vector(Qn)
        m12 = hartley.denormalize(n_norm.reshape(2, 4), norm.T_px, norm.T_world)
        m12 /= np.linalg.norm(m12)
    else:
        n_norm, singular = _null_vector(Q)
        m12 = n_norm.reshape(2, 4)
    values = {"singular_values": singular, "smallest_singular_value": float(singular[-1]),
              "condition_sigma1_over_sigma7": float(singular[0] / singular[-2]),
              "n": m12.reshape(-1)}
    if normalize:
        values["n_normalized"] = n_norm
    steps.append(SHEET.step("20-solve", values))
    return m12, steps


class Eq27:
    """Eq. (27) divided by m3 . P, for one rig and stage 1's m1, m2, R and epsilon: the residual
    in pixels of the undistorted observation against the pinhole projection,

        r_i(rho, t_z, kappa) = lambda(d_i^2) (u_i, v_i) - rho epsilon (m1 . P_i, m2 . P_i) / (r3 .
        P_i + t_z),

    with d^2 from eq. (28), and its Jacobian over x = (rho, t_z, kappa_1..kappa_q).
    """

    def __init__(self, m12, R, Xh, x_px, eps):
        a1, a2 = m12[0, :3], m12[1, :3]
        # Eq. (28) times rho^2: |u a2 - v a1|^2 / |a1 x a2|^2, free of rho.
        self.rho2_d2 = np.sum((x_px[:, :1] * a2 - x_px[:, 1:2] * a1) ** 2, axis=1)
        self.rho2_d2 /= np.sum(np.cross(a1, a2) ** 2)
        self.r3P = Xh[:, :3] @ R[2]
        self.h = eps * (Xh @ m12.T)  # epsilon (m1 . P, m2 . P); epsilon is +-1
        self.x_px = x_px

    def _terms(self, x):
        rho, tz, kappa = x[0], x[1], x[2:]
        d2 = self.rho2_d2 / rho**2  # Eq. (28).
        powers = d2[:, None] ** np.arange(1, len(kappa) + 1)  # d^(2p), p = 1..q
        depth = self.r3P + tz
        return rho, kappa, powers, depth

    def residual(self, x) -> np.ndarray:
        """r (2n,) at x = (rho, t_z, kappa)."""
        rho, kappa, powers, depth = self._terms(x)
        lam = 1.0 + powers @ kappa  # Eq. (17).
        return (lam[:, None] * self.x_px - rho * self.h / depth[:, None]).ravel()

    def jacobian(self, x) -> np.ndarray:
        """dr / d(rho, t_z, kappa) (2n, 2 + q): d^(2p) goes as rho^(-2p), the projection as
        rho / (r3 . P + t_z)."""
        rho, kappa, powers, depth = self._terms(x)
        p = np.arange(1, len(kappa) + 1)
        d_rho = -(2.0 / rho) * (powers @ (p * kappa))[:, None] * self.x_px - self.h / depth[:, None]
        d_tz = rho * self.h / depth[:, None] ** 2
        d_kappa = powers[:, None, :] * self.x_px[:, :, None]  # (n, 2, q)
        return np.concatenate([d_rho[:, :, None], d_tz[:, :, None], d_kappa], axis=2).reshape(
            2 * len(depth), -1)


def _initial_rho_tz(m12, R, Xh, x_px, eps) -> tuple[float, float]:
    """With kappa = 0, eq. (27) is linear: u (r3 . P + t_z) = epsilon |rho| m1 . P (and v with
    m2)."""
    r3P = Xh[:, :3] @ R[2]
    h = eps * (Xh @ m12.T)  # (n, 2): epsilon (m1 . P, m2 . P)
    A = np.column_stack([h.reshape(-1), -x_px.reshape(-1)])
    rhs = (x_px * r3P[:, None]).reshape(-1)
    (rho, tz), *_ = np.linalg.lstsq(A, rhs, rcond=None)
    return float(rho), float(tz)


def _stage2(m12, dec: RadialDecomposition, Xh, x_px,
            q) -> tuple[float, float, np.ndarray, list[Step]]:
    """rho, t_z and kappa_1..kappa_q by nonlinear least squares (eqs. 27-28)."""
    R, eps = dec.R_cam_world, dec.epsilon
    # Eq. (27) with kappa = 0: the start.
    rho0, tz0 = _initial_rho_tz(m12, R, Xh, x_px, eps)
    steps = [SHEET.step("27", {"rho_start": rho0, "tz_start": tz0,
                               "alpha_start": rho0 * dec.alpha_over_rho})]
    if not np.isfinite(rho0):
        raise CalibError(
            "the radial method's first stage does not fix the rig's rotation: eqs. (20)-(26) give "
            f"no finite scale (rho = {rho0:.3g}, "
            f"R {'finite' if np.all(np.isfinite(R)) else 'NaN'}), so the points do not determine "
            "m1 and m2; spread them over the image and over more depth")
    if rho0 <= 0:
        raise CalibError(
            "the radial method's first stage does not fit: with kappa = 0, eq. (27) gives the "
            f"scale rho = {rho0:.3g}, which puts the rig behind the camera; a wrong "
            f"distortion center does this, and so does a mirrored pairing: {MIRRORED_PAIRING}")
    # Eqs. (27)-(28): nonlinear least squares in rho, t_z and kappa.
    eq27 = Eq27(m12, R, Xh, x_px, eps)
    fit = least_squares(eq27.residual, np.concatenate([[rho0, tz0], np.zeros(q)]),
                        jac=eq27.jacobian, method="lm", x_scale="jac", ftol=_TOL, xtol=_TOL,
                        gtol=_TOL, max_nfev=_MAX_NFEV)
    rho, tz, kappa = float(fit.x[0]), float(fit.x[1]), fit.x[2:]
    algebraic_rms = float(np.sqrt(np.mean(np.sum(fit.fun.reshape(-1, 2) ** 2, axis=1))))
    steps.append(SHEET.step("28", {"rho": rho, "tz": tz, "kappa": kappa,
                                   "alpha": rho * dec.alpha_over_rho,
                                   "beta": rho * dec.beta_over_rho,
                                   "residual_rms_px": algebraic_rms,
                                   "evaluations": int(fit.nfev), "converged": bool(fit.status > 0),
                                   "solver_message": fit.message}, q=q))
    return rho, tz, kappa, steps


def reproject(camera: Camera, X3: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Camera.project (the full model); kappa non-invertible at the image corners is a warning, not
    a failure."""
    try:
        return camera.project(X3)[0], []
    except CalibError as exc:
        ideal, _ = camera.project_ideal(X3)
        observed = distort(ideal, camera.distortion_center_px, camera.kappa, camera.alpha,
                           camera.beta, camera.theta)
        return observed, ["the fitted kappa is valid for the points "
                          f"but not up to the image corners: {exc}"]


def solve(
    points_world_mm,
    pixels_px,
    *,
    labels=None,
    image_size_px: tuple[int, int] = (DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX),
    distortion_terms: int = 2,
    center_from: str | None = None,
    center: tuple[float, float] | None = None,
    normalize: bool = False,
) -> Derivation:
    """Calibrate with radial distortion by the two-stage method of eqs. (17)-(28).

    Parameters
    ----------
    points_world_mm, pixels_px : (N, 3) and (N, 2) array_like
        Rig points, N >= 8, not coplanar, and their pixels (:mod:`calib.conventions`).
    labels : sequence of str, optional
        Names of the points for messages.
    image_size_px : (int, int)
        Width and height; the default center is (W/2, H/2).
    distortion_terms : int
        q, the number of kappa terms (1, 2 or 3).
    center_from : {"image", "linear"}, optional
        Where the distortion center comes from: the image center (the
        default), or (u0, v0) of the homogeneous linear estimate.
    center : (float, float), optional
        A given distortion center (u, v) in pixels (instead of ``center_from``).
    normalize : bool
        Hartley-normalize the rig (and scale the pixels) before solving eq. (20).

    Returns
    -------
    Derivation
        Steps: center, (19), (20) build and solve, (21)-(26), the sign
        epsilon, (27) start, (28) fit, checks, RMS by the full model.
        The camera has u0 = v0 = center_px = the center and the fitted kappa; ``Estimate.M``
        is its K [R | t]; the residuals are observed - :meth:`Camera.project`.

    Raises
    ------
    CalibError
        Too few points, a planar rig, a bad option, points behind the camera.
    """
    q = check_distortion_terms(distortion_terms, minimum=1)
    X3, uv = check_correspondences(points_world_mm, pixels_px, min_points=MIN_POINTS,
                                   method="radial", labels=labels,
                                   why="n equations (20) for the 8 entries of m1 and m2")
    c, center_step = _center(center, center_from, X3, uv, labels, image_size_px, normalize)
    Xh = homogeneous(X3)
    x_px = uv - c  # eq. (17) measures the pixels from the distortion center
    n = len(Xh)
    steps = [center_step,
             SHEET.step("19", {"n_points": n, "first_centered_px": x_px[:3]}),
             SHEET.step("20", {"shape": [n, 8],
                               "first_rows": design_matrix(Xh[:2], x_px[:2])}, n=n)]
    # Stage 1, eqs. (19)-(26): m1, m2 from Q n = 0, then theta, beta / alpha, R, t_x, t_y and
    # epsilon.
    m12, stage1_steps = _stage1(Xh, x_px, normalize)
    steps.extend(stage1_steps)
    dec = decompose_radial(m12, Xh, x_px)
    steps.extend(dec.steps)
    # Stage 2, eqs. (27)-(28): rho (so alpha, beta), t_z and kappa.
    rho, tz, kappa, stage2_steps = _stage2(m12, dec, Xh, x_px, q)
    steps.extend(stage2_steps)

    camera = _camera(dec, rho, tz, kappa, c, X3, labels, image_size_px)
    reprojected, warnings = reproject(camera, X3)
    residuals, rms = reprojection(uv, reprojected)
    steps.append(SHEET.step("checks", {
        "relative_reproduction_error": _reproduction_error(camera, m12, dec.epsilon * rho),
        "det_R": float(np.linalg.det(camera.R_cam_world)),
        "corner_radius": camera.corner_radius()}))
    steps.append(SHEET.step("17", residual_summary(residuals)))
    estimate = Estimate(camera=camera, M=camera.M, reprojected_px=reprojected,
                        residuals_px=residuals, rms_px=rms)
    options = {"n_points": n, "distortion_terms": q, "center_px": c, "normalize": bool(normalize),
               "center_from": "given" if center is not None else (center_from or "image")}
    return Derivation("radial", tuple(steps), estimate, dec.warnings + tuple(warnings), options)


def _camera(dec: RadialDecomposition, rho, tz, kappa, c, X3, labels, image_size_px) -> Camera:
    """The camera of both stages, once every point is in front of it."""
    R = dec.R_cam_world
    try:
        check_in_front(X3 @ R[2] + tz, labels)
    except CalibError as exc:  # say what stage 1 already saw, if it saw something
        raise CalibError("; ".join((str(exc),) + dec.warnings)) from None
    return Camera(alpha=rho * dec.alpha_over_rho, beta=rho * dec.beta_over_rho, theta=dec.theta,
                  u0=float(c[0]), v0=float(c[1]), R_cam_world=R,
                  t_cam_world_mm=np.array([dec.tx_mm, dec.ty_mm, tz]), kappa=tuple(kappa),
                  center_px=(float(c[0]), float(c[1])), width_px=int(image_size_px[0]),
                  height_px=int(image_size_px[1]))


def _reproduction_error(camera: Camera, m12: np.ndarray, scale: float) -> float:
    """K_c [R | t] with the centered K (u0 = v0 = 0), rows 1-2, against scale * (m1; m2)."""
    centered = camera.replace(u0=0.0, v0=0.0).M[:2]
    return float(np.max(np.abs(centered - scale * m12)) / np.max(np.abs(centered)))
