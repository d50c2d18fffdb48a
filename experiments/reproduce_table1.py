"""Reproduce the student report's Table 1: its reference rows beside semmap's measured ladder.

    python experiments/reproduce_table1.py                      # 5 rungs x miniroom:1-5, 300 frames each
    python experiments/reproduce_table1.py --scenes miniroom_1 --max-frames 100
    python experiments/reproduce_table1.py --table-only         # re-print from finished jobs
    python experiments/reproduce_table1.py record.enabled=false --rungs ladder_icp   # overrides come first

Every rung x scene is one job of one Hydra sweep into --out (default outputs/table1): re-running resumes,
skipping finished jobs; a failed job is marked in the table instead of stopping the rest. The table is
printed as Markdown and written to OUT/table1.csv and OUT/table1.md. The two report-pipeline rungs use the
report's unguarded FGR against the whole map, which slows as the map grows (its speed: reports/table1.md,
"Mean over miniroom:1-5"), so the whole ladder is a long run.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from semmap.errors import InputError
from semmap.io.files import atomic_write_text
from semmap.report import SCENES, run_ladder, table1
from semmap.tables import markdown

log = logging.getLogger("reproduce_table1")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("outputs/table1"), help="sweep directory")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), help="twin scenes (default miniroom_1..5)")
    parser.add_argument("--max-frames", type=int, default=0, help="frames per scene (0: the whole path)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel jobs")
    parser.add_argument("--rungs", nargs="+", default=None, help="run only these rungs (experiment names)")
    parser.add_argument("--table-only", action="store_true", help="do not run, only collect and print")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every job")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if not args.table_only:
        extra = [*args.overrides, *([f"max_frames={args.max_frames}"] if args.max_frames else [])]
        proc = run_ladder(args.out, tuple(args.scenes), tuple(extra), args.jobs,
                          tuple(args.rungs) if args.rungs else None)
        if proc.returncode:
            log.error("the sweep exited with status %d; the table shows what finished", proc.returncode)
    try:
        table = table1(args.out, focus=args.scenes[0])
    except InputError as err:
        sys.stderr.write(f"reproduce_table1: error: {err}\n")
        return 2
    text = markdown(table)
    atomic_write_text(args.out / "table1.md", text + "\n")
    atomic_write_text(args.out / "table1.csv", table.to_csv(index=False))
    sys.stdout.write(text + "\n")
    log.info("wrote %s and %s", args.out / "table1.md", args.out / "table1.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
