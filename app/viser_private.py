"""Every use of viser's private API in Calib Lab, in one place (written against viser 1.1.1).

viser's public API builds and updates a GUI; two things Calib Lab needs are not in it:

- switching off the copy of each user change that viser queues for the other
  browsers (:func:`stop_cross_client_sync`), which only costs time for controls
  that belong to one browser;
- speaking viser's websocket protocol as its browser client does
  (:data:`WEBSOCKET_SUBPROTOCOL`, :func:`viewer_camera_message`,
  :func:`gui_update_message`, :func:`control_id`), so that the benchmark and the
  tests can drive 30 labs from simulated browsers (:mod:`app.bench.headless_client`).

- keeping the server off viser's public share service: no message from a
  browser opens its tunnel (:func:`close_share_tunnel`);
- checking every websocket handshake before viser accepts it
  (:func:`gated_handshakes`): its Origin (:mod:`app.connections`), and the
  size of every message from its first;

- bounding file uploads before they are buffered (:class:`UploadGuard`): viser
  keeps every part of an upload in memory until the declared number of parts
  has arrived, and takes any declared size and part count, so one browser
  could fill the server's memory for the whole class;
- a cheaper cast in viser's property setter (:func:`use_cached_prop_casts`),
  which a class pays once per follower and view on every lecturer update;
- refusing a control value viser cannot cast to the control's type (a word for
  a slider, a list for a number: :func:`guard_gui_updates`), which viser's
  handler raises on, one asyncio traceback in the log per message;
- waking viser's message sender only from its event loop's thread
  (:func:`wake_from_the_loop_only`): viser's ``push`` calls ``asyncio.Event.set``
  from whichever thread queues a message, which iterates the event's waiters
  while the loop may be adding or removing one;
- holding back a browser's control values beyond a rate (:func:`limit_gui_updates`):
  viser passes every value on, however many a script sends; and reading a
  browser's messages no faster than a rate (:func:`pace_messages`);
- setting a control's value without running its callbacks
  (:func:`set_value_quietly`): a class's follower gets the lecturer's value
  in each of its controls on every lecturer update, and viser's setter would
  schedule each ``async`` callback on the event loop only for it to ignore a
  change that is not a user's;

Nothing else in the project touches a private name of viser (``tests/test_viser_private.py``
checks that, and checks each internal used here on a real ``ViserServer``, naming
the internal that changed if a viser upgrade breaks one).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from dataclasses import dataclass
from typing import Callable

import viser

log = logging.getLogger(__name__)

__all__ = ["WEBSOCKET_SUBPROTOCOL", "stop_cross_client_sync", "control_id", "viewer_camera_message",
           "gui_update_message", "UploadGuard", "upload_start_message", "upload_part_message",
           "use_cached_prop_casts", "guard_gui_updates", "set_value_quietly",
           "wake_from_the_loop_only", "limit_gui_updates", "pace_messages", "stage_layout_css",
           "marked_button_css", "button_keys_html"]

# The subprotocol viser's client asks for when it opens the websocket; the server
# refuses a connection that names another viser version.
WEBSOCKET_SUBPROTOCOL = f"viser-v{viser.__version__}"


def stop_cross_client_sync(handle) -> None:
    """Do not queue viser's copy of each user change of ``handle`` for the other browsers.

    Why: the lab's controls are one browser's own (``client.gui``), yet viser
    1.1.1 still queues a ``GuiUpdateMessage`` per incoming change, addressed to
    every client but the sender (here: nobody); it only wakes the client's send
    loop, 20 times a second per dragging browser. ``_GuiHandleState.sync_cb``
    (``viser/_gui_api.py``, ``_create_gui_input``) is the hook that queues it;
    with it None the handle's value and its callbacks are updated as before.

    What it buys, measured apart (``calib-lab bench --only machinery``, 30
    clients, switched off in alternation with all-on runs): without it p95
    rose 32 % and 25 % in two runs (CPU per render -2 % and +18 %).

    A viser without the hook leaves the control as it is (the lab still works,
    only that copy is queued again); the test names the change.
    """
    impl = getattr(handle, "_impl", None)
    if impl is not None and hasattr(impl, "sync_cb"):
        impl.sync_cb = None


def _cast_kind(hint):
    """What viser's ``_cast_value_recursive`` does for ``hint``: a dtype to cast to, "uint8" or None
    (as is)."""
    import numpy as np
    import numpy.typing as npt

    for dtype in (np.float16, np.float32, np.float64):
        if hint == npt.NDArray[dtype]:
            return dtype
    return "uint8" if hint == npt.NDArray[np.uint8] else None


def use_cached_prop_casts() -> bool:
    """Resolve each property's type hint once, not on every assignment; the same casts as viser's.

    Why: every ``handle.prop = value`` (an HTML view's content, a line set's
    points, ...) goes through ``AssignablePropsBase._cast_value_recursive``
    (``viser/_assignable_props_api.py``), which builds four numpy typing
    aliases (``npt.NDArray[np.float16]`` ...) and compares the hint with each:
    about 11 of the 35-45 microseconds of an assignment on this machine. A
    class pays it per follower and view on every lecturer update
    (``calib-lab bench --only class``). Here the comparison is made once per
    hint and remembered; the cast itself is viser's: a dtype cast for a float
    array hint, viser's ``colors_to_uint8`` for a uint8 colour, the value as
    it is otherwise, and viser's own function for a tuple (its recursive case).

    What it buys (``calib-lab bench --only machinery``, 30 clients): without
    it CPU per render rose 4.9 %, 4.7 % and 0.5 %, p95 42 %, 25 % and -9 %, in
    three runs; in a class of 30 followers (``follow_drag``) the broadcast's CPU
    per round rose 33 % (3.7 against 2.6-2.9 ms).

    Returns whether it is in use: a viser without that method keeps its own
    (the test names the change).
    """
    from viser import _assignable_props_api as api

    base = getattr(api, "AssignablePropsBase", None)
    original = getattr(base, "_cast_value_recursive", None)
    if original is None or not hasattr(api, "colors_to_uint8"):
        return False
    if getattr(original, "calib_cached", False):
        return True
    kinds: dict = {}

    def cast(self, hint, value, prop_name: str):
        if isinstance(value, tuple):
            return original(self, hint, value, prop_name)
        try:
            kind = kinds[hint]
        except KeyError:
            kind = kinds[hint] = _cast_kind(hint)
        except TypeError:  # an unhashable hint: viser's own path
            return original(self, hint, value, prop_name)
        if kind is None:
            return value
        if kind == "uint8":
            return api.colors_to_uint8(value) if "color" in prop_name else value
        import numpy as np

        return np.asarray(value).astype(kind)

    cast.calib_cached = True
    cast.original = original
    base._cast_value_recursive = cast
    return True


def set_value_quietly(handle, value) -> None:
    """``handle.value = value`` for the browsers, without running the handle's ``on_update``
    callbacks.

    Why: viser's setter (``_GuiInputHandle.value``, ``viser/_gui_handles.py``)
    queues a ``GuiUpdateMessage``, stores the value and then calls every
    update callback; an ``async`` callback (the lab's controls': they run on
    the event loop as a user's message arrives) becomes a coroutine scheduled
    with ``run_coroutine_threadsafe``: a future and a wake-up of the event
    loop per control and follower on every lecturer update, for a callback
    that returns at once (``event.client`` is None: not a user's change).
    That was about 40 % of the broadcast thread's work per follower
    (py-spy, ``calib-lab bench --only class``, 100 followers).

    Only for a scalar value of the control's own type (a float slider, an int
    number, a bool checkbox, a str dropdown): the same conversion and "send
    only a change" as viser's setter. A viser without these internals gets
    the public setter (the callbacks then run as before; the test names the
    change).
    """
    impl = getattr(handle, "_impl", None)
    interface = getattr(getattr(impl, "gui_api", None), "_websock_interface", None)
    if impl is None or interface is None or not hasattr(impl, "update_timestamp"):
        handle.value = value
        return
    from viser._messages import GuiUpdateMessage

    value = type(impl.value)(value)
    if impl.value == value:
        return
    interface.queue_message(GuiUpdateMessage(impl.uuid, {"value": value}))
    impl.value = value
    impl.update_timestamp = time.time()


def control_id(handle) -> str:
    """The id a browser sends with a change of this control (``GuiUpdateMessage.uuid``).

    Why: a simulated browser must address the control as the real one does;
    viser 1.1.1 keeps the id in the handle's private state (``handle._impl.uuid``)
    and has no public accessor.
    """
    try:
        return str(handle._impl.uuid)
    except AttributeError:
        raise RuntimeError("viser internal changed: GuiInputHandle._impl.uuid (a control's message "
                           f"id) is gone in viser {viser.__version__}; see "
                           "app/viser_private.py") from None


# -- what a browser may not make the server do --------------------------------------------------
__all__ += ["close_share_tunnel", "gated_handshakes", "share_url_request_message",
            "server_messages"]


def close_share_tunnel(server) -> bool:
    """Remove viser's share-URL handlers from ``server``: no message can open its public tunnel.

    Why: viser 1.1.1 registers, on every ``ViserServer``, handlers for the
    client messages ``ShareUrlRequest`` and ``ShareUrlDisconnect``
    (``ViserServer.__init__``, ``viser/_viser.py``); the first calls
    ``request_share_url``, which opens a ``ViserTunnel`` to viser's public
    share service and sends every browser the public address of the lab.
    Hiding the share button (``configure_theme(show_share_button=False)``)
    leaves the handler: one message from any client, or any script, did it.
    Both handlers are unregistered from the server's websocket interface
    (``ViserServer._websock_server``); and, should a viser keep another path to
    it, this server's ``request_share_url`` is replaced by one that refuses.

    Returns whether viser's handlers were found and removed (False: a viser
    that registers them elsewhere; the refusing ``request_share_url`` still holds).
    """
    from viser import _messages

    def refuse(*_args, **_kwargs) -> None:
        log.warning("calib-lab: a share URL was requested; this server has no public tunnel")
        return None

    server.request_share_url = refuse
    server.disconnect_share_url = lambda *_args, **_kwargs: None
    interface = getattr(server, "_websock_server", None)
    handlers = getattr(interface, "_incoming_handlers", {})
    removed = False
    for name in ("ShareUrlRequest", "ShareUrlDisconnect"):
        kind = getattr(_messages, name, None)
        if kind is not None and kind in handlers:
            interface.unregister_handler(kind)  # every handler of that message, viser's lambdas
            removed = True
    return removed


_SERVE_LOCK = threading.Lock()


@contextlib.contextmanager
def gated_handshakes(process_request: Callable, *, max_message_bytes: int | None = None):
    """Each ``ViserServer`` built in this block runs ``process_request`` first, on every request.

    Why: the websocket handshake is where a connection can be refused with an
    HTTP status before it is accepted (a foreign ``Origin``, too many
    connections); viser 1.1.1 builds its websockets server inside its own
    thread (``WebsockServer._background_worker``, ``viser/infra/_infra.py``)
    with its own ``process_request`` (the page's files) and keeps no handle on
    it. That thread calls ``websockets.asyncio.server.serve`` while the
    ``ViserServer`` is being built (the constructor waits for it to listen), so
    for the length of this block ``serve`` is wrapped: ``process_request(connection,
    request)`` first, and viser's only if it returned None. The lock keeps two
    servers built at once from sharing a wrapper; outside the block ``serve`` is
    websockets' own.

    ``max_message_bytes`` replaces viser's ``max_size`` (50 MB) for every
    connection from its first frame: websockets reads a frame's length from its
    header and closes the connection (1009) on a larger one before buffering
    it. Set per browser once its lab was built (as :class:`UploadGuard` does),
    8 connections that each sent a 45 MB frame before their first camera
    message took the server from 140 to 861 MB.

    Yields a list that holds True once a server was built through the wrapper
    (empty: this viser builds its server another way; the caller says so).
    """
    import websockets.asyncio.server as ws_server

    applied: list[bool] = []
    with _SERVE_LOCK:
        original = ws_server.serve

        def serve(handler, *args, **kwargs):
            viser_process = kwargs.get("process_request")

            def gated(connection, request):
                response = process_request(connection, request)
                if response is None and viser_process is not None:
                    response = viser_process(connection, request)
                return response

            kwargs["process_request"] = gated
            if max_message_bytes is not None:
                kwargs["max_size"] = int(max_message_bytes)
            applied.append(True)
            return original(handler, *args, **kwargs)

        ws_server.serve = serve
        try:
            yield applied
        finally:
            ws_server.serve = original


def share_url_request_message() -> bytes:
    """What viser's share button sends (``ShareUrlRequest``): what a hostile script may send too."""
    from viser._messages import ShareUrlRequest

    return _encode(ShareUrlRequest())


def server_messages(frame: bytes) -> list[dict]:
    """The messages of one websocket frame the server sent: each a dict with its ``type``.

    viser's wire format (``_message_producer``, ``viser/infra/_infra.py``): the
    msgpack's length (8 bytes, little-endian), its zstd-compressed length, the
    compressed msgpack ``{"messages": [...], ...}``, then raw binary buffers.
    """
    import msgspec
    import zstandard

    size = int.from_bytes(frame[0:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed], max_output_size=size)
    return list(msgspec.msgpack.decode(inner).get("messages", ()))


def _encode(message) -> bytes:
    """A message as viser's client sends it: msgpack of its fields and its ``type``."""
    import msgspec

    payload = message.as_serializable_dict()
    payload.setdefault("type", type(message).__name__)
    return msgspec.msgpack.encode(payload)


def viewer_camera_message() -> bytes:
    """A browser's first message: where its viewer camera is (any plausible view will do).

    Why: viser counts a client as connected, and runs ``on_client_connect``,
    only after it has sent one; the class is in the private ``viser._messages``.
    """
    from viser._messages import ViewerCameraMessage

    return _encode(ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, 1.0, 1.0),
                                       fov=1.0, near=0.01, far=100.0, image_height=1080,
                                       image_width=1920, look_at=(0.0, 0.0, 0.0),
                                       up_direction=(0.0, 0.0, 1.0)))


