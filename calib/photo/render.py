"""A synthetic photograph of a dotted rig, as the camera (with its distortion) sees it.

What a real calibration starts from: an 8-bit grey image in which each
fiducial is a round dot of radius r on a plate. Every geometric step goes
through :meth:`calib.camera.Camera.project`, distortion included, so a dot's
image is the projected disk (its rim polygon's centroid within ~4e-4 px of the disk's) and its
centroid is the one :func:`calib.photo.circles.exact_centroid_px` integrates.

The photometric chain, each step a control:

1. the plates (the rig mesh's faces that face the camera, far ones first, their
   edges subdivided so that distortion bends them), Lambertian under a light
   from above-left of the camera (``shading``), or flat;
2. the dots: each rim is projected (``RIM_POINTS`` points) and each pixel
   gets the exact fraction of its area the rim polygon covers (a scan
   converter's signed-area accumulation, as a sensor integrates light over a
   pixel; a supersampled ``cv2.fillPoly`` mask was tried and is not enough:
   lattice counting leaves ~0.02 px centroid errors at 4 x 4 samples, 0.007 px
   at 16 x 16); only dots whose plate faces the camera and that no plate
   hides are drawn;
3. a linear illumination gradient over the image (``gradient``: the relative
   change from one corner to the opposite one);
4. Gaussian defocus blur (``blur_px``, its sigma);
5. Gaussian sensor noise (``noise``, grey levels) and 8-bit quantization.

Examples
--------
>>> from scenes import load_scene
>>> from calib.photo.render import render_photo
>>> rig = load_scene("two-faces")
>>> image = render_photo(rig.default_camera(kappa=(-0.2,)), rig)
>>> image.shape, image.dtype.name
((576, 768), 'uint8')
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..camera import Camera
from ..errors import CalibError
from .circles import boundary_points_world

__all__ = [
    "render_photo",
    "dot_visibility",
    "Visibility",
    "rim_pixels",
    "ALBEDO",
    "RIM_POINTS",
    "HIDDEN_REASONS",
]

# Reflectances (fraction of white) of the plate and of a dot, by the dots' polarity.
ALBEDO = {"dark": {"plate": 0.85, "dot": 0.10}, "bright": {"plate": 0.30, "dot": 0.95}}
BACKGROUND = 0.06  # the room behind the rig
AMBIENT = 0.35  # light a plate gets whatever its direction
# towards the light, camera frame
LIGHT_CAM = np.array([-0.35, -0.5, -1.0]) / np.linalg.norm([-0.35, -0.5, -1.0])
RIM_POINTS = (
    32  # rim polygon: its centroid is within ~4e-4 px of the disk's (1e-4 at 64, twice the time)
)
EDGE_SEGMENTS = 24  # a plate edge becomes this many chords, so that distortion bends it
_SHIFT = 6  # fractional bits of cv2.fillPoly's vertex coordinates
_LIFT_MM = 1e-3  # rays to the camera start this far in front of the plate
_OCCLUSION_RIM = 4  # rim points (and the center) checked for occlusion and for the image

HIDDEN_REASONS = (
    "behind the camera",
    "its plate faces away from the camera",
    "hidden by a plate",
    "outside the image",
)


@dataclass(frozen=True)
class Visibility:
    """Which dots a photo shows.

    Attributes
    ----------
    drawn : (N,) bool ndarray
        The dot is in the photo (wholly or cut by the image border).
    reasons : tuple of (str or None)
        Per dot, why it is not drawn (one of :data:`HIDDEN_REASONS`), None if drawn.
    """

    drawn: np.ndarray
    reasons: tuple


def _rig_parts(rig):
    points = np.asarray(rig.points_world_mm, dtype=float)
    normals = np.asarray(rig.normals_world, dtype=float)
    if len(points) == 0 or not np.all(np.linalg.norm(normals, axis=1) > 0):
        raise CalibError(
            "a photo needs dots on plates: this rig has points without a plate normal "
            "(a point cloud)",
            parameter="scene",
        )
    return points, normals, np.asarray(rig.mesh.vertices, float), np.asarray(rig.mesh.faces, int)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u x v for broadcasting (..., 3) arrays (numpy.cross is several times slower on small
    axes)."""
    return np.stack(
        [
            u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
            u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
            u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0],
        ],
        axis=-1,
    )


