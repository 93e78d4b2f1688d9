"""viser's private API, used only in app/viser_private.py: each internal as that module assumes it.

On a real ``ViserServer(port=0)``: a control's state holds its message id and
the cross-client sync hook; switching the hook off keeps the value and the
callbacks working; a simulated browser's messages (camera, then a control's
change) are accepted as a browser's. A viser upgrade that changes one of these
fails here with the internal's name. And no other file reaches a private name
of viser.
"""

from __future__ import annotations

import contextlib
import re
import threading
import time
from pathlib import Path

import pytest
import viser

from app.viser_private import control_id, stop_cross_client_sync
from waiting import until

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 30.0


@pytest.fixture(scope="module")
def server():
    from app.viser_private import wake_from_the_loop_only

    wake_from_the_loop_only()  # as LabServer does, before the server builds its message buffers
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield srv
    finally:
        srv.stop()


def _wait_until(predicate, what: str) -> None:
    until(predicate, what, TIMEOUT_S)


def _on_next_client(server, cb) -> None:
    """Run ``cb`` for the clients that connect from now on.

    viser also runs a new callback for every client still connected, and an
    earlier test's browser, closed, may not have left yet: that one would be
    taken for this test's (seen as a KeyError on its gone connection).
    """
    _wait_until(lambda: not server.get_clients(), "the earlier tests' browsers to leave")
    server.on_client_connect(cb)


@contextlib.contextmanager
def _browser(server, build):
    """A headless browser on ``server``, and what ``build(client)`` returned, run for its client
    before it is used."""
    from app.bench.headless_client import HeadlessClient

    built, ready = {}, threading.Event()

    def connect(client) -> None:
        built["client"] = build(client)
        ready.set()

    _on_next_client(server, connect)
    browser = HeadlessClient(server.get_port())
    try:
        assert ready.wait(TIMEOUT_S), "no client connected"
        yield browser, built["client"]
    finally:
        browser.close()


def test_a_controls_state_holds_its_id_and_the_sync_hook(server):
    slider = server.gui.add_slider("s", min=0.0, max=10.0, step=0.1, initial_value=1.0)
    assert hasattr(slider, "_impl"), (f"viser {viser.__version__}: GuiInputHandle._impl "
                                      "(a control's state) is gone")
    impl = slider._impl
    assert isinstance(getattr(impl, "uuid", None), str) and impl.uuid, \
        (f"viser {viser.__version__}: _GuiHandleState.uuid (a control's message id) is gone or "
         "not a string")
    assert control_id(slider) == impl.uuid
    assert callable(getattr(impl, "sync_cb", None)), \
        (f"viser {viser.__version__}: _GuiHandleState.sync_cb (the cross-client copy of a "
         "change) is gone or unset")
    stop_cross_client_sync(slider)
    assert impl.sync_cb is None


def test_a_simulated_browser_moves_a_control_without_the_sync_hook(server):
    from app.bench.headless_client import HeadlessClient

    connected = threading.Event()
    _on_next_client(server, lambda client: connected.set())
    slider = server.gui.add_slider("t", min=0.0, max=10.0, step=0.1, initial_value=1.0)
    stop_cross_client_sync(slider)
    seen = []
    slider.on_update(lambda event: seen.append(slider.value))
    client = HeadlessClient(server.get_port())
    try:
        # viser._messages.ViewerCameraMessage and the "viser-v<version>" subprotocol.
        assert connected.wait(TIMEOUT_S), (f"viser {viser.__version__} did not take the "
                                           "simulated browser's "
                                           "ViewerCameraMessage (viser._messages) as a connection")
        client.send_gui_update(control_id(slider), 7.5)  # viser._messages.GuiUpdateMessage
        _wait_until(lambda: slider.value == 7.5 and seen,
                    f"viser {viser.__version__} to apply a GuiUpdateMessage (viser._messages) "
                    "without sync_cb")
    finally:
        client.close()
    assert seen[-1] == 7.5


# Private names of viser: an attribute or module with a leading underscore reached through viser.
_PRIVATE = re.compile(r"\._impl(\b|_)|\bviser\._|from viser import _|\bviser\.infra\b")


