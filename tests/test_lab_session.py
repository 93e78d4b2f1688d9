"""LabSession without a browser: latest state wins, stale states are dropped, errors stay in their
lab.

The last tests use a real ViserServer with two browser-less websocket clients
(:class:`app.bench.headless_client.HeadlessClient`): each gets its own BrowserLab on
real handles.
"""

from __future__ import annotations

import threading
import time

import pytest

from app.lab.compute import compute
from app.lab.session import SETTLE_S, LabSession
from app.lab.state import LabState
from waiting import until as _until

WAIT_S = 60.0  # generous: the machine is shared


class Recorder:
    def __init__(self):
        self.results, self.errors, self.threads = [], [], set()
        self.lock = threading.Lock()

    def render(self, result):
        with self.lock:
            self.results.append(result)
            self.threads.add(threading.current_thread())

    def report(self, message):
        self.errors.append(message)


@pytest.fixture
def make_lab():
    labs = []

    def make(**kwargs):
        rec = Recorder()
        lab = LabSession(LabState.from_scene(), render=rec.render, report_error=rec.report,
                         **kwargs).start()
        labs.append(lab)
        return lab, rec

    yield make
    for lab in labs:
        lab.close()


def slow_compute(delay_s: float):
    def fn(state, data=None, *, rig=None, draft=False):
        time.sleep(delay_s)
        return compute(state, data, rig=rig, draft=draft)
    return fn


def test_stale_states_are_dropped_and_the_last_one_wins(make_lab):
    lab, rec = make_lab(compute_fn=slow_compute(0.05))
    assert lab.wait_idle(WAIT_S)
    before, shown = lab.computed, len(rec.results)
    values = [900.0 + i for i in range(60)]
    for a in values:  # a drag: much faster than one computation
        lab.update(alpha=a)
    assert lab.wait_idle(WAIT_S)
    rendered = [r.state.alpha for r in rec.results[shown:]]
    assert rendered[-1] == values[-1]  # the views end on the newest state
    assert lab.computed - before < len(values) // 2  # most states were never computed
    assert rendered == sorted(rendered)  # and those shown came in order
    assert len(lab.latencies_ms) == lab.rendered - lab.settled  # a latency per change shown


def test_a_drag_is_drawn_in_drafts_and_ends_on_the_full_result(make_lab):
    asked = []

    def fn(state, data=None, *, rig=None, draft=False):
        asked.append((state.alpha, draft, time.perf_counter()))
        time.sleep(0.02)
        return compute(state, data, rig=rig, draft=draft)

    lab, rec = make_lab(compute_fn=fn)
    assert lab.wait_idle(WAIT_S)
    shown = len(rec.results)
    lab.update(alpha=1000.0)  # a change on its own: the full result at once
    assert lab.wait_idle(WAIT_S)
    assert [(r.state.alpha, r.draft) for r in rec.results[shown:]] == [(1000.0, False)]
    assert asked[-1][:2] == (1000.0, False)
    shown, settled = len(rec.results), lab.settled
    for k in range(12):  # a drag at 25 updates a second
        time.sleep(0.04)
        t_last = time.perf_counter()
        lab.update(alpha=1001.0 + k)
    assert lab.wait_idle(WAIT_S)  # waits for the full result too
    during = rec.results[shown:-1]
    # the first may be whole
    assert during and all(r.draft and r.diagnosis is None for r in during[1:])
    last = rec.results[-1]
    assert last.state.alpha == 1012.0 and not last.draft and last.diagnosis is not None
    assert lab.settled == settled + 1 and lab.last_result is last
    # the same state, then in full
    assert asked[-1][:2] == (1012.0, False) and asked[-2][:2] == (1012.0, True)
    # in full only once the control rested (an order, not a speed)
    assert asked[-1][2] - t_last >= SETTLE_S


def test_an_internal_error_is_reported_in_its_lab_and_the_worker_goes_on(make_lab):
    def flaky(state, data=None, *, rig=None, draft=False):
        if state.alpha == 666.0:
            raise RuntimeError("boom")
        return compute(state, data, rig=rig, draft=draft)

    lab, rec = make_lab(compute_fn=flaky)
    lab.update(alpha=666.0)
    assert lab.wait_idle(WAIT_S)
    assert lab.errors == 1 and "RuntimeError: boom" in rec.errors[-1]
    lab.update(alpha=1000.0)
    assert lab.wait_idle(WAIT_S)
    assert rec.results[-1].state.alpha == 1000.0
    assert rec.errors[-1] is None  # a good update clears the message


def test_a_failing_view_does_not_stop_the_lab(make_lab):
    calls = []

    def render(result):
        calls.append(result.state.alpha)
        if result.state.alpha == 777.0:
            raise ValueError("a view broke")

    errors = []
    lab = LabSession(LabState.from_scene(), render=render, report_error=errors.append).start()
    try:
        lab.update(alpha=777.0)
        assert lab.wait_idle(WAIT_S)
        lab.update(alpha=800.0)
        assert lab.wait_idle(WAIT_S)
        assert (calls[-1] == 800.0 and lab.errors == 1 and "a view broke" in errors[0]
                and errors[-1] is None)
    finally:
        lab.close()


def test_a_user_error_is_a_result_not_an_internal_error(make_lab):
    lab, rec = make_lab()
    lab.update(scene="plane")
    assert lab.wait_idle(WAIT_S)
    assert rec.results[-1].error and "planar" in rec.results[-1].error
    assert lab.errors == 0 and rec.errors == []


