"""Every detector on the twins, scored by OMQ, with the targets of issue 5 beside the measured numbers.

    python experiments/eval_detectors.py                           # 10 twins x 3 detectors x {gt, fgr_icp}
    python experiments/eval_detectors.py --scenes miniroom_1 --registrations gt --max-frames 100

One resumable Hydra sweep (``semmap run -m``, two jobs at a time) into --out; re-running skips finished jobs,
failed jobs are marked. The table averages OMQ over miniroom:1-5 and over house:1-5 per detector and
registration, with each detector's detection time per map (``seconds.detection`` of the run: the per-frame
work of oracle and lift2d plus the final detect). Then every detector that needs no renderer masks runs on
the real TUM cabinet (ground-truth poses), and the IoU of its best box with the measured cabinet cuboid is
reported (axis-aligned, as OMQ scores it; the cuboid's yaw is ignored).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from semmap.app import launch
from semmap.evaluation.omq import box_overlaps
from semmap.io.benchbot import load_results
from semmap.io.files import atomic_write_text
from semmap.sources.tum import load_cabinet_cuboid
from semmap.tables import collect_runs, markdown

log = logging.getLogger("eval_detectors")
SCENES = [f"miniroom_{i}" for i in range(1, 6)] + [f"house_{i}" for i in range(1, 6)]
#: OMQ each detector should reach (issue 5), averaged over a scene family with ground-truth poses.
TARGETS = {"oracle": 0.8, "lift2d": 0.6, "geometric": None}
MAX_SECONDS = 2.0
MASK_FREE = ("geometric",)


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    ok = runs[runs["status"] == "ok"].copy()
    ok["family"] = ok["scene"].str.split("_").str[0]
    for (registration, detector), group in runs.groupby(["registration", "detector"], sort=True):
        done = ok[(ok["registration"] == registration) & (ok["detector"] == detector)]
        row = {"registration": registration, "detector": detector, "jobs": len(group), "ok": len(done)}
        for family in ("miniroom", "house"):
            part = done[done["family"] == family]
            row[f"omq_{family}"] = float(part["omq"].mean()) if len(part) else None
            row[f"n_{family}"] = len(part)
        row["detect_s_mean"] = float(done["seconds.detection"].mean()) if len(done) else None
        row["detect_s_max"] = float(done["seconds.detection"].max()) if len(done) else None
        row["target_omq"] = TARGETS.get(detector)
        rows.append(row)
    return pd.DataFrame(rows)


def tum_iou(out: Path, detectors: list[str]) -> pd.DataFrame:
    centroid, extent, _ = load_cabinet_cuboid()
    rows = []
    for detector in detectors:
        run_dir = out / f"tum_{detector}"
        proc = launch(["scene=tum_fr3_cabinet", "registration=gt", f"detector={detector}", "record.enabled=false",
                       "progress=false"], run_dir, check=False)
        if proc.returncode:
            rows.append({"detector": detector, "status": "failed", "error": proc.stderr.strip()[-300:]})
            continue
        objects = load_results(run_dir / "results.json").object_map
        best = 0.0
        if len(objects):
            _, iou = box_overlaps(centroid[None], extent[None], objects.centroids, objects.extents)
            best = float(iou.max())
        rows.append({"detector": detector, "status": "ok", "boxes": len(objects), "best_iou": best})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every job (before the options)")
    parser.add_argument("--out", type=Path, default=Path("outputs/eval_detectors"))
    parser.add_argument("--scenes", nargs="+", default=SCENES)
    parser.add_argument("--detectors", nargs="+", default=["oracle", "lift2d", "geometric"])
    parser.add_argument("--registrations", nargs="+", default=["gt", "fgr_icp"])
    parser.add_argument("--max-frames", type=int, default=0, help="frames per scene (0: the whole path)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--table-only", action="store_true", help="do not run, only collect and print")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    sweep = args.out / "twins"
    if not args.table_only:
        launch(["hydra/launcher=processes", f"hydra.launcher.n_jobs={args.jobs}", f"scene={','.join(args.scenes)}",
                f"registration={','.join(args.registrations)}", f"detector={','.join(args.detectors)}",
                "record.enabled=false", "progress=false", *args.overrides,
                *([f"max_frames={args.max_frames}"] if args.max_frames else [])],
               sweep, multirun=True, check=False, capture=False)
    table = summarise(collect_runs(sweep))
    text = ["## Twins: mean OMQ per scene family", "", markdown(table), "",
            f"Detection time target: at most {MAX_SECONDS} s per map; "
            f"max measured {np.nanmax(table['detect_s_max'].astype(float)):.2f} s." if len(table) else ""]
    tum = tum_iou(args.out, [d for d in args.detectors if d in MASK_FREE]) if not args.table_only else None
    if tum is not None and len(tum):
        text += ["", "## Real TUM cabinet (ground-truth poses): best box IoU with the measured cuboid", "",
                 markdown(tum)]
    report = "\n".join(text)
    atomic_write_text(args.out / "eval_detectors.md", report + "\n")
    atomic_write_text(args.out / "eval_detectors.csv", table.to_csv(index=False))
    sys.stdout.write(report + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
