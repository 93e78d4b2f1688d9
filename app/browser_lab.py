"""BrowserLab: one browser's lab, its page (controls and views) bound to its LabSession.

Built in ``on_client_connect`` on ``client.gui`` / ``client.scene`` only, so that
every student has their own camera; dropped in ``on_client_disconnect``.

Layout: the controls docked right (a quarter of the width), after a collapsible
"what you are looking at / try this", the presentation-mode switch and the stage's
buttons (:mod:`app.views.stage`, keys 1-9, 0 and -). Every view (the image, the
derivation, the lessons, results, experiment, homework, photo; the lecturer's class
views) is a docked panel of one column on the left, and the stage shows one of them
over the whole area left of the controls, or the image beside the derivation
(presentation mode's stage), or the 3D view alone, or the desk: the image over the
derivation beside the 3D view (the normal mode's). The stage and presentation mode
are in the page's address (:mod:`app.url_state`). Presentation mode (the switch, or
``calib-lab serve --present``) swaps in :data:`app.views.style.PRESENT_CSS` (words of
at least 20 px) and draws the 3D lines and labels larger.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from typing import Callable

import numpy as np

from calib.errors import CalibError
from calib.methods import METHODS
from calib.pointsfile import PointsFile, parse_points
from scenes import Rig, list_scenes, load_scene

from . import controls as ctl
from .lab.cameras import random_camera
from .lab.limits import RateLimit
from .mathml import FIT_HTML
from .lab.result import LabResult
from .lab.session import LabSession
from .lab.state import LabState, data_size_fields
from .views import derivation_panel, experiment_tab, image_view, results_table, scene3d, status
from .views import influence_table, instruments_view, lessons_tab, opencv_panel, photo_view, stage
from .views import board_tab
from .views.sortable import SORTABLE_HTML
from .views.style import COLORS, canvas_share, esc, page_css
from .viser_private import UploadGuard, guard_gui_updates, limit_gui_updates, pace_messages

__all__ = ["BrowserLab", "MAX_UPLOAD_BYTES", "MAX_FILE_POINTS", "VALUES_PER_S"]

log = logging.getLogger(__name__)

# Uploads are bounded: a points file of 20,000 lines is ~1 MB; more would only slow the lab.
MAX_UPLOAD_BYTES = 2 * 1024 * 1024
MAX_FILE_POINTS = 20_000
MAX_FILE_NAME_CHARS = 120
# Control values a browser may send a second (a drag sends about 20 of one control), and at once;
# beyond that the newest value of each control waits its turn and the others are dropped.
VALUES_PER_S, VALUES_AT_ONCE = 40.0, 40
# Messages of any kind (values, the 3D view's camera, uploads' parts) the server reads from a
# browser a second: several times what a browser sends; a script's flood waits in its own socket.
MESSAGES_PER_S, MESSAGES_AT_ONCE = 200.0, 200
# Checked as the parts arrive, before viser buffers them; one guard for all labs: the server's
# memory is one.
_UPLOADS = UploadGuard(max_bytes=MAX_UPLOAD_BYTES)
# Panel widths in CSS pixels for viser's own layout model: the page's CSS sizes the docked regions
# in shares of the window (app.views.style.LAYOUT_CSS); these are its shares of a 1920 px window,
# which viser falls back to when a user minimises a region.
_CONTROLS_WIDTH = 480
_LEFT_WIDTH = 845


def _swatch(key: str, words: str) -> str:
    return f'<span style="color:{COLORS[key]};font-weight:700">{words}</span>'


# The colours named here are the views' own (app.views.style.COLORS), so words and drawing agree.
_SYNTHETIC_LOOK = f"""<p><b>What you are looking at.</b> In 3D, the \
{_swatch("true_camera", "true camera")} (a dark blue
pyramid) photographs a rig of dots; the {_swatch("recovered_camera", "estimate")} (the orange \
pyramid, drawn a little
larger so that both show when they agree) is what the method recovers. Left, top: the image.
{_swatch("observed", "Blue circles")} are the observed dots (with noise), \
{_swatch("reprojected", "red dots")}
are where the estimate puts them, and {_swatch("residual", "green lines")} are the residuals, \
magnified (the
gain is in the legend). Left, below: the lecture's derivation with the live numbers.</p>
<p><b>Try this.</b> Drag <i>alpha</i> and watch α of eq. (8) follow it. Raise the <i>noise</i>: \
the RMS and
the smallest singular value grow. Set <i>kappa1</i> = 0.3: a linear method cannot fit \
distortion (see the
radial residuals). Choose the scene <i>plane</i>: a planar rig breaks eq. (2).</p>"""


def _file_look(source: str) -> str:
    return (f"""<p><b>What you are looking at.</b> Measured correspondences from \
