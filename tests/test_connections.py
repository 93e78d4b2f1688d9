"""Who may open a websocket to a real lab server: a page of this server (its Origin), within the caps.

A real :class:`app.server.LabServer` on 127.0.0.1 and websockets clients that
send the ``Origin`` a browser would: a foreign page gets no handshake (no 101:
403 and one line), the server's own names and ``--allow-origin`` do, and a
client without an Origin (a program, as the benchmark's) does too.
"""

from __future__ import annotations

import socket

import pytest
import websockets.sync.client
from websockets.exceptions import InvalidStatus

from app.bench.headless_client import HeadlessClient
from app.connections import Admission
from app.server import LabServer
from app.viser_private import WEBSOCKET_SUBPROTOCOL, viewer_camera_message

from waiting import until

ALLOWED_PROXY = "https://lab.example.edu"


@pytest.fixture(scope="module")
def server():
    srv = LabServer(host="127.0.0.1", port=0, compute_workers=0, allowed_origins=[ALLOWED_PROXY])
    try:
        yield srv
    finally:
        srv.stop()


def _open(port: int, origin: str | None, host: str = "127.0.0.1"):
    return websockets.sync.client.connect(f"ws://{host}:{port}", origin=origin, subprotocols=[WEBSOCKET_SUBPROTOCOL],
                                          max_size=None, compression=None, proxy=None, open_timeout=30)


def _refusal(port: int, origin: str | None) -> InvalidStatus:
    with pytest.raises(InvalidStatus) as caught:
        _open(port, origin).close()
    return caught.value


@pytest.mark.parametrize("origin", ["http://evil.example.com", "https://evil.example.com:{port}",
                                    "http://127.0.0.1:{other}", "http://localhost.evil.example.com:{port}",
                                    "null", "file://", "http://10.1.2.3:{port}"])
def test_a_foreign_origin_gets_no_handshake(server, origin):
    port = server.port
    before = len(server.labs)
    refused = _refusal(port, origin.format(port=port, other=port + 1))
    assert refused.response.status_code == 403
    line = refused.response.body.decode()
    assert line.startswith("Calib Lab: a page of") and line.count("\n") == 1, line
    assert len(server.labs) == before


@pytest.mark.parametrize("origin", ["http://127.0.0.1:{port}", "http://localhost:{port}", "http://[::1]:{port}",
                                    f"http://{socket.gethostname()}:{{port}}", ALLOWED_PROXY])
def test_a_page_of_this_server_or_an_allowed_origin_connects(server, origin):
    before = set(server.labs)
    ws = _open(server.port, origin.format(port=server.port))
    try:
        ws.send(viewer_camera_message())
        until(lambda: set(server.labs) - before, "a lab for the page")
    finally:
        ws.close()


def test_a_program_without_an_origin_connects(server):
    """Browsers always send an Origin; a client without one is a program (the benchmark's headless clients)."""
    before = set(server.labs)
    client = HeadlessClient(server.port)
    try:
        until(lambda: set(server.labs) - before, "a lab for the headless client")
    finally:
        client.close()


def test_an_address_is_allowed_only_as_the_host_the_browser_connected_to():
    """A classroom opens http://10.0.0.5:8080: its page's Origin is the Host it connected to. A name is not enough."""
    gate = Admission(host="0.0.0.0")
    assert gate.origin_refusal("http://10.0.0.5:8080", "10.0.0.5:8080", 8080) is None
    assert gate.origin_refusal("http://[fe80::1]:8080", "[fe80::1]:8080", 8080) is None
    assert gate.origin_refusal("http://10.0.0.6:8080", "10.0.0.5:8080", 8080) is not None
    assert gate.origin_refusal("http://10.0.0.5:9090", "10.0.0.5:9090", 8080) is not None  # another port
    # DNS rebinding: a foreign name pointed at this machine has Origin == Host, and is still refused.
    assert gate.origin_refusal("http://rebind.example.com:8080", "rebind.example.com:8080", 8080) is not None
    assert Admission(host="lab-host.local").origin_refusal("http://LAB-HOST.local:8080", "x", 8080) is None


def test_a_bad_allow_origin_is_one_error_line(capsys):
    from app.cli.main import main

    for url in ("ftp://lab.example.edu", "not a url", "http://:80", "http://lab.example.edu:99999"):
        assert main(["serve", "--port", "0", "--allow-origin", url]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: --allow-origin"), err


def test_websockets_own_serve_is_back_once_the_server_is_built(server):
    """The handshake check wraps websockets' serve only while viser builds its server (app.viser_private)."""
    import websockets.asyncio.server as ws_server

    assert ws_server.serve.__module__ == "websockets.asyncio.server" and isinstance(ws_server.serve, type)


def test_a_browser_that_leaves_while_its_lab_is_built_leaves_no_lab_behind(server):
    """viser runs connect and disconnect callbacks in its thread pool: a quick leaver's lab was kept for good."""
    before = set(server.labs)
    for _ in range(12):
        ws = _open(server.port, None)
        ws.send(viewer_camera_message())
        ws.close()
    until(lambda: not set(server.labs) - before, "every quick leaver's lab to be closed")
