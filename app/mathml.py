"""LaTeX -> MathML for the page (viser's markdown renders no math; MathML inside HTML does).

Conversions are cached: a method's formulas are the same strings on every
update, only the numbers beside them change. With the Latin Modern Math font
(Debian's ``fonts-lmodern``) Chromium stretches brackets over matrices.

>>> "<math" in to_mathml(r"\\rho = \\epsilon/|\\mathbf{a}_3|")
True

Every formula is shown whole: :data:`FIT_HTML`, once in a page, shrinks a display
formula (and a matrix of numbers, ``table.cl-mat``) that is wider than its box to the
box's width, whenever the page changes, a panel or the window is resized or a font
arrives; CSS alone cannot size a box's type by its content.
"""

from __future__ import annotations

import functools
import html
import logging

import latex2mathml.converter

__all__ = ["to_mathml", "MATH_FONT_CSS", "FIT_HTML"]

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


# Shrinks each wide formula to its box (batched: every font reset, then every measure, then every
# size, so the page lays out twice per change whatever the number of formulas). Run from an image
# that fails to load: viser sets HTML with innerHTML, where a <script> would not run.
_FIT_JS = ("if(!window.__calibLabFit){window.__calibLabFit=1;var busy=0;"
           # a panel that changes width (a stage's change animates) fits its formulas again
           "var ro=window.ResizeObserver?new ResizeObserver(function(){later()}):null;"
           "var fit=function(){busy=0;if(ro)document.querySelectorAll('[data-dock-leaf]')"
           ".forEach(function(l){ro.observe(l)});var els=Array.from(document.querySelectorAll("
           "'math[display=block], table.cl-mat'))"
           ".filter(function(m){return m.offsetParent!==null});"
           "els.forEach(function(m){m.style.fontSize='';var s=m.parentElement;"
           "if(s.classList.contains('cl-step'))s.classList.remove('cl-beside')});"
           # a narrow formula of a wide step goes beside the step's numbers (CSS: .cl-beside)
           "var rem=parseFloat(getComputedStyle(document.documentElement).fontSize);"
           "els.map(function(m){var s=m.parentElement;return [s,s.classList.contains('cl-step')&&"
           "s.clientWidth>=44*rem&&m.tagName!=='TABLE'&&Array.from(m.children).reduce(function(w,c){"
           "return w+c.getBoundingClientRect().width},0)<=0.6*s.clientWidth&&"
           "s.querySelector(':scope > table.cl-vals')!==null&&"
           # seven values or more are set in columns over the step's width (CSS) instead
           "s.querySelectorAll(':scope > table.cl-vals > tbody > tr').length<7]})"
           ".forEach(function(a){"
           "if(a[1])a[0].classList.add('cl-beside')});"
           "var todo=els.map(function(m){var t=m.tagName==='TABLE',p=m.parentElement,"
           "avail=t?p.clientWidth-parseFloat(getComputedStyle(p).paddingLeft)"
           "-parseFloat(getComputedStyle(p).paddingRight):m.clientWidth;"
           "return [m,avail,m.scrollWidth,parseFloat(getComputedStyle(m).fontSize)]});"
           "todo.forEach(function(a){if(a[2]>a[1]+0.5&&a[1]>0){a[0].style.fontSize="
           "(a[3]*a[1]/a[2]*0.97).toFixed(2)+'px'}})};"
           "var later=function(){if(!busy){busy=1;requestAnimationFrame(fit)}};"
           "new MutationObserver(later).observe(document.body,{childList:true,subtree:true,"
           "characterData:true});window.addEventListener('resize',later);"
           # the math font arrives after the first formulas: their widths change without a mutation
           "if(document.fonts){document.fonts.addEventListener('loadingdone',later);"
           "document.fonts.ready.then(later)}later();}")
FIT_HTML = (f'<img alt="" src="data:," style="display:none" data-calib="fit-formulas" '
            f'onerror="{html.escape(_FIT_JS)}">')
