"""Numeric options range-checked as they are parsed: argparse types, one per kind of number.

A value out of range is argparse's one line, ``error: argument --blur: ...``
and exit 2, before any work starts; so is ``inf``, ``nan`` or a number with
thousands of digits. Each option's bounds are written where the option is
declared (``type=real(0, 50, "px")``).
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

__all__ = ["real", "whole", "reals", "SEED"]

_MAX_DIGITS = 40  # int() of thousands of digits is slow before it is refused


def _shown(x: float) -> str:
    return f"{int(x):d}" if float(x).is_integer() and abs(x) < 1e19 else f"{x:g}"


def _range_text(low: float, high: float, unit: str) -> str:
    """' in 0 .. 20 px' (a whole bound without a fraction), or '' for no bounds."""
    if math.isinf(low) and math.isinf(high):
        return ""
    return f" in {_shown(low)} .. {_shown(high)}{' ' + unit if unit else ''}"


def _real(text: str, low: float, high: float, unit: str) -> float:
    try:
        value = float(text) if len(text) <= _MAX_DIGITS else math.nan
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text[:_MAX_DIGITS]!r}") from None
    if not (math.isfinite(value) and low <= value <= high):
        raise argparse.ArgumentTypeError(
            f"must be a finite number{_range_text(low, high, unit)}, got {text[:_MAX_DIGITS]}"
        )
    return value


def real(low: float = -math.inf, high: float = math.inf, unit: str = "") -> Callable[[str], float]:
    """A finite number in [low, high] (by default any finite number: the library bounds it)."""

    def parse(text: str) -> float:
        return _real(text, low, high, unit)

    parse.__name__ = "number"  # argparse names the type in its message for a ValueError
    return parse


def whole(low: float = -math.inf, high: float = math.inf, unit: str = "") -> Callable[[str], int]:
    """A whole number in [low, high] (by default any, up to 40 digits)."""

    def parse(text: str) -> int:
        try:
            if len(text) > _MAX_DIGITS:
                raise ValueError(text)
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a whole number, got {text[:_MAX_DIGITS]!r}"
            ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be a whole number{_range_text(low, high, unit)}, got {value}"
            )
        return value

    parse.__name__ = "whole number"
    return parse


def reals(
    low: float = -math.inf, high: float = math.inf, unit: str = "", *, max_items: int = 100
) -> Callable[[str], list[float]]:
    """Numbers separated by commas, each finite and in [low, high]; at most ``max_items``."""

    def parse(text: str) -> list[float]:
        items = [x.strip() for x in text.split(",") if x.strip()]
        if len(items) > max_items:
            raise argparse.ArgumentTypeError(f"at most {max_items} numbers, got {len(items)}")
        return [_real(x, low, high, unit) for x in items]

    parse.__name__ = "list of numbers"
    return parse


# A seed of numpy's default_rng: not negative (it refuses those), and 63 bits are plenty.
SEED = whole(0, 2**63 - 1)
