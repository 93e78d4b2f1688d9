"""Limits that keep one browser from costing the others (issue 28, item 5), on a real server.

- one client's flood of control values: the benign clients' p95 during it within
  2x of theirs before it, in the same run (:mod:`app.bench.flood`);
- upload slots are each browser's own, and a held slot has a time bound;
- one experiment per lab at a time: 40 clicks on "Run experiment" queue one run.
"""

from __future__ import annotations

import threading
import time
import uuid

import numpy as np
import pytest

from app import browser_lab
from app.bench.headless_client import HeadlessClient
from app.server import LabServer
from app.viser_private import control_id, upload_part_message, upload_start_message
from calib.pointsfile import format_points

from waiting import WAIT_S
from waiting import until as _until


@pytest.fixture
def labs(request):
    """A server computing in-process (lighter on a shared machine), ``request.param`` labs."""
    server = LabServer(host="127.0.0.1", port=0, compute_workers=0)
    clients = []
    try:
        for n in range(1, request.param + 1):
            clients.append(HeadlessClient(server.port))
            _until(lambda: len(server.labs) >= n, f"lab {n} to be built")
        labs = [server.labs[k] for k in sorted(server.labs)]
        for lab in labs:
            assert lab.session.wait_idle(WAIT_S)
        yield clients, labs
    finally:
        for c in clients:
            c.close()
        server.stop()


def _points_file() -> bytes:
    rng = np.random.default_rng(0)
    return format_points(rng.uniform(0, 200, (40, 3)), rng.uniform(0, 700, (40, 2))).encode()


def _hold_an_upload(client: HeadlessClient, lab) -> str:
    """Start an upload of 1 MB in 4 parts and send one: it holds its slot."""
    button, tid = control_id(lab.controls.upload), uuid.uuid4().hex
    client._ws.send(
        upload_start_message(button, tid, "held.txt", part_count=4, size_bytes=1_000_000)
    )
    client._ws.send(upload_part_message(button, tid, 0, b"1" * 250_000))
    return tid


def _upload(client: HeadlessClient, lab, content: bytes, name: str = "mine.txt") -> None:
    button, tid = control_id(lab.controls.upload), uuid.uuid4().hex
    half = len(content) // 2
    client._ws.send(upload_start_message(button, tid, name, part_count=2, size_bytes=len(content)))
    client._ws.send(upload_part_message(button, tid, 0, content[:half]))
    client._ws.send(upload_part_message(button, tid, 1, content[half:]))


@pytest.mark.parametrize("labs", [6], indirect=True)
def test_held_upload_slots_do_not_block_another_client(labs):
    """Five browsers hold an upload (four took every slot of the server before); a sixth uploads."""
    clients, labs = labs
    for client, lab in zip(clients[:5], labs[:5]):
        _hold_an_upload(client, lab)
    _until(lambda: browser_lab._UPLOADS.in_flight() == 5, "five uploads to hold their slots")
    _upload(clients[5], labs[5], _points_file())
    _until(lambda: labs[5].session.data is not None, "the sixth browser's upload to load")
    assert len(labs[5].session.data.points_world_mm) == 40
    # A browser's own slot is its own: a second upload of a holder waits for its first.
    _upload(clients[0], labs[0], _points_file(), "second.txt")
    _until(
        lambda: "another upload from this page" in labs[0].alert.content,
        "the holder's second upload refused",
    )
    assert labs[0].session.data is None


