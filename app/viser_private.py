"""Every use of viser's private API in Calib Lab, in one place (written against viser 1.1.1).

viser's public API builds and updates a GUI; two things Calib Lab needs are not in it:

- switching off the copy of each user change that viser queues for the other
  browsers (:func:`stop_cross_client_sync`), which only costs time for controls
  that belong to one browser;
- speaking viser's websocket protocol as its browser client does
  (:data:`WEBSOCKET_SUBPROTOCOL`, :func:`viewer_camera_message`,
  :func:`gui_update_message`, :func:`control_id`), so that the benchmark and the
  tests can drive 30 labs from simulated browsers (:mod:`app.bench.headless_client`).

Nothing else in the project touches a private name of viser (``tests/test_viser_private.py``
checks that, and checks each internal used here on a real ``ViserServer``, naming
the internal that changed if a viser upgrade breaks one).
"""

from __future__ import annotations

import viser

__all__ = ["WEBSOCKET_SUBPROTOCOL", "stop_cross_client_sync", "control_id", "viewer_camera_message",
           "gui_update_message"]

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

    What it bought: it was part of one change (with compute in worker
    processes, the image-plane dots as a point cloud and async slider
    callbacks) that brought ``calib-lab bench --only lab``'s 30-client p95 from
    about 200 to about 150 ms; its own share was not measured apart.

    A viser without the hook leaves the control as it is (the lab still works,
    only that copy is queued again); the test names the change.
    """
    impl = getattr(handle, "_impl", None)
    if impl is not None and hasattr(impl, "sync_cb"):
        impl.sync_cb = None


def control_id(handle) -> str:
    """The id a browser sends with a change of this control (``GuiUpdateMessage.uuid``).

    Why: a simulated browser must address the control as the real one does;
    viser 1.1.1 keeps the id in the handle's private state (``handle._impl.uuid``)
    and has no public accessor.
    """
    try:
        return str(handle._impl.uuid)
    except AttributeError:
        raise RuntimeError("viser internal changed: GuiInputHandle._impl.uuid (a control's message id) "
                           f"is gone in viser {viser.__version__}; see app/viser_private.py") from None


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

    return _encode(ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, 1.0, 1.0), fov=1.0, near=0.01,
                                       far=100.0, image_height=1080, image_width=1920, look_at=(0.0, 0.0, 0.0),
                                       up_direction=(0.0, 0.0, 1.0)))


def gui_update_message(uuid: str, value) -> bytes:
    """What a browser sends when a control moves: ``GuiUpdateMessage(uuid, {"value": value})``.

    Why: the benchmark's simulated browsers drag a slider as a person does,
    through the socket (the class is in the private ``viser._messages``).
    """
    from viser._messages import GuiUpdateMessage

    return _encode(GuiUpdateMessage(uuid=uuid, updates={"value": value}))
