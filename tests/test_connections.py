"""Who may open a websocket to a real lab server: a page of this server (its Origin), within caps.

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

from one_lab import a_new_lab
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
    return websockets.sync.client.connect(f"ws://{host}:{port}", origin=origin,
                                          subprotocols=[WEBSOCKET_SUBPROTOCOL], max_size=None,
                                          compression=None, proxy=None, open_timeout=30)


def _refusal(port: int, origin: str | None) -> InvalidStatus:
    with pytest.raises(InvalidStatus) as caught:
        _open(port, origin).close()
    return caught.value


@pytest.mark.parametrize("origin", ["http://evil.example.com", "https://evil.example.com:{port}",
                                    "http://127.0.0.1:{other}",
                                    "http://localhost.evil.example.com:{port}",
                                    "null", "file://", "http://10.1.2.3:{port}"])
def test_a_foreign_origin_gets_no_handshake(server, origin):
    port = server.port
    before = len(server.labs)
    refused = _refusal(port, origin.format(port=port, other=port + 1))
    assert refused.response.status_code == 403
    line = refused.response.body.decode()
    assert line.startswith("Calib Lab: a page of") and line.count("\n") == 1, line
    assert len(server.labs) == before


@pytest.mark.parametrize("origin", ["http://127.0.0.1:{port}", "http://localhost:{port}",
                                    "http://[::1]:{port}",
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
    """Browsers always send an Origin; a client without one is a program (the benchmark's)."""
    with a_new_lab(server, "a lab for the headless client"):
        pass


def test_an_address_is_allowed_only_as_the_host_the_browser_connected_to():
    """A classroom opens http://10.0.0.5:8080: its page's Origin is the Host it connected to.

    A name is not enough (a foreign DNS can point it here).
    """
    gate = Admission(host="0.0.0.0")
    assert gate.origin_refusal("http://10.0.0.5:8080", "10.0.0.5:8080", 8080) is None
    assert gate.origin_refusal("http://[fe80::1]:8080", "[fe80::1]:8080", 8080) is None
    assert gate.origin_refusal("http://10.0.0.6:8080", "10.0.0.5:8080", 8080) is not None
    # Another port: another server's page.
    assert gate.origin_refusal("http://10.0.0.5:9090", "10.0.0.5:9090", 8080) is not None
    # DNS rebinding: a foreign name pointed at this machine has Origin == Host, still refused.
    rebound = "rebind.example.com:8080"
    assert gate.origin_refusal(f"http://{rebound}", rebound, 8080) is not None
    named = Admission(host="lab-host.local")
    assert named.origin_refusal("http://LAB-HOST.local:8080", "x", 8080) is None


def test_a_bad_allow_origin_is_one_error_line(capsys):
    from app.cli.main import main

    for url in ("ftp://lab.example.edu", "not a url", "http://:80", "http://lab.example.edu:99999"):
        assert main(["serve", "--port", "0", "--allow-origin", url]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: --allow-origin"), err


def test_websockets_own_serve_is_back_once_the_server_is_built(server):
    """The check wraps websockets' serve only while viser builds its server (app.viser_private)."""
    import websockets.asyncio.server as ws_server

    assert ws_server.serve.__module__ == "websockets.asyncio.server"
    assert isinstance(ws_server.serve, type)


def test_a_browser_that_leaves_while_its_lab_is_built_leaves_no_lab_behind(server):
    """viser runs connect and disconnect callbacks in its thread pool.

    (Before: a lab whose browser left while it was built was kept for good.)
    """
    before = set(server.labs)
    for _ in range(12):
        ws = _open(server.port, None)
        ws.send(viewer_camera_message())
        ws.close()
    until(lambda: not set(server.labs) - before, "every quick leaver's lab to be closed")


# -- the connection caps ----------------------------------------------------------------------

ATTACKER = "127.0.0.2"  # the whole of 127/8 is this machine: another address for the same server


def _flood(port: int, n: int, seconds: float, conn) -> None:
    """In another process, from ATTACKER: up to ``n`` connections within ``seconds``, held open."""
    import time

    import websockets.sync.client
    from websockets.exceptions import InvalidStatus

    from app.viser_private import WEBSOCKET_SUBPROTOCOL, viewer_camera_message

    held, refused, failed = [], {}, 0
    deadline = time.monotonic() + seconds
    for _ in range(n):
        if time.monotonic() > deadline:
            break
        try:
            ws = websockets.sync.client.connect(f"ws://127.0.0.1:{port}",
                                                subprotocols=[WEBSOCKET_SUBPROTOCOL],
                                                compression=None, proxy=None, open_timeout=10,
                                                source_address=(ATTACKER, 0))
            ws.send(viewer_camera_message())
            held.append(ws)
        except InvalidStatus as exc:
            key = (exc.response.status_code, exc.response.body.decode())
            refused[key] = refused.get(key, 0) + 1
        except OSError:
            failed += 1
    tried = len(held) + failed + sum(refused.values())
    conn.send({"held": len(held), "refused": refused, "failed": failed, "tried": tried})
    conn.recv()
    for ws in held:
        ws.close()


@pytest.fixture(scope="module")
def capped():
    """A server with the default caps and three benign browsers (from 127.0.0.1), computed."""
    srv = LabServer(host="127.0.0.1", port=0, compute_workers=0)
    clients = []
    try:
        for n in (1, 2, 3):
            clients.append(HeadlessClient(srv.port))
            until(lambda: len(srv.labs) >= n, f"benign lab {n}")
        labs = [srv.labs[k] for k in sorted(srv.labs)]
        for lab in labs:
            assert lab.session.wait_idle(60)
        yield srv, clients, labs
    finally:
        for c in clients:
            c.close()
        srv.stop()


def _served(client, lab, alpha: float) -> None:
    from app.viser_private import control_id

    client.send_gui_update(control_id(lab.controls.inputs["alpha"]), alpha)
    def shown() -> bool:
        result = lab.session.last_result
        return result is not None and result.state.alpha == alpha

    until(shown, f"a benign lab to compute alpha = {alpha}")


def test_300_connections_in_10_s_are_capped_with_a_refusal_and_benign_ones_served(capped):
    import multiprocessing

    from app.connections import MAX_CONNECTIONS_PER_ADDRESS

    srv, clients, labs = capped
    ctx = multiprocessing.get_context("spawn")
    here, there = ctx.Pipe()
    child = ctx.Process(target=_flood, args=(srv.port, 300, 10.0, there), daemon=True)
    child.start()
    try:
        _served(clients[0], labs[0], 1111.0)  # while the flood comes
        assert here.poll(120), "the flood did not report"
        report = here.recv()
        assert report["tried"] >= 100, report  # a flood it was
        assert report["held"] == MAX_CONNECTIONS_PER_ADDRESS, report
        line = (f"Calib Lab: {MAX_CONNECTIONS_PER_ADDRESS} pages of the lab are open from "
                f"{ATTACKER}; close one first\n")
        assert report["refused"] == {(429, line): report["tried"] - report["held"]}, report
        assert len(srv.labs) <= MAX_CONNECTIONS_PER_ADDRESS + len(clients)
        # Benign browsers are served, and a new one still connects.
        _served(clients[1], labs[1], 1222.0)
        with a_new_lab(srv, "a new benign browser's lab"):
            pass
    finally:
        here.send("done")
        child.join(30)
        if child.is_alive():
            child.terminate()
    until(lambda: srv.admission.open_connections(ATTACKER) == 0,
          "the flood's connections to be given back")


def test_beyond_the_overall_cap_a_connection_and_the_page_are_refused_with_one_line():
    import http.client

    srv = LabServer(host="127.0.0.1", port=0, compute_workers=0, max_connections=3)
    held = []
    try:
        for k in range(3):  # three addresses, one each: the overall cap, not the address's
            held.append(websockets.sync.client.connect(
                f"ws://127.0.0.1:{srv.port}", subprotocols=[WEBSOCKET_SUBPROTOCOL],
                compression=None, proxy=None, open_timeout=30,
                source_address=(f"127.0.0.{10 + k}", 0)))
        with pytest.raises(InvalidStatus) as caught:
            _open(srv.port, None).close()
        assert caught.value.response.status_code == 503
        assert caught.value.response.body.decode() == \
            "Calib Lab: the lab has its 3 connections; try again in a minute\n"
        page = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
        page.request("GET", "/")
        response = page.getresponse()
        assert response.status == 503
        assert response.read().decode().startswith("Calib Lab: the lab has its 3")
        page.close()
        held.pop().close()
        until(lambda: srv.admission.open_connections() == 2, "a connection given back")
        _open(srv.port, None).close()  # a place again
    finally:
        for ws in held:
            ws.close()
        srv.stop()


@pytest.mark.parametrize("flag", ["--max-connections", "--max-connections-per-address"])
def test_a_cap_out_of_range_is_one_error_line(capsys, flag):
    from app.cli.main import main

    for value in ("0", "-5", "1000000"):
        assert main(["serve", "--port", "0", flag, value]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: {flag} must lie in 1..100000"), err