def test_no_other_file_reaches_a_private_name_of_viser():
    allowed = {ROOT / "app" / "viser_private.py", Path(__file__).resolve()}
    offenders = [f"{path.relative_to(ROOT)}:{i}: {line.strip()}"
                 for top in ("app", "calib", "scenes", "tests")
                 for path in sorted((ROOT / top).rglob("*.py")) if path not in allowed
                 for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
                 if _PRIVATE.search(line)]
    assert not offenders, "private viser API outside app/viser_private.py:\n" + "\n".join(offenders)


def test_the_upload_internals_the_guard_wraps_are_there(server):
    """UploadGuard swaps two handlers of a client's GuiApi and reads its upload buffer and its
    socket."""
    from viser._gui_api import GuiApi
    from viser._messages import FileTransferPart, FileTransferStartUpload

    for name in ("_handle_file_transfer_start", "_handle_file_transfer_part"):
        assert callable(getattr(GuiApi, name, None)), (f"viser {viser.__version__}: "
                                                       f"GuiApi.{name} is gone")
    for cls, fields in ((FileTransferStartUpload, {"source_component_uuid", "transfer_uuid",
                                                   "filename", "part_count", "size_bytes"}),
                        (FileTransferPart, {"source_component_uuid", "transfer_uuid",
                                            "part_index", "content"})):
        missing = fields - set(cls.__dataclass_fields__)
        assert not missing, f"viser {viser.__version__}: {cls.__name__} lost {missing}"
    gui = server.gui
    for name in ("_current_file_upload_states", "_gui_input_handle_from_uuid",
                 "_websock_interface"):
        assert hasattr(gui, name), f"viser {viser.__version__}: GuiApi.{name} is gone"
    handlers = gui._websock_interface._incoming_handlers
    assert gui._handle_file_transfer_start in handlers.get(FileTransferStartUpload, []), \
        (f"viser {viser.__version__}: the upload start is no longer handled by "
         "GuiApi._handle_file_transfer_start")
    assert gui._handle_file_transfer_part in handlers.get(FileTransferPart, []), \
        (f"viser {viser.__version__}: an upload part is no longer handled by "
         "GuiApi._handle_file_transfer_part")
    assert hasattr(server._websock_server, "_live_connections"), \
        f"viser {viser.__version__}: WebsockServer._live_connections (a client's socket) is gone"


def test_the_gui_update_handler_the_value_guard_wraps_is_there(server):
    """guard_gui_updates swaps a GuiApi's GuiUpdateMessage handler, which raises on a value it
    cannot cast."""
    import asyncio

    from viser._messages import GuiUpdateMessage

    gui = server.gui
    handlers = gui._websock_interface._incoming_handlers
    assert gui._handle_gui_updates in handlers.get(GuiUpdateMessage, []), \
        (f"viser {viser.__version__}: GUI updates are no longer handled by "
         "GuiApi._handle_gui_updates")
    slider = gui.add_slider("guarded", 0.0, 10.0, 0.1, 1.0)
    with pytest.raises((TypeError, ValueError)):  # what the guard is for: viser's own cast raises
        asyncio.run(gui._handle_gui_updates(0, GuiUpdateMessage(slider._impl.uuid,
                                                                {"value": "abc"})))
    assert slider.value == 1.0
    slider.remove()


def test_the_guard_drops_a_lying_upload_and_lets_an_honest_one_through(server):
    """On a real server: the guard's checks happen, viser's buffer stays empty, an honest upload
    arrives."""
    import uuid

    from app.viser_private import UploadGuard, upload_part_message, upload_start_message

    guard = UploadGuard(max_bytes=1000, max_parts=4)
    refused, received = [], []

    def build(client):
        button = client.gui.add_upload_button("file")
        button.on_upload(lambda event: received.append(button.value.content))
        guard.install(client, on_refused=refused.append)
        return client, button

    with _browser(server, build) as (browser, (client, button)):
        bid, ws = control_id(button), browser._ws
        lie = uuid.uuid4().hex
        ws.send(upload_start_message(bid, lie, "lie.txt", part_count=2, size_bytes=100))
        ws.send(upload_part_message(bid, lie, 0, b"x" * 80))
        ws.send(upload_part_message(bid, lie, 1, b"x" * 80))  # 160 > the 100 declared: dropped here
        _wait_until(lambda: refused, "the guard to refuse an upload over its declared size")
        _wait_until(lambda: guard.in_flight() == 0, "the dropped upload to be released")
        assert lie not in client.gui._current_file_upload_states, (
            "viser still buffers a dropped upload")
        ws.send(upload_start_message(bid, uuid.uuid4().hex, "big.txt", part_count=1,
                                     size_bytes=10**6))
        _wait_until(lambda: len(refused) == 2, "the guard to refuse a declared size over its bound")
        good = uuid.uuid4().hex
        ws.send(upload_start_message(bid, good, "good.txt", part_count=2, size_bytes=6))
        ws.send(upload_part_message(bid, good, 0, b"abc"))
        ws.send(upload_part_message(bid, good, 1, b"def"))
        _wait_until(lambda: received, "viser to deliver an honest upload through the guard")
        assert received == [b"abcdef"] and guard.in_flight() == 0


