"""LaTeX -> MathML for the page (viser's markdown renders no math; MathML inside HTML does).

Conversions are cached: a method's formulas are the same strings on every
update, only the numbers beside them change. With the Latin Modern Math font
(Debian's ``fonts-lmodern``) Chromium stretches brackets over matrices.

>>> "<math" in to_mathml(r"\\rho = \\epsilon/|\\mathbf{a}_3|")
True
"""

from __future__ import annotations

import functools
import html
import logging

import latex2mathml.converter

__all__ = ["to_mathml", "MATH_FONT_CSS"]

log = logging.getLogger(__name__)

# The font stack for math: Latin Modern Math has the MATH table that stretches brackets.
MATH_FONT_CSS = "math { font-family: 'Latin Modern Math', 'STIX Two Math', 'Cambria Math', math; }"


@functools.lru_cache(maxsize=512)
def to_mathml(latex: str, display: str = "block") -> str:
    """MathML for ``latex``; the LaTeX itself, escaped, if the converter cannot read it."""
    try:
        return latex2mathml.converter.convert(latex, display=display)
    except Exception as exc:  # a formula the converter does not know must not hide the step
        log.warning("latex2mathml could not convert %r: %s", latex[:80], exc)
        return f"<code>{html.escape(latex)}</code>"
