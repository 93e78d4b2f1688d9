"""Layers that point one way: the import-linter contracts of pyproject.toml hold, and they bite.

app -> scenes -> calib; inside calib, homework | study -> methods -> the core
modules; calib imports no scenes, app or viser; app.lab imports no viser.
The second test copies the packages to a temporary folder, plants one wrong
import at a time and checks that ``lint-imports`` fails, naming the contract
it breaks (and that the untouched copy passes, so the copy is what was read).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "calib", "scenes")
TOP, CALIB, CALIB_ALONE, LAB = ("app -> scenes -> calib",
                                "calib: homework | study -> methods -> core",
                                "calib imports no scenes, app or viser", "app.lab imports no viser")
# lint-imports as its console script runs it, with this interpreter (the venv of the tests).
_LINT = ("import sys; from importlinter.cli import lint_imports_command; "
         "sys.exit(lint_imports_command())")


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` in ``root``: it reads root/pyproject.toml and imports the
    packages from root."""
    env = {**os.environ, "COLUMNS": "200", "PYTHONPATH": str(root)}  # wide: one contract a line
    return subprocess.run([sys.executable, "-c", _LINT, "--no-cache", "--no-logo"], cwd=root,
                          env=env, capture_output=True, text=True, timeout=300)


def test_the_layers_hold():
    proc = lint_imports(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in (TOP, CALIB, CALIB_ALONE, LAB):
        assert f"{name} KEPT" in proc.stdout


# (where, what to add, the contracts it must break); "" adds nothing (the copy as it is).
WRONG_IMPORTS = {
    "as it is": ("calib/camera.py", "", ()),
    "calib imports scenes": ("calib/camera.py", "import scenes", (TOP, CALIB_ALONE)),
    "scenes imports app": ("scenes/loader.py", "import app.cli", (TOP,)),
    "calib imports viser": ("calib/validate.py", "import viser",
                            (CALIB_ALONE, LAB)),  # app.lab imports calib
    "a method imports the homework": ("calib/methods/m34.py", "import calib.homework", (CALIB,)),
    "the core imports a method": ("calib/rotation.py", "from calib.methods import homogeneous",
                                  (CALIB,)),
    "a module in no layer": ("calib/loose.py", "import calib.camera", (CALIB,)),
    "the study imports the homework": ("calib/study/__init__.py", "import calib.homework",
                                       (CALIB,)),
    "the lab's model imports viser": ("app/lab/state.py", "import viser", (LAB,)),
}


@pytest.fixture
def copy(tmp_path) -> Path:
    """The three packages and pyproject.toml, copied (the Monte Carlo as calib.study
    if not yet moved)."""
    for name in PACKAGES:
        shutil.copytree(ROOT / name, tmp_path / name,
                        ignore=shutil.ignore_patterns("__pycache__", "data"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    return tmp_path


@pytest.mark.parametrize("case", list(WRONG_IMPORTS))
def test_a_wrong_import_breaks_its_contract(copy, case):
    where, line, broken = WRONG_IMPORTS[case]
    path = copy / where
    path.parent.mkdir(parents=True, exist_ok=True)
    (path.parent / "__init__.py").touch()
    path.write_text((path.read_text() if path.exists() else "") + f"\n{line}\n")
    proc = lint_imports(copy)
    out = proc.stdout + proc.stderr
    assert (proc.returncode != 0) == bool(broken), out
    for name in (TOP, CALIB, CALIB_ALONE, LAB):
        assert f"{name} {'BROKEN' if name in broken else 'KEPT'}" in out, out


def test_the_contract_holds_once_the_study_replaces_the_old_monte_carlo(copy):
    # calib.study (optional in the contract) on top of calib.methods,
    # calib/experiment.py and plot.py gone.
    for name in ("experiment.py", "plot.py"):
        (copy / "calib" / name).unlink(missing_ok=True)
    (copy / "calib" / "study").mkdir(exist_ok=True)
    init = copy / "calib" / "study" / "__init__.py"
    init.write_text((init.read_text() if init.exists() else "")
                    + "\nfrom calib.methods import homogeneous\n")
    proc = lint_imports(copy)
    assert proc.returncode == 0, proc.stdout + proc.stderr