def _segments_hit_triangles(origins, end, triangles) -> np.ndarray:
    """Whether each segment from ``origins`` (m, 3) to the point ``end`` crosses a triangle
    (Moller-Trumbore)."""
    v0, e1, e2 = (
        triangles[:, 0],
        triangles[:, 1] - triangles[:, 0],
        triangles[:, 2] - triangles[:, 0],
    )
    d = end - origins  # (m, 3); the segment is origin + s d, 0 < s < 1
    pvec = _cross(d[:, None, :], e2[None])  # (m, F, 3)
    det = np.einsum("fk,mfk->mf", e1, pvec)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = origins[:, None, :] - v0[None]
    u = np.einsum("mfk,mfk->mf", tvec, pvec) * inv
    qvec = _cross(tvec, e1[None])
    v = np.einsum("mk,mfk->mf", d, qvec) * inv
    s = np.einsum("fk,mfk->mf", e2, qvec) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (s > 0) & (s < 1)
    return hit.any(axis=1)


def rim_pixels(
    camera: Camera, points_world_mm, normals_world, radius_mm: float, n_points: int = RIM_POINTS
) -> np.ndarray:
    """The projected rims, (N, K, 2) pixels (distortion included)."""
    rim = boundary_points_world(points_world_mm, normals_world, radius_mm, n_points)
    pixels, depth = camera.project(rim.reshape(-1, 3))
    pixels[depth <= 0] = np.nan
    return pixels.reshape(rim.shape[0], n_points, 2)


def dot_visibility(camera: Camera, rig, *, dot_radius_mm: float = 5.0) -> Visibility:
    """Which of the rig's dots the camera sees, and why the others are not drawn.

    A dot is drawn when its whole disk is in front of the camera, its plate
    faces the camera (n . (O - X) > 0, O the optical center), no plate of the
    rig mesh crosses the rays from its center and from eight rim points to
    O, and some of its rim falls inside the image.

    Parameters
    ----------
    camera : Camera
    rig : object
        With ``points_world_mm`` (N, 3), ``normals_world`` (N, 3) and ``mesh``
        (``vertices``, ``faces``): a :class:`scenes.loader.Rig`.
    dot_radius_mm : float
    """
    X, n, vertices, faces = _rig_parts(rig)
    center = camera.center_world_mm
    N = len(X)
    rim = boundary_points_world(X, n, dot_radius_mm, _OCCLUSION_RIM)
    samples = np.concatenate([X[:, None, :], rim], axis=1)  # (N, 9, 3)
    depth = camera.to_camera(samples.reshape(-1, 3))[:, 2].reshape(N, -1)
    behind = np.any(depth <= 0, axis=1)
    away = np.sum(n * (center - X), axis=1) <= 0
    unit_n = n / np.linalg.norm(n, axis=1)[:, None]
    lift = np.sign(np.sum(unit_n * (center - X), axis=1))[:, None] * unit_n * _LIFT_MM
    check = ~behind & ~away
    hidden = np.zeros(N, dtype=bool)
    if check.any():
        origins = (samples[check] + lift[check][:, None, :]).reshape(-1, 3)
        # The rig is made of closed bodies: a ray that crosses one enters through a face facing O.
        tri = vertices[faces]
        tri_n = _cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        front = np.sum(tri_n * (center - tri[:, 0]), axis=1) > 0
        hits = _segments_hit_triangles(origins, center, tri[front])
        hidden[check] = hits.reshape(-1, samples.shape[1]).any(axis=1)
    outside = np.zeros(N, dtype=bool)
    rest = ~behind & ~away & ~hidden
    if rest.any():
        try:
            p, _ = camera.project(samples[rest].reshape(-1, 3))
        except CalibError:  # beyond the distortion's reach: surely not in the image
            p = np.full((int(rest.sum()) * samples.shape[1], 2), np.nan)
        p = p.reshape(-1, samples.shape[1], 2)
        # Outside when all samples fall beyond one same edge of the image (a bounding-box test).
        lo, hi = np.nanmin(p, axis=1), np.nanmax(p, axis=1)
        outside[rest] = (
            (hi[:, 0] < -0.5)
            | (lo[:, 0] > camera.width_px - 0.5)
            | (hi[:, 1] < -0.5)
            | (lo[:, 1] > camera.height_px - 0.5)
            | ~np.all(np.isfinite(p), axis=(1, 2))
        )
    reasons = []
    for flags in zip(behind, away, hidden, outside):
        reasons.append(next((r for r, f in zip(HIDDEN_REASONS, flags) if f), None))
    return Visibility(drawn=~(behind | away | hidden | outside), reasons=tuple(reasons))


def _fixed_point(pixels: np.ndarray) -> np.ndarray:
    """Pixel coordinates -> cv2.fillPoly vertices with ``_SHIFT`` fractional bits (pixel centers
    are integers)."""
    return np.rint(np.clip(pixels, -1e5, 1e5) * (1 << _SHIFT)).astype(np.int32)


