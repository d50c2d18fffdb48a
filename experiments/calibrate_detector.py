"""Fit a detector's label calibration on held-out random rooms, and measure what it changes in OMQ.

    python experiments/calibrate_detector.py                       # lift2d, default seeds, writes the weights
    python experiments/calibrate_detector.py --fit-seeds 5000 5001 --eval-seeds 6000 --frames 60 --dry-run

Random rooms only (layout seeds 5000+ to fit, 6000+ to evaluate; training uses 1000+, twins are never used).
Each room is rendered along the active path with the default Kinect noise, the detector runs on the
ground-truth poses with its configured (degraded) masks, and every candidate object is labelled with the
class of the ground-truth box it overlaps most (IoU >= 0.25) or background. The calibration
(``semmap.detection.calibration``) is fitted on the fit rooms; the evaluation rooms are then scored with
one-hot labels (the report's 0.9 and 1.0), raw scores and calibrated probabilities. Writes the bundled model
``<detector>_calibration`` (``semmap/data/models/<detector>_calibration/``: the calibration and its
``card.json``) and a ``.md`` note with the table (``outputs/training/``), unless --dry-run.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from semmap.config import compose_config
from semmap.detection import make_detector
from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES, finalise
from semmap.detection.calibration import calibration_model, fit
from semmap.detection.models import write_card
from semmap.evaluation.omq import ClassVocabulary, combine, score_map
from semmap.io.files import atomic_write_text
from semmap.pipeline import PipelineConfig
from semmap.sources import open_source
from semmap.sources.synthetic.random_scene import LAYOUT_VERSION
from semmap.tables import markdown

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train_detector import RUN_DIR, counted_prior, git_commit, layout_fields  # noqa: E402  (not a package)

log = logging.getLogger("calibrate_detector")
MODELS = Path(__file__).resolve().parents[1] / "semmap" / "data" / "models"


def room_candidates(cfg: PipelineConfig, seed: int, frames: int):
    """The detector's candidates in random room ``seed`` and that room's ground truth."""
    spec = dataclasses.replace(cfg.scene, kind="random", layout_seed=seed, name=f"random_{seed}")
    source = open_source(spec, cfg.path, cfg.sensor, seed, frames)
    detector = make_detector(cfg.detector)
    for frame in source:
        detector.observe(frame, frame.pose_gt)
    return detector.candidates(), source.ground_truth


def targets_of(candidates, gt, config) -> np.ndarray:
    """Each candidate's target as OMQ sees it: the class of the GT object it is assigned to (a TP), -1 for
    background (an FP), -2 for a proposal OMQ ignores (inside a group), left out of the fit."""
    objects = finalise(config, *candidates)
    per_object = score_map(gt, objects, ClassVocabulary.from_ground_truths([gt])).per_object
    targets = np.full(len(objects), -2)
    tp = per_object[(per_object["kind"] == "gt") & (per_object["status"] == "TP")]
    vocab = ClassVocabulary(CLASS_LIST, gt.synonyms)
    for proposal, cls in zip(tp["proposal"], tp["gt_class"]):
        index = vocab.lookup(cls)
        targets[int(proposal)] = index if index is not None and index < len(OBJECT_CLASSES) else -1
    fp = per_object[(per_object["kind"] == "proposal") & (per_object["status"] == "FP")]
    targets[fp["proposal"].astype(int).to_numpy()] = -1
    return targets


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detector", default="lift2d", help="detector config (conf/detector/NAME.yaml)")
    parser.add_argument("--fit-seeds", type=int, nargs="+", default=list(range(5000, 5024)),
                        help="rooms to fit on (24 rooms give about 230 candidate objects for 4 parameters)")
    parser.add_argument("--eval-seeds", type=int, nargs="+", default=list(range(6000, 6008)))
    parser.add_argument("--frames", type=int, default=120, help="frames per room")
    parser.add_argument("--dry-run", action="store_true", help="print, write nothing")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    cfg = compose_config("config", [f"detector={args.detector}"], PipelineConfig)
    cfg = dataclasses.replace(cfg, detector=dataclasses.replace(cfg.detector, labels="scores"))
    start = time.perf_counter()
    fit_rows = [room_candidates(cfg, s, args.frames) for s in tqdm(args.fit_seeds, desc="fit rooms", unit="room")]
    scores = np.concatenate([c[2] for c, _ in fit_rows])
    support = np.concatenate([c[3] for c, _ in fit_rows])
    targets = np.concatenate([targets_of(c, gt, cfg.detector) for c, gt in fit_rows])
    used = targets >= -1
    scores, support, targets = scores[used], support[used], targets[used]
    calibration, nll_raw, nll_fit = fit(scores, support, targets)
    log.info("fitted %s on %d objects (%d background): NLL %.3f -> %.3f", calibration, len(targets),
             int((targets < 0).sum()), nll_raw, nll_fit)

    eval_rows = [room_candidates(cfg, s, args.frames) for s in tqdm(args.eval_seeds, desc="eval rooms", unit="room")]
    modes = {"one-hot 0.9 (the report's)": dataclasses.replace(cfg.detector, labels="one_hot", one_hot_confidence=0.9),
             "one-hot 1.0": dataclasses.replace(cfg.detector, labels="one_hot", one_hot_confidence=1.0),
             "raw scores": dataclasses.replace(cfg.detector, labels="scores"),
             "calibrated": dataclasses.replace(cfg.detector, labels="calibrated")}
    table = []
    for name, det_cfg in modes.items():
        per_room = []
        for candidates, gt in eval_rows:
            objects = finalise(det_cfg, *candidates, calibration if det_cfg.labels == "calibrated" else None)
            per_room.append(score_map(gt, objects, ClassVocabulary.from_ground_truths([gt])))
        mean = combine(per_room)
        table.append({"labels": name, "omq": mean.omq, "avg_pairwise": mean.avg_pairwise,
                      "avg_label": mean.avg_label, "avg_spatial": mean.avg_spatial,
                      "avg_fp_quality": mean.avg_fp_quality, "tp": mean.tp, "fp": mean.fp, "fn": mean.fn})
    text = markdown(pd.DataFrame(table))
    sys.stdout.write(text + "\n")
    elapsed = time.perf_counter() - start
    if not args.dry_run:
        name = calibration_model(args.detector)
        out = MODELS / name / f"{name}.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        provenance = {"command": " ".join(["python", "experiments/calibrate_detector.py", *(argv or sys.argv[1:])]),
                      "fit_seeds": args.fit_seeds, "eval_seeds": args.eval_seeds, "frames": args.frames,
                      "objects": int(len(targets)), "background": int((targets < 0).sum()),
                      "nll_raw": nll_raw, "nll_fitted": nll_fit, "seconds": round(elapsed, 1)}
        calibration.save(out, **provenance)
        commit = git_commit()
        write_card(out, name, parent=None, parent_source=None, commit=commit,
                   training_data={"kind": "random_rooms", "layout_version": LAYOUT_VERSION,
                                  "layout": layout_fields(cfg.scene.random_room),
                                  "fit_seeds": [args.fit_seeds[0], args.fit_seeds[-1]],
                                  "held_out_seeds": [args.eval_seeds[0], args.eval_seeds[-1]], "frames": args.frames},
                   seeds={"detector_seed": cfg.detector.seed}, command=provenance["command"],
                   held_out={"measured_at": commit, "labels": {row["labels"]: row for row in table}},
                   class_prior=counted_prior(args.fit_seeds, cfg.scene.random_room))
        RUN_DIR.mkdir(parents=True, exist_ok=True)
        atomic_write_text(RUN_DIR / f"{name}.md", "\n".join([
            f"# {args.detector} label calibration", "",
            f"Made by `{provenance['command']}` in {elapsed / 60:.1f} min on the 2-core CPU machine.",
            f"Fitted on random rooms {args.fit_seeds} ({len(targets)} candidate objects, "
            f"{int((targets < 0).sum())} of them background), {args.frames} frames each, ground-truth poses, "
            "the detector's default degraded masks.",
            f"Mean NLL per object: {nll_raw:.3f} with the raw scores, {nll_fit:.3f} calibrated.",
            f"Calibration: `{calibration}`.", "",
            f"OMQ on held-out random rooms {args.eval_seeds} by label mode (same boxes):", "", text, ""]))
        log.info("wrote %s", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