<b>{esc(source)}</b>: no true
camera exists, so nothing is compared with a truth. In 3D, the file's rig points and the
{_swatch("recovered_camera", "estimate")} (the orange pyramid) that the method recovers from them. \
Left, top: the
image. {_swatch("observed", "Blue circles")} are the file's pixels, \
{_swatch("reprojected", "red dots")} are where
the estimate puts the rig points, and {_swatch("residual", "green lines")} are the residuals, \
magnified (the gain
is in the legend): they are the only evidence of how good the calibration is.</p>
<p><b>Try this.</b> Switch the <i>method</i> and compare the RMS; under <i>refine</i>, add \
distortion terms and
see whether the residuals lose their radial pattern. Untick <i>use the points file</i> \
to go back to the
synthetic camera.</p>""")


def intro_html(source: str | None = None) -> str:
    """The collapsible "what am I looking at?", for the synthetic camera or for the points file
    ``source``.

    With a file in use a line above it says so, visible with the intro closed.
    """
    head = ("" if source is None else
            '<p class="cl-note" data-calib="intro-file">Calibrating from the points file '
            f'<b>{esc(source)}</b>: '
            "there is no true camera.</p>")
    body = _SYNTHETIC_LOOK if source is None else _file_look(source)
    return (f'<div class="cl">{head}<details class="cl-intro" data-calib="intro" '
            f'data-mode="{"synthetic" if source is None else "file"}">'
            f"<summary>What am I looking at?</summary>\n{body}\n</details></div>")


INTRO_HTML = intro_html()


def _window_aspect(client) -> float:
    """The browser window's width / height: its first camera message came before any panel was
    docked."""
    try:
        return float(client.camera.aspect)
    except (AssertionError, AttributeError, ZeroDivisionError):
        # no camera message (a headless client)
        return 16 / 9


class _MarkedPanel:
    """A viser panel whose every tab begins with the stage's mark of ``key`` (app.views.stage)."""

    def __init__(self, panel, gui, key: str):
        self.panel, self._gui, self._key = panel, gui, key

    def add_tab(self, label: str, icon=None):
        tab = self.panel.add_tab(label, icon)
        with tab:
            self._gui.add_html(stage.panel_mark(self._key))
        return tab


