"""A classroom server that one browser cannot break: hostile control values and lying uploads.

A real :class:`app.server.LabServer` and browser-less websocket clients
(:class:`app.bench.headless_client.HeadlessClient`) speaking viser's own
protocol, as a script pretending to be a browser would:

- each hostile control value of issue 14 gets a line in the sender's page
  (the lab's alert) and no traceback in the log, and the lab computes on;
- a scene name like ``../../x`` is refused (nothing a client sends becomes a path);
- an upload that lies about its size (100 parts declared, 60 x 1 MB sent, from
  another process) leaves the server's memory within 20 MB of where it was, and
  the other lab keeps working; an honest small upload still loads.
"""

from __future__ import annotations

import logging
import multiprocessing
import time
import uuid

import numpy as np
import pytest

from app.bench.headless_client import HeadlessClient
from app.server import LabServer
from app.viser_private import control_id, upload_part_message, upload_start_message
from calib.pointsfile import format_points

from waiting import WAIT_S
from waiting import until as _until


@pytest.fixture(scope="module")
def classroom():
    """A server (computing in-process: lighter on a shared machine) and two connected labs."""
    server = LabServer(host="127.0.0.1", port=0, compute_workers=0)
    clients = []
    try:
        for n in (1, 2):
            clients.append(HeadlessClient(server.port))
            _until(lambda: len(server.labs) >= n, f"lab {n} to be built")
        labs = [server.labs[k] for k in sorted(server.labs)]
        for lab in labs:
            assert lab.session.wait_idle(WAIT_S)
        yield server, clients, labs
    finally:
        for c in clients:
            c.close()
        server.stop()


def _rss_mb(pid: int | None = None) -> float:
    with open(f"/proc/{pid or 'self'}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc")


def _control(lab, name: str):
    c = lab.controls
    return c.inputs[name] if name in c.inputs else getattr(c, name)


# (control, value sent, the field it must not break): issue 14's hostile values.
HOSTILE = [
    ("sigma_px", -1.0), ("sigma_px", float("nan")), ("outlier_fraction", 2.0), ("seed", -1),
    ("image_axes", "sideways"), ("alpha", 0.0), ("size", "0 x 0"), ("residual_gain", 1e308),
    ("method", "unknown"), ("scene", "../../x"),
    # Values viser itself cannot cast to the control's type (its handler raised into asyncio).
    ("alpha", "abc"), ("seed", "abc"), ("sigma_px", [1, 2]), ("sigma_px", None),
]


def test_an_update_of_a_controls_range_or_label_is_refused(classroom, caplog):
    """A browser sends values; a script sending {"max": ...} or {"label": ...} changes nothing."""
    server, clients, labs = classroom
    lab = labs[0]
    lab._show_alert(None)
    slider = lab.controls.inputs["alpha"]
    before = (slider.max, slider.label)
    with caplog.at_level(logging.WARNING):
        for updates in ({"max": 1e9}, {"label": "<b>x</b>"}, {"value": 1000.0, "min": -5.0}):
            clients[0].send_gui_update(control_id(slider), updates=updates)
        _until(lambda: "Not applied" in lab.alert.content, "a line in the page")
        assert lab.session.wait_idle(WAIT_S)
    assert (slider.max, slider.label) == before
    assert not [r for r in caplog.records if r.exc_info], "a traceback in the log"


def test_a_clamped_value_is_shown_back_in_its_control(classroom):
    server, clients, labs = classroom
    lab = labs[0]
    slider = lab.controls.inputs["outlier_fraction"]
    clients[0].send_gui_update(control_id(slider), 2.0)
    _until(lambda: (lab.session.state.outlier_fraction != 2.0
                    and slider.value == lab.session.state.outlier_fraction),
           "the clamped value in the control")
    assert slider.value <= slider.max


@pytest.mark.parametrize("name,value", HOSTILE, ids=[f"{n}={v}" for n, v in HOSTILE])
def test_a_hostile_control_value_gets_a_line_in_the_page_and_no_traceback(classroom, name, value,
                                                                          caplog):
    server, clients, labs = classroom
    lab = labs[0]
    lab._show_alert(None)
    before = lab.session.state
    errors_before = lab.session.errors
    with caplog.at_level(logging.WARNING):
        clients[0].send_gui_update(control_id(_control(lab, name)), value)
        _until(lambda: "Not applied" in lab.alert.content,
               f"a line in the page for {name} = {value!r}")
        assert lab.session.wait_idle(WAIT_S)
    assert lab.session.errors == errors_before, lab.alert.content  # no "Internal error"
    assert "Internal error" not in lab.alert.content
    assert not [r for r in caplog.records if r.exc_info], "a traceback in the log"
    state = lab.session.state
    from app.lab.boundary import check_state

    assert check_state(state, state)[1] == []
    if name == "scene":
        assert state.scene == before.scene
    # The lab still computes: a good value is applied and shown.
    clients[0].send_gui_update(control_id(lab.controls.inputs["alpha"]), 1234.0)
    _until(lambda: (lab.session.last_result is not None
                    and lab.session.last_result.state.alpha == 1234.0),
           "the lab to compute a good value after a hostile one")