def test_the_cached_prop_casts_give_viser_s_own_casts(server):
    """Each kind of hint viser casts (float arrays, uint8 colours, tuples, plain values): the same
    value and type."""
    import numpy as np
    import numpy.typing as npt
    from viser import _assignable_props_api as api

    from app.viser_private import use_cached_prop_casts

    assert use_cached_prop_casts(), ("viser internal changed: "
                                     "AssignablePropsBase._cast_value_recursive")
    cast = api.AssignablePropsBase._cast_value_recursive
    assert getattr(cast, "calib_cached", False)
    original = cast.original
    handle = server.scene.add_frame("/cast-probe")
    cases = [(npt.NDArray[np.float32], np.arange(6.0).reshape(2, 3), "points"),
             (npt.NDArray[np.float16], [[1.0, 2.0]], "points"),
             (npt.NDArray[np.float64], np.ones(3, np.float32), "position"),
             (npt.NDArray[np.uint8], np.array([[0.5, 0.25, 1.0]]), "colors"),
             (npt.NDArray[np.uint8], np.array([[1, 2, 3]], np.uint8), "mask"),
             (str, "<p>x</p>", "content"), (float, 2.5, "thickness"), (bool, True, "visible"),
             (tuple[float, ...], (1, 2.0), "position")]
    for hint, value, name in cases:
        for _ in range(2):  # the first call resolves the hint, the second uses what it remembered
            got, want = cast(handle, hint, value, name), original(handle, hint, value, name)
            assert type(got) is type(want), (hint, name)
            if isinstance(want, np.ndarray):
                assert got.dtype == want.dtype and np.array_equal(got, want), (hint, name)
            else:
                assert got == want, (hint, name)
    handle.remove()


def test_a_quiet_value_reaches_the_browser_without_the_callbacks(server):
    """set_value_quietly: the value is stored and sent (a headless browser receives it), no
    callback runs."""
    from app.bench.headless_client import HeadlessClient
    from app.viser_private import set_value_quietly

    calls = []

    async def async_cb(event) -> None:
        calls.append("async")

    slider = server.gui.add_slider("quiet", min=0.0, max=10.0, step=0.1, initial_value=1.0)
    slider.on_update(async_cb)
    slider.on_update(lambda event: calls.append("sync"))
    impl = slider._impl
    for name in ("value", "uuid", "update_timestamp", "gui_api"):
        assert hasattr(impl, name), f"viser {viser.__version__}: _GuiHandleState.{name} is gone"
    assert hasattr(impl.gui_api, "_websock_interface"), (f"viser {viser.__version__}: "
                                                         "GuiApi._websock_interface is gone")
    client = HeadlessClient(server.get_port())
    try:
        _wait_until(lambda: len(server.get_clients()) > 0, "the headless client")
        before = -1
        while client.bytes_received != before:  # the page's first messages, all arrived
            before = client.bytes_received
            time.sleep(0.3)
        set_value_quietly(slider, 7)  # an int for a float slider: stored as the control's type
        assert slider.value == 7.0 and type(slider.value) is float
        _wait_until(lambda: client.bytes_received > before, "the value's message")
        time.sleep(0.2)  # an async callback would have run on the event loop by now
        assert calls == []
        slider.value = 8.0  # the public setter still runs both
        _wait_until(lambda: sorted(calls) == ["async", "sync"], "the public setter's callbacks")
    finally:
        client.close()
        slider.remove()


