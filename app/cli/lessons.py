"""``calib-lab lessons``: the lessons the lab ships (name, title, summary), one block each.

``calib-lab serve --lesson NAME`` opens the lab on one of them. A lesson that
needs data (Figure 1.17 needs the Oulu points file) is listed with what it needs.
"""

from __future__ import annotations

import argparse
import textwrap


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--names", action="store_true", help="only the names, one a line")


def run(args: argparse.Namespace) -> int:
    from app.lessons import REQUIREMENTS, list_lessons

    lessons = list_lessons()
    if args.names:
        print("\n".join(lesson.name for lesson in lessons))
        return 0
    width = max(len(lesson.name) for lesson in lessons)
    for lesson in lessons:
        print(f"{lesson.name:<{width}}  {lesson.title} ({len(lesson.steps)} steps)")
        summary = lesson.summary + "".join(f" Needs {REQUIREMENTS[r]} (serve --data)."
                                           for r in lesson.requires)
        print(textwrap.fill(summary, width=100, initial_indent=" " * (width + 2),
                            subsequent_indent=" " * (width + 2)))
    print("\nOpen one: calib-lab serve --lesson NAME")
    return 0
