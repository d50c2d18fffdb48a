"""A per-frame detector's label calibration (``semmap.detection.calibration``), fitted on random rooms.

Each room is rendered along the active path with the default Kinect noise, and the detector runs on the
ground-truth poses with its configured masks (``detector.mask_provider``: a learned segmenter's need a fit of
their own). Every candidate object is labelled as OMQ sees it
(``targets_of``): the class of the GT object it is assigned to, background for a false positive, or left out
inside a group. The calibration is fitted on the fit rooms; the evaluation rooms are then scored with one-hot
labels (the student report's), raw scores and calibrated probabilities, on the same boxes.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pandas as pd
from tqdm import tqdm

from semmap.detection import make_detector
from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES, finalise
from semmap.detection.calibration import fit
from semmap.evaluation.omq import combine, score_map
from semmap.io.benchbot import ClassVocabulary
from semmap.pipeline import PipelineConfig
from semmap.sources import open_source
from semmap.sources.synthetic.random_scene import LAYOUT_VERSION
from semmap.tables import markdown
from semmap.training.cards import Run, counted_prior
from semmap.training.rooms import layout_fields

log = logging.getLogger(__name__)


def room_candidates(cfg: PipelineConfig, seed: int, frames: int):
    """The detector's candidates in random room ``seed`` (``frames`` frames at ground-truth poses) and that
    room's ground truth."""
    spec = dataclasses.replace(cfg.scene, kind="random", layout_seed=seed, name=f"random_{seed}")
    source = open_source(spec, cfg.path, cfg.sensor, seed, frames)
    detector = make_detector(cfg.detector)
    for frame in source:
        detector.observe(frame, frame.pose_gt)
    return detector.candidates(), source.ground_truth


def collect(cfg: PipelineConfig, seeds: list[int], frames: int, desc: str) -> list:
    """``room_candidates`` of every seed, with a progress bar named ``desc``."""
    return [room_candidates(cfg, s, frames) for s in tqdm(seeds, desc=desc, unit="room")]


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


def fit_rooms(rows: list, config):
    """The calibration fitted on the candidates of ``rows`` (``room_candidates``' pairs), with the mean NLL
    before and after and the targets used (the ignored proposals left out)."""
    scores = np.concatenate([c[2] for c, _ in rows])
    support = np.concatenate([c[3] for c, _ in rows])
    targets = np.concatenate([targets_of(c, gt, config) for c, gt in rows])
    used = targets >= -1
    calibration, nll_raw, nll_fit = fit(scores[used], support[used], targets[used])
    log.info("fitted %s on %d objects (%d background): NLL %.3f -> %.3f", calibration, int(used.sum()),
             int((targets[used] < 0).sum()), nll_raw, nll_fit)
    return calibration, nll_raw, nll_fit, targets[used]


def label_modes(rows: list, config, calibration) -> pd.DataFrame:
    """OMQ and its parts on the rooms of ``rows``, the same boxes labelled four ways: one-hot at 0.9 (the
    report's) and 1.0, raw scores, and calibrated."""
    modes = {"one-hot 0.9 (the report's)": dataclasses.replace(config, labels="one_hot", one_hot_confidence=0.9),
             "one-hot 1.0": dataclasses.replace(config, labels="one_hot", one_hot_confidence=1.0),
             "raw scores": dataclasses.replace(config, labels="scores"),
             "calibrated": dataclasses.replace(config, labels="calibrated")}
    table = []
    for name, det_cfg in modes.items():
        per_room = []
        for candidates, gt in rows:
            objects = finalise(det_cfg, *candidates, calibration if det_cfg.labels == "calibrated" else None)
            per_room.append(score_map(gt, objects, ClassVocabulary.from_ground_truths([gt])))
        mean = combine(per_room)
        table.append({"labels": name, "omq": mean.omq, "avg_pairwise": mean.avg_pairwise,
                      "avg_label": mean.avg_label, "avg_spatial": mean.avg_spatial,
                      "avg_fp_quality": mean.avg_fp_quality, "tp": mean.tp, "fp": mean.fp, "fn": mean.fn})
    return pd.DataFrame(table)


def card_fields(run: Run, cfg: PipelineConfig, fit_seeds: list[int], eval_seeds: list[int], frames: int,
                table: pd.DataFrame) -> dict:
    """The card of a calibration fitted on ``fit_seeds`` and scored on ``eval_seeds`` (``label_modes``'
    ``table``)."""
    return {"parent": None, "parent_source": None, "commit": run.commit,
            "training_data": {"kind": "random_rooms", "layout_version": LAYOUT_VERSION,
                              "layout": layout_fields(cfg.scene.random_room),
                              "fit_seeds": [fit_seeds[0], fit_seeds[-1]],
                              "held_out_seeds": [eval_seeds[0], eval_seeds[-1]], "frames": frames},
            "seeds": {"detector_seed": cfg.detector.seed}, "mask_provider": cfg.detector.mask_provider,
            "command": run.command,
            "held_out": {"measured_at": run.commit, "labels": {row["labels"]: row for row in table.to_dict("records")}},
            "class_prior": counted_prior(fit_seeds, cfg.scene.random_room)}


def render_note(run: Run, detector: str, mask_provider: str, fit_seeds: list[int], eval_seeds: list[int],
                frames: int, targets, nll_raw: float, nll_fit: float, calibration, table: pd.DataFrame,
                minutes: float) -> str:
    """The ``.md`` note of a fit: the rooms, the fit and the OMQ by label mode."""
    return "\n".join([
        f"# {detector} label calibration ({mask_provider} masks)", "",
        f"Made by `{run.command}` in {minutes:.1f} min on the 2-core CPU machine.",
        f"Fitted on random rooms {fit_seeds} ({len(targets)} candidate objects, "
        f"{int((targets < 0).sum())} of them background), {frames} frames each, ground-truth poses, "
        f"the detector's masks from `detector.mask_provider={mask_provider}`.",
        f"Mean NLL per object: {nll_raw:.3f} with the raw scores, {nll_fit:.3f} calibrated.",
        f"Calibration: `{calibration}`.", "",
        f"OMQ on held-out random rooms {eval_seeds} by label mode (same boxes):", "", markdown(table), ""])