def test_a_failure_is_logged_once_per_lab_and_kind(classroom, caplog):
    server, clients, labs = classroom
    lab = labs[0]
    uid = control_id(lab.controls.inputs["outlier_fraction"])
    with caplog.at_level(logging.WARNING):
        for k in range(20):
            clients[0].send_gui_update(uid, 3.0 + k)
        clients[0].send_gui_update(control_id(lab.controls.inputs["alpha"]), 1000.0)
        _until(lambda: lab.session.state.alpha == 1000.0, "the last change")
        assert lab.session.wait_idle(WAIT_S)
    lines = [r for r in caplog.records if "outlier_fraction" in r.getMessage()]
    assert len(lines) <= 1, [r.getMessage() for r in lines]


def _liar(port: int, conn) -> None:
    """In another process: declare 100 parts (100 MB), send 60 x 1 MB; then 2 MB in 4 parts, send
    60 x 1 MB."""
    import websockets.sync.client

    from app.viser_private import WEBSOCKET_SUBPROTOCOL, viewer_camera_message

    ws = websockets.sync.client.connect(f"ws://127.0.0.1:{port}",
                                        subprotocols=[WEBSOCKET_SUBPROTOCOL], max_size=None,
                                        compression=None, proxy=None, open_timeout=60)
    ws.send(viewer_camera_message())
    conn.send("connected")
    button_id = conn.recv()
    part = b"x" * (1024 * 1024)
    for declared_parts, declared_bytes in ((100, 100 * 1024 * 1024), (4, 2 * 1024 * 1024)):
        tid = uuid.uuid4().hex
        ws.send(upload_start_message(button_id, tid, "big.txt", part_count=declared_parts,
                                     size_bytes=declared_bytes))
        for i in range(60):
            ws.send(upload_part_message(button_id, tid, i, part))
    conn.send("sent")
    conn.recv()
    ws.close()


def test_a_lying_upload_is_dropped_before_it_is_buffered_and_the_others_work_on(classroom):
    server, clients, labs = classroom
    ctx = multiprocessing.get_context("spawn")
    here, there = ctx.Pipe()
    before_ids = set(server.labs)
    child = ctx.Process(target=_liar, args=(server.port, there), daemon=True)
    child.start()
    try:
        assert here.poll(WAIT_S) and here.recv() == "connected"
        _until(lambda: set(server.labs) - before_ids, "the liar's lab")
        liar = server.labs[(set(server.labs) - before_ids).pop()]
        assert liar.session.wait_idle(WAIT_S)
        rss0 = _rss_mb()
        here.send(control_id(liar.controls.upload))
        assert here.poll(WAIT_S * 2) and here.recv() == "sent"
        _until(lambda: "more than the" in liar.alert.content,
               "the liar's page to say its upload was dropped")
        time.sleep(1.0)  # the last parts have been read off the socket (and dropped)
        rss1 = _rss_mb()
        assert rss1 - rss0 < 20.0, f"the server grew by {rss1 - rss0:.0f} MB"
        assert liar.session.data is None
        # Another lab keeps working meanwhile.
        other = labs[1]
        clients[1].send_gui_update(control_id(other.controls.inputs["alpha"]), 1111.0)
        _until(lambda: (other.session.last_result is not None
                        and other.session.last_result.state.alpha == 1111.0),
               "the other lab to compute")
    finally:
        here.send("done")
        child.join(10)
        if child.is_alive():
            child.terminate()


def test_an_honest_upload_still_loads(classroom):
    server, clients, labs = classroom
    lab = labs[1]
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 200, (40, 3))
    uv = rng.uniform(0, 700, (40, 2))
    content = format_points(X, uv).encode()
    button = control_id(lab.controls.upload)
    tid = uuid.uuid4().hex
    half = len(content) // 2
    ws = clients[1]._ws  # the client's own socket: the upload comes from the lab's browser
    ws.send(upload_start_message(button, tid, "mine.txt", part_count=2, size_bytes=len(content)))
    ws.send(upload_part_message(button, tid, 0, content[:half]))
    ws.send(upload_part_message(button, tid, 1, content[half:]))
    _until(lambda: lab.session.data is not None, "the honest upload to load")
    assert len(lab.session.data.points_world_mm) == 40
