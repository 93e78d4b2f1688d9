"""The 4 MB cap on a browser's message holds from a connection's first byte (issue 28, item 4).

Before, viser's own limit (50 MB) held until a browser's lab was built and the
project's cap installed on its connection: 8 connections each sending one
45 MB frame before their camera message took the server from 140 to 861 MB,
and a camera message followed at once by a 45 MB frame was accepted. Here a
real :class:`app.server.LabServer` (in this process, whose memory is measured
every 20 ms) and the senders in another process (whose 45 MB are its own).
"""

from __future__ import annotations

import multiprocessing
import threading

import pytest

from app.server import MAX_MESSAGE_BYTES, LabServer

from waiting import WAIT_S, until

FRAME_BYTES = 45 * 1024 * 1024
CONNECTIONS = 8


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc")


class _PeakRss:
    """The largest resident size of this process while the block runs, sampled every 20 ms."""

    def __enter__(self):
        self.start = self.peak = _rss_mb()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def _sample(self) -> None:
        while not self._stop.wait(0.02):
            self.peak = max(self.peak, _rss_mb())

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(5)
        self.peak = max(self.peak, _rss_mb())


def _big_message() -> bytes:
    """45 MB as one valid message (a control's value), which viser, allowing 50 MB, reads."""
    from app.viser_private import gui_update_message

    return gui_update_message("no-such-control", "x" * FRAME_BYTES)


def _send_and_see(ws, payload: bytes, first: bytes | None) -> str:
    """Send ``first`` and ``payload`` in one write, then read until the server closes.

    One write: the server reads the camera message and the big frame's header
    together, before any callback of the camera message has run (a browser's
    lab being built), as a fast enough client can make it.
    Returns ``"closed <code>"`` (or how it closed), or ``"open"`` after 20 s without a close.
    """
    from websockets.exceptions import ConnectionClosed

    try:
        if first is None:
            ws.send(payload)
        else:
            # websockets' Sans-I/O protocol makes the frames; one sendall sends both.
            with ws.protocol_mutex:
                ws.protocol.send_binary(first)
                ws.protocol.send_binary(payload)
                ws.socket.sendall(b"".join(ws.protocol.data_to_send()))
    except (ConnectionClosed, OSError):
        pass
    try:
        while True:
            ws.recv(timeout=20)
    except ConnectionClosed as exc:
        return f"closed {exc.rcvd.code if exc.rcvd is not None else 'without a close frame'}"
    except OSError:
        return "closed by a reset"
    except TimeoutError:
        return "open"


def _senders(port: int, camera_first: bool, conn) -> None:
    """In another process: CONNECTIONS sockets (1 if ``camera_first``), each sending 45 MB."""
    import websockets.sync.client

    from app.viser_private import WEBSOCKET_SUBPROTOCOL, viewer_camera_message

    payload = _big_message()
    sockets = [websockets.sync.client.connect(f"ws://127.0.0.1:{port}",
                                              subprotocols=[WEBSOCKET_SUBPROTOCOL], max_size=None,
                                              compression=None, proxy=None, open_timeout=60)
               for _ in range(1 if camera_first else CONNECTIONS)]
    first = viewer_camera_message() if camera_first else None
    outcomes = [None] * len(sockets)

    def run(i: int) -> None:
        outcomes[i] = _send_and_see(sockets[i], payload, first)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(sockets))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    conn.send(outcomes)
    for ws in sockets:
        ws.close()


def _attack(port: int, camera_first: bool) -> list:
    ctx = multiprocessing.get_context("spawn")
    here, there = ctx.Pipe()
    child = ctx.Process(target=_senders, args=(port, camera_first, there), daemon=True)
    child.start()
    try:
        assert here.poll(WAIT_S * 3), "the senders did not finish"
        return here.recv()
    finally:
        child.join(10)
        if child.is_alive():
            child.terminate()


@pytest.fixture(scope="module")
def server():
    srv = LabServer(host="127.0.0.1", port=0, compute_workers=0)
    try:
        yield srv
    finally:
        srv.stop()


def test_the_cap_is_the_project_s():
    assert MAX_MESSAGE_BYTES == 4 * 1024 * 1024 < FRAME_BYTES


def test_eight_45_mb_frames_before_the_camera_message_leave_the_memory_within_50_mb(server):
    with _PeakRss() as rss:
        outcomes = _attack(server.port, camera_first=False)
    assert all(o is not None and o.startswith("closed") for o in outcomes), outcomes
    assert rss.peak - rss.start < 50.0, f"the server grew from {rss.start:.0f} to {rss.peak:.0f} MB"
    assert not server.labs  # no camera message: no lab was built


def test_a_camera_message_followed_at_once_by_a_45_mb_frame_is_refused(server):
    before = set(server.labs)
    with _PeakRss() as rss:
        outcomes = _attack(server.port, camera_first=True)
    assert outcomes[0] != "open", "the 45 MB frame was accepted: the connection stayed open"
    refused = ("closed 1009", "closed without a close frame", "closed by a reset")
    assert outcomes[0] in refused, outcomes
    until(lambda: not set(server.labs) - before, "the refused browser's lab to be gone")
    assert rss.peak - rss.start < 50.0, f"the server grew from {rss.start:.0f} to {rss.peak:.0f} MB"
