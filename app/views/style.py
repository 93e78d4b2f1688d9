"""The page's look, in one place: colours of the figures and CSS for a classroom projector.

Large type, high contrast, few colours. The colours follow the lecture's
Figure 1.17 (right): observed points as circles, reprojections as dots.
"""

from __future__ import annotations

import html

from app.mathml import MATH_FONT_CSS

__all__ = ["COLORS", "RGB", "PAGE_CSS", "PRESENT_CSS", "SHARES", "canvas_share", "page_css", "esc",
           "fmt_num"]

COLORS = {
    "observed": "#1f4e9e",  # circles: the data
    "reprojected": "#d62728",  # dots: the estimate
    "residual": "#1b7f3b",  # residual vectors, magnified
    "outlier": "#e07b00",
    "influence": "#7b1fa2",  # rings: the points that pull the fit most
    "outside": "#8a8a8a",
    "unused": "#b8b8b8",
    "true_camera": "#1f2a44",
    "recovered_camera": "#e07b00",
    "error": "#b00020",
    "warning": "#8a5a00",
    "text": "#111111",
}

RGB = {k: tuple(int(v[i:i + 2], 16) for i in (1, 3, 5)) for k, v in COLORS.items()}

# The image view (app.views.image_view): the marks' colours and screen-pixel widths
# (non-scaling strokes), the words around the image in rem. --cl-img-h is the height the
# image's box may take: its panel's share of the window, less the tabs, axes and legend.
IMAGE_VIEW_CSS = f"""
.cl-imageview {{ font-size: 0.9rem; --cl-img-h: calc(var(--cl-split-share) * 100vh - 9.0rem); }}
.cl-imgframe {{ padding: 1.45em 0.4em 0.2em 2.9em; }}
.cl-imgbox {{ position: relative; margin: 0 auto; aspect-ratio: var(--cl-aspect);
  container-type: inline-size; width: min(100%, calc(var(--cl-img-h) * var(--cl-aspect))); }}
.cl-imgbox svg {{ position: absolute; inset: 0; width: 100%; height: 100%; display: block;
  overflow: hidden; }}
.cl-m {{ fill: none; vector-effect: non-scaling-stroke; stroke-linecap: round; }}
.cl-m-frame {{ fill: #ffffff; stroke: #222; stroke-width: 1.5px;
  vector-effect: non-scaling-stroke; }}
.cl-m-observed {{ stroke: {COLORS["observed"]}; stroke-width: 1.4px; }}
/* A dot about half an observed circle's width (1.3 % of the box): the circles scale with
   the image. */
.cl-m-dot {{ stroke: {COLORS["reprojected"]}; stroke-width: clamp(2px, 0.7cqi, 4.5px); }}
.cl-m-residual {{ stroke: {COLORS["residual"]}; stroke-width: 1.6px; }}
.cl-m-outlier {{ stroke: {COLORS["outlier"]}; stroke-width: 2.5px; }}
.cl-m-influence {{ stroke: {COLORS["influence"]}; stroke-width: 2.6px; stroke-dasharray: 7 3; }}
.cl-m-outside {{ stroke: {COLORS["outside"]}; stroke-width: 1.4px; }}
.cl-m-unused {{ stroke: {COLORS["unused"]}; stroke-width: 1.2px; }}
.cl-ax {{ position: absolute; white-space: nowrap; line-height: 1.1; color: #222; }}
.cl-ax-top {{ transform: translate(-0.2em, -115%); }}
.cl-ax-top.cl-ax-mid {{ transform: translate(-50%, -115%); }}
.cl-ax-top.cl-ax-end {{ transform: translate(calc(-100% + 0.2em), -115%); }}
.cl-ax-left {{ transform: translate(calc(-100% - 0.3em), -50%); }}
.cl-rms {{ position: absolute; top: 6%; right: 6%; padding: 0.1em 0.45em; font-size: 1.2em;
  font-weight: 700; background: rgba(255, 255, 255, 0.88); border: 1px solid #222; color: #111; }}
.cl-legend {{ display: flex; flex-wrap: wrap; column-gap: 1.1em; row-gap: 0; line-height: 1.35;
  padding-left: 2.9em; }}
.cl-legend-counts {{ color: #222; font-size: 0.92em; }}
"""

# The page's layout in shares of the window (viser 1.1.1 sizes docked panels in pixels only: its
# set_width is px, and a column's split follows its weights). The docked regions and the canvas
# between them are sized here with !important over viser's inline pixel styles; a region the
# user has minimised keeps viser's own size. The left column: the image view (a share
# --cl-split-share of the height) over the derivation.
# Shares of the window: (left column, controls), and the image view's share of the left column's
# height; the 3D view has the rest of the width. Normal and presentation mode.
SHARES = {False: (0.44, 0.25, 0.68), True: (0.46, 0.27, 0.70)}


