"""Every control's and share-link value through the lab's boundary: a line, never a traceback.

issue 28, item 6: the controls ``image size`` = "sideways" and ``kappa terms q``
= "abc" raised in their callbacks (one traceback per message), share-link
values of 1e400 raised OverflowError, and a control's value sent before a
class lab's panel was built raised ``AttributeError: 'ClassLab' object has no
attribute 'student'``. Here a real :class:`app.server.LabServer` and
browser-less websocket clients send each control a value that is none of its
own; the sender's page shows one line (``Not applied as sent``), neither the
log nor stderr (where viser prints a callback's traceback) holds a traceback,
and the lab computes on.
"""

from __future__ import annotations

import logging
import math
import threading

import pytest
import websockets.sync.client

from app import url_state
from app.lab.boundary import check_state
from app.lab.state import LabState
from app.server import LabServer
from app.viser_private import (WEBSOCKET_SUBPROTOCOL, control_id, gui_update_message,
                               server_messages, viewer_camera_message)

from one_lab import one_lab
from waiting import WAIT_S, until


@pytest.fixture(scope="module")
def lab_and_client():
    with one_lab(compute_workers=0) as (lab, client):
        yield lab, client


def _handle(lab, name: str):
    c = lab.controls
    return c.inputs[name] if name in c.inputs else getattr(c, name)


# Every control a browser sets, and a value that is none of its own (a checkbox takes any value
# as a bool: none is foreign to it).
NAN, INF = float("nan"), float("inf")
FOREIGN = [
    ("alpha", "abc"), ("beta", NAN), ("theta_deg", [1, 2]), ("u0", INF), ("v0", None),
    ("size", "sideways"), ("azimuth_deg", "abc"), ("elevation_deg", NAN), ("distance_mm", -1e308),
    ("roll_deg", "x"), ("kappa1", NAN), ("kappa2", "abc"), ("kappa3", [0.1]),
    ("scene", "../../x"), ("rig_depth", NAN), ("points_source", "magic"), ("sigma_px", -1.0),
    ("seed", INF), ("outlier_fraction", 2.0), ("points_used", NAN), ("use_file", True),
    ("mirror_world", "w"), ("method", "unknown"), ("distortion_terms", "abc"),
    ("radial_center", "nowhere"), ("radial_center_u", "abc"), ("radial_center_v", NAN),
    ("image_axes", "sideways"), ("residual_gain", 1e308), ("setting", "seed=1e400"),
    ("loss", "quadratic"), ("residual_scale", "huge"),
]


def test_every_control_a_browser_sets_has_a_case(lab_and_client):
    """Each input of the lab's controls (buttons and texts shown aside), found on the lab itself."""
    import dataclasses

    lab, _ = lab_and_client
    c = lab.controls
    handles = dict(c.inputs)
    handles.update({f.name: getattr(c, f.name) for f in dataclasses.fields(c)
                    if f.name != "inputs"})
    settable = {name for name, h in handles.items()
                if hasattr(h, "on_update") and "Button" not in type(h).__name__}
    checkboxes = {"normalize", "show_rays"}  # viser casts any value to a bool: none is foreign
    assert settable - checkboxes == {name for name, _ in FOREIGN}


@pytest.mark.parametrize("name,value", FOREIGN, ids=[f"{n}={v!r}" for n, v in FOREIGN])
def test_a_value_none_of_its_control_s_gets_a_line_and_no_traceback(lab_and_client, name, value,
                                                                     caplog, capfd):
    lab, client = lab_and_client
    lab._show_alert(None)
    errors = lab.session.errors
    capfd.readouterr()
    with caplog.at_level(logging.WARNING):
        client.send_gui_update(control_id(_handle(lab, name)), value)
        until(lambda: "Not applied" in lab.alert.content,
              f"a line in the page for {name} = {value!r}")
        assert lab.session.wait_idle(WAIT_S)
    assert lab.session.errors == errors, lab.alert.content
    assert "Internal error" not in lab.alert.content, lab.alert.content
    assert not [r for r in caplog.records if r.exc_info], "a traceback in the log"
    assert "Traceback" not in capfd.readouterr().err, "a callback's traceback, printed by viser"
    assert check_state(lab.session.state, lab.session.state)[1] == []
    # The lab computes on.
    target = 1001.0 if lab.session.state.alpha != 1001.0 else 1002.0
    client.send_gui_update(control_id(lab.controls.inputs["alpha"]), target)
    def computed() -> bool:
        result = lab.session.last_result
        return result is not None and result.state.alpha == target

    until(computed, "the lab to compute a good value after a foreign one")


