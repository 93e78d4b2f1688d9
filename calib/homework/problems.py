"""Homework problems: one per seed, from a realistic camera looking at a stored rig.

Kinds
-----
``decompose-m34``
    The lecture's homework (eqs. 13-16, no skew): given m1, m2, m3, m14, m24
    of M scaled to m34 = 1, derive m34, alpha, beta, u0, v0, r1, r2, r3,
    t_x, t_y, t_z.
``decompose-homogeneous``
    Given a unit-norm M and the sign of t_z, derive rho, epsilon, u0, v0,
    theta, alpha, beta, r1, r2, r3 and t by eqs. (5)-(9). M's sign is drawn at
    random, so epsilon is +1 or -1.
``dlt``
    Given n 3D-2D correspondences, compute M (eq. 2, up to scale and sign)
    and the parameters (eqs. 5-9).

A problem file is a JSON object: ``format``, ``version``, ``kind``, ``seed``,
``id``, ``statement``, the given numbers at the top level (for
``decompose-m34``: ``m1``, ``m2``, ``m3`` lists of 3 numbers, ``m14``, ``m24``
numbers) and ``answer_items`` (what to hand in). The given numbers carry 10
significant digits and *are* the problem: the key is derived from them, not
from the camera they came from (which the file does not hold).

The rigs come from the caller: ``new_problem(kind, seed, load_rig)`` draws
one of :data:`RIG_NAMES` by seed and asks ``load_rig(name)`` for its points
and stored view (the command line and the lab pass :func:`scenes.load_scene`),
so this package needs no rig files of its own.

Frames and units: :mod:`calib.conventions` (world mm, camera x right / y
down / z forward, pixels from the top-left corner, theta in radians).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

from ..camera import Camera
from .. import normalization as hartley
from ..errors import CalibError
from ..textfile import read_text_file
from ..methods import homogeneous as homogeneous_method
from ..observations import observe
from ..rotation import pose_from_orbit
from ..validate import MAX_ABS_COORD, check_rig_geometry
from .items import KINDS, items_of

__all__ = [
    "Problem",
    "HomeworkRig",
    "RIG_NAMES",
    "new_problem",
    "camera_of",
    "read_problem",
    "problem_from_dict",
    "FORMAT",
    "VERSION",
]

FORMAT = "calib-lab homework problem"
VERSION = 1

# The rigs a problem may use, by name: every stored scene with depth (the plane rig
# is the planar failure case of eq. 2, not a homework). A seed picks one by its
# index here, so this order is part of what a seed means.
RIG_NAMES = ("two-faces", "corner", "cloud")
_IMAGE_SIZES_PX = ((768, 576), (640, 480), (1024, 768))
_FOCAL_RANGE_PX = (500.0, 2000.0)
# beta / alpha: pixels a little off square, but far enough from 1 that
# swapping alpha and beta is a detectable mistake (>> the 1e-4 tolerance).
_ASPECT_RANGE = (0.92, 1.08)
_MIN_ASPECT_GAP = 0.01
# Principal point within this fraction of the image size from the center.
_PRINCIPAL_OFFSET = 0.05
# Skew for the homogeneous kinds: theta = 90 deg +- [0.05, 1] deg, so that
# theta and pi - theta (the sign of eq. 8's cosine) differ by > 10 x tolerance.
_SKEW_DEG_RANGE = (0.05, 1.0)
# Orbit about the stored view: degrees of azimuth, elevation, roll; mm of target offset.
_AZIMUTH_JITTER_DEG, _ELEVATION_JITTER_DEG, _ROLL_JITTER_DEG = 20.0, 10.0, 15.0
_TARGET_JITTER_MM = 40.0
_DISTANCE_FACTOR = (0.9, 1.3)
_DLT_POINTS = (10, 14)
# A dlt subset must span depth: its smallest relative singular value at least this.
_DLT_MIN_THICKNESS = 0.08
# ... and fix m uniquely: sigma_11 / sigma_1 of the normalized P at least this (measured over 300
# seeds:
# >= 0.005 for every good subset; 4e-10 for one with all points but one on a face).
_DLT_MIN_GAP = 1e-3
_SIGNIFICANT_DIGITS = 10
_MAX_TRIES = 200


class HomeworkRig(Protocol):
    """What a problem needs of a rig (:class:`scenes.Rig` has it).

    Attributes
    ----------
    points_world_mm : (N, 3) ndarray
    view : dict
        The stored view the problem's camera orbits about: ``target_mm``,
        ``up``, ``forward``, ``azimuth_deg``, ``elevation_deg``, ``distance_mm``.
    intrinsics : dict
        The stored camera, of which ``alpha`` scales the distance.
    """

    points_world_mm: np.ndarray
    view: dict
    intrinsics: dict


RigLoader = Callable[[str], HomeworkRig]


@dataclass(frozen=True, eq=False)
class Problem:
    """One homework problem.

    Attributes
    ----------
    kind : str
        One of :data:`calib.homework.items.KINDS`.
    seed : int
    id : str
        ``<kind>-<seed>`` for a generated problem; how a submission names it.
    statement : str
        The task in words.
    given : dict
        The given numbers as arrays/floats: ``m1, m2, m3, m14, m24``
        (decompose-m34); ``M, tz_positive`` (decompose-homogeneous);
        ``points_world_mm, pixels_px, image_size_px`` (dlt).
    """

    kind: str
    seed: int
    id: str
    statement: str
    given: dict[str, Any]

    def to_dict(self) -> dict:
        """The JSON object of a problem file."""
        out: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "kind": self.kind,
            "seed": self.seed,
            "id": self.id,
            "statement": self.statement,
        }
        for name, value in self.given.items():
            out[name] = value.tolist() if isinstance(value, np.ndarray) else value
        out["answer_items"] = {
            it.name: f"{it.shape_text}{', ' + it.unit if it.unit else ''}"
            for it in items_of(self.kind)
        }
        return out

    def to_json(self) -> str:
        """The problem file's text: one key a line, a row of numbers a line."""
        return dumps_rows(self.to_dict())


