"""The page's look, in one place: colours of the figures and CSS for a classroom projector.

Large type, high contrast, few colours. The colours follow the lecture's
Figure 1.17 (right): observed points as circles, reprojections as dots.
"""

from __future__ import annotations

import html

from app.mathml import MATH_FONT_CSS

__all__ = ["COLORS", "RGB", "PAGE_CSS", "esc", "fmt_num"]

COLORS = {
    "observed": "#1f4e9e",  # circles: the data
    "reprojected": "#d62728",  # dots: the estimate
    "residual": "#1b7f3b",  # residual vectors, magnified
    "outlier": "#e07b00",
    "outside": "#8a8a8a",
    "unused": "#b8b8b8",
    "true_camera": "#1f2a44",
    "recovered_camera": "#e07b00",
    "error": "#b00020",
    "warning": "#8a5a00",
    "text": "#111111",
}

RGB = {k: tuple(int(v[i:i + 2], 16) for i in (1, 3, 5)) for k, v in COLORS.items()}

# Injected once per page. viser 1.1.1 renders add_html with innerHTML, so a <style> element
# applies to the whole page. Sizes in rem follow the browser's zoom (Ctrl +), which a lecturer
# uses on a projector.
PAGE_CSS = (
    """
html { font-size: 17px; }
:root { --mantine-color-dimmed: #2a2a2a !important; }
.mantine-Slider-markLabel { display: none; }
.cl { font-size: 1.0rem; line-height: 1.4; color: #111; }
.cl h3 { font-size: 1.15rem; margin: 0.6em 0 0.3em; }
.cl h4 { font-size: 1.0rem; margin: 0.2em 0; }
.cl .cl-intro p { margin: 0.3em 0; }
.cl .cl-error { color: #b00020; font-weight: 700; border-left: 4px solid #b00020; padding: 0.2em 0.5em;
  background: #fff0f2; margin: 0.3em 0; }
.cl .cl-moment { border-left: 4px solid #8a5a00; background: #fff8e6; padding: 0.2em 0.5em; margin: 0.3em 0; }
.cl .cl-ok { color: #1b5e20; }
.cl .cl-step { border-top: 1px solid #ccc; padding: 0.35em 0 0.45em; }
.cl .cl-eq { display: inline-block; min-width: 4.2em; font-weight: 700; color: #1f4e9e; }
.cl .cl-note { font-style: italic; color: #444; margin: 0.2em 0; }
.cl table { border-collapse: collapse; }
.cl table.cl-vals { width: 100%; table-layout: fixed; }
.cl table.cl-vals td, .cl table.cl-vals th { padding: 0.05em 0.5em 0.05em 0; vertical-align: top; text-align: left; }
.cl table.cl-vals th { font-weight: 600; width: 8.5em; overflow-wrap: anywhere; }
.cl .cl-num { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.92em; }
.cl table.cl-mat td { padding: 0 0.45em; text-align: right; font-family: 'DejaVu Sans Mono', monospace;
  font-size: 0.85em; white-space: nowrap; }
.cl table.cl-mat { border-left: 2px solid #333; border-right: 2px solid #333; }
.cl .cl-min { color: #b00020; font-weight: 700; }
.cl table.cl-results { width: 100%; }
.cl table.cl-results th, .cl table.cl-results td { padding: 0.15em 0.4em; border-bottom: 1px solid #ddd;
  text-align: right; }
.cl table.cl-results th:first-child, .cl table.cl-results td:first-child { text-align: left; }
.cl table.cl-results td { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.95em; }
.cl .cl-big { font-size: 1.25rem; font-weight: 700; }
.cl svg text { font-family: 'DejaVu Sans', sans-serif; }
"""
    + MATH_FONT_CSS
    + "\nmath[display=block] { font-size: 1.12em; margin: 0.25em 0; overflow-x: auto; overflow-y: hidden; }\n"
)


def esc(text: object) -> str:
    """HTML-escape anything shown in the page (file names, messages)."""
    return html.escape(str(text), quote=True)


def fmt_num(x: float | None, digits: int = 6) -> str:
    """A number for a table: ``digits`` significant digits, '—' for none."""
    if x is None:
        return "—"
    return f"{x:.{digits}g}"
