"""The one exception type for what a user did wrong, and the failures that carry evidence."""

from __future__ import annotations

from typing import Any

__all__ = ["CalibError", "DegenerateRigError", "TooFewPointsError"]


class CalibError(ValueError):
    """Bad input a user can fix: too few points, a planar rig, a bad file, ...

    The message is one line, fit to show as it is: the command line prints
    ``error: <message>`` and exits 2; the app shows it in the page. Any other
    exception is a bug.

    Parameters
    ----------
    message : str
        One line; white space is collapsed.
    parameter : str, optional
        The library's name of the option or parameter at fault (e.g.
        ``distortion_terms``): the library speaks of parameters, and each
        front end says which of its own controls or flags that is.
    evidence : dict, optional
        What the failure found, by name, for a view that explains it (e.g.
        the singular values of a planar rig), so that nobody recomputes it.
    steps : tuple of Step, optional
        The derivation as far as it got before failing.
    """

    def __init__(
        self,
        message: str,
        *,
        parameter: str | None = None,
        evidence: dict[str, Any] | None = None,
        steps: tuple = (),
    ):
        super().__init__(" ".join(str(message).split()))
        self.parameter = parameter
        self.evidence = dict(evidence or {})
        self.steps = tuple(steps)


class DegenerateRigError(CalibError):
    """The rig does not fix the camera: collinear, planar, or a second null vector of eq. (2).

    ``evidence`` holds ``kind`` (``"collinear"``, ``"planar"`` or
    ``"not-unique"``) and, where the system was built,
    ``singular_values_relative``: the singular values of the method's system
    (P of eq. 2, Q of eq. 20) in Hartley's frame divided by the largest, so
    that a view can highlight the ones that collapsed.
    """


class TooFewPointsError(CalibError):
    """Fewer points than the method needs; ``evidence`` holds ``needed`` and ``got``."""
