"""No import circle in calib/: no module imports, even inside a function, one that imports it back.

grimp (import-linter's graph) reads every import statement, the lazy ones in
function bodies included. The second test plants a lazy import in a copy of
the package and checks that the circle is found, so the first is not vacuous.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_CYCLES = """
import json, sys, grimp
g = grimp.build_graph("calib", cache_dir=None)
print(json.dumps(sorted({tuple(sorted((a, b))) for a in g.modules
                         for b in g.find_modules_directly_imported_by(a)
                         if g.chain_exists(importer=b, imported=a)})))
"""


def circles(root: Path) -> list[list[str]]:
    """The pairs of calib's modules that import each other, directly or through others."""
    proc = subprocess.run([sys.executable, "-c", _CYCLES], cwd=root, capture_output=True, text=True,
                          env={"PYTHONPATH": str(root), "PATH": ""}, timeout=300, check=True)
    return json.loads(proc.stdout)


def test_calib_has_no_import_circle():
    assert circles(ROOT) == []


def test_a_lazy_import_back_is_found(tmp_path):
    shutil.copytree(ROOT / "calib", tmp_path / "calib",
                    ignore=shutil.ignore_patterns("__pycache__"))
    rotation = tmp_path / "calib" / "rotation.py"
    rotation.write_text(rotation.read_text() + "\n\ndef _planted():\n"
                        "    from .methods import refine  # refine imports rotation\n")
    assert ["calib.methods.refine", "calib.rotation"] in circles(tmp_path)