def test_a_browser_s_messages_paced_and_its_values_limited_still_arrive_in_order(server):
    """pace_messages wraps a connection's recv; limit_gui_updates a client's GuiUpdateMessage
    handlers."""
    import inspect

    from viser._messages import GuiUpdateMessage

    from app.viser_private import limit_gui_updates, pace_messages

    got, limited = [], []

    def build(client):
        iface = client.gui._websock_interface
        assert iface._incoming_handlers.get(GuiUpdateMessage), \
            "viser internal changed: GuiApi._websock_interface._incoming_handlers[GuiUpdateMessage]"
        connection = server._websock_server._live_connections[client.client_id]
        assert inspect.iscoroutinefunction(connection.recv), "websockets' recv is not async"
        text = client.gui.add_text("paced", "")
        text.on_update(lambda event: got.append(text.value))
        allow = iter([True] * 3 + [False] * 5 + [True] * 10_000).__next__
        limit_gui_updates(client, allow, retry_s=0.01, on_limited=lambda: limited.append(1))
        return client, text, pace_messages(client, lambda: True, retry_s=0.01)

    with _browser(server, build) as (browser, (client, text, paced)):
        assert paced
        for k in range(6):
            browser.send_gui_update(control_id(text), f"v{k}")
        _wait_until(lambda: len(got) == 4, "three values and the newest held back to arrive")
        time.sleep(0.2)
        assert len(got) == 4 and text.value == "v5" and limited == [1]  # v3, v4 dropped; told once


def test_every_message_buffer_is_set_from_its_loop_only_and_threads_messages_still_arrive(server):
    """wake_from_the_loop_only, installed before the server: a set() from another thread leaves
    the event alone; viser's own wake-up delivers what four threads queue."""
    import asyncio
    import dataclasses

    from viser.infra._async_message_buffer import AsyncMessageBuffer

    from app.viser_private import wake_from_the_loop_only

    assert ({"message_event", "event_loop"}
            <= {f.name for f in dataclasses.fields(AsyncMessageBuffer)}), \
        f"viser {viser.__version__}: AsyncMessageBuffer.message_event or .event_loop is gone"
    assert wake_from_the_loop_only(), "viser internal changed: AsyncMessageBuffer"
    assert wake_from_the_loop_only()  # twice: installed once
    assert not getattr(AsyncMessageBuffer.__init__.original, "calib_wakes_from_the_loop", False)
    with _browser(server, lambda client: (client, client.gui.add_text("from threads", ""))) as (
            browser, (client, text)):
        for buffer in (server._websock_server.get_message_buffer(),
                       client._websock_connection.get_message_buffer()):
            event = buffer.message_event  # the server's (built after the import) and this browser's
            assert isinstance(event, asyncio.Event) and type(event) is not asyncio.Event
            event.clear()
            event.set()  # this thread runs no loop: nothing happens here
            assert not event.is_set()
            woken = asyncio.run_coroutine_threadsafe(_set_in_loop(event),
                                                     buffer.event_loop).result(TIMEOUT_S)
            assert woken  # in its loop it is an asyncio.Event
        before = browser.bytes_received
        values = [f"value {k}" for k in range(400)]

        def write(part: list[str]) -> None:
            for v in part:
                text.value = v

        threads = [threading.Thread(target=write, args=(values[k::4],)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        _wait_until(lambda: browser.bytes_received > before, "the threads' messages to be sent")
        text.value = "last"
        b = browser.bytes_received
        _wait_until(lambda: browser.bytes_received > b,
                    "a message queued from this thread to be sent")


async def _set_in_loop(event) -> bool:
    event.set()
    return event.is_set()


# -- viser's share tunnel: closed on the lab's server -------------------------------------------

_RECORDED_URL = "https://share.recorded.invalid/lab"


class _RecordedTunnel:
    """Stands in for viser's ``ViserTunnel``: records that it was built; connects to nowhere.

    Built instead of the real one, nothing can reach viser's share service; it
    "connects" with an address under ``.invalid`` so that what viser would tell
    the browsers is seen.
    """

    calls: list = []

    def __init__(self, share_domain: str, local_port: int) -> None:
        type(self).calls.append((share_domain, local_port))

    def on_connect(self, callback) -> None:
        threading.Thread(target=callback, args=(1,), daemon=True).start()

    def on_disconnect(self, callback) -> None:
        pass

    def get_url(self) -> str:
        return _RECORDED_URL

    def get_status(self) -> str:
        return "connected"

    def close(self) -> None:
        pass


@pytest.fixture
def recorded_tunnel(monkeypatch):
    """viser's tunnel replaced by :class:`_RecordedTunnel` where viser builds it and defines it."""
    import viser._tunnel
    import viser._viser

    _RecordedTunnel.calls = []
    monkeypatch.setattr(viser._viser, "ViserTunnel", _RecordedTunnel)
    monkeypatch.setattr(viser._tunnel, "ViserTunnel", _RecordedTunnel)
    return _RecordedTunnel


class _ListeningBrowser:
    """A browser-less client that keeps the type (and any share URL) of every message it gets."""

    def __init__(self, port: int):
        import websockets.sync.client

        from app.viser_private import WEBSOCKET_SUBPROTOCOL, viewer_camera_message

        self.types: list[str] = []
        self.share_urls: list = []
        self.ws = websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}", subprotocols=[WEBSOCKET_SUBPROTOCOL], max_size=None,
            compression=None, proxy=None, open_timeout=30)
        self.ws.send(viewer_camera_message())
        self._thread = threading.Thread(target=self._listen, daemon=True)
        self._thread.start()

    def _listen(self) -> None:
        from websockets.exceptions import ConnectionClosed

        from app.viser_private import server_messages

        try:
            while True:
                for message in server_messages(self.ws.recv()):
                    self.types.append(message.get("type"))
                    if message.get("type") == "ShareUrlUpdated":
                        self.share_urls.append(message.get("share_url"))
        except (ConnectionClosed, OSError):
            return

    def close(self) -> None:
        self.ws.close()
        self._thread.join(5.0)


