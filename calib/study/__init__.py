"""The Monte Carlo study: bias and spread of every method versus the pixel noise.

Built on the methods (:mod:`calib.methods`), never beside them:

- :mod:`calib.study.runner`: :func:`run_experiment` and its :class:`ExperimentResult`;
- :mod:`calib.study.batched`: the batched homogeneous, m34 and Levenberg-Marquardt
  solvers the runner uses, each tested equal to the readable method
  (:mod:`calib.study.batched_refine`: refine's model and its Levenberg-Marquardt for
  a stack of trials; :mod:`calib.study.batched_radial`: the radial method's);
- :mod:`calib.study.fast_null_vector`: the Gram-matrix null vector of eq. (2), with
  its fall-back to the SVD on nearly planar rigs;
- :mod:`calib.study.report`: table rows, CSV and the text table;
- :mod:`calib.study.plot`: the figure (matplotlib; imported on its own, not here).

A rig comes in as an argument (points and a camera): nothing here imports
``scenes`` or ``app``.
"""

from .report import format_table, table_rows, to_csv, write_csv
from .runner import (
    DEFAULT_NOISE_PX,
    DEFAULT_TRIALS,
    METHODS,
    RADIAL_CENTERS,
    ExperimentResult,
    default_methods,
    run_experiment,
)

__all__ = [
    "run_experiment",
    "ExperimentResult",
    "default_methods",
    "DEFAULT_NOISE_PX",
    "DEFAULT_TRIALS",
    "METHODS",
    "RADIAL_CENTERS",
    "table_rows",
    "to_csv",
    "write_csv",
    "format_table",
]