def canvas_share(present: bool = False) -> float:
    """The 3D view's share of the window's width."""
    left, right, _ = SHARES[present]
    return 1.0 - left - right


def _share_vars(present: bool) -> str:
    left, right, split = SHARES[present]
    return (f":root {{ --cl-left: {100 * left:g}vw; --cl-right: {100 * right:g}vw; "
            f"--cl-split-share: {split:g}; }}")


LAYOUT_CSS = _share_vars(False) + """
[data-dock-region=left]:not(:has([data-dock-collapsed])) { width: var(--cl-left) !important; }
[data-dock-region=right]:not(:has([data-dock-collapsed])) { width: var(--cl-right) !important; }
[data-dock-region]:not(:has([data-dock-collapsed])) div:has(> [data-dock-column])
  { width: 100% !important; }
[data-dock-root]:not(:has([data-dock-region=left]
  [data-dock-collapsed])):has([data-dock-region=left])
  > div:first-child { left: var(--cl-left) !important; }
[data-dock-root]:not(:has([data-dock-region=right]
  [data-dock-collapsed])):has([data-dock-region=right])
  > div:first-child { right: var(--cl-right) !important; }
/* viser's shadows beside the docked regions keep its pixel widths: hidden. */
[data-dock-root] > div:not([data-dock-region]):not(:first-child):not(:has(*)) { display: none; }
[data-calib=derivation], [data-calib=results],
[data-calib=homework] { container-type: inline-size; }
/* The docked panel's vertical scroll bar lies over the content's right edge (Mantine's
   ScrollArea, about 13 px): the results keep clear of it, so that their last column (± 1 σ) is
   never under it. */
[data-calib=results], [data-calib=opencv] { padding-right: 0.9rem; }
/* On stage, the panels' drag grips go (a panel is chosen with the stage's buttons). */
[data-dock-region=left] [data-dock-griphandle] { display: none !important; }
/* A narrow formula (a matrix) beside its step's numbers when the panel is wide (app.mathml's fitter
   marks the step): more steps in sight. */
[data-calib=derivation] .cl-step.cl-beside { display: grid;
  grid-template-columns: max-content minmax(0, 1fr); column-gap: 1.2em; align-items: start; }
[data-calib=derivation] .cl-step.cl-beside > :not(math):not(table.cl-vals) { grid-column: 1 / -1; }
[data-calib=derivation] .cl-step.cl-beside > math { grid-column: 1; margin: 0.1em 0; }
[data-calib=derivation] .cl-step.cl-beside > table.cl-vals { grid-column: 2; }
/* Seven values or more (refine's start: fifteen numbers) in columns, not one tall column. */
[data-calib=derivation] table.cl-vals:has(> tbody > tr:nth-child(7)) > tbody { display: grid;
  grid-template-columns: repeat(auto-fill, minmax(12em, 1fr)); column-gap: 1em; }
[data-calib=derivation] table.cl-vals:has(> tbody > tr:nth-child(7)) > tbody > tr { display: flex; }
[data-calib=derivation] table.cl-vals:has(> tbody > tr:nth-child(7)) > tbody > tr > th { flex: none;
  width: 6.5em; }
[data-calib=derivation] table.cl-vals:has(> tbody > tr:nth-child(7)) > tbody > tr > td { flex: 1;
  min-width: 0; }
[data-calib=derivation] h3 .cl-options { font-weight: 400; font-size: 0.75em; }
[data-calib=status] .cl-moment { font-size: 0.9em; }
[data-calib=status] .cl-note, [data-calib=derivation] .cl-step > .cl-note { font-size: 0.85em;
  line-height: 1.3; }
[data-calib=derivation] table.cl-vals { line-height: 1.25; }
/* The experiment's figure fits its panel on stage: no scrolling to its bottom row. */
[data-dock-leaf]:has([data-stage-panel=experiment]) img { max-height: calc(100vh - 17rem);
  width: auto !important; max-width: 100%; margin: 0 auto; display: block; object-fit: contain; }
.cl-stage-head { font-weight: 700; margin: 0.1em 0 -0.3em; }
.cl-stage-head span { font-weight: 400; color: #333; }
/* The experiment's full-size window: most of the screen instead of Mantine's 440 px. */
.mantine-Modal-content:has([data-calib=experiment-full]) { flex: 0 0 min(94vw, 1500px) !important;
  max-width: 94vw !important; }
.cl details.cl-intro > summary { cursor: pointer; font-weight: 700; font-size: 1.0rem;
  padding: 0.2em 0; }
.cl details.cl-intro[open] > summary { margin-bottom: 0.2em; }
"""

