"""The status line under the image: the error (if any) and the teaching moments, in words."""

from __future__ import annotations

from dataclasses import dataclass

from app.lab.compute import LabResult

from .style import esc

__all__ = ["StatusHandles", "build", "update", "render_html"]

NAME = "status"  # its key in LabResult.prerendered (app.views.pages)


@dataclass
class StatusHandles:
    html: object  # viser GuiHtmlHandle
    last: str = ""


def build(gui) -> StatusHandles:
    return StatusHandles(gui.add_html('<div class="cl" data-calib="status"></div>'))


def render_html(result: LabResult) -> str:
    parts = []
    if result.error:
        parts.append(f'<p class="cl-error" data-calib="error">{esc(result.error)}</p>')
    parts += [f'<p class="cl-moment" data-calib="moment">{esc(m)}</p>' for m in result.moments]
    return f'<div class="cl" data-calib="status" data-moments="{len(result.moments)}">' + "".join(parts) + "</div>"


def update(handles: StatusHandles, result: LabResult) -> None:
    content = result.prerendered.get(NAME) or render_html(result)  # rendered in a compute worker, or here
    if content != handles.last:
        handles.html.content = content
        handles.last = content
