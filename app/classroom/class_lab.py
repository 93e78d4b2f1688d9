"""ClassLab: a browser's lab in a class, which follows the lecturer or explores on its own.

A :class:`app.browser_lab.BrowserLab` (the same controls and views) with the
class panel (:mod:`app.classroom.student_panel`) and, after the token, the
lecturer's (:mod:`app.classroom.lecturer_panel`). While it follows, the lab's
own computation is idle: the views show the lecturer's result, computed once
for the class (:mod:`app.classroom.follow`). Touching a control while
following detaches first, so the change is the student's own.

The 3D view of a follower is the class's: one scene on the server's scene
API (:attr:`Classroom.scene`, under ``/class/w``) that the broadcast updates
once per lecturer result for every browser. Each browser has its own frame
``/class`` above it, the gate: shown while it follows (and its own ``/w``
scene hidden), hidden while it explores on its own or leads (its own scene
shown). viser's client draws a node under the variant of its parent's name
that a browser has, so a browser's own hidden ``/class`` hides the shared
nodes for that browser only. Per follower there remain its controls, its
GUI views (prerendered strings) and, when the rig changes, its viewer's aim.
"""

from __future__ import annotations

import dataclasses
import logging
import secrets
import threading

from app import controls as ctl
from app.browser_lab import BrowserLab
from app.lab.compute import compute
from app.lab.result import LabResult
from app.lab.state import LabState
from app.views import lessons_tab, scene3d
from app.viser_private import set_value_quietly
from calib.errors import CalibError

from . import lecturer_panel, student_panel
from .experiment import Report
from .identity import name_key
from .roster import RateLimit

__all__ = ["ClassLab", "CLASS_GATE", "lead_html"]

# each browser's own frame above the class's shared scene (its root: CLASS_GATE + "/w")
CLASS_GATE = "/class"

log = logging.getLogger(__name__)

_SEED_RANGE = 10**6


_FIELDS = tuple(f.name for f in dataclasses.fields(LabState))
# The last pair compared and its answer: every follower compares the same two states in a round.
_last_diff: tuple = (None, None, frozenset())


def _changed_fields(old: LabState, new: LabState) -> frozenset[str]:
    """The names of the fields in which two states differ (computed once per pair for the whole
    class)."""
    global _last_diff
    a, b, changed = _last_diff
    if a is old and b is new:
        return changed
    changed = frozenset(name for name in _FIELDS if getattr(old, name) != getattr(new, name))
    _last_diff = (old, new, changed)  # one tuple, replaced whole: safe to read from another thread
    return changed


