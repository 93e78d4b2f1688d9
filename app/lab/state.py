"""LabState: every control of one browser's lab, as one frozen value.

The defaults come from the scene (its ``view`` and ``intrinsics``, see
:mod:`scenes.loader`). Units and frames are in the names, as in
:mod:`calib.conventions`: the UI shows theta in degrees (``theta_deg``); the
library takes radians.

>>> s = LabState.from_scene("two-faces")
>>> s.alpha, s.method, s.replace(alpha=1000.0).alpha
(970.0, 'homogeneous', 1000.0)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from calib.conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX, WORLD_AXES, ImageAxes
from calib.parameters import MAX_KAPPA_TERMS, PARAMETERS, kappa_names
from scenes import DEFAULT_SCENE, load_scene

__all__ = ["LabState", "Range", "RANGES", "IMAGE_SIZES"]


@dataclass(frozen=True)
class Range:
    """A slider's bounds and step (one place for the controls, the random camera and clipping)."""

    min: float
    max: float
    step: float

    def clip(self, value: float) -> float:
        return float(min(max(value, self.min), self.max))


def _camera(name: str, step: float) -> Range:
    """A camera parameter's slider: the limits of :mod:`calib.parameters` (shown units), the lab's
    step."""
    p = PARAMETERS[name]
    return Range(p.low, p.high, step)


# The camera's sliders span calib.parameters' limits (theta's in degrees, as the state holds it);
# the lab-only controls (pose, noise, display) are bounded here.
RANGES: dict[str, Range] = {
    "alpha": _camera("alpha", 1.0),
    "beta": _camera("beta", 1.0),
    "theta_deg": _camera("theta", 0.1),
    "u0": _camera("u0", 0.5),
    "v0": _camera("v0", 0.5),
    "azimuth_deg": Range(-180.0, 180.0, 0.5),
    "elevation_deg": Range(-85.0, 85.0, 0.5),
    # below ~250 mm the camera is inside the rig: points behind it
    "distance_mm": Range(40.0, 4000.0, 5.0),
    "roll_deg": Range(-180.0, 180.0, 0.5),
    **{name: _camera(name, 0.005) for name in kappa_names(MAX_KAPPA_TERMS)},
    "sigma_px": Range(0.0, 5.0, 0.05),
    "outlier_fraction": Range(0.0, 0.5, 0.01),
    "residual_gain": Range(1.0, 200.0, 1.0),
    "rig_depth": Range(0.0, 1.0, 0.01),
    "radial_center_u": _camera("u0", 0.5),
    "radial_center_v": _camera("v0", 0.5),
}

# The choices of the lab's dropdowns that are not names of scenes, methods or image axes.
RADIAL_CENTERS = ("image", "linear", "given")  # as the command line's --center-from / --center
MIRRORS = ("none", *WORLD_AXES)  # a points file's world axis to negate (a left-handed rig)
# The method sees the exact projections, or the dots found in a photo; the words the page shows for
# each.
POINT_SOURCE_LABELS = {"exact": "projections + noise", "photo": "the photograph's dots"}
POINT_SOURCES = tuple(POINT_SOURCE_LABELS)
# Which visible points "points used" keeps: a fixed even draw over the whole rig (every face),
# or the first in the rig's order (one face first: the degenerate-rigs lesson's plane plus a dot).
POINTS_ORDERS = ("spread", "first")
# refine's loss in the page, as the command line's --loss (calib.methods.refine.LOSSES).
LOSSES = ("linear", "huber", "soft_l1", "cauchy")
# The residual vectors' scale in the image view: the automatic gain (the median residual about
# 25 px long, whatever the noise) times the magnification, or the magnification alone, fixed,
# so that 0.1 px and 3 px of noise look as different as they are.
RESIDUAL_SCALES = ("auto", "fixed")

# Image sizes offered (W, H); 768 x 576 is the lecture's (Figure 1.17).
IMAGE_SIZES: tuple[tuple[int, int], ...] = ((768, 576), (640, 480), (1024, 768), (1280, 960),
                                            (1920, 1080))


def data_size_fields(data) -> dict:
    """The image size a points file comes with (its comment, else the lecture's 768 x 576 where
    every point fits, else its points' extent: :func:`calib.pointsfile.image_size_for`), as the
    state's fields; {} without a file. The page then shows the whole rig, at the file's size."""
    if data is None:
        return {}
    from calib.pointsfile import image_size_for

    (width, height), _ = image_size_for(data.pixels_px, data.image_size_px)
    return {"width_px": int(width), "height_px": int(height)}