def _plate_shading(camera: Camera, vertices, faces, shading: bool, albedo: float) -> np.ndarray:
    """The plates and the background, float (H, W): reflectance times irradiance."""
    H, W = camera.height_px, camera.width_px
    image = np.full((H, W), BACKGROUND, dtype=np.float32)
    tri = vertices[faces]  # (F, 3, 3)
    normals = _cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normals, axis=1)
    # a degenerate (flattened) triangle faces nowhere
    normals /= np.where(length > 0, length, 1.0)[:, None]
    centroids = tri.mean(axis=1)
    center = camera.center_world_mm
    facing = np.sum(normals * (center - centroids), axis=1) > 0
    depth = camera.to_camera(centroids)[:, 2]
    # Painter's order: far triangles first; every vertex of a drawn triangle must be in front.
    order = [
        f for f in np.argsort(-depth) if facing[f] and np.all(camera.to_camera(tri[f])[:, 2] > 0)
    ]
    if not order:
        return image
    s = np.arange(EDGE_SEGMENTS) / EDGE_SEGMENTS
    # (F', 3 * segments, 3)
    edges = np.concatenate(
        [
            tri[order][:, k, None, :]
            + s[None, :, None] * (tri[order][:, (k + 1) % 3, None, :] - tri[order][:, k, None, :])
            for k in range(3)
        ],
        axis=1,
    )
    try:
        outline, _ = camera.project(edges.reshape(-1, 3))
    except CalibError:  # a plate edge beyond the distortion's reach: draw it undistorted
        outline, _ = camera.project_ideal(edges.reshape(-1, 3))
    outline = outline.reshape(len(order), -1, 2)
    n_cam = normals[order] @ camera.R_cam_world.T
    irradiance = (
        AMBIENT + (1 - AMBIENT) * np.clip(n_cam @ LIGHT_CAM, 0, None)
        if shading
        else np.ones(len(order))
    )
    for poly, level in zip(outline, irradiance):
        if np.all(np.isfinite(poly)):
            cv2.fillPoly(
                image,
                [_fixed_point(poly)],
                float(albedo * level),
                lineType=cv2.LINE_8,
                shift=_SHIFT,
            )
    return image