def gui_update_message(uuid: str, value=None, *, updates: dict | None = None) -> bytes:
    """What a browser sends when a control moves: ``GuiUpdateMessage(uuid, {"value": value})``.

    Why: the benchmark's simulated browsers drag a slider as a person does,
    through the socket (the class is in the private ``viser._messages``).
    ``updates`` sends other properties instead, as a hostile script could.
    """
    from viser._messages import GuiUpdateMessage

    return _encode(GuiUpdateMessage(uuid=uuid,
                                    updates={"value": value} if updates is None else dict(updates)))


def upload_start_message(button_id: str, transfer_id: str, filename: str, *, part_count: int,
                         size_bytes: int) -> bytes:
    """What a browser sends to begin an upload (``FileTransferStartUpload``): what it *declares*."""
    from viser._messages import FileTransferStartUpload

    return _encode(FileTransferStartUpload(source_component_uuid=button_id,
                                           transfer_uuid=transfer_id, filename=filename,
                                           mime_type="text/plain", part_count=part_count,
                                           size_bytes=size_bytes))


def upload_part_message(button_id: str, transfer_id: str, index: int, content: bytes) -> bytes:
    """One part of an upload (``FileTransferPart``)."""
    from viser._messages import FileTransferPart

    return _encode(FileTransferPart(source_component_uuid=button_id, transfer_uuid=transfer_id,
                                    part_index=index, content=content))