def test_two_labs_are_independent(make_lab):
    a, ra = make_lab()
    b, rb = make_lab()
    a.update(alpha=1234.0, sigma_px=2.0)
    assert a.wait_idle(WAIT_S) and b.wait_idle(WAIT_S)
    assert b.state == LabState.from_scene()
    assert all(r.state.alpha != 1234.0 for r in rb.results)
    assert ra.results[-1].state.alpha == 1234.0
    assert ra.threads.isdisjoint(rb.threads)  # each its own worker


def test_jobs_run_in_the_worker_after_pending_changes(make_lab):
    lab, rec = make_lab()
    seen = []
    lab.update(alpha=1111.0)
    lab.submit(lambda: seen.append((threading.current_thread().name, lab.last_result.state.alpha)))
    assert lab.wait_idle(WAIT_S)
    name, alpha = seen[0]
    assert name.startswith("calib-lab-") and alpha == 1111.0


def test_close_stops_the_worker():
    lab = LabSession(LabState.from_scene(), render=lambda r: None).start()
    assert lab.wait_idle(WAIT_S)
    lab.close()
    assert not lab._thread.is_alive()



def test_a_lab_closed_while_waiting_for_its_slot_computes_nothing():
    """A browser that left mid-drag: its worker hands the slot on instead of computing for a gone
    page."""
    from app.lab.session import FairSlots

    slots, calls = FairSlots(1), []
    slots.__enter__()  # another lab holds the only slot
    lab = LabSession(LabState.from_scene(), render=lambda r: None, compute_slots=slots,
                     compute_fn=lambda *a, **k: calls.append(1)).start()
    _until(lambda: len(slots._waiting) == 1, "the lab to wait for the slot")
    lab.close(timeout=0.0)
    slots.__exit__(None, None, None)
    lab._thread.join(WAIT_S)
    assert not lab._thread.is_alive()
    assert calls == []
    assert slots._free == 1 and not slots._waiting  # the slot came back

# -- real viser handles, browser-less websocket clients --------------------------------------------
@pytest.fixture
def server():
    from app.server import LabServer

    srv = LabServer(host="127.0.0.1", port=0)
    clients = []
    yield srv, clients
    for c in clients:
        c.close()
    srv.stop()


def _connect(srv, clients, n_before):
    from app.bench.headless_client import HeadlessClient

    clients.append(HeadlessClient(srv.port))
    _until(lambda: len(srv.labs) == n_before + 1, "the lab to be built")
    lab = srv.labs[max(srv.labs)]
    assert lab.session.wait_idle(WAIT_S)
    return lab


def test_two_browsers_get_independent_labs_on_real_handles(server):
    srv, clients = server
    a = _connect(srv, clients, 0)
    b = _connect(srv, clients, 1)
    assert a is not b and a.client.client_id != b.client.client_id
    a.update(alpha=1500.0)
    assert a.session.wait_idle(WAIT_S) and b.session.wait_idle(WAIT_S)
    assert 'data-calib="rms"' in a.image.last and a.derivation.last != b.derivation.last
    assert b.session.state.alpha == LabState.from_scene().alpha
    assert clients[0].bytes_received > 0 and clients[1].bytes_received > 0


def test_a_broken_page_shows_its_error_and_the_other_browser_carries_on(server, monkeypatch):
    srv, clients = server
    a = _connect(srv, clients, 0)
    b = _connect(srv, clients, 1)
    import app.browser_lab as bl

    real = bl.results_table.update

    def broken(handles, result):
        if handles is a.results:
            raise RuntimeError("this page's table is broken")
        real(handles, result)

    monkeypatch.setattr(bl.results_table, "update", broken)
    a.update(alpha=1400.0)
    b.update(alpha=1300.0)
    assert a.session.wait_idle(WAIT_S) and b.session.wait_idle(WAIT_S)
    assert "broken" in a.alert.content and b.alert.content == ""
    assert b.session.last_result.state.alpha == 1300.0
    assert 'data-value="1300"' in b.results.last


def test_a_bad_upload_keeps_the_previous_lab(server):
    srv, clients = server
    a = _connect(srv, clients, 0)
    good = a.session.last_result
    a.load_upload("broken.txt", b"1 2 3 4 5\n1 2 oops 4 5\n")
    assert a.session.wait_idle(WAIT_S)
    assert "broken.txt line 2" in a.controls.file_status.content and "not loaded" in a.alert.content
    assert a.session.data is None and a.session.state == good.state
    a.load_upload("big.txt", b"0 " * (2 * 1024 * 1024))
    assert a.session.wait_idle(WAIT_S)
    assert "MB" in a.controls.file_status.content and a.session.data is None


def test_the_experiment_runs_in_the_worker_and_shows_its_figure(server):
    srv, clients = server
    a = _connect(srv, clients, 0)
    a.run_experiment()
    assert a.session.wait_idle(WAIT_S)
    assert 'data-state="done"' in a.experiment.status.content
    assert a.experiment.image.visible and a.experiment.image.image.ndim == 3
    assert a.experiment.image.image.std() > 1  # a plot, not a blank


def test_a_setting_that_arrives_while_the_page_is_built_is_kept(server, monkeypatch):
    """The page writes its address's setting into the share box as soon as the box exists: that
    value reaches the lab while the rest of the page is still being built, and is neither an error
    nor lost."""
    import app.browser_lab as bl

    real = bl.BrowserLab._build_lessons

    def build_then_send(lab, gui, data):
        real(lab, gui, data)
        # the browser's first message, before the 3D scene exists
        lab.apply_setting("method=m34&alpha=1001")

    monkeypatch.setattr(bl.BrowserLab, "_build_lessons", build_then_send)
    srv, clients = server
    lab = _connect(srv, clients, 0)
    assert lab.session.state.method == "m34" and lab.session.state.alpha == 1001.0
    assert lab.session.last_result.state == lab.session.state  # and it is what the views show
    assert lab.controls.inputs["alpha"].value == 1001.0
