"""A drag is drawn in drafts and ends on the full result: a real server and a websocket client.

While a slider moves (values closer than :data:`app.lab.session.SETTLE_S`), each
render is a draft: the estimate, the steps and the image, without the
diagnosis and refine's instruments, whose views keep the last resting
setting's content dimmed under one line; the share box and the address wait
too. Once the slider rests, the same state is computed in full and every view
(and the share box) shows it.
"""

from __future__ import annotations

import threading
import time

import pytest

from app import url_state
from app.viser_private import control_id
from one_lab import one_lab
from waiting import WAIT_S
from waiting import until as _until


@pytest.fixture
def lab_and_client():
    with one_lab(compute_workers=1) as (lab, client):
        yield lab, client


def test_a_drag_holds_the_diagnosis_and_the_instruments_until_the_slider_rests(lab_and_client):
    lab, client = lab_and_client
    client.send_gui_update(control_id(lab.controls.method), "refine")
    _until(lambda: lab.session.state.method == "refine", "refine")
    assert lab.session.wait_idle(WAIT_S)
    at_rest = lab.instruments.last
    assert ('data-calib="instruments"' in at_rest
            and 'data-calib="held"' not in lab.instruments.html.content)

    seen = []  # per render: draft?, the instruments' and the influence list's page content,
               # the share box
    lock = threading.Lock()
    real = lab.session._render

    def render(result):
        real(result)
        with lock:
            seen.append((result.draft, result.state.alpha, lab.instruments.html.content,
                         lab.influence.html.content, lab.controls.setting.value))

    lab.session._render = render
    alpha = control_id(lab.controls.inputs["alpha"])
    for k in range(15):  # a drag at 25 values a second
        client.send_gui_update(alpha, 900.0 + k)
        time.sleep(0.04)
    _until(lambda: lab.session.state.alpha == 914.0, "the last value")
    assert lab.session.wait_idle(WAIT_S)
    with lock:
        drafts = [s for s in seen if s[0]]
        last = seen[-1]
    assert drafts, "no render of the drag was a draft"
    for _, _, instruments, influence, setting in drafts:
        assert 'data-calib="held"' in instruments and at_rest in instruments  # the resting
                                                                              # maps, marked
        assert 'data-calib="held"' in influence
        assert "alpha=914" not in setting  # the share box waits for the rest
    draft, alpha_shown, instruments, influence, setting = last
    assert not draft and alpha_shown == 914.0
    assert 'data-calib="held"' not in instruments and instruments != at_rest  # redrawn for
                                                                              # the new camera
    assert 'data-calib="held"' not in influence and "Largest influence" in influence
    assert setting == url_state.encode(lab.session.state)
    assert lab.session.last_result.diagnosis is not None