def dumps_rows(obj: dict) -> str:
    """JSON for people: one key a line, each row of a matrix on its own line."""

    def value(v) -> str:
        if isinstance(v, list) and v and isinstance(v[0], list):
            return "[\n    " + ",\n    ".join(json.dumps(row) for row in v) + "\n  ]"
        if isinstance(v, dict):
            return (
                "{\n"
                + ",\n".join(f"    {json.dumps(k)}: {json.dumps(x)}" for k, x in v.items())
                + "\n  }"
            )
        return json.dumps(v)

    return "{\n" + ",\n".join(f"  {json.dumps(k)}: {value(v)}" for k, v in obj.items()) + "\n}\n"


def _round(x, digits: int = _SIGNIFICANT_DIGITS):
    """Round to ``digits`` significant digits (what the problem states)."""
    arr = np.asarray(x, dtype=float)
    out = np.vectorize(lambda v: float(f"{v:.{digits - 1}e}"))(arr) if arr.size else arr
    return float(out) if arr.ndim == 0 else np.asarray(out, dtype=float)


def _rng(kind: str, seed: int) -> np.random.Generator:
    # The kind enters the seed so that seed 7 of two kinds are different cameras.
    return np.random.default_rng([KINDS.index(kind), int(seed)])


def _random_camera(rng: np.random.Generator, load_rig: RigLoader, *, skew: bool):
    """A realistic camera looking at one of the rigs, every rig point in the image."""
    for _ in range(_MAX_TRIES):
        rig = load_rig(RIG_NAMES[rng.choice(len(RIG_NAMES))])
        width, height = _IMAGE_SIZES_PX[rng.integers(len(_IMAGE_SIZES_PX))]
        alpha = rng.uniform(*_FOCAL_RANGE_PX)
        aspect = rng.uniform(*_ASPECT_RANGE)
        beta = alpha * aspect
        if (
            abs(aspect - 1) < _MIN_ASPECT_GAP
            or not _FOCAL_RANGE_PX[0] <= beta <= _FOCAL_RANGE_PX[1]
        ):
            continue
        u0 = width / 2 + rng.uniform(-_PRINCIPAL_OFFSET, _PRINCIPAL_OFFSET) * width
        v0 = height / 2 + rng.uniform(-_PRINCIPAL_OFFSET, _PRINCIPAL_OFFSET) * height
        theta_deg = 90.0
        if skew:
            theta_deg += rng.choice([-1.0, 1.0]) * rng.uniform(*_SKEW_DEG_RANGE)
        view = rig.view
        # The stored view frames the rig at the stored focal length: scale the distance with alpha.
        distance = (
            view["distance_mm"] * alpha / rig.intrinsics["alpha"] * rng.uniform(*_DISTANCE_FACTOR)
        )
        target = np.asarray(view["target_mm"], float) + rng.uniform(
            -_TARGET_JITTER_MM, _TARGET_JITTER_MM, 3
        )
        R, t = pose_from_orbit(
            target,
            view["azimuth_deg"] + rng.uniform(-_AZIMUTH_JITTER_DEG, _AZIMUTH_JITTER_DEG),
            view["elevation_deg"] + rng.uniform(-_ELEVATION_JITTER_DEG, _ELEVATION_JITTER_DEG),
            distance,
            roll_deg=rng.uniform(-_ROLL_JITTER_DEG, _ROLL_JITTER_DEG),
            up_world=view["up"],
            forward_world=view["forward"],
        )
        camera = Camera(
            alpha=alpha,
            beta=beta,
            u0=u0,
            v0=v0,
            theta=np.radians(theta_deg),
            R_cam_world=R,
            t_cam_world_mm=t,
            width_px=width,
            height_px=height,
        )
        obs = observe(camera, rig.points_world_mm, sigma_px=0.0)
        if t[2] > 0 and obs.visible.all():
            return camera, rig
    raise RuntimeError(
        "no camera sees the whole rig after many tries: the generator's ranges are wrong"
    )


