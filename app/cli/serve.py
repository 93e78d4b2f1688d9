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


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1: this machine; 0.0.0.0: every network)")
    parser.add_argument("--port", type=int, default=8080,
                        help="port (default 8080; the next free one if busy; 0: any free port)")
    parser.add_argument("--scene", default=DEFAULT_SCENE, choices=list_scenes(), help="the rig each lab starts on")
    parser.add_argument("--data", metavar="FILE",
                        help="a points file ('X Y Z u v' a line) each lab starts on (no truth: real data)")
    parser.add_argument("--present", action="store_true",
                        help="start every lab in presentation mode (large words and dots for a lecture hall)")


def run(args: argparse.Namespace) -> int:
    from app.browser_lab import MAX_FILE_POINTS
    from app.server import LabServer
    from calib.errors import CalibError
    from calib.pointsfile import read_points

    if not 0 <= args.port <= 65535:
        raise CalibError(f"--port must lie in 0..65535, got {args.port}")
    data = read_points(args.data, max_points=MAX_FILE_POINTS) if args.data else None
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        server = LabServer(host=args.host, port=args.port, scene=args.scene, data=data,
                           present=getattr(args, "present", False))
    except OSError as exc:
        raise CalibError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}") from None
    print(f"Calib Lab is running: open {server.url} in a browser", flush=True)
    if args.host in ("0.0.0.0", "::"):
        print(f"  (listening on every network: students open http://<this machine's address>:{server.port})",
              flush=True)
    print("Press Ctrl+C to stop.", flush=True)
    try:
        while True:
            time.sleep(3600)
    finally:
        server.stop()
