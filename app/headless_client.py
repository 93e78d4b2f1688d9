"""A browser-less viser client: a real websocket connection that receives and discards.

The server cannot tell it from a browser: connecting runs ``on_client_connect``
(a whole BrowserLab is built on real handles) and every update is serialised
and sent over the socket. The benchmark runs 30 of these at once; the tests use
two to show that labs are independent.
"""

from __future__ import annotations

import threading

import viser
import websockets.sync.client
from websockets.exceptions import ConnectionClosed

__all__ = ["HeadlessClient"]


def _camera_message() -> bytes:
    """A browser's first message: where its viewer camera is (any plausible view will do)."""
    import msgspec

    from viser._messages import ViewerCameraMessage

    msg = ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, 1.0, 1.0), fov=1.0, near=0.01, far=100.0,
                              image_height=1080, image_width=1920, look_at=(0.0, 0.0, 0.0),
                              up_direction=(0.0, 0.0, 1.0))
    payload = msg.as_serializable_dict()
    payload.setdefault("type", type(msg).__name__)
    return msgspec.msgpack.encode(payload)


class HeadlessClient:
    """Connect to ``ws://host:port`` as viser's own client would and drain what it sends."""

    def __init__(self, port: int, host: str = "127.0.0.1", *, open_timeout_s: float = 30.0):
        self.bytes_received = 0
        self.messages_received = 0
        self._ws = websockets.sync.client.connect(
            f"ws://{host}:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
            compression=None, proxy=None, open_timeout=open_timeout_s)
        # viser counts a client as connected after its first camera message (as a browser sends it).
        self._ws.send(_camera_message())
        self._thread = threading.Thread(target=self._drain, name=f"headless-client-{port}", daemon=True)
        self._thread.start()

    def send_gui_update(self, uuid: str, value) -> None:
        """What a browser sends when a control moves: ``GuiUpdateMessage(uuid, {"value": value})``."""
        import msgspec

        from viser._messages import GuiUpdateMessage

        msg = GuiUpdateMessage(uuid=uuid, updates={"value": value})
        payload = msg.as_serializable_dict()
        payload.setdefault("type", type(msg).__name__)
        self._ws.send(msgspec.msgpack.encode(payload))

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
