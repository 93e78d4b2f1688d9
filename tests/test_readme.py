"""README sync: ``.ci/run`` runs exactly the README's test command (its second ```bash block)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# What .ci/run may do besides the README's command: shell options, go to the repository, set
# variables.
SETUP = re.compile(r"^(set( [-+]?\w+)+|cd .+|export \w+=\S*)$")
# ... and after it, the linter the test command installed (its settings in pyproject.toml).
LINT = re.compile(r"^\.venv/bin/ruff check( [\w./-]+)*$")


def bash_blocks(markdown: str) -> list[str]:
    return [b.strip() for b in re.findall(r"^```bash\n(.*?)^```", markdown, flags=re.M | re.S)]


def ci_commands(script: str) -> list[str]:
    """The script's commands: no shebang, comments or blank lines; backslash continuations
    joined."""
    joined = re.sub(r"\\\n\s*", " ", script)
    return [ln.strip() for ln in joined.splitlines()
            if ln.strip() and not ln.strip().startswith("#")]


def test_ci_runs_the_readme_test_command():
    blocks = bash_blocks((REPO / "README.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 2, ("README.md: expected a bash block to run the lab, then one to run "
                              "the tests")
    readme_command = " ".join(blocks[1].split())
    commands = ci_commands((REPO / ".ci" / "run").read_text(encoding="utf-8"))
    runs = [i for i, line in enumerate(commands) if " ".join(line.split()) == readme_command]
    assert len(runs) == 1, commands
    setup, lint = commands[:runs[0]], commands[runs[0] + 1:]
    assert all(SETUP.match(line) for line in setup), setup  # nothing else runs in CI
    assert lint and all(LINT.match(line) for line in lint), lint


def test_the_test_command_runs_pytest_on_everything():
    blocks = bash_blocks((REPO / "README.md").read_text(encoding="utf-8"))
    words = shlex.split(blocks[1])
    assert "pytest" in words[-1] or words[-1] == "pytest"
    assert words[-3:] == [".venv/bin/python", "-m", "pytest"]  # no -k, no path: the whole suite


def test_ci_script_is_executable_bash():
    path = REPO / ".ci" / "run"
    assert path.read_text().startswith("#!/usr/bin/env bash\n")
    assert path.stat().st_mode & 0o111


# Named in the Layout section, made by branches merged with this one: delete each name here
# once it exists (test_the_layout_names_files_that_exist says which).
NOT_YET_MERGED: set[str] = set()
_DESCRIPTION_COLUMN = 20  # a tree line starting further right continues the description above it


def layout_paths(markdown: str) -> list[str]:
    """The files and folders of the Layout section's tree, as paths from the repository root."""
    section = markdown.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    tree = re.search(r"^```\n(.*?)^```", section, flags=re.M | re.S).group(1)
    paths, parents = [], []
    for line in tree.splitlines():
        indent = len(line) - len(line.lstrip())
        if not line.strip() or indent >= _DESCRIPTION_COLUMN:
            continue
        depth = indent // 2
        names = [n.strip() for n in re.split(r"\s{2,}", line.strip())[0].split(",")]
        parents = parents[:depth]
        for name in names:
            paths.append("".join(parents) + name)
        if names[-1].endswith("/"):
            parents.append(names[-1])
    return paths


def test_the_layout_names_files_that_exist():
    paths = layout_paths((REPO / "README.md").read_text(encoding="utf-8"))
    assert {"calib/methods/homogeneous.py", "calib/decompose.py", "app/controls.py",
            "calib/homework/check.py", "calib/study/", "app/viser_private.py"} <= set(paths)
    missing = [p for p in paths if not (REPO / p).exists() and p not in NOT_YET_MERGED]
    assert not missing, f"README.md's Layout names files that do not exist: {missing}"
    merged = sorted(p for p in NOT_YET_MERGED if (REPO / p).exists())
    assert not merged, (f"{merged} exist now: delete them from NOT_YET_MERGED in "
                        "tests/test_readme.py")


def test_the_layout_says_where_a_reader_finds_things():
    section = ((REPO / "README.md").read_text(encoding="utf-8").split("\n## Layout\n", 1)[1]
               .split("\n## ", 1)[0])
    for what, where in (("DLT", "calib/methods/homogeneous.py"),
                        ("decomposition", "calib/decompose.py"),
                        ("slider wiring", "app/controls.py"),
                        ("homework checker", "calib/homework/check.py"),
                        ("Monte Carlo study", "calib/study/")):
        assert re.search(rf"{what}[^\n]*`{re.escape(where)}`", section), (what, where)
