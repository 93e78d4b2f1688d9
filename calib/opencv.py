"""OpenCV out and in: export a calibration in OpenCV's layout, and run OpenCV on the same points.

OpenCV users calibrating a 3D rig need what the linear methods compute:
``cv2.calibrateCamera`` refuses a non-planar rig without an initial K
("For non-planar calibration rigs the initial intrinsic matrix must be
specified"), and the linear K is that initial K.

The two distortion models are inverse to each other. The lecture's (eq. 17-18)
scales the *observed* normalized point by lambda(d^2) to get the ideal one,

    n_ideal = n (1 + kappa_1 |n|^2 + kappa_2 |n|^4 + kappa_3 |n|^6),

OpenCV's scales the *ideal* one to get the observed,

    n = n_ideal (1 + k_1 r^2 + k_2 r^4 + k_3 r^6),  r = |n_ideal|,

with n in the camera's normalized coordinates (n = K2^-1 (p - c), K2 the upper
left 2 x 2 of K). No k1, k2, k3 reproduce a given kappa exactly; the export
fits them by least squares over the radii the image covers and reports the
largest pixel mismatch, measured with ``cv2.projectPoints`` itself. OpenCV's
projection has no skew (it reads fx, fy, cx, cy of the camera matrix only): a
camera with theta != 90 deg is exported with its skew entry written, and the
mismatch then includes the skew's share.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .camera import Camera
from .decompose import mirrored_pairing
from .errors import CalibError
from .textfile import check_output_file, write_output_file

__all__ = [
    "OpenCVCalibration",
    "to_opencv",
    "check_export_path",
    "opencv_text",
    "write_opencv",
    "read_opencv",
    "calibrate_opencv",
    "calibrate_opencv_views",
    "board_text",
    "write_board",
    "EXPORT_SUFFIXES",
]

EXPORT_SUFFIXES = (".yml", ".yaml", ".json")
# Radii sampled for the fit, and the grid of pixels the mismatch is measured on.
_FIT_SAMPLES = 400
_GRID = 33
# calibrateCamera's stopping rule for the comparison: as tight as its optimum is reproducible.
CRITERIA_COUNT, CRITERIA_EPS = 500, 1e-15


@dataclass(frozen=True, eq=False)
class OpenCVCalibration:
    """A calibration in OpenCV's terms.

    Attributes
    ----------
    camera_matrix : (3, 3) ndarray
    distortion_coefficients : (5,) ndarray
        k1, k2, p1, p2, k3 (p1 = p2 = 0: the lecture's model is radial).
    rvec, tvec : (3,) ndarray
        Rodrigues vector of R_cam_world, and t (mm).
    image_width, image_height : int
    rms : float
        The calibration's RMS reprojection error (px), as computed by Calib Lab.
    mismatch_px : float
        The largest distance over the image between OpenCV's projection with
        these coefficients and the lecture's model (0 for a pinhole camera
        without skew).
    world_axis_negated : str
        "X", "Y" or "Z" where the rig was solved with that axis negated (rvec and
        tvec map the mirrored rig: negate it in your points first); "" for none.
    image_axes : str
        The pixels' frame: "v-down" (OpenCV's) or "v-up" (v' = height - v).
    limits : tuple of str
        What the export does not carry of the fit, one sentence each.
    """

    camera_matrix: np.ndarray
    distortion_coefficients: np.ndarray
    rvec: np.ndarray
    tvec: np.ndarray
    image_width: int
    image_height: int
    rms: float
    mismatch_px: float
    world_axis_negated: str = ""
    image_axes: str = "v-down"
    limits: tuple[str, ...] = ()

    def frame_words(self) -> list[str]:
        """The frame and the limits, one line each, as the file's comments and the report say."""
        lines = []
        if self.world_axis_negated:
            lines.append(f"rvec and tvec map the rig with its {self.world_axis_negated} axis "
                         f"negated (--mirror-world {self.world_axis_negated}): negate "
                         f"{self.world_axis_negated} of your points before cv2.projectPoints")
        if self.image_axes != "v-down":
            lines.append(f"pixels in the {self.image_axes} frame (v' = image_height - v), not "
                         "OpenCV's v-down: map projected v back by image_height - v")
        return lines + list(self.limits)


def _fit_k(kappa: tuple[float, ...], r_max: float) -> np.ndarray:
    """k1, k2, k3 of OpenCV's model closest to the inverse of lambda over observed radii
    [0, r_max]."""
    d = np.linspace(0.0, r_max, _FIT_SAMPLES)[1:]
    lam = 1.0 + sum(k * d ** (2 * p) for p, k in enumerate(kappa, start=1))
    r = d * lam  # the ideal radius of each observed one
    # d = r (1 + k1 r^2 + k2 r^4 + k3 r^6), weighted by r so that the error is in radius
    # (pixels / f).
    A = np.column_stack([r ** (2 * j + 1) for j in range(1, 4)])
    k, *_ = np.linalg.lstsq(A, d - r, rcond=None)
    return k


def _grid_points(camera: Camera) -> np.ndarray:
    """Camera-frame points (z = 1) whose lecture-model images cover the image on a grid."""
    from .distortion import d2_from_centered, lambda_from_d2

    u, v = np.meshgrid(
        np.linspace(0, camera.width_px, _GRID), np.linspace(0, camera.height_px, _GRID)
    )
    observed = np.column_stack([u.ravel(), v.ravel()])
    x = observed - camera.distortion_center_px
    lam = lambda_from_d2(d2_from_centered(x, camera.alpha, camera.beta, camera.theta), camera.kappa)
    ideal = camera.distortion_center_px + lam[:, None] * x
    n = np.linalg.solve(camera.K, np.column_stack([ideal, np.ones(len(ideal))]).T).T
    return observed, n


def to_opencv(
    camera: Camera,
    rms_px: float,
    *,
    M: np.ndarray | None = None,
    points_world_mm: np.ndarray | None = None,
    world_axis_negated: str | None = None,
    image_axes: str = "v-down",
    limits: tuple[str, ...] = (),
) -> OpenCVCalibration:
    """The calibration in OpenCV's layout, with k1..k3 fitted and the mismatch measured.

    Parameters
    ----------
    camera : Camera
    rms_px : float
    M, points_world_mm : optional
        The estimate's projection matrix and the points it used: a linear method
        forces det R = +1 on a mirrored pairing (and warns), so its camera alone
        does not show the mirror; M does (:func:`calib.decompose.mirrored_pairing`).
    world_axis_negated, image_axes, limits : optional
        The frame the camera was solved in and what the export leaves out
        (:class:`OpenCVCalibration`): recorded in the file.

    Raises
    ------
    CalibError
        A mirrored camera or pairing (v-up pixels or a left-handed rig), which
        no rotation vector describes, or a distortion center away from the
        principal point (OpenCV's model has none of its own).
    """
    import cv2

    R = np.asarray(camera.R_cam_world, float)
    mirrored = (
        M is not None and points_world_mm is not None and mirrored_pairing(M, points_world_mm)
    )
    if np.linalg.det(R) < 0 or mirrored:
        raise CalibError(
            "the camera is mirrored (det R < 0: v-up pixels or a left-handed rig); OpenCV needs a "
            "rotation: calibrate with v-down pixels or mirror the rig's axis first"
        )
    if not np.allclose(camera.distortion_center_px, (camera.u0, camera.v0), atol=1e-9):
        raise CalibError(
            "OpenCV's distortion is centered on the principal point; this camera's distortion "
            f"center {camera.distortion_center_px.round(3).tolist()} is elsewhere (use refine)"
        )
    q = len(camera.kappa)
    k = _fit_k(camera.kappa, camera.corner_radius()) if q and any(camera.kappa) else np.zeros(3)
    dist = np.array([k[0], k[1], 0.0, 0.0, k[2]])
    rvec, _ = cv2.Rodrigues(R)
    observed, n = _grid_points(camera)
    projected, _ = cv2.projectPoints(n.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), camera.K, dist)
    mismatch = float(np.max(np.linalg.norm(projected[:, 0] - observed, axis=1)))
    return OpenCVCalibration(
        camera.K,
        dist,
        rvec.ravel(),
        camera.t_cam_world_mm.copy(),
        int(camera.width_px),
        int(camera.height_px),
        float(rms_px),
        mismatch,
        world_axis_negated or "",
        str(image_axes),
        tuple(limits) + ((f"k1..k3 are fitted to the lecture's lambda: OpenCV's projection "
                          f"differs from it by up to {mismatch:.3g} px over the image",)
                         if mismatch > 0.01 else ()),
    )


