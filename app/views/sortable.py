"""Tables sorted by a click on a column's heading (again: the other way), in the page.

A table opts in with ``data-sortable="NAME"`` and its headings from :func:`heading_cells`;
its rows to sort carry ``data-sort-row``, a cell may carry ``data-key`` (a number to sort
by instead of its text). The order chosen is kept in the page per table name and applied
again whenever the page changes (:data:`SORTABLE_HTML`, once per page), so a table that
the server sends anew (a live class table) keeps its order. viser sets HTML with
innerHTML: the headings' ``onclick`` and an ``<img onerror>`` run, a ``<script>`` would not.

>>> "onclick" in heading_cells(["name"])
True
"""

from __future__ import annotations

import html

__all__ = ["SORTABLE_HTML", "heading_cells"]

_APPLY_JS = ("if(!window.__calibLabSort){window.__calibLabSort={};var busy=0;"
             "window.__calibLabSortApply=function(){busy=0;"
             "document.querySelectorAll('table[data-sortable]').forEach(function(t){"
             "var s=window.__calibLabSort[t.dataset.sortable];if(!s)return;"
             "var r=Array.from(t.querySelectorAll('tr[data-sort-row]'));"
             "var key=function(e){var c=e.cells[s[0]];return c?(c.dataset.key||c.textContent):''};"
             "var sorted=r.slice().sort(function(a,b){"
             "var x=key(a),y=key(b),nx=parseFloat(x),ny=parseFloat(y);"
             "return s[1]*((isNaN(nx)||isNaN(ny))?x.localeCompare(y):nx-ny)});"
             "if(sorted.some(function(e,i){return e!==r[i]}))"
             "sorted.forEach(function(e){e.parentNode.appendChild(e)})})};"
             "new MutationObserver(function(){if(!busy){busy=1;"
             "requestAnimationFrame(window.__calibLabSortApply)}})"
             ".observe(document.body,{childList:true,subtree:true});}")
SORTABLE_HTML = (f'<img alt="" src="data:," style="display:none" data-calib="sortable" '
                 f'onerror="{html.escape(_APPLY_JS)}">')
_CLICK_JS = ("var t=this.closest('table[data-sortable]'),n=t.dataset.sortable,"
             "s=(window.__calibLabSort||{})[n];if(window.__calibLabSort){window.__calibLabSort[n]="
             "[this.cellIndex,s&&s[0]===this.cellIndex?-s[1]:1];window.__calibLabSortApply()}")


def heading_cells(names) -> str:
    """``<th>`` cells, one per name (escaped), each sorting its table by its column when clicked."""
    return "".join(f'<th style="cursor:pointer" title="sort by {html.escape(str(n))}" '
                   f'onclick="{html.escape(_CLICK_JS)}">{html.escape(str(n))} ⇅</th>'
                   for n in names)
