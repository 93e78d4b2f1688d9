"""The words of each method's derivation, apart from its arithmetic.

One module per method holds its ``SHEET``: a :class:`calib.derivation.Sheet`
mapping a key (the lecture's equation number, or a name such as ``"2-solve"``
or ``"checks"``) to the step's title, LaTeX and standing note. The methods and
:mod:`calib.decompose` only emit ``SHEET.step(key, values)``.

- :mod:`calib.sheets.homogeneous`: eqs. (1)-(9), the translation, the checks, the RMS.
- :mod:`calib.sheets.m34`: eqs. (10)-(16), the checks, the RMS.
- :mod:`calib.sheets.radial`: eqs. (17)-(28), the center, the sign epsilon, the checks.
- :mod:`calib.sheets.refine`: the start, the model, the iterations, the uncertainty.
"""
