"""Load a rig: its fiducial points (mm, world frame), normals, body mesh and default view.

A scene file holds either ``faces`` (grids of dots: an origin, two in-plane
axes, the first dot's offset, the spacing and the count along each axis) or
explicit ``points_mm``; a ``body`` (``panels`` behind each face, or a ``box``);
a ``view`` (the default orbit of the camera about a target, see
:func:`calib.rotation.pose_from_orbit`) and default ``intrinsics``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from calib.camera import Camera
from calib.errors import CalibError
from calib.rotation import pose_from_orbit

__all__ = ["Rig", "list_scenes", "load_scene", "DEFAULT_SCENE"]

DATA_DIR = Path(__file__).with_name("data")
DEFAULT_SCENE = "two-faces"


@dataclass(frozen=True, eq=False)
class Rig:
    """A calibration rig.

    Attributes
    ----------
    name, title, description : str
    points_world_mm : (N, 3) ndarray
    normals_world : (N, 3) ndarray
        The outward normal of the face each dot is on (zero for a cloud).
    mesh : trimesh.Trimesh
        The rig body, world frame, mm.
    view : dict
        ``target_mm``, ``up``, ``forward``, ``azimuth_deg``, ``elevation_deg``,
        ``distance_mm``, ``roll_deg``.
    intrinsics : dict
        ``alpha``, ``beta``, ``theta_deg``, ``u0``, ``v0``, ``width_px``, ``height_px``.
    """

    name: str
    title: str
    description: str
    points_world_mm: np.ndarray
    normals_world: np.ndarray
    mesh: trimesh.Trimesh
    view: dict
    intrinsics: dict

    def with_depth(self, fraction: float) -> "Rig":
        """The rig flattened toward its best-fitting plane: depth scaled by ``fraction`` (1: as
        built, 0: a plane).

        The depth axis n is the direction in which the rig is thinnest (the last right
        singular vector of the centered points); each point moves along n to
        X' = X - (1 - fraction) ((X - c) . n) n, c the centroid, and so does the body.
        On the way to 0 the smallest singular values of eq. (2) collapse: the
        lesson of a rig without depth.
        """
        f = float(fraction)
        return self if f >= 1.0 else _flattened(self, f)

    def default_camera(self, **changes) -> Camera:
        """The camera of this rig's default ``view`` and ``intrinsics``; ``changes`` replace its
        attributes."""
        v, k = self.view, self.intrinsics
        R, t = pose_from_orbit(
            v["target_mm"],
            v["azimuth_deg"],
            v["elevation_deg"],
            v["distance_mm"],
            v.get("roll_deg", 0.0),
            up_world=v["up"],
            forward_world=v["forward"],
        )
        camera = Camera(
            alpha=k["alpha"],
            beta=k["beta"],
            theta=float(np.radians(k["theta_deg"])),
            u0=k["u0"],
            v0=k["v0"],
            R_cam_world=R,
            t_cam_world_mm=t,
            width_px=int(k["width_px"]),
            height_px=int(k["height_px"]),
        )
        return camera.replace(**changes) if changes else camera


# a slider held at one depth flattens once (and the 3D view keeps its mesh)
@functools.lru_cache(maxsize=16)
def _flattened(rig: Rig, f: float) -> Rig:
    """:meth:`Rig.with_depth` below 1 (a Rig hashes by identity; the shipped ones are cached)."""
    X = rig.points_world_mm
    c = X.mean(axis=0)
    n = np.linalg.svd(X - c, full_matrices=False)[2][-1]
    A = np.eye(3) - (1.0 - f) * np.outer(n, n)
    frame = np.eye(4)
    frame[:3, :3], frame[:3, 3] = A, c - A @ c
    points = (X - c) @ A.T + c
    if f > 1e-6:  # normals map by the inverse transpose
        normals = rig.normals_world @ np.linalg.inv(A)
    else:  # a plane: every face now faces along n (or against it)
        normals = np.sign(rig.normals_world @ n)[:, None] * n
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    mesh = rig.mesh.copy()
    mesh.apply_transform(frame)
    points.setflags(write=False)
    normals.setflags(write=False)
    return dataclasses.replace(rig, points_world_mm=points, normals_world=normals, mesh=mesh)


def list_scenes() -> list[str]:
    """Names of the stored rigs, sorted."""
    return sorted(p.stem for p in DATA_DIR.glob("*.json"))


def _face_points(face: dict) -> tuple[np.ndarray, np.ndarray]:
    o, a, b = (np.asarray(face[k], float) for k in ("origin_mm", "axis_u", "axis_v"))
    nu, nv = face["count"]
    s = np.arange(max(nu, nv)) * face["spacing_mm"] + face["first_mm"]
    iu, iv = np.meshgrid(s[:nu], s[:nv], indexing="ij")
    pts = o + iu.reshape(-1, 1) * a + iv.reshape(-1, 1) * b
    return pts, np.tile(np.asarray(face["normal"], float), (len(pts), 1))


def _panel(face: dict, thickness: float) -> trimesh.Trimesh:
    a, b, n = (np.asarray(face[k], float) for k in ("axis_u", "axis_v", "normal"))
    su, sv = face["size_mm"]
    box = trimesh.creation.box(extents=[su, sv, thickness])
    frame = np.eye(4)
    frame[:3, :3] = np.column_stack([a, b, np.cross(a, b)])
    # Center the slab on the face's rectangle, behind the dots (away from the normal).
    frame[:3, 3] = (
        np.asarray(face["origin_mm"], float) + a * su / 2 + b * sv / 2 - n * thickness / 2
    )
    box.apply_transform(frame)
    return box


def load_scene(name: str) -> Rig:
    """Load a stored rig by name (see :func:`list_scenes`).

    Only a shipped name is accepted: a name is never turned into a path (a
    browser may send ``../../x``), and the cache holds the shipped scenes only.

    Raises
    ------
    CalibError
        For an unknown name.
    """
    if not isinstance(name, str) or name not in _shipped():
        shown = repr(name)[:40]
        raise CalibError(
            f"unknown scene {shown}; choose one of {', '.join(list_scenes())}", parameter="scene"
        )
    return _load(name)


@functools.lru_cache(maxsize=1)
def _shipped() -> frozenset[str]:
    return frozenset(list_scenes())


@functools.lru_cache(maxsize=None)  # bounded by _shipped(): one entry per shipped scene
def _load(name: str) -> Rig:
    spec = json.loads((DATA_DIR / f"{name}.json").read_text(encoding="utf-8"))
    body = spec["body"]
    if "faces" in spec:
        parts = [_face_points(f) for f in spec["faces"]]
        points = np.concatenate([p for p, _ in parts])
        normals = np.concatenate([n for _, n in parts])
        mesh = trimesh.util.concatenate([_panel(f, body["thickness_mm"]) for f in spec["faces"]])
    else:
        points = np.asarray(spec["points_mm"], float)
        normals = np.zeros_like(points)
        lo, hi = np.asarray(body["min_mm"], float), np.asarray(body["max_mm"], float)
        mesh = trimesh.creation.box(extents=hi - lo)
        mesh.apply_translation((lo + hi) / 2)
    points.setflags(write=False)
    normals.setflags(write=False)
    return Rig(
        spec["name"],
        spec["title"],
        spec["description"],
        points,
        normals,
        mesh,
        spec["view"],
        spec["intrinsics"],
    )
