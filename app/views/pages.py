"""The views' HTML of a result, rendered where the result was computed.

:func:`prerender` runs in a compute worker process (:class:`app.lab.pool.ComputePool`)
right after :func:`app.lab.compute.compute`: the image view's SVG, the status,
the derivation and the results table are pure functions of the result, so the
server process only sends the strings (about 1.2 ms of its one GIL less per
update). Rendered in the server instead: in a class of 30 followers the
server's CPU per lecturer update 29 against 14-17 ms, the broadcast's per
round 23 against 3 ms (``app.bench.classroom.follow_drag``); under the 30-client
soak it rose 26 % with the old pool and fell 4.5 % with today's (``calib-lab
bench --only machinery``): it earns its place in a class. Each view's ``update`` uses
``result.prerendered[NAME]`` when present
and renders itself otherwise; both give the same string.
"""

from __future__ import annotations

from app.lab.compute import LabResult

from . import derivation_panel, image_view, influence_table, instruments_view, results_table, status

__all__ = ["prerender"]

_RENDERERS = {
    image_view.NAME: image_view.render_svg,
    status.NAME: status.render_html,
    derivation_panel.NAME: derivation_panel.render_html,
    results_table.NAME: results_table.render_html,
    influence_table.NAME: influence_table.render_html,
    instruments_view.NAME: instruments_view.render_html,
}
# What a draft (a control moving) leaves as it was: the views hold their last resting content.
_NOT_IN_DRAFTS = frozenset({influence_table.NAME, instruments_view.NAME})


def prerender(result: LabResult) -> dict[str, str]:
    """View name -> content for ``result`` (a draft's without the views it holds)."""
    return {name: render(result) for name, render in _RENDERERS.items()
            if not (result.draft and name in _NOT_IN_DRAFTS)}
