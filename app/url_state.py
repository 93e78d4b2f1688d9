"""The lab's setting in the page's address (``/?alpha=1000&kappa1=-0.2``) and the browser's local
storage.

A reload keeps a student's setting, and a lecturer hands out a link that opens
one exact setting. viser 1.1.1 gives the server no page address: its client
opens the websocket at the address cut at its first ``?`` (so a ``#fragment``
without a ``?`` before it ends up in the websocket's URL, which the browser
refuses: the page never connects), and keeps the query string in the address
bar (it only removes its own ``websocket=`` there). Its HTML elements are set
with ``innerHTML`` and not sanitised: a ``<script>`` there does not run, an
``<img onerror>`` does. So:

- server -> browser: after every state, :func:`store_html` (an image that
  fails to load, ``src="data:,"``, no request) writes the setting into the
  address's query string (``history.replaceState``: no reload, no history
  entry) and into ``localStorage``;
- browser -> server, once when the page opens: :func:`restore_html` reads the
  query string (a link handed out) or else local storage (a reload), and types
  it into the text box labelled :data:`PASTE_LABEL`, whose callback sends it
  back like any control; the lab's boundary checks every value
  (:mod:`app.lab.boundary`).

Without JavaScript the same box still works by hand: it shows the current
setting's text, and a pasted one is applied.

The text holds the scene and the fields that differ from the scene's own
defaults; a points file is never in it (it is not in the address's reach).
After them come the page's own part, when it is not the default: presentation
mode (``present=1``) and the panel the user put on stage (``stage=derivation``,
:mod:`app.views.stage`); :func:`split_view` separates them from the lab's fields.

>>> from app.lab.state import LabState
>>> text = encode(LabState.from_scene("two-faces", alpha=1000.0, method="radial"))
>>> text
'scene=two-faces&alpha=1000&method=radial'
>>> decode("https://host/?" + text)
{'scene': 'two-faces', 'alpha': 1000.0, 'method': 'radial'}
>>> apply(LabState(), decode(text)).alpha
1000.0
>>> encode(LabState(), {"present": True, "stage": "derivation"})
'scene=two-faces&present=1&stage=derivation'
>>> split_view(decode("scene=corner&stage=3d"))
({'scene': 'corner'}, {'stage': '3d'})
"""

from __future__ import annotations

import dataclasses
import functools
import html
import json
import math
import urllib.parse

from calib.errors import CalibError

from .lab.state import LabState

__all__ = ["encode", "decode", "apply", "split_view", "store_html", "restore_html", "PASTE_LABEL",
           "STORAGE_KEY", "VIEW_FIELDS"]

PASTE_LABEL = "paste a setting"
STORAGE_KEY = "calib-lab-setting"
# Not part of a setting: a points file cannot travel in a link.
_NOT_SHARED = ("use_file",)
_FIELDS = {f.name: f for f in dataclasses.fields(LabState) if f.name not in _NOT_SHARED}
_MAX_TEXT = 2000  # a setting is a few hundred characters; more is not one
# The page's part of a setting (not the lab's state): presentation mode and the stage chosen.
VIEW_FIELDS = {"present": bool, "stage": str}


def _text(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):  # the shortest text that reads back as the same float
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
    return str(value)


# a class's followers all show the lecturer's state: encoded once per update
@functools.lru_cache(maxsize=256)
def _encode_state(state: LabState) -> str:
    base = LabState.from_scene(state.scene)
    pairs = [("scene", state.scene)] + [(name, getattr(state, name)) for name in _FIELDS
                                        if name != "scene"
                                        and getattr(state, name) != getattr(base, name)]
    return urllib.parse.urlencode([(k, _text(v)) for k, v in pairs], safe="-,")


def encode(state: LabState, view: dict | None = None) -> str:
    """``scene=..&field=value..``: the scene, the fields that differ from its defaults, then
    ``view``'s.

    ``view`` (the page's part: ``present``, ``stage``) adds presentation mode when on and a
    stage when one was chosen (not None).
    """
    text = _encode_state(state)
    view = view or {}
    extra = [("present", "1")] if view.get("present") else []
    extra += [("stage", str(view["stage"]))] if view.get("stage") else []
    return text + ("&" + urllib.parse.urlencode(extra, safe="-,") if extra else "")


