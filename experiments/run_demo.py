"""Run what ``make demo`` runs and keep what it printed for the README's demo block.

    python experiments/run_demo.py            # frames rendered into an empty cache, as on a fresh machine
    python experiments/run_demo.py --cached   # with the frame cache as it is
    python experiments/run_demo.py --second   # no second runs

Runs ``semmap run hydra.run.dir=outputs/demo`` and ``semmap eval outputs/demo/results.json --per-class`` (the
Makefile's ``demo`` target), each as a user would from the shell, and writes ``reports/demo/make_demo.txt``: the
run's summary lines, the score table and the first per-class rows, then the commit, the date, the wall time of
the two commands and how the frames were read. ``make reports`` copies it into the README's output block.
Then the same scene runs again with each registration of ``--second`` (into ``outputs/demo_<registration>``,
reading the frames the demo cached), and the wall time and stage times of each such second run are appended:
what a user waits for when comparing registrations on a scene already rendered.
"""

from __future__ import annotations

import argparse
import datetime
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from semmap.reports import checkout_commit

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "demo" / "make_demo.txt"
#: The per-class rows kept after the table's header.
CLASS_ROWS = 1
#: The run's log lines kept (after the log prefix).
SUMMARY = re.compile(r"\] - (.* frames at .*|time per stage: .*)$")


def kept(run_log: str, eval_out: str) -> list[str]:
    """The lines of the demo block: the run's summary, the score table, the per-class header and first rows."""
    lines = [m[1] for line in run_log.splitlines() if (m := SUMMARY.search(line))]
    evaluation = eval_out.rstrip().splitlines()
    cut = next((i for i, line in enumerate(evaluation) if line.startswith("Per class")), len(evaluation))
    lines += evaluation[:cut + 3 + CLASS_ROWS]
    if cut + 3 + CLASS_ROWS < len(evaluation):
        lines.append("...")
    return lines


def second_run(registration: str, wall_s: float, run_log: str) -> str:
    """The line of one second run: its registration, its wall time and the run's stage times."""
    stages = next((m[1] for line in run_log.splitlines() if (m := SUMMARY.search(line))
                   and m[1].startswith("time per stage")), "time per stage: not logged")
    return f"second run, semmap run registration={registration} on the cached frames: {wall_s:.0f} s wall; {stages}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cached", action="store_true", help="read the frame cache as it is (default: empty)")
    parser.add_argument("--second", nargs="*", default=["icp", "fgr_icp"], metavar="REGISTRATION",
                        help="registrations of the second runs, on the frames the demo cached")
    args = parser.parse_args(argv)
    semmap = [sys.executable, "-m", "semmap.cli"]
    with tempfile.TemporaryDirectory() as cache:
        extra = [] if args.cached else [f"frame_cache.dir={cache}"]
        start = time.perf_counter()
        run = subprocess.run([*semmap, "run", "hydra.run.dir=outputs/demo", *extra], cwd=ROOT, capture_output=True,
                             text=True)
        if run.returncode:
            sys.stderr.write(run.stderr)
            return run.returncode
        evaluation = subprocess.run([*semmap, "eval", "outputs/demo/results.json", "--per-class"], cwd=ROOT,
                                    capture_output=True, text=True, check=True)
        wall = time.perf_counter() - start
        seconds = []
        for registration in args.second:
            start = time.perf_counter()
            again = subprocess.run([*semmap, "run", f"registration={registration}",
                                    f"hydra.run.dir=outputs/demo_{registration}", *extra], cwd=ROOT,
                                   capture_output=True, text=True)
            if again.returncode:
                sys.stderr.write(again.stderr)
                return again.returncode
            seconds.append((registration, time.perf_counter() - start, again.stderr + again.stdout))
    frames = "frame cache as it was" if args.cached else "frames rendered into an empty frame cache"
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    lines = kept(run.stderr + run.stdout, evaluation.stdout)
    options = (" --cached" if args.cached else "") + (f" --second {' '.join(args.second)}" if args.second else "")
    lines.append(f"(commit {checkout_commit(ROOT)}, {when}: {wall:.0f} s wall for both commands, {frames}; "
                 f"python experiments/run_demo.py{options})")
    lines += [second_run(registration, wall_s, log) for registration, wall_s, log in seconds]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
    sys.stdout.write(OUT.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
