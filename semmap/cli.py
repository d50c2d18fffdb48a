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
from semmap.tables import collect_runs, markdown, scores_table, write_table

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


def _table(args: argparse.Namespace) -> int:
    table = collect_runs(args.dir)
    out = args.out or args.dir
    csv_path, md_path = write_table(table, out)
    sys.stdout.write(md_path.read_text(encoding="utf-8"))
    log.info("wrote %s and %s", csv_path, md_path)
    if not args.no_plots:
        from semmap.plots import plot_sweep

        for path in plot_sweep(args.dir, out, table):
            log.info("wrote %s", path)
    not_ok = table["status"].value_counts().drop("ok", errors="ignore")
    if len(not_ok):
        log.warning("%s of %d jobs (see the status and error columns)",
                    ", ".join(f"{n} {status}" for status, n in not_ok.items()), len(table))
    return 0


def _scene_render(args: argparse.Namespace) -> int:
    from semmap.config import compose_config
    from semmap.sources.synthetic.generate import RenderJob, render_job

    job = compose_config("render", args.overrides, RenderJob)
    out = render_job(job, progress=not args.no_progress)
    sys.stdout.write(f"{out}\n")
    return 0


def _scene_random(args: argparse.Namespace) -> int:
    from semmap.config import compose_config
    from semmap.sources.synthetic.generate import RenderJob, render_random_scenes

    job = compose_config("render", ["scene=random", *args.overrides], RenderJob)
    seeds = list(range(args.first_seed, args.first_seed + args.count))
    for folder in render_random_scenes(job, args.out, seeds, progress=not args.no_progress):
        sys.stdout.write(f"{folder}\n")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``semmap`` (exposed for the docs and the tests)."""
    parser = argparse.ArgumentParser(prog="semmap", description="Object-level 3D semantic mapping workbench.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("run", help="run the mapping pipeline (Hydra overrides; see conf/config.yaml)", add_help=False)

    ev = sub.add_parser(
        "eval", help="score BenchBot results files with OMQ",
        description="Score results files with Object Map Quality, exactly as benchbot_eval does: each file "
                    "against the ground truth of its environment (name:variant), then the mean. Semantic SLAM "
                    "files (object_map) are scored against their scene; scene change detection files "
                    "(object_map_with_states) against the changes between their two scenes, both of whose "
                    "ground truths must be known.")
    ev.add_argument("results", nargs="+", type=Path,
                    help="results JSON files (BenchBot object_map or object_map_with_states format)")
    ev.add_argument("--gt", type=Path, default=None,
                    help="ground-truth file or folder (default: the bundled miniroom:1-5 and house:1-5)")
    ev.add_argument("--json", type=Path, default=None, help="write the official scores JSON here")
    ev.add_argument("--per-object", action="store_true", help="print the per-object table")
    ev.add_argument("--per-class", action="store_true", help="print the per-class table")
    ev.set_defaults(func=_eval)

    tab = sub.add_parser(
        "table", help="tabulate and plot the run directories of 'semmap run' (one run or a sweep)",
        description="Collect a run directory, or every job of a Hydra sweep directory, into one row per job "
                    "(status, overrides, metrics): table.csv with every column, table.md with the main ones "
                    "(also printed), and the plots that apply (metrics against swept numbers, trajectories, "
                    "per-class bars). Failed and unfinished jobs are rows too, with their status and error.")
    tab.add_argument("dir", type=Path, help="a run directory or a sweep directory (e.g. outputs/multirun/DATE)")
    tab.add_argument("--out", type=Path, default=None, help="folder for the table and plots (default: DIR)")
    tab.add_argument("--no-plots", action="store_true", help="write the table only")
    tab.set_defaults(func=_table)

    scene = sub.add_parser("scene", help="synthetic scenes").add_subparsers(dest="scene_command", required=True)
    render = scene.add_parser(
        "render", help="render a synthetic scene into a sequence folder",
        description="Render a synthetic twin (or random room) along a robot path into a sequence folder. "
                    "Arguments are Hydra overrides of conf/render.yaml, e.g. scene=miniroom_1 path=active out=DIR "
                    "sensor=exact path.max_frames=50 seed=3.")
    render.add_argument("overrides", nargs="*", help="Hydra overrides (key=value)")
    render.add_argument("--no-progress", action="store_true", help="no progress bar")
    render.set_defaults(func=_scene_render)
    rand = scene.add_parser(
        "random", help="render random training rooms (sequence folder + cloud.ply each)",
        description="Render random rooms over all 30 classes, one sequence folder per layout seed, each with a "
                    "fused cloud.ply beside its ground_truth.json boxes. Overrides as for 'scene render'.")
    rand.add_argument("out", type=Path, help="folder that receives random_NNNNN/ sequence folders")
    rand.add_argument("--count", type=int, default=10, help="number of rooms")
    rand.add_argument("--first-seed", type=int, default=0, help="layout seed of the first room")
    rand.add_argument("overrides", nargs="*", help="Hydra overrides (key=value), e.g. path=smooth")
    rand.add_argument("--no-progress", action="store_true", help="no progress bar")
    rand.set_defaults(func=_scene_random)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["run"]:  # Hydra owns the rest of this command line
        from semmap.app import main as run_main

        return run_main(argv[1:])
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
