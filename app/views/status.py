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
    if result.error:
        parts.append(f'<p class="cl-error" data-calib="error">{esc(result.error)}</p>')
    parts += [f'<p class="cl-moment" data-calib="moment">{esc(m)}</p>' for m in result.moments]
    return f'<div class="cl" data-calib="status" data-moments="{len(result.moments)}">' + "".join(parts) + "</div>"


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    show(handles, result.prerendered.get(NAME) or render_html(result))  # rendered in a compute worker, or here