def _check_suffix(path: Path) -> None:
    if path.suffix.lower() not in EXPORT_SUFFIXES:
        raise CalibError(
            f"{path.name}: an OpenCV calibration file ends in {', '.join(EXPORT_SUFFIXES)}",
            parameter="export",
        )


def check_export_path(path, *, overwrite: bool = True) -> Path:
    """``path`` if :func:`write_opencv` may write there (suffix, regular file); else CalibError."""
    path = Path(path)
    _check_suffix(path)
    return check_output_file(path, "OpenCV calibration", overwrite=overwrite)


def opencv_text(calibration: OpenCVCalibration, name: str = "calibration.yml") -> str:
    """``calibration`` as ``cv2.FileStorage`` writes it: YAML or JSON by ``name``'s extension."""
    return _storage_text(name, [
        ("image_width", calibration.image_width), ("image_height", calibration.image_height),
        ("camera_matrix", calibration.camera_matrix),
        ("distortion_coefficients", calibration.distortion_coefficients.reshape(1, 5)),
        ("rvec", calibration.rvec.reshape(3, 1)), ("tvec", calibration.tvec.reshape(3, 1)),
        ("rms", calibration.rms), ("model_mismatch_px", calibration.mismatch_px),
        ("world_axis_negated", calibration.world_axis_negated or "none"),
        ("image_axes", calibration.image_axes),
        *((f"note_{i}", line) for i, line in enumerate(calibration.frame_words(), start=1))])


