"""Run what ``make demo`` runs and keep what it printed for the README's demo block.

    python experiments/run_demo.py            # frames rendered into an empty cache, as on a fresh machine
    python experiments/run_demo.py --cached   # with the frame cache as it is

Runs ``semmap run hydra.run.dir=outputs/demo`` and ``semmap eval outputs/demo/results.json --per-class`` (the
Makefile's ``demo`` target), each as a user would from the shell, and writes ``reports/demo/make_demo.txt``: the
run's summary lines, the score table and the first per-class rows, then the commit, the date, the wall time of
the two commands and how the frames were read. ``make reports`` copies it into the README's output block.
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cached", action="store_true", help="read the frame cache as it is (default: empty)")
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
    frames = "frame cache as it was" if args.cached else "frames rendered into an empty frame cache"
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    lines = kept(run.stderr + run.stdout, evaluation.stdout)
    lines.append(f"(commit {checkout_commit(ROOT)}, {when}: {wall:.0f} s wall for both commands, {frames}; "
                 f"python experiments/run_demo.py{' --cached' if args.cached else ''})")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
    sys.stdout.write(OUT.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
