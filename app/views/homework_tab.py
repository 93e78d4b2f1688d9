"""The Homework tab (stub: being built)."""

from __future__ import annotations


def build(gui) -> None:
    """Build the Homework tab's controls in the current container of ``gui`` (one browser's)."""
    gui.add_markdown("The homework tab is being built.")
