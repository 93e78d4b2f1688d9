"""The command line against a hostile user: every subcommand, every output, every number.

Each case gives one ``error:`` line and exit 2, never a traceback, and is
refused before the work it would cost (the cases are quick because nothing
is computed: a hang or a 30000 x 30000 render would show as a slow test, not
a timing assertion). Truths: the kinds of file the operating system reports,
the sizes OpenCV decodes from PNG and JPEG files, and the files left as they
were.
"""

from __future__ import annotations

import os
import struct
import zlib

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import scene_camera

from app.cli.main import main
from calib.errors import CalibError
from calib.photo.imagefile import (
    MAX_PHOTO_PIXELS,
    check_photo_bytes,
    photo_size_from_header,
    read_photo_grey,
)
from calib.pointsfile import format_points
from calib.textfile import write_output_file
from scenes import load_scene


def run_cli(capsys, argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_error_line(code, out, err, *needles) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def points_file(tmp_path_factory):
    """The corner rig's exact pixels as a points file (a quick solve)."""
    X = np.array(load_scene("corner").points_world_mm)
    path = tmp_path_factory.mktemp("pts") / "corner.txt"
    path.write_text(format_points(X, scene_camera("corner").project(X)[0]))
    return path


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    folder = tmp_path_factory.mktemp("problems")
    assert (
        main(
            ["homework", "new", "--kind", "dlt", "--seed", "1", "--out", str(folder / "dlt-1.json")]
        )
        == 0
    )
    return folder


@pytest.fixture
def fifo(tmp_path):
    """A FIFO with a reader held open: a writer that fails to refuse it gets through, not hangs."""

    def make(name):
        path = tmp_path / name
        os.mkfifo(path)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        opened.append(fd)
        return path

    opened: list[int] = []
    yield make
    for fd in opened:
        os.close(fd)


# --- outputs: regular files only, an existing one only with --force ----------------------------


EXPERIMENT = ["experiment", "--trials", "2", "--noise", "1", "--method", "homogeneous", "--out"]


def _output_commands(points_file, problems, photo):
    """Every subcommand option that writes a file: (argv with {out} for the output, its suffix)."""
    return [
        (["solve", points_file, "--export", "{out}"], ".yml"),
        (["homework", "new", "--kind", "dlt", "--seed", "2", "--out", "{out}"], ".json"),
        (["homework", "grade", problems, problems, "--out", "{out}"], ".csv"),
        (["detect", photo, "--scene", "two-faces", "--out", "{out}"], ".csv"),
        (["render", "--out", "{out}"], ".png"),
        ([*EXPERIMENT, "{out}"], ".csv"),
        ([*EXPERIMENT, "{out}"], ".png"),
    ]


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    path = tmp_path_factory.mktemp("photo") / "photo.png"
    assert main(["render", "--scene", "two-faces", "--out", str(path)]) == 0
    return path


@pytest.mark.parametrize("case", range(7))
def test_an_output_that_is_a_fifo_is_refused_by_name(
    case, points_file, problems, photo, fifo, capsys
):
    argv, suffix = _output_commands(points_file, problems, photo)[case]
    path = fifo("out" + suffix)
    code, out, err = run_cli(capsys, [a if a != "{out}" else path for a in argv])
    assert_one_error_line(code, out, err, str(path), "is a FIFO", "regular file")


@pytest.mark.parametrize("case", range(7))
def test_an_output_that_is_a_device_or_directory_is_refused(
    case, points_file, problems, photo, tmp_path, capsys
):
    argv, suffix = _output_commands(points_file, problems, photo)[case]
    device = tmp_path / ("null" + suffix)
    device.symlink_to(os.devnull)  # the suffix each command asks for, on /dev/null
    code, out, err = run_cli(capsys, [a if a != "{out}" else device for a in argv] + ["--force"])
    assert_one_error_line(code, out, err, "is a device", "regular file")
    if argv[0] == "homework" and argv[1] == "new":
        return  # --out a folder there means a class set: a folder is an output folder, not refused
    folder = tmp_path / ("folder" + suffix)
    folder.mkdir()
    code, out, err = run_cli(capsys, [a if a != "{out}" else folder for a in argv] + ["--force"])
    assert_one_error_line(code, out, err, "is a directory")


@pytest.mark.parametrize("case", range(7))
def test_an_existing_output_is_overwritten_only_with_force(
    case, points_file, problems, photo, tmp_path, capsys
):
    argv, suffix = _output_commands(points_file, problems, photo)[case]
    path = tmp_path / ("out" + suffix)
    path.write_bytes(b"the student's own work")
    code, out, err = run_cli(capsys, [a if a != "{out}" else path for a in argv])
    assert_one_error_line(code, out, err, str(path), "exists already", "--force")
    assert path.read_bytes() == b"the student's own work"
    code, out, err = run_cli(capsys, [a if a != "{out}" else path for a in argv] + ["--force"])
    assert code == 0, err
    assert path.read_bytes() != b"the student's own work" and path.stat().st_size > 0


def test_a_class_set_refuses_before_writing_any_file(tmp_path, capsys):
    """One problem of the range exists: nothing is written, not even the ones before it."""
    folder = tmp_path / "set"
    folder.mkdir()
    (folder / "dlt-3.json").write_text("kept")
    code, out, err = run_cli(
        capsys, ["homework", "new", "--kind", "dlt", "--seed", "1-4", "--out", folder]
    )
    assert_one_error_line(code, out, err, "dlt-3.json", "exists already")
    assert sorted(p.name for p in folder.iterdir()) == ["dlt-3.json"]
    assert (
        main(["homework", "new", "--kind", "dlt", "--seed", "1-4", "--out", str(folder), "--force"])
        == 0
    )
    assert len(list(folder.iterdir())) == 4 and (folder / "dlt-3.json").read_text() != "kept"


def test_write_output_file_checks_the_opened_file_too(tmp_path, fifo):
    """A FIFO made after the check: the open does not block; its kind is seen before a byte."""
    path = fifo("late.csv")
    with pytest.raises(CalibError, match="is a FIFO"):
        write_output_file(path, "x", "table", overwrite=True)


# --- every number range-checked, every subcommand: one line, never a traceback ------------------

HOSTILE = [
    # (argv, words in the line)
    (["render", "--image-size", "30000", "30000", "--out", "{d}/a.png"], "--image-size"),
    (["render", "--image-size", "16384", "16384", "--out", "{d}/a.png"], "megapixels"),
    (["render", "--blur", "1e6", "--out", "{d}/a.png"], "--blur"),
    (["render", "--noise", "inf", "--out", "{d}/a.png"], "--noise"),
    (["render", "--noise", "nan", "--out", "{d}/a.png"], "--noise"),
    (["render", "--seed", "-1", "--out", "{d}/a.png"], "--seed"),
    (["render", "--seed", "9" * 5000, "--out", "{d}/a.png"], "--seed"),
    (["render", "--radius", "1e300", "--out", "{d}/a.png"], "--radius"),
    (["render", "--gradient", "1e300", "--out", "{d}/a.png"], "--gradient"),
    (["render", "--alpha", "1e400", "--out", "{d}/a.png"], "--alpha"),
    (["render", "--kappa=nan", "--out", "{d}/a.png"], "--kappa"),
    (["experiment", "--trials", "100000"], "--trials"),
    (["experiment", "--trials", "1e9"], "--trials"),
    (["experiment", "--noise", "1e308"], "--noise"),
    (["experiment", "--noise", "inf"], "--noise"),
    (["experiment", "--noise", ",".join(["1"] * 500)], "--noise"),
    (["experiment", "--seed", "-1"], "--seed"),
    (["experiment", "--out", "{d}/t.csv", "--out", "{d}/./t.csv"], "same file twice"),
    (["experiment", "--kappa", "1e300"], "kappa"),
    (["experiment", "--radial-center", "1e308,1e308"], "--radial-center"),
    (["experiment", "--distortion-terms", "99999999999999999999"], "--distortion-terms"),
    (
        ["solve", "{points}", "--method", "refine", "--loss", "huber", "--loss-scale", "1e-300"],
        "--loss-scale",
    ),
    (
        ["solve", "{points}", "--method", "refine", "--loss", "huber", "--loss-scale", "inf"],
        "--loss-scale",
    ),
    (["solve", "{points}", "--method", "refine", "--circle-radius", "1e300"], "--circle-radius"),
    (["solve", "{points}", "--image-size", "1e9", "5"], "--image-size"),
    (["solve", "{points}", "--image-size", "99999999", "5"], "--image-size"),
    (["solve", "{points}", "--method", "radial", "--center", "nan", "1"], "center"),
    (["solve", "{points}", "--method", "refine", "--distortion-terms", "-7"], "--distortion-terms"),
    (["solve", "{tiny}"], "the rig spans"),
    (["solve", "{tiny}", "--method", "refine"], "the rig spans"),
    (["detect", "{d}", "--out", "{d}/p.csv"], "is a directory"),
    (["detect", "{bomb}", "--out", "{d}/p.csv"], "30000 x 30000"),
    (["detect", "{points}", "--out", "{d}/p.csv"], "not an image"),
    (["detect", "{photo}", "--refit-rounds", "1000000000", "--out", "{d}/p.csv"], "--refit-rounds"),
    (["homework", "new", "--kind", "dlt", "--seed", "-1"], "--seed"),
    (["homework", "new", "--kind", "dlt", "--seed", "1" * 400], "--seed"),
    (["serve", "--host", "no such host..", "--port", "0"], "--host"),
    (["serve", "--port", "1e400"], "--port"),
    (["serve", "--port", "70000"], "--port"),
    (["bench", "--only", "nope"], "unknown bench section"),
    (["lessons", "--names", "extra"], "unrecognized arguments"),
]


@pytest.fixture
def hostile_files(tmp_path, points_file, photo):
    tiny = tmp_path / "tiny.txt"
    X = np.array(load_scene("corner").points_world_mm)
    tiny.write_text(format_points(X * 1e-300, scene_camera("corner").project(X)[0]))
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(_png_declaring(30000, 30000))
    return {"d": tmp_path, "points": points_file, "tiny": tiny, "bomb": bomb, "photo": photo}


@pytest.mark.parametrize("argv, words", HOSTILE, ids=[" ".join(a)[:60] for a, _ in HOSTILE])
def test_hostile_values_give_one_line(argv, words, hostile_files, capsys):
    code, out, err = run_cli(capsys, [a.format(**hostile_files) if "{" in a else a for a in argv])
    assert_one_error_line(code, out, err, words)


def test_solve_of_a_rig_scaled_by_1e_300_names_its_size(hostile_files, capsys):
    line = assert_one_error_line(*run_cli(capsys, ["solve", hostile_files["tiny"]]))
    assert "1e-06 mm" in line and "units" in line


def test_the_smallest_rig_fuzzed_is_still_solved(points_file):
    """The bound on the rig's size is far below any rig: 0.3 um across is recovered."""
    from calib.methods import solve

    rig = np.array(load_scene("corner").points_world_mm)
    scale = 3e-4 / np.ptp(rig, axis=0).max()
    cam = scene_camera("corner")
    # The whole scene scaled: the same pixels from the rig and the camera's position both scaled.
    cam_small = cam.replace(t_cam_world_mm=cam.t_cam_world_mm * scale)
    d = solve("homogeneous", rig * scale, cam_small.project(rig * scale)[0])
    assert d.estimate.camera.alpha == pytest.approx(cam.alpha, rel=1e-6)


# --- images bounded in pixels from their header, before decoding ---------------------------------


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data))
        + kind
        + data
        + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def _png_declaring(width: int, height: int, rows: int = 64) -> bytes:
    """A PNG declaring width x height, 8-bit grey, its first rows (zeros) compressed."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\x00" * ((width + 1) * rows), 9)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", ihdr)
        + _png_chunk(b"IDAT", idat)
        + _png_chunk(b"IEND", b"")
    )


def _jpeg_declaring(width: int, height: int) -> bytes:
    """A real JPEG of 8 x 8 whose start-of-frame is rewritten to declare width x height."""
    ok, buf = cv2.imencode(".jpg", np.zeros((8, 8), np.uint8))
    data = bytearray(buf.tobytes())
    i = data.index(b"\xff\xc0")
    data[i + 5 : i + 9] = struct.pack(">HH", height, width)
    return bytes(data)


@pytest.mark.parametrize("make, kind", [(_png_declaring, "PNG"), (_jpeg_declaring, "JPEG")])
def test_a_photo_declaring_30000_squared_is_refused_before_decoding(
    make, kind, tmp_path, monkeypatch, capsys
):
    path = tmp_path / f"bomb.{kind.lower()}"
    path.write_bytes(make(30000, 30000))
    assert path.stat().st_size < 200_000  # small on disk, 900 megapixels declared
    decoded = []
    monkeypatch.setattr(cv2, "imdecode", lambda *a: decoded.append(a))
    monkeypatch.setattr(cv2, "imread", lambda *a: decoded.append(a))
    with pytest.raises(
        CalibError, match=rf"the {kind} header declares 30000 x 30000 px .* not decoded"
    ):
        read_photo_grey(path)
    line = assert_one_error_line(*run_cli(capsys, ["detect", path, "--out", tmp_path / "p.csv"]))
    assert "30000 x 30000" in line and "megapixels" in line
    assert decoded == []


def test_the_bound_is_not_lower_than_a_photograph(tmp_path):
    """A photo of 48 MP passes the bound (its header only: nothing of it is decoded here)."""
    assert check_photo_bytes(_png_declaring(8000, 6000, rows=1), "x") == (8000, 6000)
    assert 8000 * 6000 <= MAX_PHOTO_PIXELS < 30000 * 30000
    with pytest.raises(CalibError, match="empty image"):
        check_photo_bytes(_png_declaring(0, 10, rows=0), "x")


@settings(max_examples=30, deadline=None)
@given(
    width=st.integers(1, 300),
    height=st.integers(1, 300),
    colour=st.booleans(),
    fmt=st.sampled_from([".png", ".jpg", ".jpg-progressive"]),
)
def test_the_header_gives_the_size_opencv_decodes(width, height, colour, fmt):
    image = np.random.default_rng(width * height).integers(
        0, 255, (height, width, 3) if colour else (height, width), dtype=np.uint8
    )
    params = [cv2.IMWRITE_JPEG_PROGRESSIVE, 1] if fmt == ".jpg-progressive" else []
    ok, buf = cv2.imencode(fmt[:4], image, params)
    data = buf.tobytes()
    decoded = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    kind, w, h = photo_size_from_header(data)
    assert (kind, w, h) == ("PNG" if fmt == ".png" else "JPEG", decoded.shape[1], decoded.shape[0])


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"\x89PNG\r\n\x1a\n",
        b"\xff\xd8",
        b"\xff\xd8\xff\xd9",
        b"GIF89a....",
        b"\xff\xd8\xff\xe0\xff\xff",
    ],
)
def test_a_header_that_gives_no_size_is_refused(data):
    with pytest.raises(CalibError, match="not an image read here"):
        check_photo_bytes(data, "x")


# --- every numeric option of every subcommand, found from the parser, with hostile values -------

HOSTILE_NUMBERS = ("-1", "0", "1e308", "nan", "-inf", "1e-300", "9" * 400)
# What each subcommand runs with besides the option tried: the smallest work, so that a value that
# passes costs little. serve is left out (a value that passes would start a server: its --port and
# --host are in HOSTILE); bench and lessons take no numbers.
BASE_ARGS = {
    "solve": ["{points}"],
    "render": ["--out", "{d}/r.png", "--image-size", "64", "48", "--force"],
    "detect": ["{photo}", "--scene", "two-faces", "--out", "{d}/p.csv", "--force"],
    "experiment": ["--trials", "2", "--noise", "1", "--method", "homogeneous", "--scene", "corner"],
}


def _numeric_options():
    """(subcommand, flag, nargs) of every option with a type (a number or a list of numbers)."""
    import argparse

    from app.cli.main import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    found = []
    for command in BASE_ARGS:
        for action in sub.choices[command]._actions:
            if action.type is not None and action.option_strings:
                found.append((command, action.option_strings[0], action.nargs or 1))
    return found


NUMERIC_OPTIONS = _numeric_options()


def test_every_subcommand_has_numeric_options_in_the_table():
    assert {c for c, _, _ in NUMERIC_OPTIONS} == set(BASE_ARGS)
    assert len(NUMERIC_OPTIONS) >= 25


@pytest.mark.parametrize(
    "command, flag, nargs", NUMERIC_OPTIONS, ids=[f"{c} {f}" for c, f, _ in NUMERIC_OPTIONS]
)
def test_hostile_numbers_never_give_a_traceback(command, flag, nargs, hostile_files, capsys):
    """Each value gives a result (exit 0) or one error line (exit 2), never a traceback."""
    base = [a.format(**hostile_files) for a in BASE_ARGS[command]]
    if flag == "--image-size" and command == "render":
        base = base[:2] + base[5:]
    for value in HOSTILE_NUMBERS:
        argv = [command, *base, *([f"{flag}={value}"] if nargs == 1 else [flag, *[value] * nargs])]
        code, out, err = run_cli(capsys, argv)
        assert "Traceback" not in err, (argv, err)
        assert code in (0, 2), (argv, code, err)
        if code == 2:
            assert len(err.strip().splitlines()) == 1 and err.startswith("error: "), (argv, err)