@dataclass(frozen=True)
class LabState:
    """Every control of one lab.

    Attributes
    ----------
    scene : str
        The rig (``scenes.list_scenes()``).
    alpha, beta, theta_deg, u0, v0 : float
        The true camera's intrinsics (eq. 4), pixels and degrees.
    width_px, height_px : int
        Image size.
    azimuth_deg, elevation_deg, distance_mm, roll_deg : float
        The true camera's pose as an orbit about the scene's target
        (:func:`calib.rotation.pose_from_orbit`).
    kappa1, kappa2, kappa3 : float
        Radial distortion of the true camera (eq. 17); 0 for a pinhole camera.
    sigma_px : float
        Gaussian noise per pixel coordinate.
    seed : int
        Seeds the noise and the outliers.
    outlier_fraction : float
        Fraction of the visible points given a gross error.
    max_points : int
        Use only ``max_points`` of the visible points (``points_order``); 0 uses them all.
    points_order : str
        ``"spread"``: a fixed draw spread over the whole rig, every face; ``"first"``: the
        first in the rig's order (:data:`POINTS_ORDERS`).
    loss : str
        refine's loss (:data:`LOSSES`): ``"linear"`` least squares, or a robust one.
    use_file : bool
        Calibrate from the loaded points file instead of the synthetic scene.
    method : str
        A name in ``calib.methods.METHODS``.
    normalize : bool
        Hartley normalization (only for a method that takes ``normalize``).
    distortion_terms : int
        q, the number of kappa terms a method estimates (only where taken).
    image_axes : str
        ``"v-down"`` (default) or ``"v-up"`` (the lecture's Figure 1.17 frame).
    residual_gain : float
        How much the image view magnifies residual vectors.
    residual_scale : str
        ``"auto"``: ``residual_gain`` times the automatic gain; ``"fixed"``: it alone
        (:data:`RESIDUAL_SCALES`).
    show_rays : bool
        Draw the rays from the true camera to the points in the 3D view.
    rig_depth : float
        The rig's depth as built (1) down to a plane (0): :meth:`scenes.Rig.with_depth`.
    radial_center : str
        The radial method's distortion center: ``"image"`` (W/2, H/2), ``"linear"``
        (the homogeneous estimate's u0, v0) or ``"given"`` (``radial_center_u, _v``; by
        default a scene's own principal point).
    radial_center_u, radial_center_v : float
        The given center, pixels.
    mirror_world : str
        A points file's world axis to negate (``"none"``, ``"X"``, ``"Y"``, ``"Z"``).
    points_source : str
        ``"exact"``: the projections (with noise); ``"photo"``: the centroids of the
        dots found in a rendered photograph (:mod:`calib.photo`).
    """

    scene: str = DEFAULT_SCENE
    alpha: float = 970.0
    beta: float = 963.0
    theta_deg: float = 90.0
    u0: float = 372.0
    v0: float = 277.0
    width_px: int = DEFAULT_WIDTH_PX
    height_px: int = DEFAULT_HEIGHT_PX
    azimuth_deg: float = 45.0
    elevation_deg: float = 15.0
    distance_mm: float = 520.0
    roll_deg: float = 0.0
    kappa1: float = 0.0
    kappa2: float = 0.0
    kappa3: float = 0.0
    sigma_px: float = 0.5
    seed: int = 0
    outlier_fraction: float = 0.0
    max_points: int = 0
    points_order: str = "spread"
    loss: str = "linear"
    use_file: bool = False
    method: str = "homogeneous"
    normalize: bool = False
    distortion_terms: int = 2
    image_axes: str = ImageAxes.V_DOWN.value
    residual_gain: float = 20.0
    residual_scale: str = "auto"
    show_rays: bool = False
    rig_depth: float = 1.0
    radial_center: str = "given"  # at the scene's principal point (with_scene): radial works
    radial_center_u: float = DEFAULT_WIDTH_PX / 2
    radial_center_v: float = DEFAULT_HEIGHT_PX / 2
    mirror_world: str = "none"
    points_source: str = "exact"

    @classmethod
    def from_scene(cls, name: str = DEFAULT_SCENE, **changes) -> "LabState":
        """The defaults of scene ``name`` (its view and intrinsics), then ``changes``."""
        return cls().with_scene(name).replace(**changes)

    def with_scene(self, name: str) -> "LabState":
        """Switch to scene ``name`` with its own camera; noise, method and display stay."""
        rig = load_scene(name)
        view, intr = rig.view, rig.intrinsics
        return self.replace(
            scene=name,
            alpha=float(intr["alpha"]), beta=float(intr["beta"]),
            theta_deg=float(intr["theta_deg"]),
            u0=float(intr["u0"]), v0=float(intr["v0"]),
            width_px=int(intr["width_px"]), height_px=int(intr["height_px"]),
            azimuth_deg=float(view["azimuth_deg"]), elevation_deg=float(view["elevation_deg"]),
            distance_mm=float(view["distance_mm"]), roll_deg=float(view.get("roll_deg", 0.0)),
            kappa1=0.0, kappa2=0.0, kappa3=0.0, max_points=0, rig_depth=1.0,
            # The given center at the scene's principal point, where radial's eq. (17) holds
            # (the image center, 16 px off on the default scene, is the wrong-center lesson).
            radial_center_u=float(intr["u0"]), radial_center_v=float(intr["v0"]),
        )

    def replace(self, **changes) -> "LabState":
        """A copy with some fields changed (unknown names are a bug: TypeError).

        ``dataclasses.replace`` without its call of ``__init__`` with all 32
        fields (8.5 us; 1.5 here): the server replaces one field for every
        value a browser sends, 600 a second in a class of thirty dragging.
        """
        if not changes:
            return self
        unknown = changes.keys() - _FIELD_NAMES
        if unknown:
            raise TypeError(f"LabState has no field {', '.join(sorted(unknown))}")
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new

    @property
    def kappa(self) -> tuple[float, ...]:
        """(kappa_1, .., kappa_q) without trailing zeros; () for a pinhole camera."""
        k = [self.kappa1, self.kappa2, self.kappa3]
        while k and k[-1] == 0.0:
            k.pop()
        return tuple(float(x) for x in k)


_FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(LabState))