_STATEMENTS = {
    "decompose-m34": (
        "The lecture's homework (eqs. 13-16). A camera without skew was calibrated by the m34 "
        "method: M is scaled so that m34 = 1, with rows (m1^T m14), (m2^T m24), (m3^T 1) "
        "given below. From m34 [m1^T m14; m2^T m24; m3^T 1] = [alpha r1^T + u0 r3^T, "
        "alpha t_x + u0 t_z; beta r2^T + v0 r3^T, beta t_y + v0 t_z; r3^T, t_z] (eq. 14), "
        "derive m34, the intrinsic parameters alpha, beta, u0, v0 (pixels) and the extrinsic ones "
        "r1, r2, r3 (the rows of R) and t_x, t_y, t_z (mm). "
        "The world origin is in front of the camera (t_z > 0)."
    ),
    "decompose-homogeneous": (
        "A camera was calibrated by the homogeneous method: M = (A b) below has unit Frobenius "
        "norm and is known up to its sign. With rho (A b) = K (R t) (eq. 3), derive rho and "
        "epsilon (eq. 5), u0, v0, theta (in radians), alpha, beta (eqs. 5-8), the rows r1, r2, r3 "
        "of R (eqs. 5, 9) and t = rho K^-1 b (mm). The world origin is in front of the camera "
        "(t_z > 0), which fixes epsilon."
    ),
    "dlt": (
        "The 3D points (mm, world frame) and their pixels (u right, v down, origin top-left) below "
        "are exact projections of one camera. Compute M (eq. 2: the unit m minimising |P m|, by "
        "the SVD of P; any scale or sign is accepted) and from it, by eqs. (5)-(9), u0, v0, theta "
        "(in radians), alpha, beta, the rows r1, r2, r3 of R and t (mm), "
        "with the rig in front of the camera."
    ),
}


def _given_m34(camera: Camera) -> dict:
    M = _round(camera.M / camera.M[2, 3])
    return {
        "m1": M[0, :3],
        "m2": M[1, :3],
        "m3": M[2, :3],
        "m14": float(M[0, 3]),
        "m24": float(M[1, 3]),
    }


def _given_homogeneous(camera: Camera, rng: np.random.Generator) -> dict:
    sign = rng.choice([-1.0, 1.0])  # the SVD's m is known up to sign: epsilon must be found
    return {"M": _round(sign * camera.M / np.linalg.norm(camera.M)), "tz_positive": True}


def _null_space_gap(points_world_mm: np.ndarray, pixels_px: np.ndarray) -> float:
    """sigma_11 / sigma_1 of eq. (2)'s P in Hartley's frame: near 0 when m is not unique.

    A rig can have depth and still fix no camera, e.g. all points but one on
    one face: P then has two null vectors.
    """
    norm = hartley.normalize(points_world_mm, pixels_px)
    singular = np.linalg.svd(
        homogeneous_method.design_matrix(norm.points_h, norm.pixels), compute_uv=False
    )
    return float(singular[-2] / singular[0])


def _given_dlt(camera: Camera, rig, rng: np.random.Generator) -> dict:
    X_all = rig.points_world_mm
    for _ in range(_MAX_TRIES):
        idx = np.sort(
            rng.choice(
                len(X_all),
                size=int(rng.integers(_DLT_POINTS[0], _DLT_POINTS[1] + 1)),
                replace=False,
            )
        )
        X = X_all[idx]
        try:
            thickness = check_rig_geometry(X)[2]
        except CalibError:
            continue
        if thickness < _DLT_MIN_THICKNESS:
            continue
        pixels = np.round(observe(camera, X, sigma_px=0.0).pixels_px, 6)
        if _null_space_gap(X, pixels) >= _DLT_MIN_GAP:
            return {
                "points_world_mm": X.copy(),
                "pixels_px": pixels,
                "image_size_px": [int(camera.width_px), int(camera.height_px)],
            }
    raise RuntimeError("no rig subset with depth found: the generator's ranges are wrong")


