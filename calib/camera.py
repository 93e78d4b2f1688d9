"""The camera model: intrinsics, pose, distortion, and projection.

Conventions (frames, units, image axes, theta in radians) are those of
:mod:`calib.conventions`.

Examples
--------
>>> import numpy as np
>>> from calib.camera import Camera
>>> cam = Camera(alpha=970.0, beta=963.0, u0=372.0, v0=277.0,
...              R_cam_world=np.eye(3), t_cam_world_mm=np.array([0.0, 0.0, 500.0]))
>>> cam.project(np.array([[0.0, 0.0, 0.0]]))[0].round(3).tolist()
[[372.0, 277.0]]
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import distortion
from .conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX

__all__ = ["Camera", "intrinsic_matrix"]


def intrinsic_matrix(alpha: float, beta: float, theta: float, u0: float, v0: float) -> np.ndarray:
    """K of eq. (4): [[alpha, -alpha cot theta, u0], [0, beta / sin theta, v0], [0, 0, 1]]."""
    return np.array(
        [
            [alpha, -alpha * np.cos(theta) / np.sin(theta), u0],
            [0.0, beta / np.sin(theta), v0],
            [0.0, 0.0, 1.0],
        ]
    )


@dataclass(frozen=True, eq=False)
class Camera:
    """A camera of the lecture's model.

    Attributes
    ----------
    alpha, beta : float
        Focal lengths, pixels.
    u0, v0 : float
        Principal point, pixels.
    R_cam_world : (3, 3) ndarray
        Rows r1, r2, r3. A linear estimate may be slightly non-orthonormal.
    t_cam_world_mm : (3,) ndarray
        t = (t_x, t_y, t_z), mm.
    theta : float
        Skew angle, radians (pi / 2: no skew).
    kappa : tuple of float
        kappa_1 .. kappa_q (q <= 3); empty for a pinhole camera.
    center_px : (2,) tuple or None
        Distortion center; ``None`` means the principal point (u0, v0).
    width_px, height_px : int
        Image size.
    """

    alpha: float
    beta: float
    u0: float
    v0: float
    R_cam_world: np.ndarray
    t_cam_world_mm: np.ndarray
    theta: float = np.pi / 2
    kappa: tuple[float, ...] = ()
    center_px: tuple[float, float] | None = None
    width_px: int = DEFAULT_WIDTH_PX
    height_px: int = DEFAULT_HEIGHT_PX

    def __post_init__(self):
        object.__setattr__(
            self, "R_cam_world", np.asarray(self.R_cam_world, dtype=float).reshape(3, 3)
        )
        object.__setattr__(
            self, "t_cam_world_mm", np.asarray(self.t_cam_world_mm, dtype=float).reshape(3)
        )
        object.__setattr__(self, "kappa", tuple(float(k) for k in self.kappa))
        if len(self.kappa) > 3:
            raise ValueError("the lecture's model has at most three kappa terms (q <= 3)")

    def replace(self, **changes) -> "Camera":
        """A copy with some attributes changed."""
        return dataclasses.replace(self, **changes)

    @property
    def theta_deg(self) -> float:
        return float(np.degrees(self.theta))

    @property
    def K(self) -> np.ndarray:
        """The intrinsic matrix of eq. (4)."""
        return intrinsic_matrix(self.alpha, self.beta, self.theta, self.u0, self.v0)

    @property
    def M(self) -> np.ndarray:
        """The projection matrix K [R | t] (3 x 4)."""
        return self.K @ np.column_stack([self.R_cam_world, self.t_cam_world_mm])

    @property
    def distortion_center_px(self) -> np.ndarray:
        return np.array(
            self.center_px if self.center_px is not None else (self.u0, self.v0), dtype=float
        )

    @property
    def center_world_mm(self) -> np.ndarray:
        """The optical center in the world frame, -R^-1 t."""
        return -np.linalg.solve(self.R_cam_world, self.t_cam_world_mm)

    def to_camera(self, points_world_mm: np.ndarray) -> np.ndarray:
        """World -> camera frame, ``R X + t`` for (N, 3) points."""
        return np.asarray(points_world_mm, dtype=float) @ self.R_cam_world.T + self.t_cam_world_mm

    def project_ideal(self, points_world_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinhole projection by M (eq. 1), without distortion.

        Returns
        -------
        pixels : (N, 2) ndarray
        depth_mm : (N,) ndarray
            z in the camera frame; <= 0 for points behind the camera (their
            pixels are then meaningless).
        """
        X = np.asarray(points_world_mm, dtype=float)
        h = X @ self.M[:, :3].T + self.M[:, 3]
        z = h[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            pixels = h[:, :2] / z[:, None]
        depth = self.to_camera(X)[:, 2]
        return pixels, depth

    def corner_radius(self) -> float:
        """Largest normalized radius (eq. 18) of the image corners about the distortion center."""
        corners = np.array(
            [[0, 0], [self.width_px, 0], [0, self.height_px], [self.width_px, self.height_px]],
            float,
        )
        d2 = distortion.d2_from_centered(
            corners - self.distortion_center_px, self.alpha, self.beta, self.theta
        )
        return float(np.sqrt(d2.max()))

    def project(self, points_world_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projection with the radial distortion of eq. (17).

        Raises :class:`calib.errors.CalibError` when kappa makes the model
        non-invertible inside the image.
        """
        pixels, depth = self.project_ideal(points_world_mm)
        if not any(self.kappa):
            return pixels, depth
        out = np.full_like(pixels, np.nan)
        ok = depth > 0
        out[ok] = (
            distortion.distort(
                pixels[ok],
                self.distortion_center_px,
                self.kappa,
                self.alpha,
                self.beta,
                self.theta,
                r_max=self.corner_radius(),
            )
            if ok.any()
            else out[ok]
        )
        return out, depth

    def parameters(self) -> dict[str, float]:
        """The scalar parameters by the lecture's names (theta in radians)."""
        out = {
            "alpha": self.alpha,
            "beta": self.beta,
            "theta": self.theta,
            "u0": self.u0,
            "v0": self.v0,
        }
        out.update({f"t{a}": float(t) for a, t in zip("xyz", self.t_cam_world_mm)})
        out.update({f"kappa{p}": k for p, k in enumerate(self.kappa, start=1)})
        return {k: float(v) for k, v in out.items()}

    def to_dict(self) -> dict:
        """JSON-ready description (lists, floats; theta also in degrees)."""
        return {
            "alpha": float(self.alpha),
            "beta": float(self.beta),
            "theta": float(self.theta),
            "theta_deg": self.theta_deg,
            "u0": float(self.u0),
            "v0": float(self.v0),
            "K": self.K.tolist(),
            "R": self.R_cam_world.tolist(),
            "t": self.t_cam_world_mm.tolist(),
            "M": self.M.tolist(),
            "kappa": list(self.kappa),
            "center_px": self.distortion_center_px.tolist(),
            "width_px": int(self.width_px),
            "height_px": int(self.height_px),
        }