@dataclass
class _Transfer:
    client_id: int
    declared_bytes: int
    received_bytes: int
    started: float
    gui: object  # the browser's GuiApi, whose buffer holds the parts


class UploadGuard:
    """Bounds on file uploads, checked before viser buffers a byte (viser 1.1.1 has no hook for it).

    Why here: viser receives an upload as a ``FileTransferStartUpload``
    (declaring a name, ``part_count`` and ``size_bytes``) and then
    ``FileTransferPart`` messages; ``GuiApi._handle_file_transfer_start`` and
    ``_handle_file_transfer_part`` (``viser/_gui_api.py``) keep every part in
    ``GuiApi._current_file_upload_states`` until all declared parts have
    arrived, for any declared size, and a websocket message may be 50 MB. One
    client declaring 100 parts and sending 60 x 1 MB took the server from 135
    to 199 MB. :meth:`install` swaps those two handlers of a client's
    ``client.gui`` for checks that call the originals only for an upload in
    bounds:

    - on the first message: the declared size at most ``max_bytes``, the part
      count at most ``max_parts`` (and no more parts than bytes), fewer than
      ``per_client`` uploads of this browser in flight (its own slots: the
      other browsers' uploads never block it), and the bytes declared by all
      uploads in flight at most ``overall_bytes`` (the server's memory);
      an upload holds its slot at most ``max_held_s`` seconds from its first
      message, whatever it sends meanwhile, and is then dropped;
    - on every part: the bytes so far at most the declared size; an upload
      over it is dropped at once (its parts released from viser's buffer).

    A message's own size is bounded before any of this, from the connection's
    first byte (:func:`gated_handshakes`, installed by ``LabServer``).

    A refused upload is told to ``on_refused(line)`` (the lab's page) and logged once per browser.
    """

    def __init__(self, *, max_bytes: int, max_parts: int = 64, per_client: int = 1,
                 overall_bytes: int = 64 * 1024 * 1024, max_held_s: float = 20.0):
        self.max_bytes, self.max_parts = int(max_bytes), int(max_parts)
        self.per_client, self.overall_bytes = int(per_client), int(overall_bytes)
        self.max_held_s = float(max_held_s)
        self._lock = threading.Lock()
        self._active: dict[str, _Transfer] = {}
        self.refused = 0

    # -- bookkeeping --------------------------------------------------------------------------
    def in_flight(self, client_id: int | None = None) -> int:
        with self._lock:
            return sum(client_id is None or t.client_id == client_id for t in self._active.values())

    def _refusal(self, client_id: int, part_count, size_bytes) -> str | None:
        """Why an upload may not start (None: it may), from what its first message declares."""
        if (not isinstance(size_bytes, int) or not isinstance(part_count, int) or size_bytes < 0
                or part_count < 0):
            return "its first message declares no valid size"
        if size_bytes > self.max_bytes:
            return (f"{size_bytes / 1e6:.1f} MB is more than the {self.max_bytes / 1e6:.0f} MB "
                    "a file may have here")
        if (part_count > self.max_parts or part_count > size_bytes
                or (size_bytes and not part_count)):
            return (f"it is sent in {part_count} parts for {size_bytes} bytes (at most "
                    f"{self.max_parts})")
        mine = sum(t.client_id == client_id for t in self._active.values())
        if mine >= self.per_client:
            return "another upload from this page is still arriving; wait for it"
        if sum(t.declared_bytes for t in self._active.values()) + size_bytes > self.overall_bytes:
            return "the server is receiving many files right now; try again in a moment"
        return None

    def _sweep(self) -> None:  # holds self._lock
        """Drop every upload that has held its slot ``max_held_s``, its parts released from its
        buffer."""
        now = time.monotonic()
        for tid in [tid for tid, t in self._active.items() if now - t.started > self.max_held_s]:
            self._active.pop(tid).gui._current_file_upload_states.pop(tid, None)

    def release_client(self, client_id: int) -> None:
        """Forget a browser's uploads (it left)."""
        with self._lock:
            for tid in [tid for tid, t in self._active.items() if t.client_id == client_id]:
                self._active.pop(tid)

    # -- viser's handlers, wrapped ------------------------------------------------------------
    def install(self, client, on_refused: Callable[[str], None]) -> None:
        """Check every upload of ``client`` (a ``viser.ClientHandle``) here before viser buffers
        it."""
        from viser._messages import FileTransferPart, FileTransferStartUpload

        gui = client.gui
        iface = gui._websock_interface
        original_start, original_part = (gui._handle_file_transfer_start,
                                         gui._handle_file_transfer_part)
        told: set[str] = set()

        def refuse(filename, reason: str) -> None:
            self.refused += 1
            line = f"{str(filename)[:60]}: not received: {reason}"
            if reason not in told:
                told.add(reason)
                log.warning("calib-lab: client %s: an upload refused: %s (not logged again for it)",
                            client.client_id, line)
            try:
                on_refused(line)
            except Exception:  # the page may be gone: nothing more to tell
                log.debug("could not show an upload's refusal", exc_info=True)

        def start(client_id, message) -> None:
            if message.source_component_uuid not in gui._gui_input_handle_from_uuid:
                return  # not one of this page's upload buttons: viser ignores it too
            with self._lock:
                self._sweep()
                reason = self._refusal(client_id, message.part_count, message.size_bytes)
                if reason is None:
                    self._active[message.transfer_uuid] = _Transfer(client_id, message.size_bytes,
                                                                    0, time.monotonic(), gui)
            if reason is not None:
                refuse(message.filename, reason)
                return
            original_start(client_id, message)
            self._release_if_done(gui, message.transfer_uuid)

        def part(client_id, message) -> None:
            tid = message.transfer_uuid
            with self._lock:
                transfer = self._active.get(tid)
                if transfer is None or transfer.client_id != client_id:
                    return  # an upload not started (or refused, or dropped): nothing is kept
                transfer.received_bytes += len(message.content)
                over = transfer.received_bytes > transfer.declared_bytes
                late = time.monotonic() - transfer.started > self.max_held_s
                if over or late:
                    self._active.pop(tid)
                    # its parts, released now
                    state = gui._current_file_upload_states.pop(tid, None)
            if over or late:
                name = state["filename"] if state else "a file"
                why = (f"it sent more than the {transfer.declared_bytes} bytes it declared" if over
                       else f"it took more than {self.max_held_s:.0f} s")
                refuse(name, why)
                return
            original_part(client_id, message)
            self._release_if_done(gui, tid)

        iface.unregister_handler(FileTransferStartUpload, original_start)
        iface.unregister_handler(FileTransferPart, original_part)
        iface.register_handler(FileTransferStartUpload, start)
        iface.register_handler(FileTransferPart, part)

    def _release_if_done(self, gui, tid: str) -> None:
        """viser removes a finished upload's state: then it is no longer in flight here either."""
        if tid not in gui._current_file_upload_states:
            with self._lock:
                self._active.pop(tid, None)


