"""BrowserLab: one browser's lab, its page (controls and views) bound to its LabSession.

Built in ``on_client_connect`` on ``client.gui`` / ``client.scene`` only, so that
every student has their own camera; dropped in ``on_client_disconnect``.

Layout (a 1920 x 1080 projector; every panel can be moved, resized or
minimised in the page): the 3D scene fills the window; the controls are docked
right, after a short "what you are looking at / try this"; on the left, the
image view over the derivation (with tabs for the results, the experiment and
the homework).
"""

from __future__ import annotations

import logging

import numpy as np

from calib.errors import CalibError
from calib.methods import METHODS
from calib.pointsfile import PointsFile, parse_points
from scenes import Rig, list_scenes, load_scene

from . import controls as ctl
from .lab.cameras import random_camera
from .lab.result import LabResult
from .lab.session import LabSession
from .lab.state import LabState
from .views import derivation_panel, experiment_tab, image_view, results_table, scene3d, status
from .views import photo_view
from .views.style import PAGE_CSS, esc
from .viser_private import UploadGuard

__all__ = ["BrowserLab", "MAX_UPLOAD_BYTES", "MAX_FILE_POINTS"]

log = logging.getLogger(__name__)

# Uploads are bounded: a points file of 20,000 lines is ~1 MB; more would only slow the lab.
MAX_UPLOAD_BYTES = 2 * 1024 * 1024
MAX_FILE_POINTS = 20_000
# Checked as the parts arrive, before viser buffers them; one guard for all labs: the server's memory is one.
_UPLOADS = UploadGuard(max_bytes=MAX_UPLOAD_BYTES)
# Panel widths in CSS pixels (the user can drag them).
_CONTROLS_WIDTH = 400
_LEFT_WIDTH = 600

