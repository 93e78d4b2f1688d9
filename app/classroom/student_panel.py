"""A student's class panel: following or exploring, where their estimate falls, the class homework.

Every browser in a class gets it (the lecturer's too, until the token is
typed). Callbacks are one line: they call one action of the student's
:class:`app.classroom.class_lab.ClassLab`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.parameters import PARAMETERS

from app.views.homework_tab import HomeworkTab
from app.views.style import esc, fmt_num
from app.viser_private import control_id

from .experiment import ParamPool, position
from .token import MAX_TOKEN_CHARS

__all__ = ["StudentPanel", "ClassHomeworkTab", "build", "follow_html", "position_html"]


class ClassHomeworkTab(HomeworkTab):
    """The Homework tab's boxes and feedback, for the class's problem (no kind, seed or key).

    A name is claimed once per class (:mod:`app.classroom.identity`): the page
    shows the code that resumes it after a reload or on another device.
    """

    def __init__(self, gui, lab):
        self.lab = lab
        gui.add_html('<div class="cl"><p><b>Class homework.</b> Type your name and get your own '
                     'problem; <b>Check and hand in</b> checks your answers and hands them to the '
                     'lecturer. Back after a reload or on another device: type your name and your '
                     'code.</p></div>')
        self.name = gui.add_text("your name", "",
                                 hint="as the lecturer should see it (at most 40 characters)")
        self.code = gui.add_text("your code", "",
                                 hint="only to resume a name you claimed: the code shown then")
        self.get_button = gui.add_button("Get my problem")
        self.get_button.on_click(lambda event: lab.act(
            lambda: lab.get_problem(str(self.name.value), str(self.code.value))))
        self.who = gui.add_html(who_html(None, None))
        super().__init__(gui)
        hidden = (self.kind, self.seed, self.new_button, self.key_button, self.problem_json_folder)
        for handle in hidden:  # the class's problem is handed out; its key once the homework closes
            handle.visible = False
        self.check_button.label = "Check and hand in"
        self.problem = None
        self.problem_html.content = ('<div class="cl"><p>Waiting for the lecturer to hand out a '
                                     'homework.</p></div>')

    def show_class_problem(self, problem) -> None:
        """Show the class's problem (no file: its JSON holds the seed, the class's secret)."""
        with self.lock:
            self.show_problem(problem, with_file=False)
        self.key_button.visible = self.lab.classroom.homework.key_allowed()

    def draw(self) -> None:
        """No problem from a kind and seed here: the class's comes by :meth:`show_class_problem`."""

    def check(self) -> None:
        self.lab.hand_in()

    def toggle_key(self) -> None:
        """The worked key, refused on the server while the lecturer's homework is open."""
        if not self.lab.classroom.homework.key_allowed():
            self.say("The worked key is shown once the lecturer closes the homework.")
            return
        HomeworkTab.toggle_key(self)

    def check_here(self):
        """The Homework tab's check (feedback in this page); (values, box and paste errors)."""
        with self.lock:
            if self.problem is None:
                return {}, ["get your problem first"]
            errors = self._fill_from_paste()
            values, box_errors = self._read_boxes()
        HomeworkTab.check(self)
        return values, errors + box_errors

    def say(self, message: str) -> None:
        self.feedback.content = ('<div class="cl" data-calib="homework-feedback"><p '
                                 f'class="cl-error">{esc(message)}</p></div>')

    def not_handed_in(self, errors: list[str]) -> None:
        """The check's feedback stays; above it, why nothing was handed in."""
        head = (f'<div class="cl" data-calib="homework-not-handed-in"><p class="cl-error">'
                f'Not handed in: {esc(errors[0])}. Mend it (or empty that box) and hand in '
                'again.</p></div>')
        self.feedback.content = head + self.feedback.content


def who_html(name: str | None, code: str | None) -> str:
    """Whose page this is for the class homework: the claimed name and, once, its code."""
    if name is None:
        return '<div class="cl" data-calib="class-identity"></div>'
    told = (f'<p>Your code: <b class="cl-num" data-calib="class-code">{esc(code)}</b>. Note it: '
            'with your name it resumes your hand-ins after a reload or on another device; '
            'nobody else can hand in as you.</p>'
            if code else '<p>Welcome back: your hand-ins continue.</p>')
    return (f'<div class="cl" data-calib="class-identity" data-name="{esc(name)}"><p>'
            f'You hand in as <b>{esc(name)}</b>.</p>{told}</div>')


@dataclass
class StudentPanel:
    panel: object
    follow: object
    detach: object
    attach: object
    position: object
    lecturer_folder: object
    token: object
    enter: object
    take_back: object
    homework: ClassHomeworkTab


