"""Every detector on the twins, scored by OMQ, with the targets beside the measured numbers.

    python experiments/eval_detectors.py                           # 10 twins x 6 detectors x {gt, online}
    python experiments/eval_detectors.py --scenes miniroom_1 --registrations gt --max-frames 100
    python experiments/eval_detectors.py --registrations gt fgr_icp  # the report's registration instead
    python experiments/eval_detectors.py --detectors bev --registrations online --trajectories OLD --out NEW

Three resumable Hydra sweeps (``semmap run -m``, two jobs at a time, each job in its own process) into --out;
re-running skips finished jobs and failed jobs are marked:

- ``frames/SCENE/``: each scene rendered once into a sequence folder (``semmap scene render``, the same
  path, sensor and seed as ``semmap run``; depth stored in millimetres), which the ``gt/`` and
  ``fgr_icp_replayed/`` jobs read instead of rendering 300 frames again (reading is much faster);
- ``gt/``: every scene x every detector with ground-truth poses;
- ``REGISTRATION/SCENE/``: for each estimating registration (``--registrations``; ``online``, the default, and
  any other), each scene registered once (oracle detector);
- ``REGISTRATION_replayed/``: the other detectors on those very poses (``registration=replay`` of each scene's
  ``trajectory_est.txt``), so registration runs once per scene, not once per detector, and every detector
  sees the same map errors. ``--trajectories OLD`` replays the trajectories of an earlier eval folder instead
  of registering again (a retrained detector on the very poses of an earlier table).

The table averages OMQ and avg FP quality over miniroom:1-5 and over house:1-5 per detector and registration,
with each detector's detection time per map (``seconds.detection`` of the run: the per-frame work of oracle and
lift2d plus the final detect). Then every detector that needs no renderer masks (``lift2d`` on the sequence's
bundled YOLO boxes) runs on the real TUM cabinet with ground-truth poses and the ``detector.*`` overrides given
(other weights, a class prior), and the IoU of its best box with the measured cabinet cuboid is reported
(axis-aligned, as OMQ scores it; the cuboid's yaw is ignored).
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from semmap.app import launch
from semmap.boxes import box_overlaps
from semmap.detection import DETECTORS as REGISTERED
from semmap.detection import detector_class
from semmap.evaluation.omq import loss_breakdown
from semmap.io.benchbot import load_results
from semmap.io.files import atomic_write_text
from semmap.registration import ESTIMATORS
from semmap.reports import checkout_commit
from semmap.sources.tum import load_cabinet_cuboid
from semmap.tables import collect_runs, markdown

log = logging.getLogger("eval_detectors")
SCENES = [f"miniroom_{i}" for i in range(1, 6)] + [f"house_{i}" for i in range(1, 6)]
#: Every detector that finds objects (the registry's, ``none`` aside).
DETECTORS = [name for name in REGISTERED if name != "none"]
#: OMQ each detector should reach (issue 5), averaged over a scene family with ground-truth poses; for the
#: learned 3D detectors (and the ensemble of bev and geometric) the target is for the best of them.
TARGETS = {"oracle": 0.8, "lift2d": 0.6, "bev": 0.45, "votenet": 0.45, "ensemble": 0.45}
MAX_SECONDS = 2.0
QUIET = ["record.enabled=false", "progress=false"]
#: Overrides that also shape the rendered frames (passed to ``semmap scene render`` too).
FRAME_KEYS = ("scene.", "path.", "sensor.", "seed=", "sensor=", "path=")
#: Keys left out of job folder names (paths with slashes; one eval folder uses one value of each).
EXCLUDE = ("hydra.job.config.override_dirname.exclude_keys=[" + ",".join(
    ["progress", "resume", "registration.replay.trajectory", "scene.kind", "scene.root", "detector.weights"]) + "]")


def summarise(runs: pd.DataFrame, registration: str | None = None) -> pd.DataFrame:
    """Mean OMQ and avg FP quality (the labels' cost on false positives, which calibration is for) per scene
    family for each (registration, detector) in ``runs``; ``registration`` relabels."""
    rows = []
    if runs.empty:
        return pd.DataFrame(rows)
    runs = runs.copy()
    if registration is not None:
        runs["registration"] = registration
    ok = runs[runs["status"] == "ok"].copy()
    ok["family"] = ok["scene"].astype(str).str.split("_").str[0]
    for (reg, detector), group in runs.groupby(["registration", "detector"], sort=True):
        done = ok[(ok["registration"] == reg) & (ok["detector"] == detector)]
        row = {"registration": reg, "detector": detector, "jobs": len(group), "ok": len(done)}
        for family in ("miniroom", "house"):
            part = done[done["family"] == family]
            row[f"omq_{family}"] = float(part["omq"].mean()) if len(part) else None
            row[f"fp_quality_{family}"] = float(part["avg_fp_quality"].mean()) if len(part) else None
            row[f"n_{family}"] = len(part)
        row["detect_s_mean"] = float(done["seconds.detection"].mean()) if len(done) else None
        row["detect_s_max"] = float(done["seconds.detection"].max()) if len(done) else None
        row["target_omq"] = TARGETS.get(detector)
        rows.append(row)
    return pd.DataFrame(rows)


#: The loss breakdown's columns averaged over a family's scenes (as OMQ is), and those summed.
BREAKDOWN_MEANS = ["omq", "found", "recall", "avg_spatial", "avg_label", "avg_pairwise", "omq_true_labels",
                   "omq_true_boxes", "omq_no_fp"]
BREAKDOWN_SUMS = ["n_gt", "tp", "fn", "fp"]


def breakdown(root: Path, runs: pd.DataFrame, registration: str | None = None) -> pd.DataFrame:
    """Where each detector loses OMQ (``semmap.evaluation.omq.loss_breakdown`` of the ``per_object.csv`` of
    every ok job in ``runs``, collected from ``root``), per registration, detector and scene family: the
    per-scene numbers averaged, the counts summed; ``registration`` relabels."""
    rows = []
    for _, run in runs[runs["status"] == "ok"].iterrows():
        per_object = root / run["job"] / "per_object.csv"
        if not per_object.exists():
            continue
        for _, env in loss_breakdown(pd.read_csv(per_object)).iterrows():
            rows.append({"registration": registration or run["registration"], "detector": run["detector"],
                         "family": str(run["scene"]).split("_")[0], **env[BREAKDOWN_MEANS + BREAKDOWN_SUMS]})
    if not rows:
        return pd.DataFrame()
    df = pd.DataFrame(rows)
    keys = ["registration", "detector", "family"]
    table = df.groupby(keys, sort=True)[BREAKDOWN_MEANS].mean().join(df.groupby(keys)[BREAKDOWN_SUMS].sum())
    return table.reset_index().sort_values(["registration", "family", "omq"], ascending=[True, False, False])


def tum_overrides(overrides: list[str]) -> list[str]:
    """The extra overrides that also apply on the TUM cabinet: the detector's (``detector.weights=...``), not the
    synthetic scenes' path, sensor or frame settings."""
    return [o for o in overrides if o.startswith("detector.")]


def tum_detectors(detectors: list[str]) -> list[str]:
    """The ``detectors`` that run on the real TUM cabinet, which has no renderer masks: those that do not need
    them (``Detector.needs_renderer_masks``; the cabinet's scene gives lift2d the sequence's YOLO boxes)."""
    return [d for d in detectors if not detector_class(d).needs_renderer_masks]


def tum_iou(out: Path, detectors: list[str], overrides: list[str]) -> pd.DataFrame:
    """Each detector on the real TUM cabinet with ground-truth poses and ``overrides`` (``tum_overrides``): its
    box count and the best box's IoU with the measured cuboid."""
    centroid, extent, _ = load_cabinet_cuboid()
    rows = []
    for detector in detectors:
        run_dir = out / f"tum_{detector}"
        proc = launch(["scene=tum_fr3_cabinet", "registration=gt", f"detector={detector}",
                       *tum_overrides(overrides), *QUIET], run_dir, check=False)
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


def render_frames(scenes: list[str], out: Path, overrides: list[str], max_frames: int) -> None:
    """Render each scene once into ``out/SCENE`` (skipped when the folder is complete)."""
    frame_overrides = [o for o in overrides if o.startswith(FRAME_KEYS)]
    for scene in scenes:
        folder = out / scene
        if (folder / "sequence.json").exists():
            continue
        log.info("rendering %s into %s", scene, folder)
        subprocess.run([sys.executable, "-m", "semmap.cli", "scene", "render", f"scene={scene}", f"out={folder}",
                        *frame_overrides, *([f"path.max_frames={max_frames}"] if max_frames else []),
                        "--no-progress"], check=True)


def sweep(overrides: list[str], out: Path, jobs: int) -> None:
    """One resumable sweep into ``out`` (its failures are marked in the table, they never stop the script)."""
    launch(["hydra/launcher=processes", f"hydra.launcher.n_jobs={jobs}", *QUIET, *overrides], out, multirun=True,
           check=False, capture=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every job (before the options)")
    parser.add_argument("--out", type=Path, default=Path("outputs/eval_detectors"))
    parser.add_argument("--scenes", nargs="+", default=SCENES)
    parser.add_argument("--detectors", nargs="+", default=DETECTORS)
    parser.add_argument("--registrations", nargs="+", default=["gt", "online"],
                        choices=["gt", *(r for r in ESTIMATORS if r != "gt")],
                        help="gt and the estimating registrations to score the detectors on")
    parser.add_argument("--max-frames", type=int, default=0, help="frames per scene (0: the whole path)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--trajectories", type=Path, default=None,
                        help="an earlier eval folder: replay its REGISTRATION/SCENE/trajectory_est.txt instead "
                             "of registering again (new detectors or weights on the same poses)")
    parser.add_argument("--table-only", action="store_true", help="do not run, only collect and print")
    args = parser.parse_args(argv)
    commit = checkout_commit(Path(__file__).resolve().parents[1])   # the code that runs, before any edit
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    out = args.out.resolve()
    common = [f"scene={','.join(args.scenes)}", *args.overrides,
              *([f"max_frames={args.max_frames}"] if args.max_frames else [])]
    others = [d for d in args.detectors if d != "oracle"]
    estimated = [r for r in args.registrations if r != "gt"]
    source = args.trajectories.resolve() if args.trajectories else out
    if args.trajectories and not args.table_only:
        for registration in estimated:
            missing = [s for s in args.scenes if not (source / registration / s / "trajectory_est.txt").exists()]
            if missing:
                parser.error(f"--trajectories {args.trajectories}: no {registration}/SCENE/trajectory_est.txt for "
                             f"{missing}")
    cached = ["scene.kind=sequence", f"scene.root={out}/frames/${{scene.name}}", EXCLUDE]
    if not args.table_only:
        if "gt" in args.registrations or others:
            render_frames(args.scenes, out / "frames", args.overrides, args.max_frames)
        if "gt" in args.registrations:
            sweep(["registration=gt", f"detector={','.join(args.detectors)}", *cached, *common], out / "gt",
                  args.jobs)
        for registration in estimated:
            if not args.trajectories:
                sweep([f"registration={registration}", "detector=oracle", "hydra.sweep.subdir=${scene.name}",
                       *common], out / registration, args.jobs)
            if others:
                sweep(["registration=replay", f"detector={','.join(others)}",
                       f"registration.replay.trajectory={source}/{registration}/${{scene.name}}/trajectory_est.txt",
                       *cached, *common], out / f"{registration}_replayed", args.jobs)
    names = [("gt", None)] + [(name, None) for name in estimated] + [(f"{name}_replayed", name) for name in estimated]
    sweeps = [(out / name, relabel) for name, relabel in names if (out / name).exists()]
    runs = [(root, collect_runs(root), relabel) for root, relabel in sweeps]
    parts = [part for part in (summarise(r, relabel) for _, r, relabel in runs) if len(part)]
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    text = ["## Twins: mean OMQ per scene family", "", markdown(table) if len(table) else "(no runs)", ""]
    if len(table):
        text.append(f"Detection time target: at most {MAX_SECONDS} s per map; "
                    f"max measured {np.nanmax(table['detect_s_max'].astype(float)):.2f} s.")
    losses = [part for part in (breakdown(root, r, relabel) for root, r, relabel in runs) if len(part)]
    if losses:
        text += ["", "## Where OMQ is lost (per-scene means; counts summed)", "",
                 "OMQ = found x avg_pairwise. found = TP / (TP + FN + FP cost), the OMQ if every match were "
                 "perfect. The omq_true_* columns keep the assignment and make one thing perfect: every match's "
                 "label (probability 1), every match's box (IoU 1), or the false positives (free).", "",
                 markdown(pd.concat(losses, ignore_index=True))]
    tum = None if args.table_only else tum_iou(out, tum_detectors(args.detectors), args.overrides)
    if tum is not None and len(tum):
        text += ["", "## Real TUM cabinet (ground-truth poses): best box IoU with the measured cuboid", "",
                 markdown(tum)]
    report = "\n".join(text)
    atomic_write_text(out / "eval_detectors.md", report + "\n")
    table["commit"] = commit
    atomic_write_text(out / "eval_detectors.csv", table.to_csv(index=False))
    sys.stdout.write(report + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