def guard_gui_updates(client, on_refused: Callable[[str, str], None]) -> None:
    """Refuse a value from ``client`` that viser cannot cast to its control's type:
    ``on_refused(label, line)``.

    viser's ``GuiApi._handle_gui_updates`` casts each value with the type of the
    control's current one (``float("abc")``) and lets the exception escape into
    asyncio ("Task exception was never retrieved", a traceback per message). The
    client's handler is wrapped: such a value changes nothing and the caller
    says so (the lab: one line in the page, one warning in the log). An update
    of anything but a control's ``value`` (its label, range, options: the
    server's to set) is refused the same way.
    """
    from viser._messages import GuiUpdateMessage

    gui = client.gui
    iface = gui._websock_interface
    original = gui._handle_gui_updates

    def refuse(message, why: str) -> None:
        handle = gui._gui_input_handle_from_uuid.get(message.uuid)
        label = str(getattr(handle, "label", None) or "a control")
        sent = ", ".join(f"{str(k)[:20]} = {str(v)[:40]!r}"
                         for k, v in list(message.updates.items())[:3])
        try:
            on_refused(label, f"{label}: {sent} {why}")
        except Exception:  # the page may be gone: nothing more to tell
            log.debug("could not show a refused value", exc_info=True)

    async def guarded(client_id, message) -> None:
        if not isinstance(message.updates, dict) or set(message.updates) - {"value"}:
            # A browser sends a control's value; its label, range or options are the server's.
            refuse(message, "is not a control's value")
            return
        try:
            await original(client_id, message)
        except (TypeError, ValueError, OverflowError) as exc:
            refuse(message, f"is not a value this control takes ({exc})")

    iface.unregister_handler(GuiUpdateMessage, original)
    iface.register_handler(GuiUpdateMessage, guarded)