class BrowserLab:
    """The lab of one browser.

    Parameters
    ----------
    client : viser.ClientHandle
    scene : str
        The initial scene.
    data : PointsFile, optional
        A points file to start with (``calib-lab serve --data``).
    rig : Rig, optional
        A rig that is not a stored scene (the benchmark).
    homework : callable, optional
        ``build(gui)`` for the Homework tab; :func:`app.views.homework_tab.build` by default.
    pool : ComputePool, optional
        Worker processes to compute in (the server's); by default this process.
    present : bool
        Start in presentation mode (``calib-lab serve --present``).
    lesson : str, optional
        A lesson to open on (``calib-lab serve --lesson``; its tab comes first).
    """

    def __init__(self, client, *, scene: str, data: PointsFile | None = None,
                 rig: Rig | None = None, homework=None, pool=None, present: bool = False,
                 lesson: str | None = None):
        self.client = client
        self.rig = rig
        self.rng = np.random.default_rng()
        # What the browser does before the lab is built waits for it (act): no action meets half
        # a lab.
        self._built = False
        self._early: list[Callable[[], None]] = []
        self._early_lock = threading.Lock()
        gui = client.gui
        gui.configure_theme(show_share_button=False, control_width="large", dark_mode=False,
                            brand_color=(31, 78, 158))
        state = LabState.from_scene(scene, use_file=data is not None, **data_size_fields(data))
        # The controls panel (viser's main panel), docked right.
        self.style = gui.add_html(f"<style>{page_css(present)}</style>")
        gui.add_html(FIT_HTML)  # every formula whole: a wide one shrinks to its panel
        # tables sorted by a click on a heading keep their order when sent anew
        gui.add_html(SORTABLE_HTML)
        self.intro = gui.add_html(INTRO_HTML)
        self.intro_source: str | None = None
        self.present = gui.add_checkbox("presentation mode", initial_value=bool(present),
                                        hint="Larger words, dots and lines, for the back row "
                                             "of a lecture hall")
        self.present.on_update(
            lambda event: self.act(lambda: self.set_presentation(self.present.value)))
        # The stage: which panel is big (app.views.stage); a button each, keys 1-9, 0 and -.
        self.stage_choice: str | None = "lessons" if lesson is not None else None
        self.stages = tuple(s.key for s in stage.STAGES if s.key != "class")
        gui.add_html('<div class="cl cl-stage-head">On stage <span>(keys 1-9, 0, -)</span></div>')
        self.stage_buttons = gui.add_button_group(stage.LABEL,
                                                  [stage.LABELS[k] for k in self.stages])
        self.stage_buttons.on_click(lambda event: self.act(
            lambda: self.set_stage(stage.by_label(str(self.stage_buttons.value)))))
        gui.add_html(stage.keys_html(self.stage_buttons, len(stage.STAGES)))
        self._window_aspect = _window_aspect(client)
        self.alert = gui.add_html("")
        # The session exists before any control: a browser's first value (the setting its address
        # holds, written into the share box by the page) can arrive while the rest of the page is
        # being built. Nothing is computed or rendered before ``start`` below.
        remote = {} if pool is None else {"compute_fn": pool.compute, "compute_slots": pool.slots}
        self.session = LabSession(state, render=self._render, report_error=self._show_alert,
                                  data=data, rig=rig, name=f"client {client.client_id}", **remote)
        self.controls = ctl.build_controls(gui, self, state, scenes=list_scenes(),
                                           methods=list(METHODS),
                                           n_points=len(self._rig(state).points_world_mm))
        _UPLOADS.install(client, on_refused=self._file_refused)
        # a value viser cannot cast: one line, no traceback
        guard_gui_updates(client, on_refused=self._refuse_value)
        self._said_limited = RateLimit(per_s=0.2, burst=1)  # the page says so at most every 5 s
        limit_gui_updates(client, RateLimit(VALUES_PER_S, VALUES_AT_ONCE).allow,
                          retry_s=1.0 / VALUES_PER_S, on_limited=self._values_limited)
        pace_messages(client, RateLimit(MESSAGES_PER_S, MESSAGES_AT_ONCE).allow,
                      retry_s=1.0 / MESSAGES_PER_S)
        self._experiment_asked = threading.Lock()  # held while a run waits or runs
        # The views, each a docked panel of one column on the left; the stage (app.views.stage)
        # shows one of them, or two, and gives the rest of the width to the 3D view or to them.
        self.panels: dict = {}
        with self._panel("image", "Image the camera sees"):
            self.image = image_view.build(gui)
        with self._panel("derivation", "Derivation"):
            self.status = status.build(gui)  # the error and the teaching moments, first
            self.derivation = derivation_panel.build(gui)
        self._build_lessons(gui, data)
        with self._panel("results", "Results"):
            self.results = results_table.build(gui)
            self.influence = influence_table.build(gui)
            self.opencv = opencv_panel.build(
                gui, on_download=lambda: self.session.submit(self._download_opencv),
                on_compare=lambda: self.session.submit(self._compare_opencv))
            self.instruments = instruments_view.build(gui)
        with self._panel("experiment", "Experiment"):
            self.experiment = experiment_tab.build(gui, self.run_experiment)
            experiment_tab.set_present(self.experiment, bool(self.present.value))
        with self._panel("homework", "Homework"):
            self._build_homework(gui, homework)
        with self._panel("photo", "Photo"):
            self.photo = photo_view.build(
                gui, lambda source: self.act(lambda: self.update(points_source=source)))
        with self._panel("board", "Board"):
            self.board = board_tab.build(gui, client, self)
        gui.main_panel.dock_right()
        gui.main_panel.set_width(_CONTROLS_WIDTH)
        self.panels["image"].set_width(_LEFT_WIDTH)
        self.scene = scene3d.build(client.scene, client, present=bool(self.present.value),
                                   canvas_aspect=self._window_aspect * canvas_share(present))
        self._show_view()
        if data is not None:
            self._show_file(data)
            self._sync(state)
        self._build_more(client)
        self.session.start()
        if lesson is not None:
            self.session.submit(lambda: lessons_tab.open_lesson(self.lessons, self, lesson))
        self._open()

    def _build_more(self, client) -> None:
        """Panels of another kind of lab (a class's), built before the browser's actions run."""

    # -- a browser's actions, once the lab is built ---------------------------------------------
    def act(self, action: Callable[[], None]) -> None:
        """Run ``action`` (a control's callback's work) now, or as soon as the lab is built.

        viser runs a control's callbacks as soon as the control exists, while
        the rest of the page is still being built (the page types a link's
        setting into its box at once): such an action waits, in order, and runs
        when the lab is complete (:meth:`_open`); nothing the browser sent is lost.
        """
        if not self._built:
            with self._early_lock:
                if not self._built:
                    self._early.append(action)
                    return
        action()

    def _open(self) -> None:
        """The lab is built: run what the browser did meanwhile, then every action as it comes."""
        while True:
            with self._early_lock:
                early, self._early = self._early, []
                if not early:
                    self._built = True
                    return
            for action in early:
                try:
                    action()
                except Exception:  # as viser would for the callback: logged, the lab still opens
                    log.exception("an action of client %s before its lab was built failed",
                                  self.client.client_id)

    # -- views ------------------------------------------------------------------------------
    def _render(self, result: LabResult) -> None:
        with self.client.atomic():
            self._render_views(result)
            scene3d.update(self.scene, result)

    def _render_views(self, result: LabResult) -> None:
        """Everything of ``result`` but the 3D scene: the GUI views and the controls' options and
        setting."""
        with self.client.atomic():
            self._show_intro(result)
            image_view.update(self.image, result)
            status.update(self.status, result)
            derivation_panel.update(self.derivation, result)
            results_table.update(self.results, result)
            influence_table.update(self.influence, result)
            opencv_panel.update(self.opencv, result)
            instruments_view.update(self.instruments, result)
            lessons_tab.update(self.lessons, result)
            photo_view.update(self.photo, result)
            ctl.show_method_options(self.controls, result.method_options)
            if not result.draft:  # the share box and the address follow once the control rests
                ctl.show_setting(self.controls, result.state, self.view_setting())

    def _show_intro(self, result: LabResult) -> None:
        """The intro speaks of the points file while one is in use, of the synthetic camera
        otherwise."""
        data = self.session.data
        source = (data.source if result.state.use_file and result.rig is None and data is not None
                  else None)
        if source != self.intro_source:
            self.intro.content = intro_html(source)
            self.intro_source = source

    def _refuse_value(self, field: str, message: str) -> None:
        self.session.refuse(field, message)

    def _values_limited(self) -> None:
        if self._said_limited.allow():
            self.session.refuse("values", f"this page sent more than {VALUES_PER_S:.0f} values a "
                                "second; the newest of each control is used, the others are "
                                "dropped")

    def _show_alert(self, message: str | None) -> None:
        self.alert.content = ("" if message is None else
                              '<div class="cl"><p class="cl-error" data-calib="alert">'
                              f'{esc(message)}</p></div>')

    def _build_homework(self, gui, build) -> None:
        """The Homework tab; a failure there shows a message and never breaks the lab."""
        try:
            if build is None:
                from .views import homework_tab

                build = homework_tab.build
            self.homework = build(gui)
        except Exception as exc:  # a broken tab must not take the lab down
            log.exception("the homework tab failed to build")
            gui.add_html('<div class="cl"><p class="cl-error" data-calib="homework-error">'
                         'The homework tab could '
                         f'not be built: {esc(type(exc).__name__)}: {esc(exc)}</p></div>')

    def _build_lessons(self, gui, data: PointsFile | None) -> None:
        with self._panel("lessons", "Lessons"):
            self.lessons = lessons_tab.build(gui, self, data=data)

    @contextlib.contextmanager
    def _panel(self, key: str, title: str):
        """A docked panel of the left column, below the last one, holding the stage's mark for
        ``key``."""
        gui = self.client.gui
        panel = gui.add_panel()
        with panel.add_tab(title):
            gui.add_html(stage.panel_mark(key))
            yield panel
        if self.panels:
            panel.dock_below(list(self.panels.values())[-1])
        else:
            panel.dock_left()
        self.panels[key] = panel

    def stage_panel(self, key: str):
        """A docked panel for the stage ``key`` made after the page (the lecturer's class views).

        Its tabs are the caller's (``panel.add_tab``); each holds the stage's mark first. The
        stage's buttons gain ``key``'s.
        """
        gui = self.client.gui
        panel = _MarkedPanel(gui.add_panel(), gui, key)
        panel.panel.dock_below(list(self.panels.values())[-1])
        self.panels[key] = panel.panel
        if key not in self.stages:
            self.stages = self.stages + (key,)
            self.stage_buttons.options = tuple(stage.LABELS[k] for k in self.stages)
        self._show_view()
        return panel

    # -- the stage and presentation mode -------------------------------------------------------
    @property
    def stage(self) -> str:
        """The stage shown: the user's choice, or presentation mode's or the normal mode's
        default."""
        return self.stage_choice or stage.default(bool(self.present.value))

    def set_stage(self, key: str | None) -> None:
        """Put ``key`` on stage (None: the mode's default); the page's CSS, the 3D view's width, the
        address."""
        if key is not None and key not in self.stages:
            return
        self.stage_choice = key
        self._show_view()

    def set_presentation(self, on: bool) -> None:
        """Presentation mode on or off: the page's CSS and the 3D view's line widths."""
        if bool(self.present.value) != bool(on):
            self.present.value = bool(on)  # its callback comes back here
            return
        if hasattr(self, "scene"):  # else the page is being built: its end shows the view
            scene3d.set_presentation(self.scene, bool(on))
        if hasattr(self, "experiment"):
            experiment_tab.set_present(self.experiment, bool(on))
        self._show_view()

    def _show_view(self) -> None:
        # a setting that arrives while the page is built: shown at its end
        if not hasattr(self, "scene"):
            return
        on = bool(self.present.value)
        key = self.stage
        content = (f'<style data-calib="page-style" data-stage="{key}" '
                   f'data-present="{str(on).lower()}">'
                   f"{page_css(on)}\n{stage.css(key, on, self.stage_buttons, self.stages)}</style>")
        if self.style.content != content:
            self.style.content = content
        share = stage.canvas_share(key, on)
        if share > 0:  # the 3D view frames the rig for the width it has
            self.scene.canvas_aspect = self._window_aspect * share
        result = self.session.last_result
        if result is not None:
            ctl.show_setting(self.controls, result.state, self.view_setting())

    def view_setting(self) -> dict:
        """The page's part of the setting: presentation mode and the stage the user chose."""
        return {"present": bool(self.present.value), "stage": self.stage_choice}

    def _apply_view(self, view: dict) -> None:
        if "stage" in view:
            self.stage_choice = view["stage"] if view["stage"] in self.stages else None
        if "present" in view and bool(view["present"]) != bool(self.present.value):
            self.present.value = bool(view["present"])  # its callback shows the view
        else:
            self._show_view()

    def _rig(self, state: LabState) -> Rig:
        return self.rig if self.rig is not None else load_scene(state.scene)

    # -- actions (called by the controls' callbacks; each one line of work or a job) --------
    def update(self, **changes) -> None:
        state = self.session.update(**changes)
        if any(getattr(state, name) != value for name, value in changes.items()):
            # clamped or refused at the boundary: the control shows what the lab uses
            self._sync(state)

    def set_use_file(self, flag: bool) -> None:
        self._sync(self.session.update(use_file=bool(flag), max_points=0))

    def apply_state(self, state: LabState) -> None:
        """Set the whole state (a lesson's step, or the student's setting back) and show it in the
        controls."""
        self._sync(self.session.transform(lambda s: state))

    def apply_setting(self, text: str) -> None:
        """A setting's text (from the page's address, local storage or pasted): its fields,
        checked."""
        from . import url_state

        try:
            changes = url_state.decode(text)
        except CalibError as exc:
            self._show_alert(str(exc))
            return
        changes, view = url_state.split_view(changes)
        if view:
            self._apply_view(view)
        self._sync(self.session.transform(lambda s: url_state.apply(s, changes)))

    def reset(self) -> None:
        self._sync(self.session.transform(
            lambda s: s.with_scene(s.scene).replace(max_points=s.max_points)))

    def choose_scene(self, name: str) -> None:
        self._sync(self.session.transform(lambda s: s.with_scene(name).replace(use_file=False)))

    def random_camera(self) -> None:
        def job() -> None:
            self._sync(self.session.transform(lambda s: random_camera(s, self.rng, rig=self.rig)))

        self.session.submit(job)

    def load_upload(self, name: str, content: bytes) -> None:
        name = str(name)  # a browser names the file: shown in the page and the log, so bounded
        name = name if len(name) <= MAX_FILE_NAME_CHARS else name[:MAX_FILE_NAME_CHARS - 1] + "…"
        self.session.submit(lambda: self._load(name, content))

    def run_experiment(self) -> None:
        """Run the experiment in the lab's worker, unless a run already waits or runs (one per
        lab)."""
        if self._experiment_asked.acquire(blocking=False):  # atomic: clicks run in viser's threads
            self.session.submit(self._experiment)

    def close(self) -> None:
        _UPLOADS.release_client(self.client.client_id)
        self.session.close()

    # -- jobs, in the lab's worker ------------------------------------------------------------
    def _sync(self, state: LabState) -> None:
        data = self.session.data
        n = (len(data.points_world_mm) if state.use_file and data is not None
             else len(self._rig(state).points_world_mm))
        ctl.sync_controls(self.controls, state, n_points=n)

    def _load(self, name: str, content: bytes) -> None:
        """Parse an upload; on success calibrate from it, on failure say why and keep everything."""
        try:
            if len(content) > MAX_UPLOAD_BYTES:
                raise CalibError(f"{name}: {len(content) / 1e6:.1f} MB is more than the "
                                 f"{MAX_UPLOAD_BYTES / 1e6:.0f} MB a points file may have here")
            try:
                text = content.decode("utf-8")
            except UnicodeDecodeError:
                raise CalibError(f"{name}: not a text file (expected lines 'X Y Z u v')") from None
            data = parse_points(text, source=name, max_points=MAX_FILE_POINTS)
        except CalibError as exc:
            self._file_refused(str(exc))
            return
        self._show_alert(None)
        self.session.set_data(data, use_file=True, max_points=0, **data_size_fields(data))
        self._show_file(data)
        if getattr(self, "lessons", None) is not None:
            lessons_tab.offer(self.lessons, data)  # an uploaded Oulu file: Figure 1.17's lesson
        self._sync(self.session.state)

    def _file_refused(self, reason: str) -> None:
        self.controls.file_status.content = f"**Not loaded:** {reason}"
        self._show_alert(f"The file was not loaded: {reason}. The lab keeps its previous data.")

    def _show_file(self, data: PointsFile) -> None:
        self.controls.file_status.content = (f"Loaded **{data.source}**: "
                                             f"{len(data.points_world_mm)} points. "
                                             "There is no truth for real data.")
        self.controls.use_file.disabled = False
        self.controls.use_file.value = self.session.state.use_file

    def shown_result(self) -> LabResult | None:
        """The result this page's views show (a class follower's: the lecturer's)."""
        return self.session.last_result

    def _download_opencv(self) -> None:
        """Send the current estimate as an OpenCV FileStorage file, and say what k1..k3 it took."""
        result = self.shown_result()
        try:
            name, content, words = opencv_panel.export(result)
        except CalibError as exc:
            opencv_panel.show_error(self.opencv, str(exc), result)
            return
        self.client.send_file_download(name, content, save_immediately=True)
        opencv_panel.show(self.opencv, words, result)

    def _compare_opencv(self) -> None:
        """OpenCV's calibrateCamera on the lab's points, beside the current estimate."""
        result = self.shown_result()
        try:
            words = opencv_panel.compare(result)
        except CalibError as exc:
            opencv_panel.show_error(self.opencv, str(exc), result)
            return
        opencv_panel.show(self.opencv, words, result)

    def _experiment(self) -> None:
        try:
            self._run_experiment()
        finally:
            self._experiment_asked.release()

    def _run_experiment(self) -> None:
        h = self.experiment
        state = self.session.state
        try:
            experiment_tab.show_running(h, "Running the experiment…")
            image, text = experiment_tab.run(state, self._rig(state))
        except CalibError as exc:
            experiment_tab.show_error(h, str(exc))
            return
        except Exception as exc:
            experiment_tab.show_error(h, f"The experiment failed: {type(exc).__name__}: {exc}")
            raise
        experiment_tab.show_figure(h, image, text)
