"""Points files: separators, comments, line numbers in every error, and the writer's round trip."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.errors import CalibError
from calib.pointsfile import format_points, parse_points, read_points


def test_separators_comments_and_blank_lines():
    text = ("# X Y Z u v\n"
            "1 2 3 4 5\n"
            "\n"
            "  6\t7  8 9   10   # spaces and a tab\n"
            "11,12,13,14,15\n"
            "16, 17 ,18 , 19,20,\n"  # commas with spaces, a trailing comma
            "   # an indented comment\n"
            "-1.5e2 +2 .5 4. 1E-3\r\n")
    pf = parse_points(text, source="t.txt")
    assert pf.points_world_mm.tolist() == [[1, 2, 3], [6, 7, 8], [11, 12, 13], [16, 17, 18],
                                           [-150, 2, 0.5]]
    assert pf.pixels_px.tolist() == [[4, 5], [9, 10], [14, 15], [19, 20], [4, 0.001]]
    assert pf.line_numbers == (2, 4, 5, 6, 8)
    assert pf.labels == ["t.txt line 2", "t.txt line 4", "t.txt line 5", "t.txt line 6",
                         "t.txt line 8"]
    assert pf.source == "t.txt"


def test_read_points_names_the_file(tmp_path):
    path = tmp_path / "rig.csv"
    path.write_text("X_mm,Y_mm,Z_mm,u_px,v_px\n1,2,3,4,5\n1,2,3,4,five\n")
    with pytest.raises(CalibError, match=r"^rig.csv line 3: 'five' is not a number$"):
        read_points(path)


ROWS = np.array([[1.5, 2, 3, 384.25, 288], [-4, 5.5, 6, 100, 200.75], [7, 8, 9.125, 1e-3, 5e2]])


def _lines(sep: str, rows=ROWS, decimal: str = ".") -> list[str]:
    return [sep.join(f"{x:g}".replace(".", decimal) for x in row) for row in rows]


@pytest.mark.parametrize("sep, decimal", [(";", "."), (";", ","), ("\t", "."), (",", "."),
                                          (" ", "."), ("; ", ",")])
def test_separators_detected(sep, decimal):
    """Semicolon (a European spreadsheet: decimal commas too), tab, comma or space, found from the
    data."""
    pf = parse_points("\n".join(_lines(sep, decimal=decimal)) + "\n")
    assert np.array_equal(np.column_stack([pf.points_world_mm, pf.pixels_px]), ROWS)


def test_header_in_any_order_bom_and_crlf():
    order = [4, 0, 3, 2, 1]  # v X u Z Y
    names = ["v_px", "X_mm", "U", "z", "Y"]
    text = "\ufeff" + ";".join(names) + "\r\n" + "\r\n".join(_lines(";", ROWS[:, order])) + "\r\n"
    pf = parse_points(text, source="excel.csv")
    assert np.array_equal(np.column_stack([pf.points_world_mm, pf.pixels_px]), ROWS)
    assert pf.line_numbers == (2, 3, 4)


def test_columns_pick_five_of_a_stereo_pair():
    right = ROWS[:, 3:] + 10.0
    stereo = np.column_stack([ROWS, right])  # X Y Z u1 v1 u2 v2
    body = "\n".join(" ".join(f"{x:g}" for x in row) for row in stereo) + "\n"
    by_number = parse_points(body, columns=(1, 2, 3, 6, 7))
    by_name = parse_points("X Y Z u1 v1 u2 v2\n" + body, columns=("x", "y", "z", "u2", "v2"))
    for pf in (by_number, by_name):
        assert (np.array_equal(pf.pixels_px, right)
                and np.array_equal(pf.points_world_mm, ROWS[:, :3]))
    with pytest.raises(CalibError, match="expected 5 numbers X Y Z u v, got 7 .*columns"):
        parse_points(body)
    with pytest.raises(CalibError, match="column 8 does not exist: the lines have 7"):
        parse_points(body, columns=(1, 2, 3, 6, 8))
    with pytest.raises(CalibError, match="no column named 'w2'"):
        parse_points("X Y Z u1 v1 u2 v2\n" + body, columns=("x", "y", "z", "u2", "w2"))


@pytest.mark.parametrize("field", ["1_0", "0x10", "1e", "--1", "1.2.3"])
def test_only_plain_numbers(field):
    """Python's float() reads '1_0' as 10; a points file's number is plain decimal."""
    with pytest.raises(CalibError, match=rf"^f line 2: '{re.escape(field)}' is not a number$"):
        parse_points(f"1 2 3 4 5\n1 2 3 4 {field}\n", source="f")


def test_absurd_coordinates_name_their_line():
    with pytest.raises(CalibError, match=r"^f line 2: a coordinate beyond 1e\+15"):
        parse_points("1 2 3 4 5\n1 2 3 1e299 5\n", source="f")


def test_mixed_separator_gets_a_hint():
    with pytest.raises(CalibError, match="semicolons here"):
        parse_points("1 2 3 4 5\n1;2;3;4;5\n")


@pytest.mark.parametrize("line, message", [
    ("1 2 3 4", "expected 5 numbers X Y Z u v, got 4: '1 2 3 4'"),
    ("1 2 3 4 5 6", "expected 5 numbers X Y Z u v, got 6"),
    ("1 2 3 4 five", "'five' is not a number"),
    ("1 2 3 4 0x10", "'0x10' is not a number"),
    ("1 2 nan 4 5", "non-finite value (NaN or infinity)"),
    ("1 2 3 inf 5", "non-finite value (NaN or infinity)"),
    ("1;2;3;4;5", "expected 5 numbers X Y Z u v, got 1"),
])
def test_errors_name_the_line(line, message):
    text = "# header\n1 2 3 4 5\n\n" + line + "\n6 7 8 9 10\n"
    with pytest.raises(CalibError) as info:
        parse_points(text, source="f.txt")
    assert (str(info.value) == f"f.txt line 4: {message}"
            or str(info.value).startswith(f"f.txt line 4: {message}"))
    assert "\n" not in str(info.value)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 40), st.integers(0, 40),
       st.sampled_from(["1 2 3", "a b c d e", "1 2 3 4 5 6 7"]))
def test_the_named_line_is_the_bad_one(n_before, n_comments, bad):
    """Whatever comes before it (points, comments, blank lines), the message names the bad line's
    number."""
    lines = ["1 2 3 4 5"] * n_before + ["# c", ""] * n_comments
    rng = np.random.default_rng(n_before * 41 + n_comments)
    lines = list(rng.permutation(lines)) if lines else []
    text = "\n".join(lines + [bad, "1 2 3 4 5"])
    with pytest.raises(CalibError, match=rf"^input line {len(lines) + 1}: "):
        parse_points(text)


def test_empty_and_limits():
    with pytest.raises(CalibError, match="no points found"):
        parse_points("# nothing\n\n", source="e.txt")
    pf = parse_points("1 2 3 4 5\n" * 3, max_points=3)
    assert len(pf.pixels_px) == 3
    with pytest.raises(CalibError, match="more than 3 points"):
        parse_points("1 2 3 4 5\n" * 4, max_points=3)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)] * 5),
                min_size=1, max_size=30))
def test_format_then_parse_round_trip(rows):
    data = np.array(rows, dtype=float)
    pf = parse_points(format_points(data[:, :3], data[:, 3:]))
    # format_points writes 9 significant digits.
    assert np.allclose(np.column_stack([pf.points_world_mm, pf.pixels_px]), data, rtol=1e-8,
                       atol=1e-300)
    assert pf.line_numbers == tuple(range(2, len(rows) + 2))  # line 1 is the header


def test_bad_paths(tmp_path):
    with pytest.raises(CalibError, match="no such file"):
        read_points(tmp_path / "missing.txt")
    with pytest.raises(CalibError, match="is a directory"):
        read_points(tmp_path)
    (tmp_path / "latin1.txt").write_bytes("1 2 3 4 5 # caf\xe9\n".encode("latin-1"))
    with pytest.raises(CalibError, match="not a text file"):
        read_points(tmp_path / "latin1.txt")


def test_only_regular_files_are_read(tmp_path):
    """A FIFO would block and a device never end: both are refused by name, at once."""
    import os

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(CalibError, match=r"pipe: is a FIFO, not a points file"):
        read_points(fifo)
    with pytest.raises(CalibError, match=r"^/dev/zero: is a device, not a points file"):
        read_points("/dev/zero")


def test_files_are_read_with_a_size_cap(tmp_path):
    from calib.textfile import read_text_file

    big = tmp_path / "big.txt"
    big.write_text("1 2 3 4 5\n" * 300)
    with pytest.raises(CalibError, match="larger than"):
        read_text_file(big, "points", max_bytes=1000)
    assert read_text_file(big, "points", max_bytes=3000).count("\n") == 300


# --- files as spreadsheets and the Oulu toolbox write them (issue 24, item 8) --------------------

def test_quoted_header_and_fields_are_read():
    pf = parse_points('"X","Y","Z","u","v"\n"1.5","2","3","400.25","300"\n')
    assert pf.points_world_mm.tolist() == [[1.5, 2.0, 3.0]]
    assert pf.pixels_px.tolist() == [[400.25, 300.0]]


@pytest.mark.parametrize("sep, tail", [(",", ",,,,,,\n"), (",", ",,,,\n,,,,\n"), (";", ";;;;\n"),
                                       ("\t", "\t\t\t\n")])
def test_rows_of_separators_only_are_skipped(sep, tail):
    pf = parse_points(sep.join("12345") + "\n" + tail + sep.join("67890") + "\n")
    assert pf.line_numbers == (1, 2 + tail.count("\n"))


def test_a_commented_header_names_the_columns():
    """Oulu's own style: '# X_mm,Y_mm,...' before the data; its names pick columns."""
    text = "# X_mm,Y_mm,Z_mm,u_px,v_px,w\n1,2,3,4,5,6\n"
    pf = parse_points(text, columns=("X", "Y", "Z", "u", "w"))
    assert pf.pixels_px.tolist() == [[4.0, 6.0]]
    assert parse_points("# just a note\n1 2 3 4 5\n").pixels_px.tolist() == [[4.0, 5.0]]


def test_too_few_columns_blame_no_flag():
    with pytest.raises(CalibError) as info:
        parse_points("1 2\n3 4\n")
    assert info.value.parameter is None and "expected 5 numbers X Y Z u v, got 2" in str(info.value)
    assert "columns" not in str(info.value)


def test_too_many_columns_say_what_works_in_the_page_too():
    with pytest.raises(CalibError, match="header line X Y Z u v") as info:
        parse_points("1 2 3 4 5 6 7\n")
    assert info.value.parameter is None
