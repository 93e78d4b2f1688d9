"""Reading a user's text file, every failure a one-line :class:`CalibError` naming the file."""

from __future__ import annotations

from pathlib import Path

from .errors import CalibError

__all__ = ["read_text_file"]


def read_text_file(path, what: str, *, encoding: str = "utf-8") -> str:
    """The text of ``path``, a ``what`` file (for the messages: "points", "answer", ...).

    Raises
    ------
    CalibError
        No such file, a directory, not text (undecodable, or NUL bytes: valid
        UTF-8 can still be binary, an .npy or a .mat), or unreadable.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding=encoding)
    except FileNotFoundError:
        raise CalibError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise CalibError(f"{p}: is a directory, not a {what} file") from None
    except UnicodeDecodeError:
        raise CalibError(f"{p}: not a text file (a {what} file is text)") from None
    except OSError as exc:
        raise CalibError(f"{p}: cannot read it ({exc.strerror})") from None
    if "\x00" in text:
        raise CalibError(f"{p}: not a text file (it contains NUL bytes)")
    return text
