"""A user's files: a text file read, an output written; each failure a one-line CalibError.

Both take regular files only: reading a FIFO blocks, a device never ends, and
writing to either hangs or loses the output (:func:`read_text_file`,
:func:`check_output_file`, :func:`write_output_file`).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import CalibError

__all__ = [
    "read_text_file",
    "read_file_bytes",
    "check_regular_file",
    "check_output_file",
    "write_output_file",
    "MAX_TEXT_BYTES",
]

# Far above any file the project reads (the lab takes 2 MB; 20,000 points are ~1 MB), and
# far below what would take a lecturer's laptop down: /dev/zero used to end in MemoryError.
MAX_TEXT_BYTES = 64 * 1024 * 1024


def _kind(mode: int) -> str:
    """What a file that is not a regular one is, for a message."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "a socket" if stat.S_ISSOCK(mode) else "a special file"


def check_regular_file(path, what: str) -> Path:
    """``path`` as a Path if it names an existing regular file (symlinks followed); else CalibError.

    The message names what it is instead: no such file, a directory, a FIFO,
    a device, a socket.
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
        raise CalibError(f"{p}: is {_kind(mode)}, not a {what} file (give a regular file)")
    return p


def read_file_bytes(path, what: str, *, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path``, a ``what`` file, at most ``max_bytes`` of them.

    Raises
    ------
    CalibError
        What :func:`check_regular_file` refuses, a file larger than
        ``max_bytes``, or unreadable.
    """
    p = check_regular_file(path, what)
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
    return data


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
    data = read_file_bytes(path, what, max_bytes=max_bytes)
    p = Path(path)
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError:
        raise CalibError(f"{p}: not a text file (a {what} file is text)") from None
    if "\x00" in text:
        raise CalibError(f"{p}: not a text file (it contains NUL bytes)")
    return text


def _exists(p: Path) -> str:
    return f"{p}: exists already; not overwritten (add --force to overwrite it)"


def _not_regular(p: Path, mode: int, what: str) -> str:
    return f"{p}: is {_kind(mode)}; the {what} file goes to a regular file only"


def check_output_file(path, what: str, *, overwrite: bool = False) -> Path:
    """``path`` as a Path if a ``what`` file may be written there, else a CalibError saying why not.

    A new file in an existing folder may be; an existing regular file only
    with ``overwrite`` (the command line's ``--force``); a directory, a FIFO,
    a device or a socket never (a FIFO would block the writer until someone
    reads, a device swallow the output). Called before the work that makes
    the output, so that a refusal costs nothing; :func:`write_output_file`
    checks again as it opens.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        if not p.parent.is_dir():
            raise CalibError(f"{p}: cannot write the {what} file (no folder {p.parent})") from None
        return p
    except OSError as exc:
        raise CalibError(f"{p}: cannot write the {what} file ({exc.strerror})") from None
    if not stat.S_ISREG(mode):
        raise CalibError(_not_regular(p, mode, what))
    if not overwrite:
        raise CalibError(_exists(p))
    return p


def write_output_file(path, data: str | bytes, what: str, *, overwrite: bool = False) -> None:
    """Write ``data`` (text as UTF-8) to the regular file ``path`` if :func:`check_output_file` may.

    Opened without blocking (should the path have become a FIFO since the
    check, the open fails or the file's kind is seen before a byte is written)
    and without truncating until the open file is known to be a regular one.
    """
    p = check_output_file(path, what, overwrite=overwrite)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    flags = os.O_WRONLY | os.O_CREAT | getattr(os, "O_NONBLOCK", 0)
    flags |= 0 if overwrite else os.O_EXCL
    try:
        fd = os.open(p, flags, 0o666)
    except FileExistsError:
        raise CalibError(_exists(p)) from None
    except OSError as exc:
        raise CalibError(f"{p}: cannot write the {what} file ({exc.strerror})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise CalibError(_not_regular(p, mode, what))
        os.ftruncate(fd, 0)
        view = memoryview(payload)
        while view:
            view = view[os.write(fd, view) :]
    except OSError as exc:
        raise CalibError(f"{p}: cannot write the {what} file ({exc.strerror})") from None
    finally:
        os.close(fd)
