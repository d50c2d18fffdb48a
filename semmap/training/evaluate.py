"""OMQ of a learned detector on random rooms, and the label calibration fitted to what OMQ counts.

The held-out numbers of a model card come from ``evaluate``: the detector's own ``detect_objects`` on each
room's budgeted map, as ``detect`` runs in the pipeline, scored by OMQ against the room's whole ground truth.
The calibration ``p(object) = sigmoid(a logit(s) + b)``, ``softmax(logits / T)`` (``BevCalibration``, which
``votenet`` shares) is fitted by maximum likelihood on validation rooms' detections, each labelled as OMQ's
assignment sees it (``omq_targets``: the class of the GT object it is matched to, or background), so the
probabilities are calibrated for the matches that OMQ scores.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

from semmap.detection import DetectorConfig
from semmap.detection.base import OBJECT_CLASSES, finalise
from semmap.detection.bev import BevCalibration, Detections
from semmap.evaluation.omq import score_map
from semmap.training.rooms import Room, budgeted
from semmap.types import Scores


def omq_of(room: Room, det: Detections, probs: np.ndarray) -> Scores:
    """OMQ's scores of one room's detections with the given (N, 30) class probabilities."""
    return score_map(room.gt, finalise(DetectorConfig(name="bev"), det.centroids, det.extents, probs))


def omq_targets(room: Room, det: Detections, raw_scores: Callable[[Detections], np.ndarray]) -> np.ndarray:
    """Each detection's class as OMQ's assignment sees it on the detector's ``raw_scores``: its GT object's,
    or -1 (background)."""
    per_object = omq_of(room, det, raw_scores(det)).per_object
    targets = np.full(len(det), -1)
    tp = per_object[(per_object["kind"] == "gt") & (per_object["status"] == "TP")]
    for proposal, cls in zip(tp["proposal"], tp["gt_class"]):
        targets[int(proposal)] = OBJECT_CLASSES.index(cls)
    return targets


def fit_calibration(dets: list[Detections], targets: list[np.ndarray]) -> tuple[BevCalibration, float, float]:
    """Maximum-likelihood (a, b, T) over the detections (target class or background); with the mean NLL
    before (the identity) and after."""
    det = Detections(np.zeros((0, 3)), np.zeros((0, 3)), np.concatenate([d.score for d in dets]),
                     np.concatenate([d.class_logits for d in dets]))
    y = np.concatenate(targets)

    def nll(cal: BevCalibration) -> float:
        probs = cal.apply(det)
        p = np.where(y >= 0, probs[np.arange(len(y)), np.maximum(y, 0)], 1.0 - probs.sum(1))
        return float(-np.mean(np.log(np.clip(p, 1e-6, 1.0))))

    res = minimize(lambda v: nll(BevCalibration(v[0], v[1], float(np.exp(v[2])))), np.zeros(3) + [1, 0, 0],
                   method="L-BFGS-B", bounds=[(0.05, 10), (-10, 10), (np.log(0.05), np.log(20))])
    fitted = BevCalibration(float(res.x[0]), float(res.x[1]), float(np.exp(res.x[2])))
    return fitted, nll(BevCalibration()), nll(fitted)


def evaluate(model, rooms: list[Room], detect: Callable, labels: str = "calibrated") -> dict:
    """Mean OMQ and summed TP/FP/FN of ``detect(model, config, points, colors)`` (a learned detector's
    ``detect_objects``) on the rooms' budgeted maps, with the seconds per map; a dict, as cards store it."""
    omqs, tp, fp, fn, seconds = [], 0, 0, 0, []
    config = DetectorConfig(labels=labels)
    for room in rooms:
        points, colors = budgeted(room.points, room.colors)
        start = time.perf_counter()
        objects = detect(model, config, points, colors)
        seconds.append(time.perf_counter() - start)
        s = score_map(room.gt, objects)
        omqs.append(s.omq)
        tp, fp, fn = tp + s.tp, fp + s.fp, fn + s.fn
    return {"omq": float(np.mean(omqs)), "tp": tp, "fp": fp, "fn": fn, "s_per_map": float(np.mean(seconds)),
            "s_per_map_max": float(np.max(seconds)), "omq_per_room": [round(float(v), 4) for v in omqs]}
