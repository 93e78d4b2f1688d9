"""The lecturer's token: random, compared in constant time, never shown or logged in full.

viser 1.1.1 does not let the server see the page's address: its client strips
the query string before opening the websocket (``getDefaultServerFromUrl`` in
``viser/client/src/App.tsx``), and the websocket's own request is only on a
private attribute of the server. So the lecturer types the token into the
page's "lecturer token" box; the server compares it with
:func:`hmac.compare_digest` and, on a match, builds the lecturer panel in that
browser only.

>>> t = new_token()
>>> matches(t, t), matches(t, t[:-1] + "?"), matches(t, "")
(True, False, False)
>>> redacted(t).endswith("…")
True
"""

from __future__ import annotations

import hmac
import secrets

__all__ = ["new_token", "matches", "redacted", "TOKEN_BYTES", "MAX_TOKEN_CHARS"]

TOKEN_BYTES = 16  # 128 bits: guessing is hopeless, even without the rate limit on attempts
MAX_TOKEN_CHARS = 200  # a longer text is refused before it is compared


def new_token() -> str:
    """A fresh URL-safe token (``secrets.token_urlsafe``)."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def matches(given: object, token: str) -> bool:
    """Whether ``given`` is the token, in time independent of where they differ."""
    text = str(given or "").strip()
    if not text or len(text) > MAX_TOKEN_CHARS:
        return False
    return hmac.compare_digest(text.encode("utf-8"), token.encode("utf-8"))


def redacted(token: str) -> str:
    """The first four characters and an ellipsis: enough to tell two classes apart in a log."""
    return token[:4] + "…"
