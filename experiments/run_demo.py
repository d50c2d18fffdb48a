"""Run what ``make demo`` runs and keep what it printed for the README's demo block.

    python experiments/run_demo.py            # frames rendered into an empty cache, as on a fresh machine
    python experiments/run_demo.py --cached   # with the frame cache as it is
    python experiments/run_demo.py --second   # no second runs

Runs ``semmap run hydra.run.dir=outputs/demo`` and ``semmap eval outputs/demo/results.json --per-class`` (the
Makefile's ``demo`` target), each as a user would from the shell, and writes ``reports/demo/make_demo.txt``: the
run's summary lines, the score table and the first per-class rows, then the commit, the date, the wall time of
the two commands and how the frames were read. ``make reports`` copies it into the README's output block.
Then the same scene runs again with each registration of ``--second`` (into ``outputs/demo_<registration>``,
reading the frames the demo cached), and the wall time and stage times of each such second run are appended
as it finishes (a failed one as its exit status; the script then exits with it): what a user waits for when
comparing registrations on a scene already rendered.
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


def second_run(registration: str, wall_s: float, run: subprocess.CompletedProcess) -> str:
    """The line of one second run: its registration, its wall time and the run's stage times, or its exit status
    where it failed."""
    head = f"second run, semmap run registration={registration} on the cached frames: "
    if run.returncode:
        return head + f"failed with exit status {run.returncode} after {wall_s:.0f} s"
    stages = next((m[1] for line in (run.stderr + run.stdout).splitlines() if (m := SUMMARY.search(line))
                   and m[1].startswith("time per stage")), "time per stage: not logged")
    return head + f"{wall_s:.0f} s wall; {stages}"


def timed(args: list[str]) -> tuple[subprocess.CompletedProcess, float]:
    """``semmap ARGS`` run from the repository's root as a user would from the shell, and its wall time."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", *args], cwd=ROOT, capture_output=True, text=True)
    return proc, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cached", action="store_true", help="read the frame cache as it is (default: empty)")
    parser.add_argument("--second", nargs="*", default=["icp", "fgr_icp"], metavar="REGISTRATION",
                        help="registrations of the second runs, on the frames the demo cached")
    args = parser.parse_args(argv)
    failed = 0
    with tempfile.TemporaryDirectory() as cache:
        extra = [] if args.cached else [f"frame_cache.dir={cache}"]
        run, run_s = timed(["run", "hydra.run.dir=outputs/demo", *extra])
        if run.returncode:
            sys.stderr.write(run.stderr)
            return run.returncode
        evaluation, eval_s = timed(["eval", "outputs/demo/results.json", "--per-class"])
        if evaluation.returncode:
            sys.stderr.write(evaluation.stderr)
            return evaluation.returncode
        frames = "frame cache as it was" if args.cached else "frames rendered into an empty frame cache"
        when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
        lines = kept(run.stderr + run.stdout, evaluation.stdout)
        options = (" --cached" if args.cached else "") + (f" --second {' '.join(args.second)}" if args.second else "")
        lines.append(f"(commit {checkout_commit(ROOT)}, {when}: {run_s + eval_s:.0f} s wall for both commands, "
                     f"{frames}; python experiments/run_demo.py{options})")
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text("\n".join(lines) + "\n")      # the demo's block stands even if a second run fails
        for registration in args.second:
            again, again_s = timed(["run", f"registration={registration}",
                                    f"hydra.run.dir=outputs/demo_{registration}", *extra])
            if again.returncode:
                sys.stderr.write(again.stderr)
                failed = again.returncode
            with OUT.open("a") as block:
                block.write(second_run(registration, again_s, again) + "\n")
    sys.stdout.write(OUT.read_text())
    return failed


if __name__ == "__main__":
    raise SystemExit(main())
