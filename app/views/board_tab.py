"""The Board tab: "a board in N poses" or uploaded photographs, calibrated by Zhang's method.

Its controls make a :class:`app.lab.board.BoardSetting`; every change submits one
job to the lab's worker (:meth:`app.lab.session.LabSession.submit`), which computes
:func:`app.lab.board.compute_board` for the newest setting only (an older job finds
a newer version and returns) and renders: a status line (the error in one line, or
K and the worst view), the picked view's image (its photograph, the points found,
the reprojection and the residuals magnified), the derivation's steps (the same
step renderer as the Derivation tab), and, when asked, the camera and every board
pose in the 3D view (estimated orange, true grey).

Uploads: one JPEG or PNG at a time, each bounded in bytes and pixels before it is
decoded (:func:`calib.photo.board.detect_views`); a refused or boardless
photograph is one line, and the lab goes on.
"""

from __future__ import annotations

import base64
import threading
from dataclasses import dataclass, field

import numpy as np

from app.lab.board import MAX_VIEWS, MODES, BoardResult, BoardSetting, compute_board

from .derivation_panel import step_html
from .html_view import HtmlViewHandles, build_html, show
from .style import esc

__all__ = ["build", "render_status", "render_image", "render_derivation", "BoardTab"]

_GAIN = 20.0  # residual vectors drawn this many times their length
_MAX_PHOTOS = MAX_VIEWS
_DISPLAY_WIDTH_PX = 640
MM = 1e-3  # the 3D scene is drawn in metres
_CAMERA_AT_M = (0.1, -0.45, 0.1)  # beside the lab's rig (about 0.3 m across)
_CAMERA_WXYZ = (np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0)  # -90 deg about x: camera z -> world y


@dataclass
class BoardTab:
    """The tab's handles, its setting and its photographs (one browser's)."""

    controls: dict
    status: HtmlViewHandles
    image: HtmlViewHandles
    derivation: HtmlViewHandles
    scene: object
    setting: BoardSetting = field(default_factory=BoardSetting)
    photos: list = field(default_factory=list)  # (name, bytes) as uploaded
    views: list = field(default_factory=list)  # BoardView per photo, for the setting's board
    display: dict = field(default_factory=dict)  # name -> data URL of a small JPEG
    version: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)
    last: BoardResult | None = None
    nodes: list = field(default_factory=list)  # the 3D scene's handles under /board
    gui: object = None
    lesson: object = None
    lesson_text: HtmlViewHandles | None = None
    lesson_check: HtmlViewHandles | None = None
    step: int | None = None


def build(gui, client, lab) -> BoardTab:
    """The tab's controls and views in the current container; nothing is computed until asked."""
    c = {}
    c["mode"] = gui.add_dropdown("boards from", MODES, initial_value="synthetic",
                                 hint="a synthetic board in N poses, or your photographs")
    c["n_views"] = gui.add_slider("views", 1, MAX_VIEWS, 1, 5)
    c["tilt_deg"] = gui.add_slider("tilt (deg)", 0.0, 60.0, 0.5, 30.0)
    c["noise_px"] = gui.add_slider("noise (px)", 0.0, 2.0, 0.05, 0.3)
    c["k1"] = gui.add_slider("k1", -0.5, 0.5, 0.01, -0.2)
    c["parallel"] = gui.add_checkbox("parallel boards", False,
                                     hint="every board in the first one's orientation")
    c["cols"] = gui.add_number("board columns", 9, min=2, max=30, step=1)
    c["rows"] = gui.add_number("board rows", 6, min=2, max=30, step=1)
    # The upload button is made when the photographs are chosen (_photo_controls): until then the
    # page has only the points file's file input.
    c["photos"] = gui.add_folder("Photographs")
    c["view"] = gui.add_slider("view shown", 1, MAX_VIEWS, 1, 1)
    c["show3d"] = gui.add_checkbox("boards in the 3D view", False)
    tab = BoardTab(c, build_html(gui, "board-status", "Change a control to calibrate."),
                   build_html(gui, "board-image", ""), build_html(gui, "board-derivation", ""),
                   client.scene)

    def changed(name, cast):
        def on_update(_event):
            value = cast(c[name].value)
            lab.act(lambda: _change(tab, lab, **{name: value}))
        return on_update

    for name, cast in (("mode", str), ("n_views", int), ("tilt_deg", float),
                       ("noise_px", float), ("k1", float), ("parallel", bool), ("cols", int),
                       ("rows", int)):
        c[name].on_update(changed(name, cast))
    c["view"].on_update(lambda _e: lab.act(lambda: _change(tab, lab, view=int(c["view"].value)
                                                           - 1)))
    c["show3d"].on_update(lambda _e: lab.act(lambda: _submit(tab, lab)))
    tab.gui = gui
    _build_lesson(gui, tab, lab)
    return tab