def limit_gui_updates(client, allow: Callable[[], bool], *, retry_s: float,
                      on_limited: Callable[[], None]) -> None:
    """Pass ``client``'s control values on while ``allow()``; beyond, the newest of each control
    waits.

    Why: one script can send thousands of values a second, and every one
    would go through viser's handler and the lab's callback (issue 28: 19,135
    values in 5 s gave the other browsers' drags a p95 of 1.3 s). The client's
    ``GuiUpdateMessage`` handlers (``GuiApi._websock_interface``, viser's and
    :func:`guard_gui_updates`' if installed first) are wrapped: a value
    ``allow()`` refuses replaces the one of its control waiting (the others are
    dropped), and the waiting values are passed on every ``retry_s`` as
    ``allow()`` lets them, so a control always ends on the last value sent.
    ``on_limited()`` is called once per stretch of values held back.
    """
    from viser._messages import GuiUpdateMessage

    iface = client.gui._websock_interface
    handlers = list(iface._incoming_handlers.get(GuiUpdateMessage, []))
    waiting: dict = {}  # control id -> (client id, its newest message), oldest first

    async def deliver(client_id, message) -> None:
        try:
            for handler in handlers:
                out = handler(client_id, message)
                if asyncio.iscoroutine(out):
                    await out
        except RuntimeError:  # a value released as the server stops: viser's thread pool is shut
            log.debug("a held-back value arrived as the server stopped", exc_info=True)

    def release() -> None:
        while waiting and allow():
            uuid = next(iter(waiting))
            asyncio.ensure_future(deliver(*waiting.pop(uuid)))
        if waiting:
            asyncio.get_running_loop().call_later(retry_s, release)

    async def limited(client_id, message) -> None:
        if not waiting and allow():
            await deliver(client_id, message)
            return
        if not waiting:  # a stretch begins: told once, released from the loop until it ends
            asyncio.get_running_loop().call_later(retry_s, release)
            try:
                on_limited()
            except Exception:  # the page may be gone: nothing more to tell
                log.debug("could not say that values were held back", exc_info=True)
        waiting.pop(message.uuid, None)
        waiting[message.uuid] = (client_id, message)  # the newest, behind the other controls'

    for handler in handlers:
        iface.unregister_handler(GuiUpdateMessage, handler)
    iface.register_handler(GuiUpdateMessage, limited)


