"""Classroom: the class's shared state: the token, who is here, follow-me, the experiment, the
homework.

One object per ``calib-lab serve --class``. The followers' 3D view is one
scene for the whole class (:attr:`Classroom.scene`, on the server's scene
API once the server is bound: :meth:`Classroom.bind`), drawn once per
lecturer result by the broadcast thread before it writes each follower's
controls and views. Every lecturer action checks the caller's role here (a student's browser has no
lecturer controls, and a call from one is refused). The lead is handed over, never lost: a page that
types the token takes it, the page that led is told so and offered "Take back the lead" (any page
that typed the token may take it back). A round pools one report per page connected now (a page that
leaves takes its report with it). The lecturer's panel and the students' "where you are"
are refreshed by one thread, at most a few times a second, from the newest
class state.
"""

from __future__ import annotations

import logging
import threading
import time

from app.views import scene3d
from calib.errors import CalibError
from calib.study import run_experiment
from scenes import load_scene

from . import lecturer_panel, student_panel
from .class_lab import CLASS_GATE, ClassLab
from .experiment import Report, pool_reports
from .follow import Broadcast
from .homework import ClassHomework
from .roster import Roster
from .token import matches, new_token, redacted

__all__ = ["Classroom"]

log = logging.getLogger(__name__)

_REFRESH_S = 0.25  # the lecturer's panel and the students' positions, at most 4 times a second


