"""Who may open a websocket to the lab: a page of this server (its Origin), and how many at once.

Checked in the opening handshake, before the connection is accepted (HTTP 101)
and before viser spends anything on it (:func:`app.viser_private.gated_handshakes`
calls :meth:`Admission.check` for every HTTP request):

- **Origin.** A browser names, in the ``Origin`` header of a websocket
  handshake, the page that opens it. Unchecked, any web page the lecturer
  opens could drive a lab on ``127.0.0.1`` (and read what it sends). Allowed:
  a page of this server, i.e. an Origin whose port is the port connected to
  and whose host is one of the server's names (``127.0.0.1``, ``localhost``,
  ``::1``, the ``--host`` value, the machine's host name),
  or an address (an IP literal, as a classroom types ``http://10.0.0.5:8080``)
  equal to the host the browser connected to (its ``Host`` header: a page
  served by another machine has another address, and names, which a foreign
  DNS could point here, are not taken this way); and every origin given with
  ``calib-lab serve --allow-origin URL`` (a reverse proxy's address, say). A
  handshake *without* an Origin is allowed: browsers always send one, so it
  is a program (the benchmark's simulated browsers, a test, a script), which
  no web page can make the lecturer's browser be.
- **Connections.** At most ``max_connections`` websockets at once, and at most
  ``max_per_address`` from one address: a class of about 40 with a browser
  each, the lecturer's tabs and reloads, and a margin (100 and 16 by default;
  ``calib-lab serve --max-connections N --max-connections-per-address N``).
  Beyond them the handshake is refused with 503 (the lab is full) or 429
  (this address has enough), before a lab is built for it. The page itself
  (``/``) is refused the same way while its websocket would be, so that a
  browser shows the line instead of a page that never connects.

A refusal is an HTTP response with a one-line body (``Calib Lab: ...``) and
one warning in the log per kind of refusal.

>>> gate = Admission(host="127.0.0.1")
>>> gate.origin_refusal("http://localhost:8080", "localhost:8080", 8080) is None
True
>>> gate.origin_refusal("http://evil.example.com", "127.0.0.1:8080", 8080)
'a page of http://evil.example.com may not open this lab (only pages of this server)'
"""

from __future__ import annotations

import asyncio
import http
import ipaddress
import logging
import socket
import threading
import urllib.parse
from collections import Counter
from collections.abc import Iterable

from calib.errors import CalibError

__all__ = ["Admission", "normalized_origin", "MAX_CONNECTIONS", "MAX_CONNECTIONS_PER_ADDRESS"]

log = logging.getLogger(__name__)

# A class of ~40 browsers, the lecturer's tabs, reloads in flight, and a margin.
MAX_CONNECTIONS = 100
# One student's tabs and reloads (a lecturer on the server's own machine opens a few more).
MAX_CONNECTIONS_PER_ADDRESS = 16
_DEFAULT_PORTS = {"http": 80, "https": 443}
_PAGES = ("/", "/index.html")
_WILDCARDS = ("", "0.0.0.0", "::")


