"""A real lab server with one browser-less client connected and its lab computed (shared by
tests)."""

from __future__ import annotations

import contextlib

from app.bench.headless_client import HeadlessClient
from app.server import LabServer
from waiting import WAIT_S, until


@contextlib.contextmanager
def one_lab(**server_kwargs):
    """Yield ``(lab, client)``: a :class:`LabServer` on 127.0.0.1 with one connected, idle lab."""
    server = LabServer(host="127.0.0.1", port=0, **server_kwargs)
    client = HeadlessClient(server.port)
    try:
        until(lambda: len(server.labs) == 1, "the lab to be built")
        lab = next(iter(server.labs.values()))
        assert lab.session.wait_idle(WAIT_S)
        yield lab, client
    finally:
        client.close()
        server.stop()


@contextlib.contextmanager
def a_new_lab(server, what: str):
    """A headless client connects to ``server`` and a lab is built for it; closed after the
    block."""
    before = set(server.labs)
    client = HeadlessClient(server.port)
    try:
        until(lambda: set(server.labs) - before, what)
        yield client
    finally:
        client.close()
