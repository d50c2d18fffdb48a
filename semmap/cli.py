"""The ``semmap`` command line: one entry point, one subcommand per user task.

User errors (bad files, unknown environments) end the command with exit status 2 and one line on stderr
that names the file and the field; a traceback means a bug in semmap.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import pandas as pd

from semmap.errors import InputError
from semmap.evaluation.omq import evaluate_files
from semmap.io.benchbot import load_results
from semmap.io.files import atomic_write_text
from semmap.tables import markdown, scores_table

log = logging.getLogger("semmap")


def _eval(args: argparse.Namespace) -> int:
    results = [load_results(p) for p in args.results]
    per_file, final = evaluate_files(results, args.gt)
    table = scores_table(per_file, [str(p) for p in args.results], final if len(per_file) > 1 else None)
    sys.stdout.write(markdown(table) + "\n")
    if args.per_object:
        sys.stdout.write("\nPer object\n" + markdown(final.per_object) + "\n")
    if args.per_class:
        sys.stdout.write("\nPer class\n" + markdown(final.per_class) + "\n")
    if args.json:
        doc = {
            "task_details": results[0].task_details,
            "environment_details": [r.environment_details for r in results],
            "scores": final.official(),
        }
        atomic_write_text(args.json, json.dumps(doc, indent=2))
        log.info("wrote %s", args.json)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``semmap`` (exposed for the docs and the tests)."""
    parser = argparse.ArgumentParser(prog="semmap", description="Object-level 3D semantic mapping workbench.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True)

    ev = sub.add_parser(
        "eval", help="score BenchBot results files with OMQ",
        description="Score object_map results files with Object Map Quality, exactly as benchbot_eval does: "
                    "each file against the ground truth of its environment (name:variant), then the mean.")
    ev.add_argument("results", nargs="+", type=Path, help="results JSON files (BenchBot object_map format)")
    ev.add_argument("--gt", type=Path, default=None,
                    help="ground-truth file or folder (default: the bundled miniroom:1-5 and house:1-5)")
    ev.add_argument("--json", type=Path, default=None, help="write the official scores JSON here")
    ev.add_argument("--per-object", action="store_true", help="print the per-object table")
    ev.add_argument("--per-class", action="store_true", help="print the per-class table")
    ev.set_defaults(func=_eval)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    pd.set_option("display.width", 200)
    try:
        return args.func(args)
    except InputError as err:
        sys.stderr.write(f"semmap {args.command}: error: {err}\n")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
