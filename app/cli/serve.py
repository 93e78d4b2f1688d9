"""``calib-lab serve``: start the browser lab and print the address to open.

``calib-lab`` alone is ``calib-lab serve``. By default the lab listens on this
machine only (127.0.0.1); ``--host 0.0.0.0`` opens it to a classroom, where each
browser gets its own independent lab.
"""

from __future__ import annotations

import argparse
import logging
import time

from scenes import DEFAULT_SCENE, list_scenes

from .numbers import whole


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1: this machine; 0.0.0.0: "
                             "every network)")
    parser.add_argument("--port", type=whole(0, 65535), default=8080,
                        help="port (default 8080; the next free one if busy; 0: any free port)")
    parser.add_argument("--scene", default=DEFAULT_SCENE, choices=list_scenes(),
                        help="the rig each lab starts on")
    parser.add_argument("--data", metavar="FILE",
                        help="a points file ('X Y Z u v' a line) each lab starts on "
                             "(no truth: real data)")
    parser.add_argument("--lesson", metavar="NAME",
                        help="open every lab on this lesson (calib-lab lessons lists them)")
    parser.add_argument("--class", dest="class_mode", action="store_true",
                        help="a class: the lecturer (with the printed token) leads, "
                             "the students follow")
    parser.add_argument("--class-dir", metavar="DIR",
                        help="with --class: keep every homework hand-in in DIR as it arrives "
                             "(a restart keeps them)")
    parser.add_argument("--allow-origin", metavar="URL", action="append", default=[],
                        help="also let pages of URL open the lab (repeatable; e.g. a reverse "
                             "proxy's https://lab.example.edu); this server's pages always may")
    parser.add_argument("--max-connections", metavar="N", type=int, default=None,
                        help="browsers connected at once, at most (default 100: a class of 40 and "
                             "a margin)")
    parser.add_argument("--max-connections-per-address", metavar="N", type=int, default=None,
                        help="browsers connected at once from one address, at most (default 16)")
    parser.add_argument("--present", action="store_true",
                        help="start every lab in presentation mode (large words and "
                             "dots for a lecture hall)")


def run(args: argparse.Namespace) -> int:
    from app.browser_lab import MAX_FILE_POINTS
    from app.connections import normalized_origin
    from app.server import LabServer
    from calib.errors import CalibError
    from calib.pointsfile import read_points

    for url in getattr(args, "allow_origin", []):
        normalized_origin(url)  # a bad one is an error line now, before anything is started
    caps = _connection_caps(args)
    data = read_points(args.data, max_points=MAX_FILE_POINTS) if args.data else None
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    classroom = _classroom(args)
    lesson = _lesson(args, data)
    try:
        server = LabServer(host=args.host, port=args.port, scene=args.scene, data=data,
                           classroom=classroom, present=getattr(args, "present", False),
                           lesson=lesson, allowed_origins=getattr(args, "allow_origin", []), **caps,
                           compute_workers=_compute_workers(args.host, classroom))
    except OSError as exc:
        raise CalibError(f"cannot listen on {args.host}:{args.port}: "
                         f"{exc.strerror or exc}") from None
    except UnicodeError:  # the IDNA codec refuses the name (an empty label, one too long)
        raise CalibError(f"--host {args.host!r}: not a host name or address") from None
    print(f"Calib Lab is running: open {server.url} in a browser", flush=True)
    if args.host in ("0.0.0.0", "::"):
        print("  (listening on every network: students open "
              f"http://<this machine's address>:{server.port})",
              flush=True)
    if classroom is not None:
        _print_class(server, classroom, args)
    print("Press Ctrl+C to stop.", flush=True)
    try:
        while True:
            time.sleep(3600)
    finally:
        server.stop()


def _connection_caps(args) -> dict:
    """LabServer's caps from --max-connections and --max-connections-per-address (each >= 1)."""
    from app.connections import MAX_CONNECTIONS, MAX_CONNECTIONS_PER_ADDRESS
    from calib.errors import CalibError

    caps = {}
    for flag, name, default in (("--max-connections", "max_connections", MAX_CONNECTIONS),
                                ("--max-connections-per-address", "max_connections_per_address",
                                 MAX_CONNECTIONS_PER_ADDRESS)):
        value = getattr(args, name, None)
        value = default if value is None else value
        if not 1 <= value <= 100_000:
            raise CalibError(f"{flag} must lie in 1..100000, got {value}")
        caps[name] = value
    return caps


def _compute_workers(host: str, classroom) -> int:
    """Worker processes for the labs: none for this machine's own browser, two for a class or LAN.

    One browser computes faster in the server's process: CPU per render 5.3
    against 6.1 ms, p95 33 against 42 ms (``calib-lab bench --only machinery``,
    one client); the workers pay off once many browsers drag at once.
    """
    import ipaddress

    from app.server import COMPUTE_WORKERS

    try:
        local = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:  # a name: perhaps a network's
        local = False
    return 0 if local and classroom is None else COMPUTE_WORKERS


def _classroom(args):
    """The class of ``--class`` (None without it); ``--class-dir`` alone is an error."""
    from calib.errors import CalibError

    if not getattr(args, "class_mode", False):
        if getattr(args, "class_dir", None):
            raise CalibError("--class-dir keeps a class's hand-ins: add --class")
        return None
    from app.classroom import Classroom

    return Classroom(class_dir=args.class_dir)


def _lan_address() -> str:
    """This machine's address on the network a student reaches it by (no packet is sent)."""
    import socket

    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("10.255.255.255", 1))  # UDP connect only picks the outgoing interface
            return s.getsockname()[0]
    except OSError:
        return "<this machine's address>"


def _print_class(server, classroom, args) -> None:
    """The two addresses: the students', and the lecturer's with the token (shown here only)."""
    everywhere = args.host in ("0.0.0.0", "::")
    student = f"http://{_lan_address()}:{server.port}" if everywhere else server.url
    print(f"  students open:     {student}", flush=True)
    if not everywhere and args.host in ("127.0.0.1", "localhost", "::1"):
        print(f"                     ({args.host} is this machine only: no other machine can "
              "reach it; for a class start with --host 0.0.0.0)", flush=True)
    print(f"  lecturer opens:    {server.url}  and types the lecturer token {classroom.token}",
          flush=True)
    print("                     (tab Class, 'I am the lecturer'; do not show this "
          "terminal on the projector)",
          flush=True)
    if args.class_dir:
        print(f"  hand-ins are kept in {classroom.homework.directory}", flush=True)


def _lesson(args, data) -> str | None:
    """The lesson of ``--lesson`` (None without it); an unknown one, or one whose data is absent,
    is an error."""
    from app.lessons import REQUIREMENTS, LessonError, load_lesson
    from app.views.lessons_tab import available
    from calib.errors import CalibError

    name = getattr(args, "lesson", None)
    if name is None:
        return None
    try:
        lesson = load_lesson(name)
    except LessonError as exc:
        raise CalibError(str(exc), parameter="lesson") from None
    missing = set(lesson.requires) - available(data)
    if missing:
        raise CalibError(f"lesson {lesson.name!r} needs "
                         f"{', '.join(REQUIREMENTS[m] for m in sorted(missing))}: "
                         "add --data FILE", parameter="lesson")
    return lesson.name
