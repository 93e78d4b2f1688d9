"""``calib-lab homework``: generate problems, print keys, check answers, grade a class.

    calib-lab homework new --kind decompose-m34 --seed 7 --out p7.json
    calib-lab homework new --kind dlt --seed 1-30 --out problems/      (a class set)
    calib-lab homework key p7.json [--json]
    calib-lab homework check p7.json answers.json [--json]   # exit 0 all right, 1 some wrong,
                                                             # 2 unreadable
    calib-lab homework grade problems/ submissions/ [--out report.csv]   # no --out: CSV on stdout

Thin: parsing, then one call into :mod:`calib.homework`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from calib.errors import CalibError
from calib.homework import KINDS, check, key_for, load_answers_file, new_problem, read_problem
from calib.homework.render import check_text, key_text, problem_text
from calib.textfile import check_output_file, write_output_file
from scenes import load_scene

_MAX_CLASS = 1000  # a range of seeds larger than any class is a typo


def add_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="homework_command", metavar="{new,key,check,grade}")
    new = sub.add_parser("new", help="write a problem as JSON (a different one for each seed)")
    new.add_argument("--kind", required=True, choices=KINDS)
    new.add_argument("--seed", required=True,
                     help="a whole number, or a range A-B with --out a folder")
    new.add_argument("--out",
                     help="the problem file (default: print it); a folder for a range of seeds")
    new.add_argument("--force", action="store_true", help="overwrite problem files that exist")
    key = sub.add_parser("key", help="print the worked answer with every step of the derivation")
    key.add_argument("problem")
    key.add_argument("--json", action="store_true",
                     help="one JSON object (itself a valid answer file)")
    chk = sub.add_parser("check",
                         help="check answers (JSON or key,value CSV): exit 0 all right, "
                              "1 some wrong")
    chk.add_argument("problem")
    chk.add_argument("answers")
    chk.add_argument("--json", action="store_true")
    grade = sub.add_parser("grade",
                           help="grade every submission in a folder; one CSV row per submission")
    grade.add_argument("problems_dir")
    grade.add_argument("submissions_dir")
    grade.add_argument("--out", help="the report, CSV (default: the CSV on standard output, "
                                     "the summary on standard error)")
    grade.add_argument("--force", action="store_true", help="overwrite the report if it exists")


def _seeds(text: str) -> range:
    """The seeds of ``--seed N`` or ``--seed A-B``, the range's size checked before
    anything is built."""
    first, sep, last = text.partition("-")
    try:
        if len(text) > 40:  # a seed is a short whole number; int() of 5000 digits is
                            # slow and then refused
            raise ValueError(text)
        low, high = (int(first), int(last)) if sep else (int(first), int(first))
    except ValueError:
        raise CalibError("--seed must be a whole number or a range A-B, "
                         f"got {text[:40]!r}") from None
    if high < low or high - low + 1 > _MAX_CLASS:
        raise CalibError(f"--seed {text}: a range of 1 to {_MAX_CLASS} seeds, low-high")
    return range(low, high + 1)


def _new(args) -> int:
    seeds = _seeds(args.seed)
    if len(seeds) == 1 and not (args.out and Path(args.out).is_dir()):
        if args.out:
            check_output_file(args.out, "problem", overwrite=args.force)
        problem = new_problem(args.kind, seeds[0], load_scene)
        if args.out:
            write_output_file(args.out, problem.to_json(), "problem", overwrite=args.force)
            print(f"wrote {args.out}: {problem.id}", file=sys.stderr)
        else:
            sys.stdout.write(problem.to_json())
        return 0
    if not args.out:
        raise CalibError("a range of seeds needs --out FOLDER")
    folder = Path(args.out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CalibError(f"{folder}: cannot make the folder ({exc.strerror})") from None
    for seed in seeds:  # every file checked before the first is written
        check_output_file(folder / f"{args.kind}-{seed}.json", "problem", overwrite=args.force)
    for seed in seeds:
        problem = new_problem(args.kind, seed, load_scene)
        write_output_file(folder / f"{problem.id}.json", problem.to_json(), "problem",
                          overwrite=args.force)
    print(f"wrote {len(seeds)} problems to {folder}/ ({args.kind}-{seeds[0]}.json ... "
          f"{args.kind}-{seeds[-1]}.json)")
    return 0


def _key(args) -> int:
    key = key_for(read_problem(args.problem))
    if args.json:
        print(json.dumps(key.to_dict(), indent=2))
    else:
        print(problem_text(key.problem) + "\n\n" + key_text(key))
    return 0


def _check(args) -> int:
    problem = read_problem(args.problem)
    result = check(problem, load_answers_file(args.answers))
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(check_text(result))
    return 0 if result.all_correct else 1


def _grade(args) -> int:
    from calib.homework.grade import grade_directory, report_text, row_detail, write_report

    if args.out:
        check_output_file(args.out, "report", overwrite=args.force)
    rows, warnings = grade_directory(args.problems_dir, args.submissions_dir)
    if args.out:
        write_report(rows, args.out, overwrite=args.force)
        summary = sys.stdout
    else:  # the README's `homework grade DIR/problems DIR/submissions`: the report itself on stdout
        sys.stdout.write(report_text(rows))
        summary = sys.stderr
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    width = max([len(r.student) for r in rows] + [7])
    for r in rows:
        score = f"{r.score:>2}/{r.out_of:<2}"
        print(f"{r.student:<{width}}  {r.problem_id or '?':<26} {r.status:<11} {score}  "
              f"{row_detail(r)}", file=summary)
    n_bad = sum(r.result is None for r in rows)
    print(f"graded {len(rows) - n_bad} of {len(rows)} submissions ({n_bad} unreadable); "
          f"report: {args.out or 'standard output'}", file=summary)
    return 0


def run(args: argparse.Namespace) -> int:
    handlers = {"new": _new, "key": _key, "check": _check, "grade": _grade}
    if args.homework_command is None:
        raise CalibError("say what to do: calib-lab homework {new,key,check,grade} "
                         "(see 'calib-lab homework --help')")
    return handlers[args.homework_command](args)