# Presentation mode (a toggle in the page, ``calib-lab serve --present``): for the back row of a
# lecture hall. The image view's words at least 19 px, its dots 7 px, the derivation larger,
# the image column wider.
PRESENT_CSS = _share_vars(True) + """
html { font-size: 20px; }
.cl-imageview { font-size: 20px; --cl-img-h: calc(var(--cl-split-share) * 100vh - 10.4rem); }
.cl-imgframe { padding-left: 3.1em; }
.cl-legend { padding-left: 0.4em; }
.cl-legend-counts { font-size: 1em; }
.cl-m-dot { stroke-width: clamp(5px, 0.75cqi, 8px); }
.cl-m-observed { stroke-width: 2px; }
.cl-m-residual { stroke-width: 2.6px; }
.cl-m-frame { stroke-width: 2px; }
.cl-m-influence { stroke-width: 3px; }
[data-calib=derivation] { font-size: 1rem; }
/* What a back row reads in viser's own controls: labels, values, buttons, tab and panel names. */
[data-dock-root] label, [data-dock-root] input, [data-dock-root] button,
[data-dock-root] [data-dock-tab], [data-dock-root] [data-dock-tab] *,
[data-dock-root] .mantine-Select-input, .mantine-Select-option, .mantine-Combobox-option,
[data-dock-root] summary, [data-dock-root] .mantine-Text-root,
[data-dock-root] .mantine-Button-label, [data-dock-root] legend, [data-dock-root] legend *,
[data-dock-region=right] p, .cl table:not(.cl-mat), .cl table:not(.cl-mat) > * > tr > td,
.cl table:not(.cl-mat) > * > tr > th, .cl table.cl-vals .cl-num
  { font-size: 20px !important; }
[data-dock-root] button { height: auto !important; min-height: 1.9em; padding-top: 0.15em;
  padding-bottom: 0.15em; }
[data-dock-root] input { height: auto !important; min-height: 1.7em; }
"""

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
.cl .cl-error { color: #b00020; font-weight: 700; border-left: 4px solid #b00020;
  padding: 0.2em 0.5em; background: #fff0f2; margin: 0.3em 0; }
.cl .cl-moment { border-left: 4px solid #8a5a00; background: #fff8e6; padding: 0.2em 0.5em;
  margin: 0.3em 0; }
.cl .cl-ok { color: #1b5e20; }
.cl .cl-step { border-top: 1px solid #ccc; padding: 0.35em 0 0.45em; }
.cl .cl-eq { display: inline-block; min-width: 4.2em; font-weight: 700; color: #1f4e9e; }
.cl .cl-note { font-style: italic; color: #444; margin: 0.2em 0; }
.cl-held { position: relative; }
.cl-held > .cl-held-body { opacity: 0.35; }
.cl-held > .cl-held-note { position: sticky; top: 0; height: 0; z-index: 1; margin: 0;
  overflow: visible; }
.cl-held > .cl-held-note > span { display: block; padding: 0.2em 0.5em; margin-top: 0.3em;
  font-style: italic; color: #222; background: rgba(255, 255, 255, 0.9); text-align: center; }
.cl table { border-collapse: collapse; }
.cl table.cl-vals { width: 100%; table-layout: fixed; }
.cl table.cl-vals td, .cl table.cl-vals th { padding: 0.05em 0.5em 0.05em 0; vertical-align: top;
  text-align: left; }
.cl table.cl-vals th { font-weight: 600; width: 8.5em; overflow-wrap: anywhere; }
.cl .cl-num { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.92em; }
.cl table.cl-mat td { padding: 0 0.45em; text-align: right;
  font-family: 'DejaVu Sans Mono', monospace; font-size: 0.85em; white-space: nowrap; }
.cl table.cl-mat { border-left: 2px solid #333; border-right: 2px solid #333; }
.cl .cl-min { color: #b00020; font-weight: 700; }
.cl table.cl-results { width: 100%; }
.cl table.cl-results th, .cl table.cl-results td { padding: 0.15em 0.4em;
  border-bottom: 1px solid #ddd; text-align: right; }
.cl table.cl-results th:first-child, .cl table.cl-results td:first-child { text-align: left; }
.cl table.cl-results td { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.95em; }
.cl .cl-big { font-size: 1.25rem; font-weight: 700; }
"""
    + MATH_FONT_CSS
    + "\nmath[display=block] { font-size: 1.12em; margin: 0.25em 0; overflow-x: auto; "
      "overflow-y: hidden; }\n"
    + IMAGE_VIEW_CSS
    + LAYOUT_CSS
)


def page_css(present: bool = False) -> str:
    """The page's ``<style>`` content: the classroom CSS, plus presentation mode's
    when ``present``."""
    return PAGE_CSS + (PRESENT_CSS if present else "")


def esc(text: object) -> str:
    """HTML-escape anything shown in the page (file names, messages)."""
    return html.escape(str(text), quote=True)


def fmt_num(x: float | None, digits: int = 6) -> str:
    """A number for a table: ``digits`` significant digits, '—' for none."""
    if x is None:
        return "—"
    return f"{x:.{digits}g}"
