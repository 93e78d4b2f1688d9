"""The status line under the image: the error (if any) and the teaching moments, in words."""

from __future__ import annotations

from app.lab.result import LabResult

from .html_view import HtmlViewHandles, build_html, show
from .style import esc

__all__ = ["build", "update", "render_html"]

NAME = "status"  # its key in LabResult.prerendered (app.views.pages)


def build(gui) -> HtmlViewHandles:
    return build_html(gui, "status", "")


def render_html(result: LabResult) -> str:
    parts = []
    moments = list(result.moments)
    if result.error and result.derivation is None and moments:
        # a failure that teaches: its plain sentence first, in the error's place; the method's own
        # words after
        parts.append(f'<p class="cl-error" data-calib="error-why">{esc(moments.pop(0))}</p>')
        parts.append('<p class="cl-note" data-calib="error">The method says: '
                     f'{esc(result.error)}</p>')
    elif result.error:
        parts.append(f'<p class="cl-error" data-calib="error">{esc(result.error)}</p>')
    if (result.error and result.derivation is None and result.observed_px is not None
            and len(result.observed_px)):
        parts.append('<p class="cl-note" data-calib="no-estimate">No estimate: the image shows the '
                     'observed dots only.</p>')
    if result.state.use_file and result.true_camera is None:
        parts.insert(0, '<p class="cl-note" data-calib="data-mode">Calibrating from the '
                        f'{esc(result.source)}: real correspondences, no true camera to compare '
                        'with; the residuals are the evidence.</p>')
    # A radial share without distortion to explain is a remark, not a warning: no box around it.
    parts += [f'<p class="{"cl-note" if _remark(m, result) else "cl-moment"}" '
              f'data-calib="moment">{esc(m)}</p>'
              for m in moments]
    return (f'<div class="cl" data-calib="status" data-moments="{len(result.moments)}">'
            + "".join(parts) + "</div>")


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    # rendered in a compute worker, or here
    show(handles, result.prerendered.get(NAME) or render_html(result))


def _remark(moment: str, result) -> bool:
    """The residuals' radial share when the true camera has no distortion (nothing is wrong)."""
    camera = result.true_camera
    return camera is not None and not any(camera.kappa) and moment.startswith("The residuals are ")