def build(gui, lab) -> StudentPanel:
    """The class panel, docked above the controls; callbacks call ``lab``."""
    panel = gui.add_panel()
    with panel.add_tab("Class"):
        follow = gui.add_html(follow_html(True))
        detach = gui.add_button("Explore on my own", hint="your own setting from now on")
        attach = gui.add_button("Back to the lecturer", visible=False)
        pos = gui.add_html("")
        folder = gui.add_folder("I am the lecturer", expand_by_default=False)
        with folder:
            token = gui.add_text("lecturer token", "", hint="printed by calib-lab serve --class")
            gui.add_html(masked_css(control_id(token)))  # on a projected page: dots, not the token
            enter = gui.add_button("Enter")
        take_back = gui.add_button("Take back the lead", color="red", visible=False,
                                   hint="this page led until another page typed the token")
    with panel.add_tab("Class homework"):
        homework = ClassHomeworkTab(gui, lab)
    panel.dock_above(gui.main_panel)
    detach.on_click(lambda event: lab.act(lab.detach))
    attach.on_click(lambda event: lab.act(lab.attach))
    enter.on_click(
        lambda event: lab.act(lambda: lab.claim(str(token.value or "")[:MAX_TOKEN_CHARS + 1])))
    take_back.on_click(lambda event: lab.act(lab.take_back))
    return StudentPanel(panel, follow, detach, attach, pos, folder, token, enter, take_back,
                        homework)


def masked_css(uuid: str) -> str:
    """CSS that shows a text box's characters as dots (Chromium's and Safari's text-security).

    viser 1.1.1 has no password box, and only the box's label carries the
    control's id (``<label for=ID>``, in a paragraph in a div, beside the input's
    wrapper in one flex row): the row that holds that label is found with ``:has``.
    """
    row = f'.mantine-Flex-root:has(> div > p > label[for="{esc(uuid)}"])'
    return f"<style>{row} input {{ -webkit-text-security: disc; }}</style>"


def follow_html(following: bool) -> str:
    if following:
        text = "You follow the lecturer: your lab shows the lecturer's setting."
    else:
        text = ("You explore on your own: your setting is yours. <b>Back to the lecturer</b> "
                "follows again.")
    return ('<div class="cl" data-calib="follow-state" '
            f'data-following="{str(following).lower()}"><p>{text}</p></div>')


# The class's tables fit the docked panel (a quarter of a 1280 px window): fixed columns (each
# table's <colgroup>) whose long words wrap, and smaller figures. Sent inside each table's HTML,
# so it is there whichever tab shows it.
TABLE_CSS = ("<style>.cl table.cl-results.cl-class { table-layout: fixed; } "
             ".cl table.cl-results.cl-class th, .cl table.cl-results.cl-class td { "
             "overflow-wrap: anywhere; "
             "padding: 0.15em 0.2em; font-size: 0.8em; vertical-align: top; } "
             ".cl table.cl-results.cl-class th { vertical-align: bottom; } "
             ".cl table.cl-results.cl-class td { white-space: nowrap; overflow: hidden; "
             "text-overflow: ellipsis; } "
             ".cl table.cl-results.cl-class td.cl-words { white-space: normal; "
             "font-family: inherit; text-align: left; }"
             "</style>")


def colgroup(*widths_pct: int) -> str:
    """The columns' shares of a ``cl-class`` table's width."""
    return ("<colgroup>" + "".join(f'<col style="width:{int(w)}%">' for w in widths_pct)
            + "</colgroup>")


def position_html(pools: dict[str, ParamPool], mine: dict[str, float] | None, heading: str) -> str:
    """Where this student's estimate lies in the class, parameter by parameter."""
    if mine is None:
        return (f'<div class="cl" data-calib="class-position"><p>{esc(heading)}: your lab is '
                'solving the lecturer\'s camera with its own noise…</p></div>')
    rows = []
    for name, pool in pools.items():
        p = PARAMETERS[name]
        x = mine.get(name)
        share = position(pool, x) if x is not None else float("nan")
        where = "—" if not np.isfinite(share) else f"{100 * share:.0f} % below you"
        rows.append(f'<tr data-param="{esc(name)}"><td>{esc(p.symbol)}</td>'
                    f'<td>{fmt_num(p.shown(x), 5)}</td>'
                    f'<td>{fmt_num(p.shown(pool.mean), 5) if pool.n else "—"}</td>'
                    f'<td>{fmt_num(p.shown(pool.truth), 5)}</td>'
                    f'<td class="cl-words">{esc(where)}</td></tr>')
    return (f'<div class="cl" data-calib="class-position">{TABLE_CSS}<h4>{esc(heading)}</h4>'
            f'<table class="cl-results cl-class">{colgroup(7, 25, 25, 20, 23)}'
            '<tr><th></th><th>yours</th><th>class mean</th><th>truth</th>'
            '<th>where you are</th></tr>'
            + "".join(rows) + "</table></div>")
