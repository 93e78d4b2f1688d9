"""Calib Lab's mathematics: camera model, observations, methods, derivations.

No user-interface import lives here. Conventions: :mod:`calib.conventions`.
"""
