"""The lab's server: one ViserServer, one BrowserLab per connected browser.

>>> srv = LabServer(host="127.0.0.1", port=0)   # doctest: +SKIP
>>> srv.url                                       # doctest: +SKIP
'http://127.0.0.1:40123'
"""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Sequence

from calib.pointsfile import PointsFile
from scenes import DEFAULT_SCENE, Rig, load_scene

from .browser_lab import BrowserLab
from .lab.allocator import return_large_buffers, trim_periodically
from .lab.pool import ComputePool
from .connections import MAX_CONNECTIONS, MAX_CONNECTIONS_PER_ADDRESS, Admission
from .views.pages import prerender
from .viser_private import (close_share_tunnel, gated_handshakes, use_cached_prop_casts,
                            wake_from_the_loop_only)

__all__ = ["LabServer"]

log = logging.getLogger(__name__)

# Two processes compute while this one renders and sends: with 30 browsers dragging, one process
# saturated one core (its GIL) and the second stayed idle (``calib-lab bench --only lab``).
COMPUTE_WORKERS = 2
# The largest websocket message a browser may send, from a connection's first byte: viser's client
# sends a file in parts of 512 KB, a control's value in about 150 bytes (viser itself allows 50 MB).
MAX_MESSAGE_BYTES = 4 * 1024 * 1024


def _check_address(host: str) -> None:
    """Raise OSError unless this machine can listen on ``host`` (any port).

    viser takes every OSError while binding for a busy port: it tries the next
    1000 ports and then waits forever, so an unknown or foreign address would
    hang ``calib-lab serve`` without a word.
    """
    family, kind, proto, _, address = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0]
    with socket.socket(family, kind, proto) as probe:
        probe.bind(address)


class LabServer:
    """Serve the lab: every browser gets its own :class:`BrowserLab`.

    Parameters
    ----------
    host : str
        127.0.0.1 (this machine only, the default) or 0.0.0.0 (a classroom).
    port : int
        0 lets the system choose a free port (see :attr:`port`).
    scene : str
        The scene each lab starts on.
    data : PointsFile, optional
        A points file each lab starts on.
    rig : Rig, optional
        A rig that is not a stored scene (the benchmark).
    verbose : bool
        viser's own connection messages.
    compute_workers : int
        Processes that compute the labs (:class:`app.lab.pool.ComputePool`), so that
        this process only renders and sends; 0 computes here.
    classroom : Classroom, optional
        Class mode (:class:`app.classroom.Classroom`): a lecturer leads, the students follow.
    present : bool
        Every lab starts in presentation mode (``calib-lab serve --present``).
    lesson : str, optional
        A lesson every lab opens on (``calib-lab serve --lesson``).
    allowed_origins : sequence of str
        Origins (URLs) besides this server's own whose pages may open a lab
        (``calib-lab serve --allow-origin``; see :mod:`app.connections`).
    max_connections, max_connections_per_address : int
        Websockets open at once, overall and from one address; beyond them a
        connection is refused with one line (:mod:`app.connections`).
    """

    def __init__(self, *, host: str = "127.0.0.1", port: int = 8080, scene: str = DEFAULT_SCENE,
                 data: PointsFile | None = None, rig: Rig | None = None, verbose: bool = False,
                 homework=None, compute_workers: int = COMPUTE_WORKERS, classroom=None,
                 present: bool = False, lesson: str | None = None,
                 allowed_origins: Sequence[str] = (), max_connections: int = MAX_CONNECTIONS,
                 max_connections_per_address: int = MAX_CONNECTIONS_PER_ADDRESS):
        import viser

        load_scene(scene)  # an unknown scene is a CalibError now, not in every browser
        return_large_buffers()  # a long class: the server's memory levels off (app.lab.allocator)
        self._stopped = threading.Event()
        trim_periodically(self._stopped)
        _check_address(host)
        # Every handshake checked before viser accepts it (app.connections): a foreign page is
        # refused, and so is a connection beyond the caps.
        self.admission = Admission(host=host, allowed_origins=allowed_origins,
                                   max_connections=max_connections,
                                   max_per_address=max_connections_per_address)
        self.scene, self.data, self.rig, self.homework = scene, data, rig, homework
        # Class mode (calib-lab serve --class): every lab is a ClassLab of this Classroom.
        self.classroom = classroom
        self.lesson = lesson  # calib-lab serve --lesson: every lab opens on it
        self._new_lab = BrowserLab if classroom is None else classroom.lab
        self.labs: dict[int, BrowserLab] = {}
        self.present = bool(present)
        self.pool = (ComputePool(compute_workers, prerender=prerender) if compute_workers > 0
                     else None)
        self._lock = threading.Lock()
        self._gone: dict[int, bool] = {}  # browsers that left before their lab was in self.labs
        # Before the ViserServer: its message buffers are built with it (see app.viser_private).
        wake_from_the_loop_only()
        use_cached_prop_casts()
        with gated_handshakes(self.admission.check, max_message_bytes=MAX_MESSAGE_BYTES) as gated:
            self.server = viser.ViserServer(host=host, port=port, label="Calib Lab",
                                            verbose=verbose)
        if not gated:
            self.server.stop()
            raise RuntimeError("viser no longer builds its websockets server through "
                               "websockets.asyncio.server.serve: the handshake checks are not in "
                               "place (see app/viser_private.py)")
        self.server.gui.configure_theme(show_share_button=False, control_width="large")
        # The button hidden is not enough: viser's handler opens its public tunnel on one message.
        if not close_share_tunnel(self.server):
            log.warning("viser's share-URL handlers were not found: its request_share_url "
                        "refused instead")
        if classroom is not None:  # the followers' shared 3D scene lives on this server's scene
            classroom.bind(self.server, present=self.present)
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def host(self) -> str:
        return str(self.server.get_host())

    @property
    def url(self) -> str:
        host = self.host
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.port}"

    def _connect(self, client) -> None:
        with self._lock:
            if self._gone.pop(client.client_id, None):  # it left before its lab was begun
                return
        try:
            lab = self._new_lab(client, scene=self.scene, data=self.data, rig=self.rig,
                                homework=self.homework, pool=self.pool, present=self.present,
                                lesson=self.lesson)
        except Exception:  # one page that cannot be built must not stop the server
            log.exception("could not build the lab of client %s", client.client_id)
            return
        with self._lock:
            gone = self._gone.pop(client.client_id, None)
            if not gone:
                self.labs[client.client_id] = lab
        if gone:  # it left while its lab was being built: nobody else would ever close that lab
            self._close(lab)

    def _disconnect(self, client) -> None:
        # viser runs both callbacks in its thread pool: a browser that leaves at once (a refused
        # frame, a script) can be gone before its lab is built, which _connect then closes.
        with self._lock:
            lab = self.labs.pop(client.client_id, None)
            if lab is None:
                self._gone[client.client_id] = True
        if lab is not None:
            self._close(lab)

    def _close(self, lab) -> None:
        if self.classroom is not None:
            self.classroom.left(lab)
        lab.close()

    def stop(self) -> None:
        self._stopped.set()
        with self._lock:
            labs, self.labs = list(self.labs.values()), {}
        for lab in labs:
            lab.close()
        if self.classroom is not None:
            self.classroom.close()
        if self.pool is not None:
            self.pool.close()
        self.server.stop()
