"""Find the dots of a photograph and their sub-pixel centroids, saying why each other blob was
refused.

The steps, each plain OpenCV or numpy:

1. **Threshold** against the local mean (``cv2.adaptiveThreshold``, a window
   larger than a dot): a pixel is a dot pixel when it is darker (for dark
   dots) than the mean around it by ``offset`` grey levels. A local
   threshold follows the plates' shading and the illumination gradient, where
   one global (Otsu) threshold would not.
2. **Blobs**: 8-connected components of the mask (``cv2.connectedComponentsWithStats``).
3. **Levels**: each blob's zone is its mask grown by ``margin_px`` (the
   pixels its rim only partly covers); its background b is the mean of a ring
   just outside, away from every other blob; its contrast is the mean depth
   of its interior below b.
4. **Centroid**: the intensity-weighted centroid over the zone with weights
   w = max(b - I, 0) (for dark dots). A sensor integrates light over each
   pixel, so w is the contrast times the fraction of the pixel the dot
   covers, and the weighted centroid is the centroid of the dot's image area,
   which :mod:`calib.photo.circles` models. A Gaussian blur moves no first
   moment, so defocus does not bias it either.
5. **Refusal**, with the reason kept per blob: too small or too large (area in
   pixels), cut by the image border, too faint (contrast), or not an
   ellipse: the coverage c = clip(w / contrast, 0, 1) is compared with that of
   the ellipse of the blob's own second moments (semi-axes 2 sqrt(eigenvalues)
   of the covariance), residual = (sum |c - e| + the ellipse's area the zone
   misses) / area. A disk seen in perspective is (to second order) an
   ellipse; a square leaves ~0.2, a bar or a cross more.

Examples
--------
>>> from scenes import load_scene
>>> from calib.photo.render import render_photo
>>> from calib.photo.detect import detect_dots
>>> rig = load_scene("two-faces")
>>> centroids, info = detect_dots(render_photo(rig.default_camera(), rig))
>>> centroids.shape
(512, 2)
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import CalibError

__all__ = ["detect_dots", "DetectionInfo", "Rejected", "REJECTION_REASONS"]

# Threshold window: wider than a dot (else a large dot leaves a ring), narrow near plate edges.
BLOCK_PX = 51
OFFSET = 12.0  # grey levels below the local mean that make a dot pixel
MIN_AREA_PX = 10.0
MAX_AREA_FRACTION = 0.02  # of the image: a dot is never this large
MAX_SHAPE_RESIDUAL = 0.12
MIN_CONTRAST = 25.0  # grey levels
MARGIN_PX = 2  # the zone of partly covered pixels around a blob's mask
RING_PX = 3  # width of the background ring beyond the zone

REJECTION_REASONS = (
    "too small",
    "too large",
    "cut by the image border",
    "too faint",
    "not an ellipse",
)


@dataclass(frozen=True)
class Rejected:
    """A blob that is not taken for a dot."""

    centroid_px: tuple[float, float]
    area_px: float
    reason: str  # starts with one of REJECTION_REASONS, then the figures


@dataclass(frozen=True)
class DetectionInfo:
    """What :func:`detect_dots` measured, per accepted dot (same order as its centroids) and per
    refusal.

    Attributes
    ----------
    area_px : (k,) ndarray
        Sum of the coverage c: the dot's image area.
    contrast : (k,) ndarray
        Grey levels between the dot's interior and its background.
    background : (k,) ndarray
        The background level around each dot (grey levels of the image).
    axes_px : (k, 2) ndarray
        Semi-axes of the moment ellipse, major first.
    angle_rad : (k,) ndarray
        Direction of the major axis (from u towards v).
    shape_residual : (k,) ndarray
    rejected : tuple of Rejected
    settings : dict
        The thresholds used.
    """

    area_px: np.ndarray
    contrast: np.ndarray
    background: np.ndarray
    axes_px: np.ndarray
    angle_rad: np.ndarray
    shape_residual: np.ndarray
    rejected: tuple
    settings: dict


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def _per_label(labels: np.ndarray, values, n: int) -> np.ndarray:
    return np.bincount(labels, values, minlength=n)[:n]


def _ring_planes(
    idx: np.ndarray, lab: np.ndarray, s: np.ndarray, width: int, centers: np.ndarray, n: int
) -> np.ndarray:
    """Per blob, the plane b0 + b1 (u - u_c) + b2 (v - v_c) fitted to its ring by least squares,
    (n, 3).

    ``idx``, ``lab``, ``s``: the ring pixels' flat indices, labels and signal.
    A plane, not a mean: under an illumination gradient a flat background
    would tilt every weight and move the centroid (~0.01 px at 30 % over the image).
    """
    v, u = np.divmod(idx, width)
    du = u - np.take(np.ascontiguousarray(centers[:, 0]), lab)
    dv = v - np.take(np.ascontiguousarray(centers[:, 1]), lab)
    basis = (None, du, dv)
    A = np.empty((n, 3, 3))
    rhs = np.empty((n, 3))
    for i in range(3):
        rhs[:, i] = _per_label(lab, s if i == 0 else basis[i] * s, n)
        for j in range(i, 3):
            weight = None if i == j == 0 else basis[j] if i == 0 else basis[i] * basis[j]
            A[:, i, j] = A[:, j, i] = _per_label(lab, weight, n)
    # A ring too thin for a plane (a blob at the border, in a crowd) keeps its mean: tiny slopes.
    A += np.eye(3) * 1e-6 * np.maximum(A[:, :1, :1], 1.0)
    ok = A[:, 0, 0] > 1.0
    plane = np.zeros((n, 3))
    plane[ok] = np.linalg.solve(A[ok], rhs[ok][..., None])[..., 0]
    return plane


def _blur_variance(suu, svv, suv, area) -> np.ndarray:
    """The isotropic blur variance b with det(S - b I) = (area / 4 pi)^2, S the coverage moments.

    A uniform ellipse of area A has det S = (A / 4 pi)^2; a Gaussian blur of
    variance b adds b I to S and keeps A (and the pixel box adds 1/12,
    which the coverage already holds), so b is the smaller root of
    b^2 - tr(S) b + det S - (A / 4 pi)^2 = 0, clipped to [0, min eigenvalue).
    """
    tr, det = suu + svv, suu * svv - suv**2
    disc = np.maximum(tr**2 - 4.0 * (det - (area / (4.0 * np.pi)) ** 2), 0.0)
    b = 0.5 * (tr - np.sqrt(disc))
    smallest = 0.5 * (tr - np.sqrt(np.maximum((suu - svv) ** 2 + 4 * suv**2, 0.0)))
    return np.clip(b, 0.0, 0.9 * np.maximum(smallest, 0.0))


def detect_dots(
    image: np.ndarray,
    *,
    polarity: str = "dark",
    block_px: int = BLOCK_PX,
    offset: float = OFFSET,
    min_area_px: float = MIN_AREA_PX,
    max_area_px: float | None = None,
    max_shape_residual: float = MAX_SHAPE_RESIDUAL,
    min_contrast: float = MIN_CONTRAST,
    margin_px: int = MARGIN_PX,
) -> tuple[np.ndarray, DetectionInfo]:
    """Detect round dots and their area centroids.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        A grey photograph (:func:`calib.photo.render.render_photo`'s or a real one).
    polarity : {"dark", "bright"}
        Dark dots on a bright plate, or the reverse.
    block_px : int
        Odd window of the adaptive threshold, pixels. It must be wider than
        a dot (a larger dot leaves only its rim above the threshold: pass
        about twice the largest dot's diameter when a camera predicts it);
        a wide window, though, reaches past plate edges and shrinks the
        masks of the dots next to them (0.12 px errors at 101 px and a blur
        of 1 px, 0.04 px at 41 px).
    offset : float
        Grey levels beyond the local mean that make a dot pixel.
    min_area_px, max_area_px : float
        Accepted dot areas (default maximum: 2 % of the image).
    max_shape_residual : float
        Largest misfit to the moment ellipse, relative to the area.
    min_contrast : float
        Smallest depth of a dot below its background, grey levels.
    margin_px : int
        Growth of each blob's mask over its partly covered rim pixels.

    Returns
    -------
    centroids_px : (k, 2) ndarray
        (u, v) of the accepted dots, in the order of their blobs (top to bottom).
    info : DetectionInfo
    """
    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0:
        raise CalibError(
            f"a grey image (H x W) is needed, got shape {img.shape}", parameter="image"
        )
    if polarity not in ("dark", "bright"):
        raise CalibError(f"polarity must be dark or bright, got {polarity!r}", parameter="polarity")
    if block_px < 3 or block_px % 2 == 0:
        raise CalibError(
            f"block_px must be odd and at least 3, got {block_px}", parameter="block_px"
        )
    H, W = img.shape
    max_area_px = MAX_AREA_FRACTION * H * W if max_area_px is None else float(max_area_px)
    # The signal s: how much a pixel is "dot", grey levels (dots bright in s).
    img8 = img if img.dtype == np.uint8 else np.clip(np.rint(img), 0, 255).astype(np.uint8)
    s8 = cv2.bitwise_not(img8) if polarity == "dark" else img8
    mask = cv2.adaptiveThreshold(
        s8, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, block_px, -float(offset)
    )
    n, labels, stats, centers = cv2.connectedComponentsWithStats(
        mask, connectivity=8, ltype=cv2.CV_32S
    )
    settings = {
        "polarity": polarity,
        "block_px": block_px,
        "offset": offset,
        "min_area_px": min_area_px,
        "max_area_px": max_area_px,
        "max_shape_residual": max_shape_residual,
        "min_contrast": min_contrast,
        "margin_px": margin_px,
    }
    # Size and border first, from the components' statistics alone (the background, specks of
    # noise).
    area_mask = stats[:, cv2.CC_STAT_AREA].astype(float)
    x, y, bw, bh = (stats[:, i] for i in range(4))
    border = (x <= 0) | (y <= 0) | (x + bw >= W) | (y + bh >= H)
    rejected = {}
    for k in (
        np.flatnonzero(area_mask < min_area_px)[1:]
        if area_mask[0] < min_area_px
        else np.flatnonzero(area_mask < min_area_px)
    ):
        rejected[k] = f"too small: area {area_mask[k]:.0f} px < {min_area_px:g}"
    for k in np.flatnonzero(area_mask > max_area_px):
        rejected.setdefault(k, f"too large: area {area_mask[k]:.0f} px > {max_area_px:g}")
    for k in np.flatnonzero(border):
        rejected.setdefault(k, "cut by the image border")
    rejected.pop(0, None)  # label 0 is what is not above the threshold
    candidates = np.array([k for k in range(1, n) if k not in rejected], dtype=int)
    m = len(candidates) + 1  # candidate labels 1 .. m - 1; 0 is none
    label_type = np.uint16 if m < 2**16 else np.float32  # types cv2.dilate takes
    lut = np.zeros(n, dtype=label_type)
    lut[candidates] = np.arange(1, m)
    cand = np.take(lut, labels)  # twice as fast as lut[labels] on a whole image
    ctr = np.vstack([[0.0, 0.0], centers[candidates]])
    mc = _measure(s8, cand, mask, ctr, m, margin_px) if m > 1 else None

    accepted = []
    for i, k in enumerate(candidates, start=1):
        if mc["contrast"][i] < min_contrast:
            rejected[k] = (
                f"too faint: contrast {mc['contrast'][i]:.1f} < {min_contrast:g} grey levels"
            )
        elif mc["residual"][i] > max_shape_residual:
            rejected[k] = (
                f"not an ellipse: shape residual {mc['residual'][i]:.3f} > {max_shape_residual:g}"
            )
        else:
            accepted.append(i)
    a = np.array(accepted, dtype=int)
    where = {k: i for i, k in enumerate(candidates, start=1)}
    rejections = []
    for k in sorted(rejected):
        i = where.get(k)
        centroid = mc["centroid"][i] if i is not None else centers[k]
        area = float(mc["area"][i]) if i is not None else float(area_mask[k])
        rejections.append(Rejected((float(centroid[0]), float(centroid[1])), area, rejected[k]))
    if not len(a):
        empty = np.zeros((0, 2))
        return empty, DetectionInfo(
            np.zeros(0),
            np.zeros(0),
            np.zeros(0),
            empty,
            np.zeros(0),
            np.zeros(0),
            tuple(rejections),
            settings,
        )
    plane = mc["plane"][a, 0]
    info = DetectionInfo(
        area_px=mc["area"][a],
        contrast=mc["contrast"][a],
        background=255.0 - plane if polarity == "dark" else plane,
        axes_px=mc["axes"][a],
        angle_rad=mc["angle"][a],
        shape_residual=mc["residual"][a],
        rejected=tuple(rejections),
        settings=settings,
    )
    return mc["centroid"][a], info


def _measure(
    s: np.ndarray, labels: np.ndarray, mask: np.ndarray, centers: np.ndarray, n: int, margin_px: int
) -> dict:
    """Levels, centroids and shape of labelled blobs 1 .. n - 1 (steps 3-5 of the module docstring).

    Speed: the per-pixel arithmetic is float32 (the sums, by ``np.bincount``, are
    float64; coordinates are taken about each blob's center, so they stay below
    ~30 px and float32 keeps ~1e-6 px), and which pixels count for a blob's
    level is a 0/1 weight rather than a boolean selection of the pixels.
    """
    H, W = s.shape
    f4 = np.float32
    # Zones (mask + margin) and background rings; a pixel two grown blobs both reach takes the
    # larger label.
    zone = cv2.dilate(labels, _disk(margin_px))
    ring = cv2.dilate(labels, _disk(margin_px + RING_PX))
    zone_l, ring_l = zone.ravel(), ring.ravel()
    idx = np.flatnonzero(zone_l)
    lab = zone_l[idx].astype(np.intp)
    ring[zone != 0] = 0
    ring_idx = np.flatnonzero(ring_l)
    flat_s = s.ravel()
    plane = _ring_planes(
        ring_idx, ring_l[ring_idx].astype(np.intp), flat_s[ring_idx].astype(float), W, centers, n
    )

    # A blob's level: the mean of its interior (its mask less a pixel), or of its mask if too thin
    # for one.
    s_zone = flat_s[idx].astype(f4)
    # 255 where the pixel is in the blob's own component
    own = cv2.compare(labels, zone, cv2.CMP_EQ)
    in_mask = cv2.bitwise_and(own, own, mask=mask).ravel()[idx].astype(f4) * f4(1 / 255)
    in_interior = cv2.bitwise_and(own, own, mask=cv2.erode(mask, _disk(1))).ravel()[idx].astype(
        f4
    ) * f4(1 / 255)
    in_count = _per_label(lab, in_interior, n)
    in_sum = _per_label(lab, in_interior * s_zone, n)
    mask_count = _per_label(lab, in_mask, n)
    mask_sum = _per_label(lab, in_mask * s_zone, n)
    level = np.where(
        in_count > 0, in_sum / np.maximum(in_count, 1), mask_sum / np.maximum(mask_count, 1)
    )
    contrast = level - plane[:, 0]

    # Weighted moments over each zone, about the component's center (small numbers).
    v_px, u_px = np.divmod(idx, W)

    def per_pixel(values: np.ndarray) -> np.ndarray:
        """A per-blob value at each zone pixel, float32."""
        return np.take(np.ascontiguousarray(values, dtype=f4), lab)

    du0 = u_px.astype(f4) - per_pixel(centers[:, 0])
    dv0 = v_px.astype(f4) - per_pixel(centers[:, 1])
    w = s_zone - per_pixel(plane[:, 0])
    w -= per_pixel(plane[:, 1]) * du0
    w -= per_pixel(plane[:, 2]) * dv0
    np.maximum(w, 0.0, out=w)
    safe = np.maximum(_per_label(lab, w, n), 1e-12)
    cu = _per_label(lab, w * du0, n) / safe
    cv = _per_label(lab, w * dv0, n) / safe

    # Shape: coverage against that of a blurred ellipse with the same area and second moments.
    c = w * per_pixel(1.0 / np.maximum(contrast, 1e-9))
    np.clip(c, 0.0, 1.0, out=c)
    area = _per_label(lab, c, n)
    area_safe = np.maximum(area, 1e-12)
    du = du0 - per_pixel(cu)
    dv = dv0 - per_pixel(cv)
    cdu, cdv = c * du, c * dv
    suu = _per_label(lab, cdu * du, n) / area_safe
    svv = _per_label(lab, cdv * dv, n) / area_safe
    suv = _per_label(lab, cdu * dv, n) / area_safe
    blur2 = _blur_variance(suu, svv, suv, area)
    euu, evv = suu - blur2, svv - blur2  # the sharp ellipse's moments
    det = np.maximum(euu * evv - suv**2, 1e-12)
    # rho^2 = [du dv] E^-1 [du dv]^T, the ellipse's own radius (2 on its rim).
    rho2 = per_pixel(evv / det) * du * du
    rho2 -= per_pixel(2.0 * suv / det) * du * dv
    rho2 += per_pixel(euu / det) * dv * dv
    # Signed distance (pixels) inside the ellipse rho = 2, along the ray from the center; the
    # edge is a blurred step (the blur plus the pixel's own box, variance 1/12), taken as the
    # linear ramp of the Gaussian's slope at the edge (the error function costs 5 ms here):
    # |d| (2 / rho - 1) = 2 sqrt(|d|^2 / rho^2) - |d|.
    d2 = du * du + dv * dv
    with np.errstate(divide="ignore", invalid="ignore"):
        inside_by = np.sqrt(d2 / rho2) * f4(2.0) - np.sqrt(d2)
    inside_by[~(rho2 > 0)] = np.inf
    e = inside_by * per_pixel(1.0 / np.sqrt(2 * np.pi * (blur2 + 1.0 / 12.0)))
    e += f4(0.5)
    np.clip(e, 0.0, 1.0, out=e)
    missed = np.maximum(4.0 * np.pi * np.sqrt(det) - _per_label(lab, e, n), 0.0)
    e -= c
    residual = (_per_label(lab, np.abs(e, out=e), n) + missed) / area_safe
    half_trace, root = (euu + evv) / 2, np.sqrt(np.maximum(((euu - evv) / 2) ** 2 + suv**2, 0.0))
    axes = 2.0 * np.sqrt(np.maximum(np.stack([half_trace + root, half_trace - root], axis=1), 0.0))
    return {
        "plane": plane,
        "contrast": contrast,
        "centroid": np.column_stack([cu, cv]) + centers,
        "area": area,
        "residual": residual,
        "axes": axes,
        "angle": 0.5 * np.arctan2(2 * suv, euu - evv),
    }