@pytest.mark.parametrize("labs", [1], indirect=True)
def test_a_held_slot_is_dropped_after_its_time_bound(labs, monkeypatch):
    clients, labs = labs
    monkeypatch.setattr(browser_lab._UPLOADS, "max_held_s", 1.0)
    tid = _hold_an_upload(clients[0], labs[0])
    gui = labs[0].client.gui
    _until(
        lambda: tid in gui._current_file_upload_states,
        "viser to buffer the held upload's first part",
    )
    time.sleep(1.2)
    clients[0]._ws.send(
        upload_part_message(control_id(labs[0].controls.upload), tid, 1, b"1" * 250_000)
    )
    _until(lambda: "took more than 1 s" in labs[0].alert.content, "the late part refused")
    assert tid not in gui._current_file_upload_states  # its parts released
    assert browser_lab._UPLOADS.in_flight() == 0
    _upload(clients[0], labs[0], _points_file())  # its slot is free again
    _until(lambda: labs[0].session.data is not None, "the next upload to load")


@pytest.mark.parametrize("labs", [1], indirect=True)
def test_forty_clicks_on_run_experiment_queue_one_run(labs, monkeypatch):
    from app.views import experiment_tab

    clients, labs = labs
    lab = labs[0]
    runs = []

    def run(state, rig):  # stands in for the Monte Carlo (1-2 s of CPU): counts and takes a while
        runs.append(threading.get_ident())
        time.sleep(0.5)
        return np.full((8, 8, 3), 255, np.uint8), "stand-in"

    monkeypatch.setattr(experiment_tab, "run", run)
    button = control_id(lab.experiment.button)
    for _ in range(40):
        clients[0].send_gui_update(button, True)
    clients[0].send_gui_update(control_id(lab.controls.inputs["alpha"]), 1234.5)  # after the clicks
    _until(lambda: lab.session.state.alpha == 1234.5, "the value sent after the clicks to arrive")
    _until(lambda: runs, "the experiment to run")
    time.sleep(1.0)  # the clicks' callbacks run in viser's threads: every one has had its turn
    assert lab.session.wait_idle(WAIT_S)
    assert len(runs) == 1
    clients[0].send_gui_update(button, True)  # once it has run, a click runs it again
    _until(lambda: len(runs) == 2, "a later click to run the experiment again")


@pytest.mark.parametrize("labs", [1], indirect=True)
def test_values_beyond_the_rate_are_dropped_but_the_newest_wins_with_one_line(labs):
    clients, labs = labs
    lab, alpha = labs[0], control_id(labs[0].controls.inputs["alpha"])
    seen, lines = [], []
    lab.session.update = (
        lambda real: lambda **changes: (seen.append(changes), real(**changes))[1]
    )(lab.session.update)
    lab.session._report_error = (lambda real: lambda line: (lines.append(line), real(line)))(
        lab.session._report_error
    )
    values = [900.0 + k / 10 for k in range(2_000)]
    for v in values:
        clients[0].send_gui_update(alpha, v)
    _until(lambda: lab.session.state.alpha == values[-1], "the last value sent to win")
    assert lab.session.wait_idle(WAIT_S)
    passed = [c["alpha"] for c in seen if "alpha" in c]
    assert passed[-1] == values[-1] and passed == sorted(passed)  # in order, the newest last
    assert len(passed) < len(values) // 4  # the excess dropped
    said = [line for line in lines if line and "more than 40 values a second" in line]
    assert 1 <= len(said) <= 10, (
        lines
    )  # the page's one alert line, said now and then, not once per value


def test_one_client_flooding_values_keeps_the_others_p95_within_twice_their_own():
    """Six clients drag alpha; a seventh floods halfway on: their p95 during / before <= 2."""
    from app.bench.flood import flood

    out = flood(6, 12.0)
    before, during = np.percentile(out["before_s"], 95), np.percentile(out["during_s"], 95)
    assert out["flooded"] > 2_000  # a flood: far above the 40 values a second a page may send
    assert out["errors"] == 0 and len(out["during_s"]) > 100
    assert during <= 2.0 * before, (before, during, out["flooded"])
    # What makes it so, and holds however loaded the machine: the flood costs the server little CPU
    # (read as it came, each value decoded and passed on: 2.7-5.3 times the CPU of the half before).
    assert out["server_cpu_during_s"] <= 2.0 * out["server_cpu_before_s"], out
