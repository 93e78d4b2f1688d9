"""One browser's lab, without the browser: its state, its computation and its worker.

- :mod:`app.lab.state`: :class:`~app.lab.state.LabState`, every control of one browser.
- :mod:`app.lab.compute`: ``compute(state, data) -> LabResult``, pure (no viser).
- :mod:`app.lab.session`: one worker per lab, latest state wins, errors isolated.
- :mod:`app.lab.pool`: ``compute`` (and the views' HTML) in worker processes, for the server.
"""