def _typed(name: str, text: str):
    """``text`` as field ``name``'s type (the boundary then checks its range)."""
    kind = VIEW_FIELDS[name] if name in VIEW_FIELDS else type(getattr(LabState(), name))
    try:
        if kind is bool:
            if text not in ("0", "1", "true", "false"):
                raise ValueError(text)
            return text in ("1", "true")
        if kind is int:  # 1e400, 1.5, nan go on as numbers: the boundary refuses them with its line
            number = float(text)
            return int(number) if math.isfinite(number) and number.is_integer() else number
        return kind(text)
    except ValueError:
        raise CalibError(f"setting: {name}={text[:30]!r} is not a {kind.__name__}",
                         parameter=name) from None


def decode(text: str) -> dict:
    """The fields of a setting's text (or of a whole link: everything after '?' or '#'); one line
    for a bad one."""
    text = str(text).strip()
    if len(text) > _MAX_TEXT:
        raise CalibError(f"setting: {len(text)} characters is not a setting (at most {_MAX_TEXT})")
    for mark in ("?", "#"):
        text = text.split(mark, 1)[1] if mark in text else text
    out = {}
    for name, value in urllib.parse.parse_qsl(text, keep_blank_values=True, strict_parsing=False):
        if name not in _FIELDS and name not in VIEW_FIELDS:
            raise CalibError(f"setting: {name[:30]!r} is not a control of the lab")
        out[name] = _typed(name, value)
    if not out and text:
        raise CalibError(f"setting: {text[:40]!r} holds no 'name=value'")
    return out


def split_view(changes: dict) -> tuple[dict, dict]:
    """``changes`` as (the lab's fields, the page's: presentation mode and stage)."""
    return ({k: v for k, v in changes.items() if k not in VIEW_FIELDS},
            {k: v for k, v in changes.items() if k in VIEW_FIELDS})


def apply(state: LabState, changes: dict) -> LabState:
    """``state`` with a setting applied: its scene first (with that scene's camera), then its
    fields."""
    changes = split_view(changes)[0]
    scene = changes.get("scene", state.scene)
    rest = {k: v for k, v in changes.items() if k != "scene"}
    return state.with_scene(scene).replace(**rest) if "scene" in changes else state.replace(**rest)


def store_html(text: str) -> str:
    """An element that puts ``text`` in the address's query string and local storage (once
    restored)."""
    js = (f"if(window.__calibLabRestored!==undefined){{var s={json.dumps(text)};"
          f"try{{localStorage.setItem({json.dumps(STORAGE_KEY)},s)}}catch(e){{}}"
          "history.replaceState(null,'','?'+s);}")
    return (f'<img alt="" src="data:," style="display:none" data-calib="setting-store" '
            f'data-setting="{html.escape(text)}" onerror="{html.escape(js)}">')


def restore_html() -> str:
    """An element that, once, types the address's (or else the stored) setting into the paste
    box."""
    js = ("if(window.__calibLabRestored===undefined){"
          "var s=(location.search||'').slice(1);"
          f"if(!s){{try{{s=localStorage.getItem({json.dumps(STORAGE_KEY)})||''}}catch(e){{s=''}}}}"
          "window.__calibLabRestored=s;var n=0;"
          "var put=function(){var l=Array.from(document.querySelectorAll('label')).find("
          f"function(e){{return e.textContent.trim()==={json.dumps(PASTE_LABEL)}}});"
          "var i=null,e=l;"
          "for(var k=0;e&&!i&&k<4;k++){e=e.parentElement;i=e&&e.querySelector('input,textarea')}"
          "if(!i){if(n++<100){setTimeout(put,100)}return}"
          "var set=Object.getOwnPropertyDescriptor(window.HTMLInputElement.prototype,'value').set;"
          "set.call(i,s);i.dispatchEvent(new Event('input',{bubbles:true}));};"
          "if(s){put()}}")
    return ('<img alt="" src="data:," style="display:none" data-calib="setting-restore" '
            f'onerror="{html.escape(js)}">')