def pace_messages(client, allow: Callable[[], bool], *, retry_s: float) -> bool:
    """Read ``client``'s next message only once ``allow()``; meanwhile the rest wait in its socket.

    Why: :func:`limit_gui_updates` drops a flood's values, but only after the
    server has read, decoded and dispatched each one (a few tens of
    microseconds of the one GIL each: a script's 18,000 values a second are
    most of a core). viser's ``_message_consumer`` (``viser/infra/_infra.py``)
    awaits ``recv()`` of the browser's websockets connection
    (``ViserServer._websock_server._live_connections[client_id]``) in a loop;
    that connection's ``recv`` is wrapped to wait for ``allow()`` first. While
    it waits, websockets stops reading the socket once its queue is full, and
    the sender's own socket blocks: the flood costs the server nothing more.
    Returns whether it is in use (no such connection: left as it is).
    """
    server = client._viser_server
    connection = server._websock_server._live_connections.get(client.client_id)
    original = getattr(connection, "recv", None)
    if original is None:
        return False

    async def recv(*args, **kwargs):
        while not allow():
            await asyncio.sleep(retry_s)
        return await original(*args, **kwargs)

    connection.recv = recv
    return True


class _LoopThreadEvent(asyncio.Event):
    """An ``asyncio.Event`` whose ``set`` does nothing outside its event loop's thread.

    viser's ``AsyncMessageBuffer.push`` calls ``message_event.set()`` in the
    thread that queues the message, and then, for the sender waiting on the
    event, ``loop.call_soon_threadsafe(message_event.set)``. The first is not
    thread-safe: ``set`` iterates the event's waiters (a deque) while the loop's
    thread may add or remove one in ``wait``, and under the 30-client soak on a
    slow machine a lab's render thread got "RuntimeError: deque mutated during
    iteration" (3 in about 210,000 renders). The second alone wakes the sender.
    It is a fix, not a speed-up (switched off: CPU per render 2.7 % lower, p95
    22 % higher, in one run of ``calib-lab bench --only machinery``).
    """

    _viser_loop: asyncio.AbstractEventLoop

    def set(self) -> None:
        if asyncio._get_running_loop() is self._viser_loop:
            super().set()


