"""Who may open a websocket to the lab: a page of this server (its Origin).

Checked in the opening handshake, before the connection is accepted (HTTP 101)
and before viser spends anything on it (:func:`app.viser_private.gated_handshakes`
calls :meth:`Admission.check` for every HTTP request):

- **Origin.** A browser names, in the ``Origin`` header of a websocket
  handshake, the page that opens it. Unchecked, any web page the lecturer
  opens could drive a lab on ``127.0.0.1`` (and read what it sends). Allowed:
  a page of this server, i.e. an Origin whose port is the port connected to
  and whose host is one of the server's names (``127.0.0.1``, ``localhost``,
  ``::1``, the ``--host`` value, the machine's host name and its full name),
  or an address (an IP literal, as a classroom types ``http://10.0.0.5:8080``)
  equal to the host the browser connected to (its ``Host`` header: a page
  served by another machine has another address, and names, which a foreign
  DNS could point here, are not taken this way); and every origin given with
  ``calib-lab serve --allow-origin URL`` (a reverse proxy's address, say). A
  handshake *without* an Origin is allowed: browsers always send one, so it
  is a program (the benchmark's simulated browsers, a test, a script), which
  no web page can make the lecturer's browser be.

A refusal is an HTTP response with a one-line body (``Calib Lab: ...``) and
one warning in the log per kind of refusal.

>>> gate = Admission(host="127.0.0.1")
>>> gate.origin_refusal("http://localhost:8080", "localhost:8080", 8080) is None
True
>>> gate.origin_refusal("http://evil.example.com", "127.0.0.1:8080", 8080)
'a page of http://evil.example.com may not open this lab (only pages of this server)'
"""

from __future__ import annotations

import http
import ipaddress
import logging
import socket
import urllib.parse
from collections import Counter
from collections.abc import Iterable

from calib.errors import CalibError

__all__ = ["Admission", "normalized_origin"]

log = logging.getLogger(__name__)

_DEFAULT_PORTS = {"http": 80, "https": 443}
_WILDCARDS = ("", "0.0.0.0", "::")


def normalized_origin(url: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of an origin or a URL (``http://Lab.example:80/x`` -> http, lab.example, 80).

    Raises
    ------
    CalibError
        Not an ``http``/``https`` URL with a host (a one-line message).
    """
    try:
        parts = urllib.parse.urlsplit(str(url).strip())
        port = parts.port
    except ValueError:
        raise CalibError(f"--allow-origin {str(url)[:60]!r}: not a URL (e.g. http://lab.example.edu:8080)") from None
    if parts.scheme not in _DEFAULT_PORTS or not parts.hostname:
        raise CalibError(f"--allow-origin {str(url)[:60]!r}: expected http:// or https:// and a host "
                         "(e.g. http://lab.example.edu:8080)")
    return parts.scheme, parts.hostname.lower(), port if port is not None else _DEFAULT_PORTS[parts.scheme]


def _host_of(host_header: str | None) -> str | None:
    """The host part of a ``Host`` header (``10.0.0.5:8080``, ``[::1]:8080``), lower-cased."""
    if not host_header:
        return None
    try:
        return urllib.parse.urlsplit("//" + host_header.strip()).hostname
    except ValueError:
        return None


def _is_address(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _own_names(host: str) -> frozenset[str]:
    names = {"127.0.0.1", "localhost", "::1", socket.gethostname(), socket.getfqdn()}
    if host not in _WILDCARDS:
        names.add(host)
    return frozenset(n.lower() for n in names if n)


class Admission:
    """The handshake's checks for one server: Origin and connection counts.

    Parameters
    ----------
    host : str
        The address the server listens on (``--host``); a name of its own.
    allowed_origins : iterable of str
        More origins a page may have (``--allow-origin``), as URLs.
    """

    def __init__(self, *, host: str, allowed_origins: Iterable[str] = ()):
        self.names = _own_names(str(host))
        self.allowed = frozenset(normalized_origin(o) for o in allowed_origins)
        self._told: set[str] = set()
        self.refused: Counter[str] = Counter()

    def origin_refusal(self, origin: str | None, host_header: str | None, port: int) -> str | None:
        """Why a page of ``origin`` may not open a websocket on ``port`` (None: it may)."""
        if origin is None:
            return None  # not a browser: a program (see the module's docstring)
        try:
            scheme, host, origin_port = normalized_origin(origin)
        except CalibError:
            return f"a page of {origin[:60]} may not open this lab (not an http(s) origin)"
        if (scheme, host, origin_port) in self.allowed:
            return None
        if origin_port == port and (host in self.names or _is_address(host) and host == _host_of(host_header)):
            return None
        return f"a page of {origin[:60]} may not open this lab (only pages of this server)"

    def _refuse(self, connection, kind: str, status: http.HTTPStatus, why: str):
        self.refused[kind] += 1
        if kind not in self._told:
            self._told.add(kind)
            log.warning("calib-lab: refused a connection from %s: %s (%s; not logged again for this kind)",
                        _address(connection), why, int(status))
        return connection.respond(status, f"Calib Lab: {why}\n")

    def check(self, connection, request):
        """websockets' ``process_request``: a refusal (an HTTP response) or None (go on).

        ``connection`` and ``request`` are websockets' ``ServerConnection`` and
        ``Request``; runs on the server's event loop for every HTTP request.
        """
        if request.headers.get("Upgrade", "").lower() == "websocket":
            port = connection.local_address[1]
            why = self.origin_refusal(request.headers.get("Origin"), request.headers.get("Host"), port)
            if why is not None:
                return self._refuse(connection, "origin", http.HTTPStatus.FORBIDDEN, why)
        return None


def _address(connection) -> str:
    try:
        return str(connection.remote_address[0])
    except (TypeError, IndexError, AttributeError, OSError):
        return "an unknown address"