def _storage_text(name: str, entries) -> str:
    """(key, value) entries as ``cv2.FileStorage`` writes them, YAML or JSON by ``name``."""
    import cv2

    _check_suffix(Path(name))
    fs = cv2.FileStorage(Path(name).name, cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    for key, value in entries:
        fs.write(key, value)
    return fs.releaseAndGetString()


def board_text(K, distortion, rvecs, tvecs, image_size_px, rms_px: float,
               name: str = "calibration.yml") -> str:
    """A many-view calibration (Zhang's) as OpenCV's calibration sample writes one.

    camera_matrix, distortion_coefficients (k1, k2, p1, p2, k3), image size, rms and
    extrinsic_parameters: one row (rvec, tvec) per view, as the sample's.
    """
    extrinsics = np.column_stack([np.asarray(rvecs, float), np.asarray(tvecs, float)])
    return _storage_text(name, [
        ("image_width", int(image_size_px[0])), ("image_height", int(image_size_px[1])),
        ("nr_of_frames", len(extrinsics)), ("camera_matrix", np.asarray(K, float)),
        ("distortion_coefficients", np.asarray(distortion, float).reshape(1, 5)),
        ("avg_reprojection_error", float(rms_px)), ("extrinsic_parameters", extrinsics)])


def write_board(path, text: str, *, overwrite: bool = True) -> None:
    """Write :func:`board_text` to the regular file ``path``."""
    write_output_file(Path(path), text, "OpenCV calibration", overwrite=overwrite)


def write_opencv(path, calibration: OpenCVCalibration, *, overwrite: bool = True) -> None:
    """Write :func:`opencv_text` to the regular file ``path`` (an existing one with
    ``overwrite``)."""
    path = Path(path)
    write_output_file(
        path, opencv_text(calibration, path.name), "OpenCV calibration", overwrite=overwrite
    )


def read_opencv(path) -> dict[str, np.ndarray | float | int]:
    """Read a file of :func:`write_opencv` (or any with the same keys) through
    ``cv2.FileStorage``."""
    import cv2

    path = Path(path)
    _check_suffix(path)
    if not path.is_file():
        raise CalibError(f"{path}: no such file")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        out = {}
        for key in ("camera_matrix", "distortion_coefficients", "rvec", "tvec"):
            node = fs.getNode(key)
            if node.empty():
                raise CalibError(f"{path.name}: no {key} in it")
            out[key] = node.mat()
        for key in ("image_width", "image_height"):
            out[key] = int(fs.getNode(key).real())
        out["rms"] = float(fs.getNode("rms").real())
        return out
    finally:
        fs.release()


def calibrate_opencv(
    points_world_mm,
    pixels_px,
    K_start: np.ndarray,
    image_size_px: tuple[int, int],
    distortion_terms: int,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``cv2.calibrateCamera`` on one view of a 3D rig, seeded with a linear K.

    OpenCV takes no skew, so K_start's skew entry is dropped; tangential
    distortion is held at zero (the lecture's model is radial) and
    k_{q+1}..k_3 at zero.

    Returns
    -------
    rms_px, K, dist (5,), rvec (3,), tvec (3,)
    """
    import cv2

    q = int(distortion_terms)
    flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST
    for p, flag in ((1, cv2.CALIB_FIX_K1), (2, cv2.CALIB_FIX_K2), (3, cv2.CALIB_FIX_K3)):
        if p > q:
            flags |= flag
    K0 = np.array(K_start, dtype=float)
    K0[0, 1] = 0.0
    X = np.asarray(points_world_mm, dtype=np.float64).reshape(-1, 1, 3)
    uv = np.asarray(pixels_px, dtype=np.float64).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, CRITERIA_COUNT, CRITERIA_EPS)
    try:
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
            [X],
            [uv],
            tuple(int(s) for s in image_size_px),
            K0,
            np.zeros(5),
            flags=flags,
            criteria=criteria,
        )
    except cv2.error as exc:
        raise CalibError(
            f"OpenCV's calibrateCamera failed: {str(exc).strip().splitlines()[-1]}"
        ) from None
    return float(rms), K, dist.ravel()[:5], rvecs[0].ravel(), tvecs[0].ravel()


def calibrate_opencv_views(board_mm, views_px, image_size_px: tuple[int, int]):
    """``cv2.calibrateCamera`` on several views of a flat board, with its own start and model.

    OpenCV's default: its closed-form start for planar targets, k1, k2, p1, p2, k3, zero skew;
    stopped as :data:`CRITERIA_EPS` says (tighter than its default, so that the optimum is
    reproducible to ~1e-9 px).

    Returns
    -------
    rms_px, K, dist (5,), rvecs (N, 3), tvecs (N, 3)
    """
    import cv2

    board = np.asarray(board_mm, dtype=np.float64)[:, :2]
    X = np.column_stack([board, np.zeros(len(board))]).reshape(-1, 1, 3)
    uv = [np.asarray(v, dtype=np.float32).reshape(-1, 1, 2) for v in views_px]
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, CRITERIA_COUNT, CRITERIA_EPS)
    try:
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
            [X.astype(np.float32)] * len(uv), uv, tuple(int(s) for s in image_size_px), None,
            None, criteria=criteria)
    except cv2.error as exc:
        raise CalibError(
            f"OpenCV's calibrateCamera failed: {str(exc).strip().splitlines()[-1]}"
        ) from None
    return (float(rms), K, dist.ravel()[:5],
            np.array([r.ravel() for r in rvecs]), np.array([t.ravel() for t in tvecs]))