def wake_from_the_loop_only() -> bool:
    """Make every viser message buffer built from now on wake its sender from its event loop only.

    Every buffer, the server's (what goes to every browser: a class's shared
    scene) and each browser's (its page), gets a :class:`_LoopThreadEvent` as
    its ``message_event`` when it is built: the labs' threads queue messages
    on both. Returns whether it is in use: a viser whose buffer has no
    ``message_event`` and ``event_loop`` keeps its own (the test names the change).
    """
    import dataclasses

    from viser.infra import _async_message_buffer as buffers

    cls = getattr(buffers, "AsyncMessageBuffer", None)
    names = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else set()
    if not {"message_event", "event_loop"} <= names:
        return False
    original = cls.__init__
    if getattr(original, "calib_wakes_from_the_loop", False):
        return True

    def __init__(self, *args, **kwargs) -> None:
        original(self, *args, **kwargs)
        event = self.message_event
        if type(event) is asyncio.Event:
            event._viser_loop = self.event_loop
            event.__class__ = _LoopThreadEvent

    __init__.calib_wakes_from_the_loop = True
    __init__.original = original
    cls.__init__ = __init__
    return True



# -- the projector's stage (app.views.stage): viser's panels, shown one at a time ------------------
# viser 1.1.1 can dock, size (in pixels) and minimise a panel, but it cannot show one docked panel
# and hide the others of its column, lay a column's panels side by side, size a region in shares
# of the window, say which tab is open, or bind a key. What the stage needs of its page is written
# here against viser's own markup of the docked layout (``data-dock-*`` attributes of its client,
# ``src/ControlPanel/dock``) and of an input (its wrapper's ``id`` is the control's uuid). What
# viser would need to make this public: ``PanelHandle.visible`` that frees its place in the column
# (today a hidden panel leaves its split weight), a column's direction (stacked or side by side),
# widths as shares of the window, and a keyboard shortcut on a button.

