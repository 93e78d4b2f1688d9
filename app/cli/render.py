"""``calib-lab render``: a synthetic photograph of a scene's rig, as a camera sees it.

Thin: the camera from the scene's own and the options given (the lab's camera,
:func:`app.lab.cameras.true_camera`), then :func:`calib.photo.render_photo`,
written losslessly with ``cv2.imwrite``. ``calib-lab detect`` reads it back.

    calib-lab render --scene two-faces --kappa -0.2 --blur 0.7 --noise 2 --out photo.png

The camera options are shared with ``calib-lab detect`` (its camera guess):
:func:`add_camera_options` and :func:`camera_from_args`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .numbers import SEED, real, reals, whole

__all__ = ["add_parser", "run", "add_camera_options", "camera_from_args", "checked_kappa",
           "CAMERA_OPTIONS"]

# Flag -> (LabState field, help). The values are the lab's sliders'
# (app.lab.state.RANGES bounds them).
CAMERA_OPTIONS = {
    "--alpha": ("alpha", "focal length in u, pixels"),
    "--beta": ("beta", "focal length in v, pixels"),
    "--theta-deg": ("theta_deg", "angle between the image axes, degrees (90: no skew)"),
    "--u0": ("u0", "principal point u, pixels"),
    "--v0": ("v0", "principal point v, pixels"),
    "--azimuth": ("azimuth_deg", "the camera's orbit about the rig: azimuth, degrees"),
    "--elevation": ("elevation_deg", "elevation, degrees"),
    "--distance": ("distance_mm", "distance to the rig's target, mm"),
}
_PNG = (".png",)  # lossless: a JPEG's blocks would move the centroids
MAX_SIDE_PX = 16384
# A defocus far beyond any photograph's; cv2's kernel grows as 6 sigma (1e6 px: bad_alloc).
MAX_BLUR_PX = 20.0


def add_camera_options(parser: argparse.ArgumentParser, title: str) -> None:
    """The camera flags (default: the scene's own camera), in a group named ``title``."""
    group = parser.add_argument_group(title, "default: the scene's own camera")
    for flag, (_, help_text) in CAMERA_OPTIONS.items():
        group.add_argument(flag, type=float, default=None, help=help_text)
    group.add_argument("--kappa", type=reals(), default=[], metavar="LIST",
                       help="radial distortion kappa1[,kappa2[,kappa3]] (eq. 17)")


def checked_kappa(kappa: list[float]) -> tuple[float, ...]:
    """``--kappa``'s terms, as many as the model has (q <= 3), each within its slider's range."""
    from app.lab.state import RANGES
    from calib.errors import CalibError
    from calib.parameters import check_distortion_terms

    try:
        check_distortion_terms(len(kappa))
    except CalibError as exc:
        raise CalibError(f"--kappa gives {len(kappa)} terms: {exc}") from None
    for i, k in enumerate(kappa, start=1):
        bounds = RANGES[f"kappa{i}"]
        if not bounds.min <= k <= bounds.max:
            raise CalibError(f"--kappa: kappa{i} = {k:g} is outside {bounds.min:g} .. "
                             f"{bounds.max:g}")
    return tuple(float(k) for k in kappa)


def camera_from_args(args: argparse.Namespace, size_px: tuple[int, int] | None = None):
    """The scene's rig and the camera the flags describe (the scene's own where
    a flag is absent)."""
    from app.lab.cameras import true_camera
    from app.lab.state import RANGES, LabState
    from calib.errors import CalibError
    from scenes import load_scene

    state = LabState.from_scene(args.scene)  # an unknown scene: CalibError naming --scene
    changes = {}
    for flag, (field, _) in CAMERA_OPTIONS.items():
        value = getattr(args, flag[2:].replace("-", "_"))
        if value is None:
            continue
        bounds = RANGES[field]
        if not bounds.min <= value <= bounds.max:
            raise CalibError(f"{flag} {value:g} is outside {bounds.min:g} .. {bounds.max:g}")
        changes[field] = float(value)
    changes.update((f"kappa{i}", k) for i, k in enumerate(checked_kappa(args.kappa), start=1))
    if size_px is not None:
        changes["width_px"], changes["height_px"] = size_px
    state = state.replace(**changes)
    rig = load_scene(state.scene)
    return rig, true_camera(state, rig)


def add_parser(parser: argparse.ArgumentParser) -> None:
    from scenes import DEFAULT_SCENE

    parser.add_argument("--scene", default=DEFAULT_SCENE, help="the rig (default %(default)s)")
    parser.add_argument("--out", required=True, metavar="FILE.png",
                        help="the photograph (8-bit grey PNG)")
    parser.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    parser.add_argument("--image-size", nargs=2, type=whole(1, MAX_SIDE_PX, "px"), default=None,
                        metavar=("W", "H"),
                        help="pixels (default: the scene's, 768 576; at most what detect reads)")
    add_camera_options(parser, "the camera")
    photo = parser.add_argument_group("the photograph")
    photo.add_argument("--radius", type=real(0.01, 50.0, "mm"), default=5.0,
                       help="the dots' radius, mm (default 5, as on the Oulu rig)")
    photo.add_argument("--blur", type=real(0.0, MAX_BLUR_PX, "px"), default=0.0,
                       help="defocus: sigma of a Gaussian blur, pixels")
    photo.add_argument("--noise", type=real(0.0, 255.0, "grey levels"), default=0.0,
                       help="sensor noise, grey levels (standard deviation)")
    photo.add_argument("--gradient", type=real(-1.0, 1.0), default=0.0,
                       help="illumination change from the top-left corner to the "
                            "bottom-right one (0.3: 30 %%)")
    photo.add_argument("--flat", action="store_true", help="no shading: every plate equally lit")
    photo.add_argument("--polarity", choices=("dark", "bright"), default="dark",
                       help="dark dots on bright plates, "
                            "or the reverse")
    photo.add_argument("--seed", type=SEED, default=0,
                       help="seed of the noise (default %(default)s)")


def run(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from calib.errors import CalibError
    from calib.photo import dot_visibility, render_photo
    from calib.photo.imagefile import MAX_PHOTO_PIXELS
    from calib.textfile import check_output_file, write_output_file

    out = Path(args.out)
    if out.suffix.lower() not in _PNG:
        raise CalibError(f"--out {out}: the photograph is written as PNG (lossless); name it *.png")
    check_output_file(out, "photograph", overwrite=args.force)
    if args.image_size is not None and args.image_size[0] * args.image_size[1] > MAX_PHOTO_PIXELS:
        width, height = args.image_size
        raise CalibError(f"--image-size {width} {height} is {width * height / 1e6:.0f} megapixels; "
                         f"at most {MAX_PHOTO_PIXELS / 1e6:g} (what calib-lab detect reads)")
    rig, camera = camera_from_args(args, tuple(args.image_size) if args.image_size else None)
    image = render_photo(camera, rig, dot_radius_mm=args.radius, blur_px=args.blur,
                         noise=args.noise, gradient=args.gradient, shading=not args.flat,
                         polarity=args.polarity, rng=np.random.default_rng(args.seed))
    encoded, png = cv2.imencode(".png", image)
    if not encoded:
        raise CalibError(f"--out {out}: could not encode the photograph as PNG")
    write_output_file(out, png.tobytes(), "photograph", overwrite=args.force)
    shown = dot_visibility(camera, rig, dot_radius_mm=args.radius)
    print(f"wrote {out}: {image.shape[1]} x {image.shape[0]} px, {int(shown.drawn.sum())} of "
          f"{len(shown.drawn)} dots of scene {rig.name} in view (radius {args.radius:g} mm)")
    return 0
