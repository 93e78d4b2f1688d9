"""Every text a browser types is bounded before it is parsed, and every parser is linear.

issue 28: ``parse_number``'s two patterns were quadratic (``"1" + 24,000 spaces
+ "x"`` held the GIL 13 s), and so was the points file's number pattern
(``\\d+\\.?\\d*`` on a run of digits followed by a letter). Here:

- a 50,000-character lesson answer is refused by its length with one line,
  before it is parsed; so are a homework box, a pasted answer sheet and an
  upload's file name beyond their bounds;
- the new ``parse_number`` accepts and rejects exactly as the old one (kept
  below as the reference, quadratic but correct) on texts hypothesis builds
  from the pieces a student types;
- the points file's number pattern accepts exactly what ``float`` and the
  old pattern accept, and reads a long run of digits.
"""

from __future__ import annotations

import math
import re

from hypothesis import given, settings
from hypothesis import strategies as st

from app.lab.compute import compute
from app.lab.state import LabState
from app.lessons import Question, Tolerance, check_answer
from app.lessons.questions import MAX_ANSWER_CHARS, parse_number

_OLD_TIMES_TEN = re.compile(r"\s*(?:[x×*·]|\\times|\\cdot)\s*10\s*\^\s*\{?\s*([+-]?\d+)\s*\}?\s*$")


def _reference_parse(text: str) -> float | None:
    """parse_number as it was before issue 28 (quadratic in the worst case, not in meaning)."""
    s = str(text).strip().replace("\u2212", "-").replace("\u2009", "").replace("\u202f", "")
    s = re.sub(r"(?<=\d) (?=\d{3}\b)", "", s)
    m = _OLD_TIMES_TEN.search(s)
    if m:
        s = f"{s[:m.start()]}e{m.group(1)}"
    if "," in s and "." not in s and s.count(",") == 1:
        s = s.replace(",", ".")
    if not re.fullmatch(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", s):
        return None
    value = float(s)
    return value if math.isfinite(value) else None


# The pieces a student's answer is made of, and the ones that break it.
_PIECES = ["0", "1", "7", "10", "024", " ", ".", ",", "e", "E", "-", "+", "\u2212", "\u2009",
           "x", "×", "*", "·", "\\times", "\\cdot", "^", "{", "}", "a", "nan", "inf", "_"]
# The points file's number pattern before issue 28 (quadratic on a digit run ending in a letter).
_OLD_POINTS_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
                                r"|[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


@settings(max_examples=3000, deadline=None)
@given(st.lists(st.sampled_from(_PIECES), max_size=14).map("".join))
def test_parse_number_accepts_and_rejects_as_the_reference(text):
    assert parse_number(text) == _reference_parse(text), repr(text)


@settings(max_examples=500, deadline=None)
@given(mantissa=st.from_regex(r"[+-]?(\d{1,6}(\.\d{0,6})?|\.\d{1,6})", fullmatch=True),
       times=st.sampled_from([" x ", "×", " * ", "·", " \\times ", "\\cdot"]),
       power=st.integers(-30, 30), braces=st.booleans())
def test_parse_number_reads_a_power_of_ten_as_the_reference(mantissa, times, power, braces):
    text = f"{mantissa}{times}10^{{{power}}}" if braces else f"{mantissa}{times}10^{power}"
    assert parse_number(text) == _reference_parse(text) == float(f"{mantissa}e{power}")


def test_a_50000_character_answer_is_refused_by_its_length_with_one_line():
    result = compute(LabState.from_scene("two-faces", sigma_px=0.0))
    question = Question("How many equations?", "n_equations", Tolerance("absolute", 0.0),
                        "Two per point.")
    for text in ("1" + " " * 49_998 + "x", "1" * 50_000, " " * 50_000):
        ok, message = check_answer(question, text, result)
        assert not ok and "\n" not in message
        assert f"at most {MAX_ANSWER_CHARS} characters" in message and "50,000" in message, message
    # At the bound, an answer is parsed and judged as before.
    padded = "1024".rjust(MAX_ANSWER_CHARS)
    assert check_answer(question, padded, result)[0]


def test_the_points_file_pattern_accepts_what_the_old_one_did_and_reads_long_digit_runs():
    from calib.pointsfile import _NUMBER

    for text in ("1", "-1.5", "1.", ".5", "1e3", "1.5E-3", "+.5e+2", "nan", "-Inf", "infinity",
                 "1.2.3", "1e", "e3", ".", "1_0", "0x10", "1,5", "--1", "1e3.5"):
        assert bool(_NUMBER.fullmatch(text)) == bool(_OLD_POINTS_NUMBER.fullmatch(text)), text
    assert _NUMBER.fullmatch("1" * 200_000)
    assert not _NUMBER.fullmatch("1" * 200_000 + "x")


@settings(max_examples=1000, deadline=None)
@given(st.text(alphabet="0123456789.eE+-x_ ", max_size=12))
def test_the_points_file_pattern_agrees_with_the_old_one(text):
    from calib.pointsfile import _NUMBER

    assert bool(_NUMBER.fullmatch(text)) == bool(_OLD_POINTS_NUMBER.fullmatch(text))


def test_a_homework_box_and_a_pasted_sheet_beyond_their_bounds_get_a_line_and_are_kept():
    """On a real viser GUI (a server's, no browser needed): the check reads what a browser set."""
    import viser

    from app.views.homework_tab import MAX_BOX_CHARS, MAX_PASTE_CHARS, HomeworkTab

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        tab = HomeworkTab(server.gui)
        name, box = next(iter(tab.boxes.items()))
        box.value = "1" + " " * MAX_BOX_CHARS + "x"
        long_paste = "{" + " " * MAX_PASTE_CHARS + "}"
        tab.paste.value = long_paste
        tab.check()
        feedback = tab.feedback.content
        assert f"the {name} box: {MAX_BOX_CHARS + 2:,} characters" in feedback, feedback
        assert f"pasted answers: {MAX_PASTE_CHARS + 2:,} characters" in feedback, feedback
        assert tab.paste.value == long_paste  # nothing a student typed is lost
        box.value = "1" * 12
        tab.paste.value = ""
        tab.check()
        assert "characters is more than" not in tab.feedback.content
    finally:
        server.stop()