def stage_layout_css(marks: dict[str, str], shown: tuple[str, ...], *, side_by_side: bool,
                     full: bool, left: str, split: float) -> str:
    """CSS that shows only the docked panels ``shown`` (keys of ``marks``) of the left column.

    ``marks`` maps a panel's key to a CSS selector of an element only that panel holds.
    ``side_by_side`` lays the shown panels in a row (the first ``split`` of the width), else
    stacked (the first ``split`` of the height); ``full`` gives the left region the whole
    width left of the controls (the 3D canvas then has none); an empty ``shown`` hides the left
    region (the canvas gets it). ``left`` is the region's width otherwise (a CSS length). The
    width is the page's ``--cl-left``, which the canvas's place follows (app.views.style).
    """
    region = "[data-dock-region=left]"
    leaf = "[data-dock-scroll] > div:has(> [data-dock-leaf] {mark})"
    if not shown:
        return f":root {{ --cl-left: 0px !important; }}\n{region} {{ display: none !important; }}"
    width = "calc(100vw - var(--cl-right))" if full else left
    rules = [f":root {{ --cl-left: {width} !important; }}",
             f"{region} [data-dock-divider] {{ display: none !important; }}",
             f"{region} [data-dock-scroll] {{ display: flex !important; "
             f"flex-direction: {'row' if side_by_side else 'column'} !important; }}"]
    # a panel of one tab alone: its name is on the chosen button, its header's room its own
    if len(shown) == 1:
        rules.append(f"{region} [data-dock-strip]:not(:has([data-dock-tab] ~ [data-dock-tab])) "
                     "{ display: none !important; }")
    for key, mark in marks.items():
        sel = leaf.format(mark=mark)
        if key not in shown:
            rules.append(f"{sel} {{ display: none !important; }}")
            continue
        grow = split if key == shown[0] and len(shown) > 1 else (1 - split if len(shown) > 1 else 1)
        basis = "width" if side_by_side else "height"
        rules.append(
            f"{sel} {{ display: flex !important; flex: {grow:g} 1 0 !important; "
            f"min-{basis}: 0 !important; "
            f"{'height: auto !important; ' if side_by_side else 'width: 100% !important; '}"
            f"max-{basis}: none !important; }}")
    return "\n".join(rules)


def _group_row(handle) -> str:
    """A selector of a labelled control's row: viser 1.1.1 puts ``<label for=uuid>`` in its first
    cell."""
    return f'div:has(> div > p > label[for="{control_id(handle)}"])'


def marked_button_css(handle, index: int, css: str) -> str:
    """CSS giving the ``index``-th button (0-based) of a button group ``handle`` the declarations
    ``css``.

    viser 1.1.1's button group shows no chosen option. Its label's cell is hidden too (the page
    says what the buttons are above them), so that the buttons have the panel's width.
    """
    row = _group_row(handle)
    return (f"{row} > div:first-child {{ display: none !important; }}\n"
            f"{row} button:nth-of-type({int(index) + 1}) {{ {css} }}")


def button_keys_html(handle, keys: str) -> str:
    """An element that binds the keys ``keys`` (one character each) to the buttons of ``handle`` in
    order.

    A key pressed outside a text box (a ticked checkbox may have the focus), without Ctrl, Alt
    or Meta, clicks that button (the click goes to the server as viser's own). Bound once per
    page (viser sets HTML with innerHTML: an ``<img onerror>`` runs, a ``<script>`` would not).
    """
    import html
    import json

    buttons = f"{_group_row(handle)} button"
    js = ("if(!window.__calibLabKeys){window.__calibLabKeys=1;"
          "document.addEventListener('keydown',function(e){"
          "if(e.ctrlKey||e.altKey||e.metaKey||e.repeat)return;"
          "var t=e.target;"
          "if(t&&(t.isContentEditable||/^(TEXTAREA|SELECT)$/.test(t.tagName)||(t.tagName==='INPUT'"
          "&&!/^(checkbox|radio|button)$/.test(t.type))))return;"
          f"var k={json.dumps(keys)}.indexOf(e.key);if(k<0||e.key.length!==1)return;"
          f"var b=document.querySelectorAll({json.dumps(buttons)});"
          "if(b[k]){b[k].click();e.preventDefault();}});}")
    return ('<img alt="" src="data:," style="display:none" data-calib="stage-keys" '
            f'onerror="{html.escape(js)}">')