# --- the lesson "one plane fails, many planes succeed" --------------------------------------------

_LESSON_OFF = "(no lesson)"


def _build_lesson(gui, tab: BoardTab, lab) -> None:
    """A step picker, the step's words, an answer box and its check, in a folder."""
    from app.lessons.board_lesson import load_board_lesson

    lesson = load_board_lesson()
    labels = [_LESSON_OFF] + [f"{i}. {s.title}" for i, s in enumerate(lesson.steps, start=1)]
    c = tab.controls
    with gui.add_folder(f"Lesson: {lesson.title}"):
        c["lesson_step"] = gui.add_dropdown("lesson step", labels, initial_value=_LESSON_OFF)
        tab.lesson_text = build_html(gui, "board-lesson", esc(lesson.summary))
        c["answer"] = gui.add_text("board answer", "")
        c["check"] = gui.add_button("Check the answer")
        tab.lesson_check = build_html(gui, "board-lesson-check", "")
    tab.lesson = lesson

    def on_step(_event):
        index = labels.index(c["lesson_step"].value) - 1
        lab.act(lambda: _open_step(tab, lab, index))

    def on_check(_event):
        text = str(c["answer"].value)
        lab.act(lambda: lab.session.submit(lambda: _check(tab, text)))

    c["lesson_step"].on_update(on_step)
    c["check"].on_click(on_check)


def _open_step(tab: BoardTab, lab, index: int) -> None:
    from app.lessons.board_lesson import setting_of

    if index < 0:
        show(tab.lesson_text, esc(tab.lesson.summary))
        return
    step = tab.lesson.steps[index]
    with tab.lock:
        tab.setting = setting_of(tab.lesson, index)
        tab.step = index
    show(tab.lesson_text, _step_html(index, step))
    show(tab.lesson_check, "")
    _submit(tab, lab)
    # The controls show the step's setting (their callbacks set the same values again).
    for name in ("n_views", "tilt_deg", "noise_px", "k1", "parallel", "cols", "rows", "mode"):
        tab.controls[name].value = getattr(tab.setting, name)


def _step_html(index: int, step) -> str:
    from app.lessons.loader import split_math
    from app.mathml import to_mathml

    words = "".join(esc(t) if kind == "text" else to_mathml(t, display="inline")
                    for kind, t in split_math(step.text))
    ask = (f'<p data-calib="board-question"><b>Question:</b> {esc(step.question.prompt)}</p>'
           if step.question else "")
    return (f'<div class="cl" data-calib="board-lesson" data-step="{index + 1}">'
            f'<h4>{index + 1}. {esc(step.title)}</h4><p>{words}</p>'
            f'<p class="cl-note">Watch: {esc(step.watch)}</p>{ask}</div>')


def _check(tab: BoardTab, text: str) -> None:
    """The answer against the live derivation of the step's setting (this tab's last result)."""
    from app.lessons.board_lesson import BOARD_ANSWERS
    from app.lessons.questions import QuestionError, check_answer

    step = tab.lesson.steps[tab.step] if tab.step is not None else None
    if step is None or step.question is None:
        message, ok = "This step asks no question: choose a step with one.", False
    else:
        try:
            ok, message = check_answer(step.question, text, tab.last, BOARD_ANSWERS)
        except QuestionError as exc:
            ok, message = False, f"Cannot check here: {exc}"
    show(tab.lesson_check, f'<div class="cl" data-calib="board-lesson-check" '
                           f'data-ok="{str(ok).lower()}"><p>{esc(message)}</p></div>')


def _photo_controls(tab: BoardTab, lab) -> None:
    """The upload and clear buttons, in the Photographs folder, once."""
    c = tab.controls
    with tab.lock:
        if "upload" in c:
            return
        with c["photos"]:
            c["upload"] = tab.gui.add_upload_button("Add a photograph (JPEG or PNG)", icon=None,
                                                    mime_type="image/*")
            c["clear"] = tab.gui.add_button("Clear the photographs")
    c["upload"].on_upload(lambda _e: lab.act(lambda: _upload(tab, lab, c["upload"].value.name,
                                                             c["upload"].value.content)))
    c["clear"].on_click(lambda _e: lab.act(lambda: _clear(tab, lab)))


# --- actions ------------------------------------------------------------------------------------

