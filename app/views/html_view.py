"""What the HTML views share: one ``add_html`` handle, resent only when its content changes.

A view that a draft (``LabResult.draft``: a control moving) does not redo is
*held*: its last content stays, dimmed under one line that says it belongs
to the last resting setting, until the full result replaces it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["HtmlViewHandles", "build_html", "show", "hold", "show_or_hold", "HELD_NOTE"]

HELD_NOTE = "For the last setting at rest: redrawn when the control stops moving."


@dataclass
class HtmlViewHandles:
    html: object  # viser GuiHtmlHandle
    last: str = ""
    held: bool = False


def build_html(gui, data_calib: str, placeholder: str = "starting…") -> HtmlViewHandles:
    """An HTML view in the current container of ``gui``, marked ``data-calib`` for tests and
    styles."""
    return HtmlViewHandles(gui.add_html(f'<div class="cl" data-calib="{data_calib}">'
                                        f'{placeholder}</div>'))


def show(handles: HtmlViewHandles, content: str) -> None:
    """Send ``content`` unless the browser already has it (an unchanged view costs nothing)."""
    if content != handles.last or handles.held:
        handles.html.content = content
        handles.last = content
        handles.held = False


def hold(handles: HtmlViewHandles) -> None:
    """Keep what is shown, marked as the last resting setting's (sent once per drag; nothing shown:
    nothing to hold)."""
    if handles.held or not handles.last:
        return
    # The line overlays the content (no layout shift below the view when a drag starts or ends), and
    # sticks to the top of the panel while the view is scrolled under it (a long list is never
    # dimmed unexplained).
    handles.html.content = (f'<div class="cl cl-held" data-calib="held"><p class="cl-held-note">'
                            f'<span>{HELD_NOTE}</span></p>'
                            f'<div class="cl-held-body">{handles.last}</div></div>')
    handles.held = True


def show_or_hold(handles: HtmlViewHandles, result, name: str, render) -> None:
    """A view a draft does not redo: a draft holds it, a full result shows its content (prerendered
    or ``render``)."""
    if result.draft:
        hold(handles)
    else:
        # rendered in a compute worker, or here
        show(handles, result.prerendered.get(name) or render(result))