INTRO_HTML = """<div class="cl cl-intro">
<h3>Calib Lab: calibrating a camera from a known 3D rig</h3>
<p><b>What you are looking at.</b> A camera (dark pyramid) photographs a rig of dots on two faces. Left, top:
its image. <span style="color:#1f4e9e">Blue circles</span> are the observed dots (with noise),
<span style="color:#d62728">red dots</span> are where the calibrated camera (orange pyramid) puts them, and
<span style="color:#1b7f3b">green lines</span> are the residuals, magnified. Left, below: the lecture's
derivation with the live numbers, equation by equation.</p>
<p><b>Try this.</b> Drag <i>alpha</i> and watch α of eq. (8) follow it. Raise the <i>noise</i>: the RMS and
the smallest singular value grow. Set <i>kappa1</i> = 0.3: a linear method cannot fit distortion (see the
radial residuals). Choose the scene <i>plane</i>: a planar rig breaks eq. (2).</p>
</div>"""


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
    """

    def __init__(self, client, *, scene: str, data: PointsFile | None = None, rig: Rig | None = None,
                 homework=None, pool=None):
        self.client = client
        self.rig = rig
        self.rng = np.random.default_rng()
        gui = client.gui
        gui.configure_theme(show_share_button=False, control_width="large", dark_mode=False,
                            brand_color=(31, 78, 158))
        state = LabState.from_scene(scene, use_file=data is not None)
        # The controls panel (viser's main panel), docked right.
        gui.add_html(f"<style>{PAGE_CSS}</style>")
        gui.add_html(INTRO_HTML)
        self.alert = gui.add_html("")
        self.controls = ctl.build_controls(gui, self, state, scenes=list_scenes(), methods=list(METHODS),
                                           n_points=len(self._rig(state).points_world_mm))
        _UPLOADS.install(client, on_refused=self._file_refused)
        # The image and the status, top left.
        self.image_panel = gui.add_panel()
        with self.image_panel.add_tab("Image the camera sees"):
            self.image = image_view.build(gui)
        # The derivation and friends, below it.
        self.info_panel = gui.add_panel()
        with self.info_panel.add_tab("Derivation"):
            self.status = status.build(gui)  # the error and the teaching moments, first
            self.derivation = derivation_panel.build(gui)
        with self.info_panel.add_tab("Results"):
            self.results = results_table.build(gui)
        with self.info_panel.add_tab("Experiment"):
            self.experiment = experiment_tab.build(gui, self.run_experiment)
        with self.info_panel.add_tab("Homework"):
            self._build_homework(gui, homework)
        with self.info_panel.add_tab("Photo"):
            self.photo = photo_view.build(gui, lambda source: self.update(points_source=source))
        gui.main_panel.dock_right()
        gui.main_panel.set_width(_CONTROLS_WIDTH)
        self.image_panel.dock_left()
        self.image_panel.set_width(_LEFT_WIDTH)
        self.info_panel.dock_below(self.image_panel)
        self.scene = scene3d.build(client.scene, client)
        remote = {} if pool is None else {"compute_fn": pool.compute, "compute_slots": pool.slots}
        self.session = LabSession(state, render=self._render, report_error=self._show_alert, data=data, rig=rig,
                                  name=f"client {client.client_id}", **remote)
        if data is not None:
            self._show_file(data)
            self._sync(state)
        self.session.start()

    # -- views ------------------------------------------------------------------------------
    def _render(self, result: LabResult) -> None:
        with self.client.atomic():
            image_view.update(self.image, result)
            status.update(self.status, result)
            derivation_panel.update(self.derivation, result)
            results_table.update(self.results, result)
            photo_view.update(self.photo, result)
            scene3d.update(self.scene, result)
            ctl.show_method_options(self.controls, result.method_options)

    def _show_alert(self, message: str | None) -> None:
        self.alert.content = "" if message is None else f'<div class="cl"><p class="cl-error" data-calib="alert">{esc(message)}</p></div>'

    def _build_homework(self, gui, build) -> None:
        """The Homework tab; a failure there shows a message and never breaks the lab."""
        try:
            if build is None:
                from .views import homework_tab

                build = homework_tab.build
            build(gui)
        except Exception as exc:  # a broken tab must not take the lab down
            log.exception("the homework tab failed to build")
            gui.add_html(f'<div class="cl"><p class="cl-error" data-calib="homework-error">The homework tab could '
                         f'not be built: {esc(type(exc).__name__)}: {esc(exc)}</p></div>')

    def _rig(self, state: LabState) -> Rig:
        return self.rig if self.rig is not None else load_scene(state.scene)

    # -- actions (called by the controls' callbacks; each one line of work or a job) --------
    def update(self, **changes) -> None:
        self.session.update(**changes)

    def set_use_file(self, flag: bool) -> None:
        self._sync(self.session.update(use_file=bool(flag), max_points=0))

    def reset(self) -> None:
        self._sync(self.session.transform(lambda s: s.with_scene(s.scene).replace(max_points=s.max_points)))

    def choose_scene(self, name: str) -> None:
        self._sync(self.session.transform(lambda s: s.with_scene(name).replace(use_file=False)))

    def random_camera(self) -> None:
        def job() -> None:
            self._sync(self.session.transform(lambda s: random_camera(s, self.rng, rig=self.rig)))

        self.session.submit(job)

    def load_upload(self, name: str, content: bytes) -> None:
        self.session.submit(lambda: self._load(name, content))

    def run_experiment(self) -> None:
        self.session.submit(self._experiment)

    def close(self) -> None:
        _UPLOADS.release_client(self.client.client_id)
        self.session.close()

    # -- jobs, in the lab's worker ------------------------------------------------------------
    def _sync(self, state: LabState) -> None:
        data = self.session.data
        n = len(data.points_world_mm) if state.use_file and data is not None else len(self._rig(state).points_world_mm)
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
        self.session.set_data(data, use_file=True, max_points=0)
        self._show_file(data)
        self._sync(self.session.state)

    def _file_refused(self, reason: str) -> None:
        self.controls.file_status.content = f"**Not loaded:** {reason}"
        self._show_alert(f"The file was not loaded: {reason}. The lab keeps its previous data.")

    def _show_file(self, data: PointsFile) -> None:
        self.controls.file_status.content = (f"Loaded **{data.source}**: {len(data.points_world_mm)} points. "
                                             "There is no truth for real data.")
        self.controls.use_file.disabled = False
        self.controls.use_file.value = self.session.state.use_file

    def _experiment(self) -> None:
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