def _change(tab: BoardTab, lab, **changes) -> None:
    if changes.get("mode") == "photographs":
        _photo_controls(tab, lab)
    board_changed = any(k in changes for k in ("cols", "rows"))
    with tab.lock:
        tab.setting = tab.setting.replace(**changes)
    if board_changed and tab.photos:
        lab.session.submit(lambda: _detect_all(tab))
    _submit(tab, lab)


def _upload(tab: BoardTab, lab, name: str, content: bytes) -> None:
    def job():
        from calib.photo.board import detect_views

        if len(tab.photos) >= _MAX_PHOTOS:
            show(tab.status, _line(f"{name}: at most {_MAX_PHOTOS} photographs; clear some first",
                                   error=True))
            return
        view = detect_views([(name, bytes(content))], _pattern(tab))[0]
        with tab.lock:
            tab.photos.append((name, bytes(content)))
            tab.views.append(view)
            if view.size_px is not None:
                tab.display[name] = _display_url(bytes(content), name)
    lab.session.submit(job)
    _submit(tab, lab)


def _clear(tab: BoardTab, lab) -> None:
    with tab.lock:
        tab.photos, tab.views, tab.display = [], [], {}
    _submit(tab, lab)


def _detect_all(tab: BoardTab) -> None:
    from calib.photo.board import detect_views

    with tab.lock:
        photos = list(tab.photos)
    views = detect_views(photos, _pattern(tab))
    with tab.lock:
        tab.views = views


def _pattern(tab: BoardTab) -> tuple[int, int]:
    return int(tab.setting.cols), int(tab.setting.rows)


def _submit(tab: BoardTab, lab) -> None:
    """One job for the newest setting: an older job, run later, sees a newer version and returns."""
    with tab.lock:
        tab.version += 1
        version = tab.version

    def job():
        with tab.lock:
            if version != tab.version:
                return
            setting, views = tab.setting, list(tab.views)
        result = compute_board(setting, views)
        tab.last = result
        _render(tab, result)
    lab.session.submit(job)


def _display_url(data: bytes, name: str) -> str:
    """The photograph as a small grey JPEG data URL (it has been bounded already)."""
    import cv2

    from calib.photo.imagefile import decode_photo_grey

    image = decode_photo_grey(data, name)
    if image.shape[1] > _DISPLAY_WIDTH_PX:
        scale = _DISPLAY_WIDTH_PX / image.shape[1]
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 85])
    return "data:image/jpeg;base64," + base64.b64encode(jpeg.tobytes()).decode()


# --- rendering ----------------------------------------------------------------------------------

def _render(tab: BoardTab, result: BoardResult) -> None:
    show(tab.status, render_status(result))
    show(tab.image, render_image(result, tab.display))
    show(tab.derivation, render_derivation(result))
    _render_3d(tab, result)


def _line(text: str, *, error: bool = False) -> str:
    cls = "cl-error" if error else "cl-note"
    return f'<div class="cl" data-calib="board-status"><p class="{cls}">{esc(text)}</p></div>'


def render_status(result: BoardResult) -> str:
    """One line for an error; else K (linear and refined), the RMS and the worst view."""
    left = "".join(f'<p class="cl-note" data-calib="board-left-out">left out: {esc(r)}</p>'
                   for r in result.left_out.values())
    if result.derivation is None:
        return (f'<div class="cl" data-calib="board-status" data-failed="true">'
                f'<p class="cl-error" data-calib="board-error">{esc(result.error)}</p>{left}</div>')
    est = result.derivation.estimate
    K, K0 = est.K, est.linear_K
    warn = "".join(f'<p class="cl-note">Warning: {esc(w)}</p>' for w in result.derivation.warnings)
    return (f'<div class="cl" data-calib="board-status" data-views="{len(est.view_names)}" '
            f'data-worst="{esc(est.worst_view)}" data-rms="{est.rms_px:.6g}">'
            f'<p>{len(est.view_names)} views: linear K fx {K0[0, 0]:.2f}, fy {K0[1, 1]:.2f}, '
            f'cx {K0[0, 2]:.2f}, cy {K0[1, 2]:.2f}; refined fx {K[0, 0]:.2f}, fy {K[1, 1]:.2f}, '
            f'cx {K[0, 2]:.2f}, cy {K[1, 2]:.2f}; RMS {est.rms_px:.4f} px.</p>'
            f'<p data-calib="board-worst">Worst view: <b>{esc(est.worst_view)}</b> '
            f'({est.view_rms_px.max():.3f} px; the others '
            f'{result.derivation.value("rms_without_worst_px"):.3f} px)</p>{warn}{left}</div>')