def _draw(kind: str, seed: int, load_rig: RigLoader):
    if kind not in KINDS:
        raise CalibError(f"unknown homework kind {kind!r}; choose one of {', '.join(KINDS)}")
    if int(seed) < 0:
        raise CalibError(f"the seed must be a whole number >= 0, got {seed}")
    rng = _rng(kind, seed)
    camera, rig = _random_camera(rng, load_rig, skew=kind != "decompose-m34")
    return camera, rig, rng


def camera_of(kind: str, seed: int, load_rig: RigLoader) -> Camera:
    """The camera a problem was drawn from: the ground truth, for tests and teachers.

    The problem file does not hold it; its given numbers are this camera's M
    (rounded to 10 significant digits) or its exact projections.
    """
    return _draw(kind, seed, load_rig)[0]


def new_problem(kind: str, seed: int, load_rig: RigLoader) -> Problem:
    """The problem of ``kind`` for ``seed`` (the same seed always gives the same problem).

    Parameters
    ----------
    kind : str
        One of :data:`calib.homework.items.KINDS`.
    seed : int
        A whole number >= 0.
    load_rig : callable
        ``load_rig(name) -> rig`` for each name in :data:`RIG_NAMES`
        (:func:`scenes.load_scene`); the seed picks the name.

    Raises
    ------
    CalibError
        For an unknown kind or a negative seed.
    """
    camera, rig, rng = _draw(kind, seed, load_rig)
    if kind == "decompose-m34":
        given = _given_m34(camera)
    elif kind == "decompose-homogeneous":
        given = _given_homogeneous(camera, rng)
    else:
        given = _given_dlt(camera, rig, rng)
    return Problem(kind, int(seed), f"{kind}-{int(seed)}", _STATEMENTS[kind], given)


# --- reading a problem file -------------------------------------------------------------

_GIVEN_SHAPES = {
    "decompose-m34": {"m1": (3,), "m2": (3,), "m3": (3,), "m14": (), "m24": ()},
    "decompose-homogeneous": {"M": (3, 4)},
    "dlt": {"points_world_mm": (-1, 3), "pixels_px": (-1, 2), "image_size_px": (2,)},
}