def _dot_coverage(shape: tuple[int, int], rims_px: np.ndarray) -> np.ndarray:
    """Exact fraction of each pixel the rim polygons cover, float32 (H, W).

    The signed-area accumulation of scan converters for fonts: every polygon
    edge is cut where it crosses a pixel boundary, so that each piece lies in
    one pixel (column ix, row iy); a piece rising by dy covers, in its row,
    the part dy (ix + 1 - x_mid) of its own pixel to its right and all of
    every pixel further right. Accumulating dy (ix + 1 - x_mid) at ix and
    dy (x_mid - ix) at ix + 1, then summing along each row, gives every
    pixel's covered area exactly (up to rounding); its absolute value does
    not depend on the rims' orientation. Pixel i spans [i - 1/2, i + 1/2].
    """
    H, W = shape
    out = np.zeros((H, W), np.float32)
    rims_px = np.asarray(rims_px, dtype=float)
    if rims_px.size == 0:
        return out
    # (N, K, 2): pixel i now spans [i, i + 1)
    P = rims_px[np.all(np.isfinite(rims_px), axis=(1, 2))] + 0.5
    if not len(P):
        return out
    # Accumulate over the box the rims span only (a pixel left of it is covered by nothing).
    x_lo, y_lo = np.clip(np.floor(P.reshape(-1, 2).min(axis=0)), 0, [W, H]).astype(int)
    x_hi, y_hi = np.clip(np.ceil(P.reshape(-1, 2).max(axis=0)), 0, [W, H]).astype(int)
    if x_hi <= x_lo or y_hi <= y_lo:
        return out
    P = P - [x_lo, y_lo]
    H, W = y_hi - y_lo, x_hi - x_lo
    x0, y0 = P[..., 0].ravel(), P[..., 1].ravel()
    x1, y1 = np.roll(P[..., 0], -1, axis=1).ravel(), np.roll(P[..., 1], -1, axis=1).ravel()
    dx, dy = x1 - x0, y1 - y0
    # An edge crosses at most ceil(|dx|) vertical boundaries, floor(min x) + 1 .. floor(max x).
    k = np.arange(1, max(int(np.ceil(max(np.abs(dx).max(), np.abs(dy).max()))), 1) + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = (np.floor(np.minimum(x0, x1))[:, None] + k - x0[:, None]) / dx[:, None]
        ty = (np.floor(np.minimum(y0, y1))[:, None] + k - y0[:, None]) / dy[:, None]
    t = np.concatenate([np.zeros((len(x0), 1)), tx, ty, np.ones((len(x0), 1))], axis=1)
    t[~((t > 0) & (t < 1))] = 1.0  # no crossing: an empty piece at the end
    t[:, 0] = 0.0
    t.sort(axis=1)
    t_mid = 0.5 * (t[:, 1:] + t[:, :-1])
    piece_dy = (t[:, 1:] - t[:, :-1]) * dy[:, None]
    xm = x0[:, None] + t_mid * dx[:, None]
    ym = y0[:, None] + t_mid * dy[:, None]
    keep = (piece_dy != 0) & (ym >= 0) & (ym < H) & (xm < W)
    xm, piece_dy = xm[keep], piece_dy[keep]
    ix, iy = np.floor(xm).astype(np.int64), ym[keep].astype(np.int64)
    left = ix < 0  # wholly left of the image: it covers its whole row inside
    own = np.where(left, piece_dy, piece_dy * (ix + 1 - xm))
    cell = iy * (W + 1) + np.maximum(ix, 0)
    acc = (
        np.bincount(
            np.concatenate([cell, cell + 1]),
            np.concatenate([own, piece_dy - own]),
            minlength=H * (W + 1),
        )
        .astype(np.float32)
        .reshape(H, W + 1)
    )
    # float32 sums: a row's cancelling terms leave ~1e-6 (of a pixel's area), cleared below.
    coverage = np.abs(np.cumsum(acc, axis=1)[:, :W])
    coverage[coverage < 1e-5] = 0.0
    out[y_lo:y_hi, x_lo:x_hi] = np.minimum(coverage, 1.0, out=coverage)
    return out


def render_photo(
    camera: Camera,
    rig,
    *,
    dot_radius_mm: float = 5.0,
    blur_px: float = 0.0,
    noise: float = 0.0,
    gradient: float = 0.0,
    shading: bool = True,
    polarity: str = "dark",
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Render the rig's dots and plates as the camera sees them.

    Parameters
    ----------
    camera : Camera
        Its size is the image's; its distortion bends every rim and edge.
    rig : object
        ``points_world_mm``, ``normals_world``, ``mesh``: a :class:`scenes.loader.Rig`.
    dot_radius_mm : float
        The dots' radius (5 mm on the Oulu rig).
    blur_px : float
        Sigma of the Gaussian defocus blur, pixels (0: sharp).
    noise : float
        Standard deviation of the sensor noise, grey levels of 255.
    gradient : float
        Relative change of the illumination from the top-left corner to the
        bottom-right one (0.3: the far corner gets 30 % more light).
    shading : bool
        Lambertian plates under a directional light; False: every plate alike.
    polarity : {"dark", "bright"}
        Dark dots on bright plates, or the reverse.
    rng : numpy.random.Generator, optional
        For the noise (a fresh unseeded one by default).

    Returns
    -------
    (H, W) uint8 ndarray
    """
    if polarity not in ALBEDO:
        raise CalibError(
            f"polarity must be one of {', '.join(ALBEDO)}, got {polarity!r}", parameter="polarity"
        )
    if not dot_radius_mm > 0:
        raise CalibError(
            f"the dot radius must be positive, got {dot_radius_mm}", parameter="dot_radius_mm"
        )
    if blur_px < 0 or noise < 0:
        raise CalibError(
            "blur and noise must not be negative", parameter="blur_px" if blur_px < 0 else "noise"
        )
    X, n, vertices, faces = _rig_parts(rig)
    albedo = ALBEDO[polarity]
    image = _plate_shading(camera, vertices, faces, shading, albedo["plate"])
    drawn = dot_visibility(camera, rig, dot_radius_mm=dot_radius_mm).drawn
    if drawn.any():
        coverage = _dot_coverage(image.shape, rim_pixels(camera, X[drawn], n[drawn], dot_radius_mm))
        # A dot changes the reflectance under it; the irradiance is its plate's.
        coverage *= albedo["dot"] / albedo["plate"] - 1.0
        coverage += 1.0
        image *= coverage
    if gradient:
        H, W = image.shape
        # 1 + gradient ((u / (W - 1) + v / (H - 1)) / 2 - 1/2), as an outer sum in float32.
        along_u = np.linspace(-gradient / 4, gradient / 4, W, dtype=np.float32)
        along_v = np.linspace(1 - gradient / 4, 1 + gradient / 4, H, dtype=np.float32)
        image *= np.add.outer(along_v, along_u)
    if blur_px > 0:
        image = cv2.GaussianBlur(
            image, (0, 0), sigmaX=float(blur_px), borderType=cv2.BORDER_REPLICATE
        )
    image *= 255.0
    if noise > 0:
        # cv2.randn is ~5 x faster than numpy's normal here; its (thread-local) generator is seeded
        # from rng.
        rng = np.random.default_rng() if rng is None else rng
        cv2.setRNGSeed(int(rng.integers(2**31 - 1)))
        grain = np.empty_like(image)
        cv2.randn(grain, 0.0, float(noise))
        image += grain
    # Round to nearest and saturate to 0..255 in one pass (as np.clip(np.rint(.)) then uint8, 3 x
    # faster).
    return cv2.add(image, 0.0, dtype=cv2.CV_8U)
