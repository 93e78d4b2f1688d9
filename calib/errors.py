"""The one exception type for what a user did wrong."""

from __future__ import annotations

__all__ = ["CalibError"]


class CalibError(ValueError):
    """Bad input a user can fix: too few points, a planar rig, a bad file, ...

    The message is one line, fit to show as it is: the command line prints
    ``error: <message>`` and exits 2; the app shows it in the page. Any other
    exception is a bug.
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
