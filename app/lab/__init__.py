"""One browser's lab, without the browser: its state, its computation and its worker.

- :mod:`app.lab.state`: :class:`~app.lab.state.LabState`, every control of one browser.
- :mod:`app.lab.compute`: ``compute(state, data) -> LabResult``, pure (no viser): the orchestration.
- :mod:`app.lab.result`: :class:`~app.lab.result.LabResult`, what the views show.
- :mod:`app.lab.cameras`: the camera a state describes, and a random one that sees the rig.
- :mod:`app.lab.table`: the results table's rows, by :mod:`calib.parameters`' names.
- :mod:`app.lab.moments`: the teaching moments, in words, from the result or the failure.
- :mod:`app.lab.session`: one worker per lab, latest state wins, errors isolated.
- :mod:`app.lab.pool`: ``compute`` (and the views' HTML) in worker processes, for the server.
"""