class ClassLab(BrowserLab):
    """One browser's lab in a class (``classroom``: the
    :class:`app.classroom.classroom.Classroom`)."""

    def __init__(self, client, *, classroom, pool=None, **kwargs):
        self.classroom = classroom
        self.following = True  # before the lab starts: its first result may arrive at once
        # following, the gate and what is shown change together
        self._follow_lock = threading.Lock()
        self._gated = False  # the class's scene shown (the gate open, the own scene hidden)
        self._synced = None  # the lecturer's state last shown in this page's controls
        self._framed = None  # what this browser's viewer was last aimed at (scene3d.framing_key)
        self.lecturer: lecturer_panel.LecturerPanel | None = None
        self._pool = pool
        self._handins = RateLimit(per_s=0.2, burst=3)  # a hand-in each 5 s, three at once
        self._claims = RateLimit(per_s=0.1, burst=3)
        self._names = RateLimit(per_s=0.1, burst=5)  # name claims and codes tried: a few a minute
        self._round_report: Report | None = None
        self.problem = None
        self.identity = None  # the name this page claimed (app.classroom.identity.Claim)
        self.gate = client.scene.add_frame(CLASS_GATE, show_axes=False, visible=False)
        super().__init__(client, pool=pool, **kwargs)

    def _build_more(self, client) -> None:
        """The class panel, before any action of the browser runs (they detach, which shows it)."""
        self.student = student_panel.build(client.gui, self)

    @property
    def client_id(self) -> int:
        return int(self.client.client_id)

    @property
    def is_lecturer(self) -> bool:
        return self.classroom.roster.is_lecturer(self.client_id)

    # -- the views: own results, or the lecturer's --------------------------------------------
    def _render(self, result: LabResult) -> None:
        if self.is_lecturer:
            with self._follow_lock:
                self._render_own(result)
            self.classroom.lecturer_result(self, result)
            return
        with self._follow_lock:
            if not self.following or self.classroom.broadcast.latest is None:
                self._render_own(result)

    def _render_own(self, result: LabResult | None) -> None:
        """This lab's own result, in its own scene (the class's hidden for this browser)."""
        if result is None:
            return
        with self.client.atomic():
            BrowserLab._render(self, result)
            self._gate(False)

    def _show_own(self) -> None:
        """A job: the own scene again after following (the state may not have changed: no new
        result)."""
        with self._follow_lock:
            # else a new result of its own was shown meanwhile
            if not self.following and self._gated:
                self._render_own(self.session.last_result)

    def show_followed(self, result: LabResult) -> None:
        """Show the lecturer's result and setting (in the broadcast thread, after the class's
        scene)."""
        if result is None:
            return
        with self._follow_lock:
            if not self.following:
                return
            # the controls and the views in one window: one wake-up of viser's loop
            with self.client.atomic():
                self._sync_followed(result)
                shared = self.classroom.scene
                # a class without a server's scene (no LabServer): this page's own
                if shared is None:
                    BrowserLab._render(self, result)
                else:
                    self._render_views(result)
                where = self.classroom.lesson_place()
                # the lecturer's lesson and step (the setting came with the result)
                if where is not None:
                    lessons_tab.follow(self.lessons, where)
                if shared is None:
                    return
                key = scene3d.framing_key(shared)
                if key != self._framed:  # a new rig or file: aim this browser's viewer, once
                    self._framed = key
                    scene3d.frame(shared, self.client, self.scene.canvas_aspect, result)
                self._gate(True)

    def shown_result(self) -> LabResult | None:
        """While following, the lecturer's result (what the views show): OpenCV's buttons use it."""
        latest = self.classroom.broadcast.latest
        if self.following and not self.is_lecturer and latest is not None:
            return latest
        return super().shown_result()

    def lesson_moved(self) -> None:
        """The lecturer opened, left or stepped through a lesson: the followers' Lessons tabs
        follow now."""
        if self.is_lecturer:
            self.classroom.broadcast.refresh()

    def _sync_followed(self, result: LabResult) -> None:
        """The lecturer's setting in this page's controls, touching only what changed since the
        last one shown.

        While a page follows, its controls are only ever set from here (a user's
        touch detaches first), so a drag of one slider writes that slider only;
        any other change (a scene, the size, a file) goes through
        :func:`app.controls.sync_controls`, which compares every control.
        """
        state, old = result.state, self._synced
        if state is old:
            return
        changed = _changed_fields(old, state) if old is not None else None
        inputs = self.controls.inputs
        if changed is not None and changed <= inputs.keys():
            for name in changed:  # no callback to run: they ignore a change that is not a user's
                set_value_quietly(inputs[name], getattr(state, name))
        else:
            ctl.sync_controls(self.controls, state,
                              n_points=len(result.points_world_mm) if state.use_file else None)
        self._synced = state

    def _gate(self, on: bool) -> None:
        """The class's scene shown for this browser (its own hidden), or the reverse; under
        ``_follow_lock``."""
        if on == self._gated:
            return
        self._gated = on
        with self.client.atomic():
            self.gate.visible = on
            scene3d.set_shown(self.scene, not on)

    # -- following ----------------------------------------------------------------------------
    def detach(self) -> None:
        """Explore on my own: the lab continues from the lecturer's setting, as the student's."""
        if not self.following:
            return
        with self._follow_lock:
            self.following = False
        self.classroom.roster.set_following(self.client_id, False)
        latest = self.classroom.broadcast.latest
        if latest is not None:
            self.session.transform(lambda s: latest.state.replace(use_file=False)
                                   if not s.use_file else latest.state)
        self.session.submit(self._show_own)
        self._show_follow()

    def attach(self) -> None:
        """Back to the lecturer: the lecturer's newest view, and every one after it."""
        with self._follow_lock:
            self.following = True
            self._synced = self._framed = None  # the controls and the viewer were the student's own
        self.classroom.roster.set_following(self.client_id, True)
        self._show_follow()
        # a round with the lecturer's newest view: this page catches up
        self.classroom.broadcast.refresh()

    def _show_follow(self) -> None:
        s = self.student
        s.follow.content = student_panel.follow_html(self.following)
        s.detach.visible, s.attach.visible = self.following, not self.following
        self.classroom.changed()

    def _own(self) -> None:
        if self.following and not self.is_lecturer:
            self.detach()

    # Every action of a control is the student's own: detach first.
    def update(self, **changes) -> None:
        self._own()
        super().update(**changes)

    def set_use_file(self, flag: bool) -> None:
        self._own()
        super().set_use_file(flag)

    def reset(self) -> None:
        self._own()
        super().reset()

    def choose_scene(self, name: str) -> None:
        self._own()
        super().choose_scene(name)

    def random_camera(self) -> None:
        self._own()
        super().random_camera()

    def load_upload(self, name: str, content: bytes) -> None:
        self._own()
        super().load_upload(name, content)

    def apply_setting(self, text: str) -> None:
        self._own()
        super().apply_setting(text)

    def run_experiment(self) -> None:
        self._own()
        super().run_experiment()

    def lesson_touched(self) -> None:
        """A button of the Lessons tab (before its job runs): a follower's own move: it detaches.

        Not in ``apply_state``: ``serve --lesson`` opens the lesson in every page as it
        joins, which is no student's touch.
        """
        self._own()

    # -- the lecturer -------------------------------------------------------------------------
    def claim(self, text: str) -> None:
        self.student.token.value = ""  # the token leaves the page at once (a projector shows it)
        if self._claims.allow():
            self.classroom.claim(self, text)

    def take_back(self) -> None:
        self.classroom.take_back(self)

    def gained_lead(self, from_another: bool) -> None:
        """This page leads now (the classroom decided); ``from_another``: from another page."""
        with self._follow_lock:
            self.following = False
        self.session.submit(self._show_own)
        s = self.student
        s.lecturer_folder.visible = False
        s.detach.visible = s.attach.visible = s.take_back.visible = False
        s.follow.content = lead_html(True, from_another)
        if self.lecturer is None:
            # The lecturer's views on the stage, full width (its button "Class"), not in the docked
            # panel.
            self.lecturer = lecturer_panel.build(self.stage_panel("class"), self.client.gui, self)
        self.classroom.changed()  # the panel's contents
        self.session.submit(lambda: self.classroom.lecturer_result(self, self.session.last_result))

    def lost_lead(self) -> None:
        """Another page took the lead: this one says so, explores on its own, may take it back."""
        s = self.student
        s.follow.content = lead_html(False, True)
        s.take_back.visible = True
        s.detach.visible = s.attach.visible = False
        if self.lecturer is not None:
            self.lecturer.counts.content = lead_html(False, True)

    def start_round(self) -> None:
        self.session.submit(lambda: self.classroom.start_round(self))

    def hand_out(self, kind: str) -> None:
        self.session.submit(lambda: self.classroom.hand_out(self, kind))

    def refresh_class(self) -> None:
        self.classroom.changed()

    def close_homework(self) -> None:
        self.session.submit(lambda: self.classroom.close_homework(self))

    def download_report(self) -> None:
        if self.is_lecturer:  # saved at once: no notification with a link, stacking on every click
            csv_bytes = self.classroom.homework.report_csv().encode("utf-8")
            self.client.send_file_download("class-report.csv", csv_bytes, save_immediately=True)

    # -- a round of the class experiment, in this lab's worker ---------------------------------
    def solve_round(self, number: int, state, rig, bound: dict[str, float]) -> None:
        """Solve the lecturer's camera and method with this lab's own noise; report it to the
        class."""
        def job() -> None:
            own = state.replace(seed=secrets.randbelow(_SEED_RANGE))
            solve = self._pool.compute if self._pool is not None else compute
            result = solve(own, None, rig=rig)
            if result.derivation is None:
                self.classroom.report(self, number, None, result.error or "the method failed")
                return
            est = result.derivation.estimate
            params = est.camera.parameters()
            sigma = {k: float(est.sigma[k]) if est.sigma and k in est.sigma
                     else bound.get(k, float("nan"))
                     for k in params}
            self.classroom.report(self, number, Report(str(self.client_id), params, sigma), None)

        self.session.submit(job)

    # -- the class homework -------------------------------------------------------------------
    def get_problem(self, name: str, code: str = "") -> None:
        self.session.submit(lambda: self._get_problem(name, code))

    def _get_problem(self, name: str, code: str) -> None:
        """Claim the name (or resume it with its code), then show this round's problem for it."""
        tab = self.student.homework
        homework = self.classroom.homework
        try:
            held = self.identity
            if held is None or name_key(name) != name_key(held.name) or code:
                if not self._names.allow():
                    raise CalibError("too many names or codes tried from this page: wait a minute")
                claim, new_code = homework.claim(name, code)
                self.identity = claim
                tab.who.content = student_panel.who_html(claim.name, new_code)
                tab.code.value = ""
            problem = homework.problem_for(self.identity)
        except CalibError as exc:
            tab.say(str(exc))
            return
        self.problem = problem
        tab.show_class_problem(problem)

    def hand_in(self) -> None:
        self.session.submit(self._hand_in)

    def _hand_in(self) -> None:
        tab = self.student.homework
        if self.problem is None:
            tab.say("get your problem first (type your name above)")
            return
        if not self._handins.allow():
            tab.say("You handed in a moment ago: wait a few seconds and check again.")
            return
        values, errors = tab.check_here()
        if errors:  # a box or a paste that does not parse: nothing handed in; the page says why
            tab.not_handed_in(errors)
            return
        try:
            self.classroom.submit(self, self.identity, self.problem, values)
        except CalibError as exc:
            tab.not_handed_in([str(exc)])


def lead_html(leads: bool, handed_over: bool) -> str:
    """What a lecturer's page says of the lead: it leads (taken from another page), or lost it."""
    if leads:
        text = "You lead the class."
        if handed_over:
            text += (" <b>You take the lead from another page</b> (the lecturer's other device?): "
                     "that page is told, and can take it back.")
    else:
        text = ("<b>Another page took the lead</b> by typing the lecturer token: your buttons no "
                "longer lead the class. <b>Take back the lead</b> if that was not you.")
    return (f'<div class="cl" data-calib="follow-state" data-lecturer="{str(leads).lower()}" '
            f'data-handed-over="{str(handed_over).lower()}"><p>{text}</p></div>')
