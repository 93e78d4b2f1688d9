"""Reading a user's text file, every failure a one-line :class:`CalibError` naming the file."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import CalibError

__all__ = ["read_text_file", "MAX_TEXT_BYTES"]

# Far above any file the project reads (the lab takes 2 MB; 20,000 points are ~1 MB), and
# far below what would take a lecturer's laptop down: /dev/zero used to end in MemoryError.
MAX_TEXT_BYTES = 64 * 1024 * 1024


def read_text_file(
    path, what: str, *, encoding: str = "utf-8", max_bytes: int = MAX_TEXT_BYTES
) -> str:
    """The text of ``path``, a ``what`` file (for the messages: "points", "answer", ...).

    Only a regular file is read (a FIFO would block, a device never end), and
    at most ``max_bytes`` of it.

    Raises
    ------
    CalibError
        No such file, a directory, a FIFO, a device or a socket, a file larger
        than ``max_bytes``, not text (undecodable, or NUL bytes: valid UTF-8 can
        still be binary, an .npy or a .mat), or unreadable.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode  # follows symlinks: a link to a regular file is fine
    except FileNotFoundError:
        raise CalibError(f"{p}: no such file") from None
    except OSError as exc:
        raise CalibError(f"{p}: cannot read it ({exc.strerror})") from None
    if stat.S_ISDIR(mode):
        raise CalibError(f"{p}: is a directory, not a {what} file")
    if not stat.S_ISREG(mode):
        kind = (
            "a FIFO"
            if stat.S_ISFIFO(mode)
            else "a device"
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket"
            if stat.S_ISSOCK(mode)
            else "a special file"
        )
        raise CalibError(f"{p}: is {kind}, not a {what} file (give a regular file)")
    try:
        # O_NONBLOCK: should the path have become a FIFO since the check, opening it does not hang.
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise CalibError(f"{p}: cannot read it ({exc.strerror})") from None
    if len(data) > max_bytes:
        size = f"{max_bytes / 2**20:g} MB" if max_bytes >= 2**20 else f"{max_bytes} bytes"
        raise CalibError(f"{p}: larger than {size}; a {what} file is far smaller")
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError:
        raise CalibError(f"{p}: not a text file (a {what} file is text)") from None
    if "\x00" in text:
        raise CalibError(f"{p}: not a text file (it contains NUL bytes)")
    return text
