"""The Monte Carlo table as rows, CSV and text, in the units :mod:`calib.parameters` shows.

>>> from calib.study import format_table, run_experiment, to_csv
>>> from scenes import load_scene
>>> rig = load_scene("corner")
>>> res = run_experiment(rig.default_camera(), rig.points_world_mm, noise_px=(0.5,), trials=5,
...                      methods=("m34",))
>>> to_csv(res).splitlines()[0]
'method,noise_px,parameter,unit,truth,mean,bias,std,rmse,bound_std,failures,trials'
"""

from __future__ import annotations

import csv
import io

from ..parameters import PARAMETERS
from .runner import ExperimentResult

__all__ = ["table_rows", "to_csv", "write_csv", "format_table", "COLUMNS"]

COLUMNS = (
    "method",
    "noise_px",
    "parameter",
    "unit",
    "truth",
    "mean",
    "bias",
    "std",
    "rmse",
    "bound_std",
    "failures",
    "trials",
)
_FLOAT_FORMAT = "{:.10g}"


def table_rows(result: ExperimentResult) -> list[dict]:
    """One row per method, noise level and parameter (keys :data:`COLUMNS`), in shown units
    (degrees)."""
    rows = []
    mean, bias, spread, rmse = result.mean, result.bias, result.spread, result.rmse
    for mi, method in enumerate(result.methods):
        for li, sigma in enumerate(result.noise_px):
            for j, name in enumerate(result.parameters):
                f = PARAMETERS[name].factor
                rows.append(
                    {
                        "method": method,
                        "noise_px": float(sigma),
                        "parameter": name,
                        "unit": PARAMETERS[name].unit,
                        "truth": f * result.truth[j],
                        "mean": f * mean[mi, li, j],
                        "bias": f * bias[mi, li, j],
                        "std": f * spread[mi, li, j],
                        "rmse": f * rmse[mi, li, j],
                        "bound_std": f * result.bound[li, j],
                        "failures": int(result.failures[mi, li]),
                        "trials": result.trials,
                    }
                )
    return rows


def _cell(value):
    return _FLOAT_FORMAT.format(value) if isinstance(value, float) else value


def _write(result: ExperimentResult, stream) -> None:
    writer = csv.DictWriter(stream, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: _cell(v) for k, v in row.items()} for row in table_rows(result))


def to_csv(result: ExperimentResult) -> str:
    """The table as CSV text (a header line, then :func:`table_rows`)."""
    out = io.StringIO()
    _write(result, out)
    return out.getvalue()


def write_csv(result: ExperimentResult, path) -> None:
    """Write :func:`to_csv` to ``path``."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        _write(result, fh)


def format_table(result: ExperimentResult) -> str:
    """A text table per parameter: noise, the bound, then each method's spread and bias."""
    spread, bias = result.spread, result.bias
    head = f"{'noise px':>9} {'bound':>10} " + " ".join(
        f"{m + ' std':>15} {m + ' bias':>15}" for m in result.methods
    )
    lines = [
        result.caption(),
        "std: spread over the trials; bias: mean - truth; bound: refine's predicted std "
        "(Cramer-Rao) at the truth",
        "",
    ]
    for j, name in enumerate(result.parameters):
        p = PARAMETERS[name]
        f = p.factor
        lines += [f"{name} ({p.unit or 'dimensionless'}), truth {f * result.truth[j]:.6g}", head]
        for li, sigma in enumerate(result.noise_px):
            cells = " ".join(
                f"{f * spread[mi, li, j]:>15.4g} {f * bias[mi, li, j]:>+15.4g}"
                for mi in range(len(result.methods))
            )
            lines.append(f"{sigma:>9.3g} {f * result.bound[li, j]:>10.4g} {cells}")
        lines.append("")
    for mi, method in enumerate(result.methods):
        if result.failures[mi].any():
            lines.append(
                f"{method}: {int(result.failures[mi].sum())} trial(s) failed and are left out"
            )
    return "\n".join(lines)
