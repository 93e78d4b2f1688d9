"""A browser-less viser client: a real websocket connection that receives and discards.

The server cannot tell it from a browser: connecting runs ``on_client_connect``
(a whole BrowserLab is built on real handles) and every update is serialised
and sent over the socket. The benchmark runs 30 of these at once; the tests use
two to show that labs are independent. viser's protocol, which is private, is
spoken through :mod:`app.viser_private`.
"""

from __future__ import annotations

import threading

import websockets.sync.client
from websockets.exceptions import ConnectionClosed

from app.viser_private import WEBSOCKET_SUBPROTOCOL, gui_update_message, viewer_camera_message

__all__ = ["HeadlessClient"]


class HeadlessClient:
    """Connect to ``ws://host:port`` as viser's own client would and drain what it sends."""

    def __init__(self, port: int, host: str = "127.0.0.1", *, open_timeout_s: float = 30.0):
        self.bytes_received = 0
        self.messages_received = 0
        self._ws = websockets.sync.client.connect(
            f"ws://{host}:{port}", subprotocols=[WEBSOCKET_SUBPROTOCOL], max_size=None,
            compression=None, proxy=None, open_timeout=open_timeout_s)
        # viser counts a client as connected after its first camera message (as a browser sends it).
        self._ws.send(viewer_camera_message())
        self._thread = threading.Thread(target=self._drain, name=f"headless-client-{port}",
                                        daemon=True)
        self._thread.start()

    def send_gui_update(self, uuid: str, value=None, *, updates: dict | None = None) -> None:
        """What a browser sends when a control moves (its id from
        :func:`app.viser_private.control_id`).

        ``updates``: other properties of the control instead of its value (what a hostile script
        may send).
        """
        self._ws.send(gui_update_message(uuid, value, updates=updates))

    def _drain(self) -> None:
        try:
            while True:
                data = self._ws.recv()
                self.bytes_received += len(data)
                self.messages_received += 1
        except (ConnectionClosed, OSError):
            return

    def close(self) -> None:
        try:
            self._ws.close()
        finally:
            self._thread.join(5.0)