class Classroom:
    """The shared state of one class.

    Parameters
    ----------
    token : str, optional
        The lecturer's token; a fresh one by default (:func:`app.classroom.token.new_token`).
    class_dir : path, optional
        Where hand-ins are kept (``--class-dir``).
    """

    def __init__(self, *, token: str | None = None, class_dir=None):
        self.token = token or new_token()
        self.roster = Roster()
        self.labs: dict[int, ClassLab] = {}
        self.lecturer_id: int | None = None
        self._proven: set[int] = set()  # pages that typed the token: each may take the lead back
        self.homework = ClassHomework(load_scene, class_dir)
        self.scene: scene3d.Scene3DHandles | None = None  # the followers' shared 3D scene (bind)
        # how often it was drawn: once per lecturer result shown, whatever the class size
        self.scene_updates = 0
        self.broadcast = Broadcast(self._followers, shared=self._draw_scene)
        self._lock = threading.Lock()
        self.round_no = 0
        self.round_truth: dict[str, float] = {}
        self.round_reports: dict[int, Report] = {}
        self.round_heading = None
        self._dirty = threading.Event()
        self._closed = False
        self._refresher = threading.Thread(target=self._refresh_loop, name="calib-lab-class",
                                           daemon=True)
        self._refresher.start()

    # -- the server's hooks -------------------------------------------------------------------
    def bind(self, server, present: bool = False) -> None:
        """The class's shared 3D scene on ``server`` (a ``viser.ViserServer``: its scene reaches
        every browser).

        Every browser gets its messages once (viser's broadcast buffer; a browser
        that joins later gets them replayed); each shows or hides it with its own
        gate frame (:data:`app.classroom.class_lab.CLASS_GATE`). ``present``:
        the lines and labels of presentation mode (``calib-lab serve --present``),
        for the whole class (a student's own switch changes its own scene).
        """
        self.scene = scene3d.build(server.scene, None, present=present, root=f"{CLASS_GATE}/w")

    def lab(self, client, **kwargs) -> ClassLab:
        """Build a browser's lab (the server's ``on_client_connect``)."""
        self.roster.join(int(client.client_id))
        try:
            lab = ClassLab(client, classroom=self, **kwargs)
        except Exception:
            self.roster.leave(int(client.client_id))
            raise
        with self._lock:
            self.labs[lab.client_id] = lab
        self.broadcast.refresh()  # the lecturer's newest view, in the class's scene and this page
        self._join_round(lab)
        self.changed()
        return lab

    def left(self, lab) -> None:
        with self._lock:
            self.labs.pop(lab.client_id, None)
            self._proven.discard(lab.client_id)
            self.round_reports.pop(lab.client_id, None)  # a round counts the pages connected now
            if self.lecturer_id == lab.client_id:
                self.lecturer_id = None
        self.roster.leave(lab.client_id)
        self.changed()

    def close(self) -> None:
        self._closed = True
        self._dirty.set()
        self.broadcast.close()
        self.homework.close()

    # -- follow me ----------------------------------------------------------------------------
    def _draw_scene(self, result) -> None:
        """The lecturer's result in the shared scene (in the broadcast thread, before the followers'
        views)."""
        if self.scene is not None and result is not None:
            scene3d.update(self.scene, result)
            self.scene_updates += 1

    def _followers(self) -> list[ClassLab]:
        with self._lock:
            labs = dict(self.labs)
        return [labs[k] for k in self.roster.followers() if k in labs]

    def lesson_place(self) -> tuple[str | None, int] | None:
        """The lecturer's lesson and step (:meth:`app.views.lessons_tab.LessonPlayer.where`); None
        without a lecturer."""
        with self._lock:
            lecturer = self.labs.get(self.lecturer_id) if self.lecturer_id is not None else None
        lessons = getattr(lecturer, "lessons", None)
        return None if lessons is None else lessons.player.where()

    def lecturer_result(self, lab, result) -> None:
        if result is not None and lab.client_id == self.lecturer_id:
            self.broadcast.publish(result)

    def claim(self, lab, text: str) -> bool:
        """The lecturer's token typed in ``lab``'s page: on a match that browser leads."""
        if not matches(text, self.token):
            log.warning("calib-lab class: a wrong lecturer token from client %s", lab.client_id)
            return False
        with self._lock:
            self._proven.add(lab.client_id)
        self._take_lead(lab)
        log.warning("calib-lab class: client %s leads (token %s)", lab.client_id,
                    redacted(self.token))
        return True

    def take_back(self, lab) -> bool:
        """A page that typed the token before takes the lead again (no other page may)."""
        with self._lock:
            allowed = lab.client_id in self._proven and lab.client_id != self.lecturer_id
        if allowed:
            self._take_lead(lab)
            log.warning("calib-lab class: client %s takes the lead back", lab.client_id)
        return allowed

    def _take_lead(self, lab) -> None:
        """``lab`` leads; the page that led until now (if any) is told, and may take it back."""
        with self._lock:
            other = self.lecturer_id not in (None, lab.client_id)
            previous = self.labs.get(self.lecturer_id) if other else None
            self.lecturer_id = lab.client_id
        if previous is not None:
            self.roster.make_student(previous.client_id)
        self.roster.make_lecturer(lab.client_id)
        if previous is not None:
            previous.lost_lead()
        lab.gained_lead(from_another=previous is not None)
        self.changed()

    def _not_leading(self, lab) -> None:
        """A lecturer-only action from a page that does not lead: refused (a past lead told why)."""
        log.warning("calib-lab class: a lecturer's action from client %s, which does not lead: "
                    "refused", lab.client_id)
        panel = getattr(lab, "lecturer", None)
        if panel is not None:
            panel.homework_status.content = panel.round_status.content = (
                '<div class="cl"><p class="cl-error">Another page leads the class now: '
                '<b>Take back the lead</b> (tab Class) first.</p></div>')

    def _is_lecturer(self, lab) -> bool:
        return lab.client_id == self.lecturer_id and self.roster.is_lecturer(lab.client_id)

    # -- the class experiment ---------------------------------------------------------------
    def start_round(self, lab) -> None:
        """A new round on the lecturer's camera and method (in the lecturer's lab's worker)."""
        if not self._is_lecturer(lab):
            self._not_leading(lab)
            return
        panel = lab.lecturer
        state, result = lab.session.state, lab.session.last_result
        try:
            if state.use_file or result is None or result.true_camera is None:
                raise CalibError("a class experiment needs a synthetic scene "
                                 "(a points file has no truth)")
            if state.sigma_px <= 0:
                raise CalibError("set the noise above 0: with none every student gets the same "
                                 "estimate")
            cam = result.true_camera
            visible = result.points_world_mm
            bound_run = run_experiment(cam, visible, noise_px=[state.sigma_px], trials=2,
                                       methods=["homogeneous"], distortion_terms=len(cam.kappa))
        except CalibError as exc:
            panel.round_status.content = ('<div class="cl"><p class="cl-error">'
                                          f'{lecturer_panel.esc(exc)}</p></div>')
            return
        bound = {name: float(b) for name, b in zip(bound_run.parameters, bound_run.bound[0])}
        with self._lock:
            self.round_no += 1
            self.round_state, self.round_rig, self.round_bound = state, result.rig, bound
            self.round_truth = cam.parameters()
            self.round_reports = {}
            self.round_heading = (f"Round {self.round_no}: {state.method}, "
                                  f"noise {state.sigma_px:g} px, {len(visible)} points")
            labs = [self.labs[k] for k in self.roster.students() if k in self.labs]
        panel.round_status.content = (
            f'<div class="cl"><p>{lecturer_panel.esc(self.round_heading)} started.</p></div>')
        for student in labs:
            self._join_round(student)
        self.changed()

    def _join_round(self, lab) -> None:
        with self._lock:
            if not self.round_no or lab.client_id == self.lecturer_id:
                return
            args = (self.round_no, self.round_state, self.round_rig, self.round_bound)
        lab.student.position.content = student_panel.position_html({}, None, self.round_heading)
        lab.solve_round(*args)

    def report(self, lab, number: int, report: Report | None, error: str | None) -> None:
        with self._lock:
            if number != self.round_no:
                return  # a late report of an old round
            if report is not None:
                self.round_reports[lab.client_id] = report
        if error is not None:
            lab.student.position.content = ('<div class="cl"><p class="cl-error">'
                                            f'{student_panel.esc(error)}</p></div>')
        self.changed()

    def pools(self, names) -> dict:
        """The round's reports pooled, one per page connected now."""
        with self._lock:
            reports = [r for k, r in self.round_reports.items() if k in self.labs]
            truth = dict(self.round_truth)
        return pool_reports(reports, truth, names) if truth else {}

    # -- the class homework -------------------------------------------------------------------
    def hand_out(self, lab, kind: str) -> None:
        def act() -> str:
            number = self.homework.hand_out(kind)
            return (f"Homework round {number} ({kind}) handed out: each student types a name "
                    "and gets a problem.")

        for student in self._homework_action(lab, act):
            student.student.homework.key_button.visible = False  # a new round: its keys secret
            student.student.homework.key_html.content = ""
            student.student.homework.problem_html.content = (
                '<div class="cl"><p class="cl-big">The lecturer handed out a '
                f'{lecturer_panel.esc(kind)} homework: '
                'type your name and <b>Get my problem</b>.</p></div>')
        self.changed()

    def close_homework(self, lab) -> None:
        """The lecturer closes the round: no more hand-ins; the worked keys may be shown."""
        def act() -> str:
            number = self.homework.close_homework()
            return (f"Homework round {number} closed: no more hand-ins; every student may now "
                    "see the worked key.")

        for student in self._homework_action(lab, act):
            student.student.homework.key_button.visible = True
        self.changed()

    def _homework_action(self, lab, act) -> list[ClassLab]:
        """A lecturer's homework action: ``act()``'s words (or its error) in the lecturer's status.

        Returns the students' labs to tell; none when the action was refused or failed.
        """
        if not self._is_lecturer(lab):
            self._not_leading(lab)
            return []
        try:
            said = act()
        except CalibError as exc:
            status = f'<p class="cl-error">{lecturer_panel.esc(exc)}</p>'
            lab.lecturer.homework_status.content = f'<div class="cl">{status}</div>'
            return []
        said_html = f'<p>{lecturer_panel.esc(said)}</p>'
        lab.lecturer.homework_status.content = f'<div class="cl">{said_html}</div>'
        with self._lock:
            return [self.labs[k] for k in self.roster.students() if k in self.labs]

    def submit(self, lab, claim, problem, values: dict):
        row = self.homework.submit(claim, problem, values)
        self.changed()
        return row

    # -- refreshing the lecturer's panel and the students' positions -------------------------
    def changed(self) -> None:
        self._dirty.set()

    def _refresh_loop(self) -> None:
        while not self._closed:
            self._dirty.wait()
            if self._closed:
                return
            self._dirty.clear()
            try:
                self._refresh()
            except Exception:  # a page that went away meanwhile: the next refresh starts afresh
                log.exception("calib-lab class: refreshing the class views failed")
            time.sleep(_REFRESH_S)

    def _refresh(self) -> None:
        with self._lock:
            lecturer = self.labs.get(self.lecturer_id) if self.lecturer_id is not None else None
            labs, reports, heading = dict(self.labs), dict(self.round_reports), self.round_heading
        if lecturer is not None and lecturer.lecturer is not None:
            panel = lecturer.lecturer
            names = panel.chosen_names()
            connected, following = self.roster.counts()
            panel.counts.content = lecturer_panel.counts_html(connected, following)
            pools = self.pools(names)
            panel.pooled.content = lecturer_panel.pool_html(pools, heading)
            rows = self.homework.rows()
            panel.table.content = lecturer_panel.homework_html(rows,
                                                               missing=self.homework.missing(rows))
        else:
            names = lecturer_panel.ROUND_PARAMETERS[:4]
            pools = self.pools(names)
        if not reports:
            return
        for client_id, report in reports.items():
            lab = labs.get(client_id)
            if lab is not None:
                try:
                    lab.student.position.content = student_panel.position_html(
                        pools, report.estimate, heading)
                except Exception:  # that browser left: the others go on
                    log.exception("calib-lab class: could not update a student's position")
