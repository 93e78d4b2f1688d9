"""README sync: ``.ci/run`` runs exactly the README's test command (its second ```bash block)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# What .ci/run may do besides the README's command: shell options, go to the repository, set variables.
SETUP = re.compile(r"^(set( [-+]?\w+)+|cd .+|export \w+=\S*)$")


def bash_blocks(markdown: str) -> list[str]:
    return [b.strip() for b in re.findall(r"^```bash\n(.*?)^```", markdown, flags=re.M | re.S)]


def ci_commands(script: str) -> list[str]:
    """The script's commands: no shebang, comments or blank lines; backslash continuations joined."""
    joined = re.sub(r"\\\n\s*", " ", script)
    return [ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def test_ci_runs_the_readme_test_command():
    blocks = bash_blocks((REPO / "README.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 2, "README.md: expected a bash block to run the lab, then one to run the tests"
    readme_command = " ".join(blocks[1].split())
    commands = ci_commands((REPO / ".ci" / "run").read_text(encoding="utf-8"))
    *setup, last = commands
    assert " ".join(last.split()) == readme_command
    assert all(SETUP.match(line) for line in setup), setup  # nothing else runs in CI


def test_the_test_command_runs_pytest_on_everything():
    blocks = bash_blocks((REPO / "README.md").read_text(encoding="utf-8"))
    words = shlex.split(blocks[1])
    assert "pytest" in words[-1] or words[-1] == "pytest"
    assert words[-3:] == [".venv/bin/python", "-m", "pytest"]  # no -k, no path: the whole suite


def test_ci_script_is_executable_bash():
    path = REPO / ".ci" / "run"
    assert path.read_text().startswith("#!/usr/bin/env bash\n")
    assert path.stat().st_mode & 0o111