@pytest.mark.parametrize("field", ["seed", "max_points", "distortion_terms", "width_px",
                                   "height_px", "alpha"])
@pytest.mark.parametrize("text", ["1e400", "-1e400", "nan", "1.5", "9" * 400])
def test_a_share_link_value_beyond_any_number_is_one_line(field, text):
    """A link's value goes to the boundary as a number: refused with a line (was: OverflowError)."""
    state = LabState.from_scene()
    changes = url_state.decode(f"{field}={text}")
    new, notes = check_state(state, url_state.apply(state, changes))
    if field == "alpha" and text in ("1.5", "9" * 400):  # a real alpha: clamped, and said so
        assert new.alpha != state.alpha or notes
        return
    assert new == state, f"{field}={text} changed the state"
    assert len(notes) == 1 and "\n" not in notes[0].message, notes


def test_a_class_lab_s_first_value_waits_for_its_panel_and_is_not_lost(capfd, monkeypatch):
    """The page types a link's setting into its box once the box exists, before the class panel.

    The class panel's building is held until the box's callback has run and its
    action waits for the lab (``BrowserLab.act``), so that the value surely comes
    before the panel.
    """
    from app.classroom import Classroom, student_panel

    text = "scene=two-faces&alpha=1234"
    build = student_panel.build

    def held_build(gui, lab):
        until(lambda: lab.controls.setting.value == text, "the early value to arrive")
        until(lambda: lab._early, "the box's callback to hold its action for the lab")
        return build(gui, lab)

    monkeypatch.setattr(student_panel, "build", held_build)
    server = LabServer(host="127.0.0.1", port=0, classroom=Classroom(), compute_workers=0)
    ws = websockets.sync.client.connect(f"ws://127.0.0.1:{server.port}",
                                        subprotocols=[WEBSOCKET_SUBPROTOCOL], max_size=None,
                                        compression=None, proxy=None, open_timeout=30)
    try:
        capfd.readouterr()
        ws.send(viewer_camera_message())
        box = None
        while box is None:  # the paste box's id, from the message that creates it
            for message in server_messages(ws.recv(timeout=WAIT_S)):
                props = message.get("props") or {}
                label = props.get("label")
                if message.get("type") == "GuiTextMessage" and label == url_state.PASTE_LABEL:
                    box = message["uuid"]
        ws.send(gui_update_message(box, text))
        # Read what comes, as a browser does.
        threading.Thread(target=_drain, args=(ws,), daemon=True).start()
        until(lambda: server.labs, "the class lab")
        lab = next(iter(server.labs.values()))
        until(lambda: lab.session.state.alpha == 1234.0,
              "the early setting applied once the lab is built")
        assert lab.session.wait_idle(WAIT_S)
        assert not lab.following  # the setting was the student's own: the lab detached, and says so
        assert 'data-following="false"' in lab.student.follow.content
        err = capfd.readouterr().err
        assert "Traceback" not in err and "AttributeError" not in err, err[-2000:]
    finally:
        ws.close()
        server.stop()


def _drain(ws) -> None:
    try:
        while True:
            ws.recv()
    except Exception:  # closed: the test is over
        return


def test_a_link_value_is_checked_as_a_number_not_cut_to_one():
    assert url_state.decode("seed=1.5") == {"seed": 1.5}
    assert url_state.decode("seed=12") == {"seed": 12}
    assert math.isinf(url_state.decode("max_points=1e400")["max_points"])