def normalized_origin(url: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of an origin: ``http://Lab.example/x`` -> http, lab.example, 80.

    Raises
    ------
    CalibError
        Not an ``http``/``https`` URL with a host (a one-line message).
    """
    try:
        parts = urllib.parse.urlsplit(str(url).strip())
        port = parts.port
    except ValueError:
        raise CalibError(f"--allow-origin {str(url)[:60]!r}: not a URL "
                         "(e.g. http://lab.example.edu:8080)") from None
    if parts.scheme not in _DEFAULT_PORTS or not parts.hostname:
        raise CalibError(f"--allow-origin {str(url)[:60]!r}: expected http:// or https:// "
                         "and a host "
                         "(e.g. http://lab.example.edu:8080)")
    port = port if port is not None else _DEFAULT_PORTS[parts.scheme]
    return parts.scheme, parts.hostname.lower(), port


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
    # The host name only: its full name (socket.getfqdn) can cost a DNS query; pass it with --host
    # or --allow-origin where students type it.
    names = {"127.0.0.1", "localhost", "::1", socket.gethostname()}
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
    max_connections, max_per_address : int
        Websockets open at once, overall and from one address.
    """

    def __init__(self, *, host: str, allowed_origins: Iterable[str] = (),
                 max_connections: int = MAX_CONNECTIONS,
                 max_per_address: int = MAX_CONNECTIONS_PER_ADDRESS):
        self.names = _own_names(str(host))
        self.allowed = frozenset(normalized_origin(o) for o in allowed_origins)
        self.max_connections, self.max_per_address = int(max_connections), int(max_per_address)
        self._lock = threading.Lock()  # the counts are read from other threads (tests, the bench)
        self._open: Counter[str] = Counter()
        self._told: set[str] = set()
        self._watchers: set[asyncio.Task] = set()  # the loop holds its tasks weakly only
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
        own = host in self.names or _is_address(host) and host == _host_of(host_header)
        if origin_port == port and own:
            return None
        return f"a page of {origin[:60]} may not open this lab (only pages of this server)"

    def open_connections(self, address: str | None = None) -> int:
        """Websockets open now: all, or those from ``address``."""
        with self._lock:
            return sum(self._open.values()) if address is None else self._open[address]

    def _full(self, address: str) -> tuple[http.HTTPStatus, str] | None:  # holds self._lock
        if sum(self._open.values()) >= self.max_connections:
            return (http.HTTPStatus.SERVICE_UNAVAILABLE,
                    f"the lab has its {self.max_connections} connections; try again in a minute")
        if self._open[address] >= self.max_per_address:
            return (http.HTTPStatus.TOO_MANY_REQUESTS,
                    f"{self.max_per_address} pages of the lab are open from {address}; "
                    "close one first")
        return None

    def _refuse(self, connection, kind: str, status: http.HTTPStatus, why: str):
        self.refused[kind] += 1
        if kind not in self._told:
            self._told.add(kind)
            log.warning("calib-lab: refused a connection from %s: %s (%s; not logged again for "
                        "this kind)",
                        _address(connection), why, int(status))
        return connection.respond(status, f"Calib Lab: {why}\n")

    def check(self, connection, request):
        """websockets' ``process_request``: a refusal (an HTTP response) or None (go on).

        ``connection`` and ``request`` are websockets' ``ServerConnection`` and
        ``Request``; runs on the server's event loop for every HTTP request.
        """
        upgrade = request.headers.get("Upgrade", "").lower() == "websocket"
        if upgrade:
            port = connection.local_address[1]
            headers = request.headers
            why = self.origin_refusal(headers.get("Origin"), headers.get("Host"), port)
            if why is not None:
                return self._refuse(connection, "origin", http.HTTPStatus.FORBIDDEN, why)
        elif request.path.partition("?")[0] not in _PAGES:
            return None  # the page's scripts and images: viser's
        address = _address(connection)
        with self._lock:
            full = self._full(address)
            if full is None and upgrade:
                self._open[address] += 1  # given back when the connection closes
        if full is not None:
            return self._refuse(connection, "full" if upgrade else "page", *full)
        if upgrade:
            watcher = asyncio.get_running_loop().create_task(
                self._give_back_when_closed(connection, address))
            self._watchers.add(watcher)
            watcher.add_done_callback(self._watchers.discard)
        return None

    async def _give_back_when_closed(self, connection, address: str) -> None:
        try:
            await connection.wait_closed()
        finally:
            with self._lock:
                self._open[address] -= 1
                if self._open[address] <= 0:
                    del self._open[address]


def _address(connection) -> str:
    try:
        return str(connection.remote_address[0])
    except (TypeError, IndexError, AttributeError, OSError):
        return "an unknown address"
