"""A photograph's size from its header, bounded before a pixel is decoded.

A PNG of 151 KB can declare 30000 x 30000 pixels (zeros compress 1000 to 1):
decoding it takes 2.7 GB. So the width and height are read from the header
(PNG's IHDR, JPEG's start-of-frame marker) and an image beyond
:data:`MAX_PHOTO_PIXELS` is refused before ``cv2.imdecode`` sees it. The same
check serves a file on the command line (:func:`read_photo_grey`) and bytes
uploaded to the lab (:func:`check_photo_bytes`).

Examples
--------
>>> import cv2, numpy as np
>>> ok, png = cv2.imencode(".png", np.zeros((3, 5), np.uint8))
>>> photo_size_from_header(png.tobytes())
('PNG', 5, 3)
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import CalibError
from ..textfile import read_file_bytes

__all__ = [
    "photo_size_from_header",
    "check_photo_bytes",
    "read_photo_grey",
    "decode_photo_grey",
    "MAX_PHOTO_PIXELS",
    "MAX_PHOTO_BYTES",
]

# 50 megapixels: an 8K frame (8192 x 5464 = 44.8 MP) or a 48 MP phone photo passes; decoding one
# takes 150 MB in colour (3 bytes a pixel) and detect's float images a few times its grey size.
MAX_PHOTO_PIXELS = 50_000_000
MAX_PHOTO_BYTES = 64 * 1024 * 1024  # a 50 MP PNG of a photograph is about this large
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# JPEG's start-of-frame markers (SOF0-SOF15) carry the size; C4 (DHT), C8, CC (DAC) are no frames.
_JPEG_FRAMES = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
# Markers without a length field: TEM, RST0-7 (SOI and EOI end or begin nothing here).
_JPEG_STANDALONE = frozenset([0x01, *range(0xD0, 0xD8)])


def _png_size(data: bytes) -> tuple[int, int] | None:
    # The signature, then the IHDR chunk: length (4), "IHDR", width (4), height (4), big-endian.
    if len(data) < 24 or data[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", data[16:24])


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    """The size of the first frame: walk the segments from SOI to the first SOFn."""
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill bytes before a marker
            i += 1
            continue
        if marker in _JPEG_STANDALONE:
            i += 2
            continue
        if marker in (0xD9, 0xDA):  # EOI or the scan before any frame: no size given
            return None
        (length,) = struct.unpack(">H", data[i + 2 : i + 4])
        if marker in _JPEG_FRAMES:
            if i + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[i + 5 : i + 9])
            return width, height
        i += 2 + length
    return None


def photo_size_from_header(data: bytes) -> tuple[str, int, int] | None:
    """(format, width, height) from a PNG or JPEG header; None for any other content.

    Only the first bytes up to the frame header are read: nothing is decoded.
    """
    head = bytes(data[:2])
    if bytes(data[:8]) == _PNG_SIGNATURE:
        size = _png_size(bytes(data[:24]))
        return None if size is None else ("PNG", *size)
    if head == b"\xff\xd8":
        size = _jpeg_size(bytes(data))
        return None if size is None else ("JPEG", *size)
    return None


def check_photo_bytes(
    data: bytes, name: str, *, max_pixels: int = MAX_PHOTO_PIXELS
) -> tuple[int, int]:
    """(width, height) of a PNG or JPEG photograph in ``data``, its size bounded before decoding.

    Raises
    ------
    CalibError
        Naming ``name``: not a PNG or JPEG (or a header too broken to give a
        size), a size of zero, or more than ``max_pixels`` pixels.
    """
    found = photo_size_from_header(data)
    if found is None:
        raise CalibError(
            f"{name}: not an image read here "
            "(a PNG or JPEG photograph, whose header gives its size)"
        )
    kind, width, height = found
    if width == 0 or height == 0:
        raise CalibError(
            f"{name}: the {kind} header declares an empty image ({width} x {height} px)"
        )
    if width * height > max_pixels:
        raise CalibError(
            f"{name}: the {kind} header declares {width} x {height} px ({width * height / 1e6:.0f} "
            f"megapixels), more than the {max_pixels / 1e6:g} megapixels a photograph may have; "
            "it is not decoded"
        )
    return width, height


def read_photo_grey(
    path, *, max_pixels: int = MAX_PHOTO_PIXELS, max_bytes: int = MAX_PHOTO_BYTES
) -> np.ndarray:
    """The photograph at ``path`` as an 8-bit grey image, refused by name before decoding if unfit.

    A regular file (not a directory, FIFO or device) of at most ``max_bytes``,
    a PNG or JPEG whose header declares at most ``max_pixels`` pixels; then
    ``cv2.imdecode`` of the bytes read once (no second open to race with).
    """
    data = read_file_bytes(path, "photograph", max_bytes=max_bytes)
    return decode_photo_grey(data, str(Path(path)), max_pixels=max_pixels, max_bytes=max_bytes)


def decode_photo_grey(
    data: bytes, name: str, *, max_pixels: int = MAX_PHOTO_PIXELS, max_bytes: int = MAX_PHOTO_BYTES
) -> np.ndarray:
    """The photograph in ``data`` (a file's or an upload's bytes) as an 8-bit grey image.

    At most ``max_bytes``, its header's size checked (:func:`check_photo_bytes`), then
    ``cv2.imdecode``; a truncated or damaged file is refused by ``name``, in one line.
    """
    import cv2

    if len(data) > max_bytes:
        raise CalibError(f"{name}: larger than {max_bytes / 2**20:g} MB; a photograph is smaller")
    check_photo_bytes(data, name, max_pixels=max_pixels)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise CalibError(f"{name}: not an image OpenCV can read (a damaged PNG or JPEG?)")
    return image
