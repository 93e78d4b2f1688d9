"""What the HTML views share: one ``add_html`` handle, resent only when its content changes."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["HtmlViewHandles", "build_html", "show"]


@dataclass
class HtmlViewHandles:
    html: object  # viser GuiHtmlHandle
    last: str = ""


def build_html(gui, data_calib: str, placeholder: str = "starting…") -> HtmlViewHandles:
    """An HTML view in the current container of ``gui``, marked ``data-calib`` for tests and styles."""
    return HtmlViewHandles(gui.add_html(f'<div class="cl" data-calib="{data_calib}">{placeholder}</div>'))


def show(handles: HtmlViewHandles, content: str) -> None:
    """Send ``content`` unless the browser already has it (an unchanged view costs nothing)."""
    if content != handles.last:
        handles.html.content = content
        handles.last = content