def test_without_the_fix_one_message_opens_the_tunnel_and_every_browser_gets_the_url(
        recorded_tunnel):
    """The probe itself: on a plain ViserServer, its share button hidden, one request opens it."""
    from app.viser_private import share_url_request_message

    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    srv.gui.configure_theme(show_share_button=False)
    browsers = []
    try:
        browsers = [_ListeningBrowser(srv.get_port()) for _ in range(2)]
        _wait_until(lambda: len(srv.get_clients()) == 2, "two browsers")
        browsers[0].ws.send(share_url_request_message())
        _wait_until(lambda: recorded_tunnel.calls, "viser to build its tunnel")
        _wait_until(lambda: all(_RECORDED_URL in b.share_urls for b in browsers),
                    "every browser to get the URL")
    finally:
        for b in browsers:
            b.close()
        srv.stop()
    assert recorded_tunnel.calls == [("share.viser.studio", srv.get_port())]


def test_a_share_request_to_the_lab_spawns_nothing_and_reaches_no_browser(recorded_tunnel):
    from app.server import LabServer
    from app.viser_private import gui_update_message, share_url_request_message

    server = LabServer(host="127.0.0.1", port=0, compute_workers=0)
    browsers = []
    try:
        browsers = [_ListeningBrowser(server.port) for _ in range(2)]
        _wait_until(lambda: len(server.labs) == 2, "two labs")
        lab = server.labs[min(server.labs)]
        assert lab.session.wait_idle(TIMEOUT_S)
        sender = browsers[sorted(server.labs).index(lab.client.client_id)]
        for _ in range(3):
            sender.ws.send(share_url_request_message())
        # A message after them, applied: the server has read the requests.
        sender.ws.send(gui_update_message(control_id(lab.controls.inputs["alpha"]), 1234.0))
        _wait_until(lambda: lab.session.state.alpha == 1234.0, "the message after the requests")
        time.sleep(1.0)  # viser's handler would run in its thread pool: time for it to show
        assert recorded_tunnel.calls == [], "viser's share tunnel was built"
        assert not any(b.share_urls for b in browsers), [b.share_urls for b in browsers]
        assert not any("ShareUrlUpdated" in b.types for b in browsers)
    finally:
        for b in browsers:
            b.close()
        server.stop()