def _array(value, shape: tuple, name: str, source: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CalibError(f"{source}: {name!r} must be numbers, got {str(value)[:60]!r}") from None
    if (
        isinstance(value, bool)
        or arr.ndim != len(shape)
        or any(s not in (-1, a) for s, a in zip(shape, arr.shape))
    ):
        want = (
            "a number"
            if not shape
            else "an array of shape " + " x ".join("N" if s == -1 else str(s) for s in shape)
        )
        raise CalibError(f"{source}: {name!r} must be {want}, got {json.dumps(value)[:60]}")
    if not np.all(np.isfinite(arr)):
        raise CalibError(f"{source}: {name!r} has a non-finite value")
    return arr


# The largest image side a problem may name (a 100-megapixel sensor is about 12,000 px wide).
_MAX_IMAGE_SIDE_PX = 100_000


def _image_size(size: np.ndarray, source: str) -> list[int]:
    """``image_size_px`` as two whole numbers of pixels, each 1 .. :data:`_MAX_IMAGE_SIDE_PX`."""
    if not all(float(v).is_integer() and 1 <= v <= _MAX_IMAGE_SIDE_PX for v in size):
        raise CalibError(
            f"{source}: 'image_size_px' must be two whole numbers of pixels, 1 to "
            f"{_MAX_IMAGE_SIDE_PX}, got {[float(v) for v in size]}"
        )
    return [int(v) for v in size]


def problem_from_dict(data: Any, source: str = "problem") -> Problem:
    """Validate a problem object (as read from JSON) and return the :class:`Problem`.

    Raises
    ------
    CalibError
        For anything but a problem: not an object, an unknown kind, a missing
        or misshapen given number.
    """
    if not isinstance(data, dict):
        raise CalibError(f"{source}: a problem file holds a JSON object, got {type(data).__name__}")
    kind = data.get("kind")
    if kind not in KINDS:
        raise CalibError(
            f"{source}: 'kind' must be one of {', '.join(KINDS)}, got {kind!r} "
            "(is this a problem file?)"
        )
    shapes = _GIVEN_SHAPES[kind]
    missing = [k for k in shapes if k not in data]
    if missing:
        raise CalibError(
            f"{source}: a {kind} problem needs {', '.join(shapes)}; missing {', '.join(missing)}"
        )
    given: dict[str, Any] = {}
    for name, shape in shapes.items():
        arr = _array(data[name], shape, name, source)
        given[name] = float(arr) if arr.ndim == 0 else arr
    if kind == "decompose-homogeneous":
        tz_positive = data.get("tz_positive", True)
        if not isinstance(tz_positive, bool):
            raise CalibError(f"{source}: 'tz_positive' must be true or false, got {tz_positive!r}")
        given["tz_positive"] = tz_positive
    if kind == "dlt":
        if len(given["points_world_mm"]) != len(given["pixels_px"]):
            raise CalibError(
                f"{source}: {len(given['points_world_mm'])} points but "
                f"{len(given['pixels_px'])} pixels"
            )
        given["image_size_px"] = _image_size(given["image_size_px"], source)
    seed = data.get("seed", -1)
    seed = int(seed) if isinstance(seed, (int, float)) and not isinstance(seed, bool) else -1
    problem_id = str(data.get("id") or (f"{kind}-{seed}" if seed >= 0 else Path(source).stem))
    return Problem(kind, seed, problem_id, str(data.get("statement", _STATEMENTS[kind])), given)


# A homework number is a camera's (pixels, mm, matrix entries): far below this. Beyond it a number
# is
# a typo or an attack, and Python would fail on it deep inside (OverflowError converting a 400-digit
# integer to a float, ValueError beyond 4300 digits).
MAX_ABS_NUMBER = MAX_ABS_COORD
# Deeper nesting than any problem or answer file has (M as rows: 2); 100k levels ended in
# RecursionError.
MAX_JSON_DEPTH = 32


class _Refused(ValueError):
    """A JSON token refused while parsing (its message is the user's line)."""


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 16 or abs(int(text)) > MAX_ABS_NUMBER:
        raise _Refused(
            f"the number {text[:20]}{'...' if len(text) > 20 else ''} ({len(text)} digits) is "
            f"beyond {MAX_ABS_NUMBER:g}, more than any homework number"
        )
    return int(text)


def _bounded_float(text: str) -> float:
    x = float(text)
    if not abs(x) <= MAX_ABS_NUMBER:
        raise _Refused(
            f"the number {text[:20]}{'...' if len(text) > 20 else ''} is beyond "
            f"{MAX_ABS_NUMBER:g}, more than any homework number"
        )
    return x


def _no_constant(name: str):
    raise _Refused(f"{name} is not a number a homework file may hold (write a finite number)")


def _depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` outside strings (a linear scan, no recursion)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def loads_bounded(text: str, source: str, what: str) -> Any:
    """``json.loads`` for a homework file, every number and the nesting bounded.

    Refused, each with one line naming ``source``: invalid JSON; nesting deeper
    than :data:`MAX_JSON_DEPTH`; a number beyond :data:`MAX_ABS_NUMBER` (an
    integer of more than 16 digits is refused before it is converted);
    ``NaN``, ``Infinity`` and ``-Infinity`` (which Python's json accepts).

    Raises
    ------
    CalibError
    """
    if _depth(text) > MAX_JSON_DEPTH:
        raise CalibError(
            f"{source}: nested deeper than {MAX_JSON_DEPTH} levels; {what} files are flat"
        )
    try:
        return json.loads(
            text, parse_int=_bounded_int, parse_float=_bounded_float, parse_constant=_no_constant
        )
    except _Refused as exc:
        raise CalibError(f"{source}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise CalibError(
            f"{source}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    except RecursionError:  # the depth scan above should make this unreachable
        raise CalibError(f"{source}: nested too deeply; {what} files are flat") from None


def read_json_file(path, what: str) -> Any:
    """Read a JSON file, every failure a one-line :class:`CalibError` naming the file."""
    p = Path(path)
    text = read_text_file(p, what)
    if not text.strip():
        raise CalibError(f"{p}: the file is empty (a {what} file is a JSON object)")
    return loads_bounded(text, str(p), what)


def read_problem(path) -> Problem:
    """Read and validate a problem file (see :func:`problem_from_dict`)."""
    return problem_from_dict(read_json_file(path, "problem"), source=str(path))