def render_image(result: BoardResult, display: dict) -> str:
    """The picked view: its photograph (if any), the points found (blue), the reprojection
    (orange) and the residuals x 20 (green)."""
    if not result.views_px:
        return '<div class="cl" data-calib="board-image" data-view=""></div>'
    j = result.view
    name = result.view_names[j]
    w, h = result.image_size_px
    uv = result.views_px[j]
    parts = []
    url = display.get(name)
    if url:
        parts.append(f'<image href="{url}" x="0" y="0" width="{w}" height="{h}"/>')
    else:
        parts.append(f'<rect x="0" y="0" width="{w}" height="{h}" fill="#f4f4f4" '
                     'stroke="#999"/>')
    parts += [f'<circle cx="{u:.2f}" cy="{v:.2f}" r="2.5" fill="#1f77b4"/>' for u, v in uv]
    rms = ""
    if result.derivation is not None:
        est = result.derivation.estimate
        rep, res = est.reprojected_px[j], est.residuals_px[j]
        tips = rep + _GAIN * res
        parts += [f'<line x1="{a:.2f}" y1="{b:.2f}" x2="{c:.2f}" y2="{d:.2f}" stroke="#2ca02c" '
                  'stroke-width="1.5"/>' for (a, b), (c, d) in zip(rep, tips)]
        parts += [f'<path d="M{u - 3:.2f},{v:.2f}h6M{u:.2f},{v - 3:.2f}v6" stroke="#ff7f0e" '
                  'stroke-width="1.2"/>' for u, v in rep]
        rms = f", RMS {est.view_rms_px[j]:.3f} px"
    svg = (f'<svg viewBox="0 0 {w} {h}" style="width:100%;height:auto" '
           f'xmlns="http://www.w3.org/2000/svg">{"".join(parts)}</svg>')
    return (f'<div class="cl" data-calib="board-image" data-view="{esc(name)}">'
            f'<p>View {j + 1} of {len(result.views_px)}: <b>{esc(name)}</b>{rms} '
            f'(blue: found, orange: reprojected, green: residual x {_GAIN:g})</p>{svg}</div>')


def render_derivation(result: BoardResult) -> str:
    """The steps (or those before the error) with the same renderer as the Derivation tab."""
    steps = "".join(step_html(i, s) for i, s in enumerate(result.steps, start=1))
    failed = ' data-failed="true"' if result.derivation is None else ""
    why = (f'<p class="cl-error">{esc(result.error)}</p><p>The method stopped after '
           f'{len(result.steps)} step(s); here they are.</p>' if result.derivation is None
           and result.steps else "")
    return (f'<div class="cl" data-calib="board-derivation" data-steps="{len(result.steps)}"'
            f'{failed}><h3>Zhang\'s method</h3>{why}{steps}</div>')


def _render_3d(tab: BoardTab, result: BoardResult) -> None:
    """The camera and every board pose under /board (only with "boards in the 3D view")."""
    scene = tab.scene
    for node in reversed(tab.nodes):  # the frame last: its children first
        node.remove()
    tab.nodes = []
    if not tab.controls["show3d"].value:
        return
    w, h = result.image_size_px
    K = (result.derivation.estimate.K if result.derivation is not None
         else result.truth["K"] if result.truth else None)
    if K is None:
        return
    # The camera's frame, beside the lab's rig: looking along world +y, its v axis down.
    tab.nodes.append(scene.add_frame("/board", position=_CAMERA_AT_M, wxyz=_CAMERA_WXYZ,
                                     show_axes=False))
    fov = float(2 * np.arctan(h / 2 / K[1, 1]))
    tab.nodes.append(scene.add_camera_frustum("/board/camera", fov=fov, aspect=w / h, scale=0.05,
                                              color=(40, 40, 40)))
    board = np.column_stack([result.board_mm, np.zeros(len(result.board_mm))])
    lo, hi = board.min(axis=0), board.max(axis=0)
    corners = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0],
                        [lo[0], hi[1], 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    from calib.rotation import matrix_from_rotvec

    poses = []
    if result.derivation is not None:
        est = result.derivation.estimate
        poses += [("est", w_, t_, (255, 127, 14)) for w_, t_ in zip(est.rvecs, est.tvecs)]
    if result.truth is not None:
        poses += [("true", w_, t_, (150, 150, 150))
                  for w_, t_ in zip(result.truth["rvecs"], result.truth["tvecs"])]
    for k, (kind, w_, t_, color) in enumerate(poses):
        pts = (corners @ matrix_from_rotvec(w_).T + t_) * MM
        tab.nodes.append(scene.add_mesh_simple(
            f"/board/{kind}_{k}", vertices=pts.astype(np.float32), faces=faces, color=color,
            opacity=0.6 if kind == "est" else 0.3, side="double"))
