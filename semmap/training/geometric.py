"""Training of the ``geometric`` detector's cluster classifier (``semmap.detection.geometric``) on random rooms.

The rooms' maps (``semmap.training.rooms.room_map``) go through exactly ``detect``'s segmentation
(``semmap.detection.geometric.segment``); each candidate is labelled with the class of the GT box its cuboid
overlaps most (3D IoU above ``label_iou``), else "not an object". An MLP (torch) is trained on the training
rooms' candidates, its temperature is fitted on the held-out rooms (minimum NLL), and the held-out rooms are
scored with OMQ as ``detect`` scores them (candidate selection included). The weights are plain numpy arrays
(``.npz``), so inference needs no torch.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import minimize_scalar
from tqdm import tqdm

from semmap.boxes import box_overlaps
from semmap.detection import DetectorConfig
from semmap.detection.base import OBJECT_CLASSES, finalise
from semmap.detection.geometric import (CLASSIFIER_LABELS, CLUSTER_VOXEL, FEATURE_NAMES, NON_OBJECT, WHOLE,
                                        GeometricClassifier, Segmentation, cluster_points, find_structure, segment,
                                        select_candidates)
from semmap.evaluation.omq import score_map
from semmap.geometry import point_cloud
from semmap.io.benchbot import ClassVocabulary
from semmap.sources.synthetic.random_scene import random_ground_truth
from semmap.training.cards import Run
from semmap.training.rooms import RoomSet, Splits, layout_text, room_map

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GeometricTraining:
    """The labelling, segmentation and MLP of a classifier training (``experiments/train_geometric.py``'s
    options). The defaults were chosen by the held-out rooms' OMQ (reports/training.md, "geometric's
    classifier")."""

    #: A candidate is labelled with a GT box's class above this 3D IoU.
    label_iou: float = 0.15
    #: ``segment``'s settings, as ``detect`` runs it.
    min_points: int = 30
    bound_percentile: float = 1.0
    hidden: int = 256
    layers: int = 3
    dropout: float = 0.3
    epochs: int = 100
    batch: int = 256
    lr: float = 3e-3
    weight_decay: float = 1e-2
    #: Seeds torch.
    train_seed: int = 0


@dataclass
class RoomCandidates:
    """One room's candidates: features, labels, and what is needed to score ``detect``'s selection with OMQ."""

    seed: int
    features: np.ndarray
    labels: np.ndarray
    centroids: np.ndarray
    extents: np.ndarray
    parent: np.ndarray
    role: np.ndarray
    stats: dict


def room_candidates(seed: int, rooms: RoomSet, options: GeometricTraining) -> RoomCandidates:
    """Segment random room ``seed`` as ``detect`` does and label each candidate by the GT box it overlaps most."""
    points, colors, render_s = room_map(seed, rooms)
    gt = random_ground_truth(seed, rooms.layout)
    seg = segment(points, colors, options.min_points, options.bound_percentile, seed=0)
    labels = np.full(len(seg), CLASSIFIER_LABELS.index(NON_OBJECT))
    best_gt_iou = np.zeros(len(gt))
    if len(seg) and len(gt):
        _, iou = box_overlaps(gt.centroids, gt.extents, seg.centroids, seg.extents)
        best = iou.argmax(0)
        hit = iou[best, np.arange(iou.shape[1])] > options.label_iou
        labels[hit] = [CLASSIFIER_LABELS.index(gt.classes[g]) for g in best[hit]]
        best_gt_iou = iou.max(1)
    stats = {"seed": seed, "points": len(points), "candidates": len(seg), "clusters": int(np.sum(seg.role == WHOLE)),
             "gt": len(gt), "gt_found": int(np.sum(best_gt_iou > options.label_iou)), "render_s": render_s}
    return RoomCandidates(seed, seg.features, labels, seg.centroids, seg.extents, seg.parent, seg.role, stats)


def collect(seeds, rooms: RoomSet, options: GeometricTraining, desc: str,
            progress: bool = True) -> list[RoomCandidates]:
    """``room_candidates`` of every seed, with a progress bar named ``desc``."""
    return [room_candidates(seed, rooms, options) for seed in tqdm(seeds, desc=desc, unit="room", disable=not progress)]


def held_out_omq(rooms: list[RoomCandidates], clf: GeometricClassifier, room_set: RoomSet) -> dict:
    """OMQ of ``detect``'s output (selection included) on the held-out random rooms, summed over rooms."""
    omqs, tp, fp, fn = [], 0, 0, 0
    for room in rooms:
        gt = random_ground_truth(room.seed, room_set.layout)
        probs = clf.probabilities(room.features)
        seg = Segmentation(None, (None,) * len(room.labels), room.centroids, room.extents, room.features,
                           room.parent, room.role)
        keep = select_candidates(seg, 1.0 - probs[:, -1])
        omap = finalise(DetectorConfig(name="geometric"), room.centroids[keep], room.extents[keep],
                        probs[keep, :len(OBJECT_CLASSES)])
        score = score_map(gt, omap, ClassVocabulary.from_ground_truths([gt]))
        omqs.append(score.omq)
        tp, fp, fn = tp + score.tp, fp + score.fp, fn + score.fn
    return {"held_omq_mean": float(np.mean(omqs)), "held_tp": tp, "held_fp": fp, "held_fn": fn}


def train_mlp(x: np.ndarray, y: np.ndarray, options: GeometricTraining) -> dict[str, np.ndarray]:
    """Train the MLP (torch, CPU) and return its arrays (without the temperature)."""
    torch.manual_seed(options.train_seed)
    torch.set_num_threads(1)
    mean, std = x.mean(0), x.std(0) + 1e-6
    xt = torch.tensor((x - mean) / std, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.long)
    k = len(CLASSIFIER_LABELS)
    sizes = [x.shape[1], *([options.hidden] * options.layers), k]
    mods: list = []
    for i in range(len(sizes) - 1):
        mods.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            mods += [torch.nn.ReLU(), torch.nn.Dropout(options.dropout)]
    net = torch.nn.Sequential(*mods)
    # Rare classes are weighted up (square root of inverse frequency), so the MLP does not drop them outright.
    counts = np.bincount(y, minlength=k).astype(float)
    weight = np.where(counts > 0, (counts.max() / np.maximum(counts, 1)) ** 0.5, 0.0)
    loss_fn = torch.nn.CrossEntropyLoss(weight=torch.tensor(weight / weight[y].mean(), dtype=torch.float32))
    opt = torch.optim.AdamW(net.parameters(), lr=options.lr, weight_decay=options.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, options.epochs)
    gen = torch.Generator().manual_seed(options.train_seed)
    for epoch in range(options.epochs):
        net.train()
        order = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for start in range(0, len(xt), options.batch):
            idx = order[start:start + options.batch]
            opt.zero_grad()
            loss = loss_fn(net(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        if epoch % max(options.epochs // 5, 1) == 0 or epoch == options.epochs - 1:
            log.info("epoch %d: train loss %.3f", epoch, total / len(xt))
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    arrays = {"feature_mean": mean, "feature_std": std, "n_layers": np.array(len(linears))}
    for i, lin in enumerate(linears):
        arrays[f"w{i}"] = lin.weight.detach().numpy().T.astype(np.float32)
        arrays[f"b{i}"] = lin.bias.detach().numpy().astype(np.float32)
    return arrays


def fit_temperature(logits: np.ndarray, y: np.ndarray) -> float:
    """The temperature minimising the NLL of ``softmax(logits / T)`` (bounded scalar search)."""

    def nll(log_t: float) -> float:
        z = logits / np.exp(log_t)
        z = z - z.max(1, keepdims=True)
        return float(np.mean(np.log(np.exp(z).sum(1)) - z[np.arange(len(y)), y]))

    return float(np.exp(minimize_scalar(nll, bounds=(np.log(0.05), np.log(20.0)), method="bounded").x))


def nll_of(probs: np.ndarray, y: np.ndarray) -> float:
    """Mean negative log-likelihood of the labels ``y`` under ``probs``."""
    return float(-np.mean(np.log(np.maximum(probs[np.arange(len(y)), y], 1e-12))))


def class_table(y_train: np.ndarray, y_held: np.ndarray, pred: np.ndarray) -> str:
    """Per label: training and held-out candidates, and the held-out ones predicted right (markdown)."""
    lines = [f"| {'class':<14} | train | held-out | held-out correct |", "|---|---:|---:|---:|"]
    k = len(CLASSIFIER_LABELS)
    tr, he = np.bincount(y_train, minlength=k), np.bincount(y_held, minlength=k)
    ok = np.bincount(y_held[pred == y_held], minlength=k)
    for i, name in enumerate(CLASSIFIER_LABELS):
        lines.append(f"| {name:<14} | {tr[i]} | {he[i]} | {ok[i]} |")
    return "\n".join(lines)


def fit(train: list[RoomCandidates], held: list[RoomCandidates], rooms: RoomSet, options: GeometricTraining,
        data_s: float) -> tuple[dict[str, np.ndarray], dict, str]:
    """Train the classifier on ``train``, fit its temperature on ``held`` and score it there: its arrays (as
    ``GeometricClassifier`` reads them), the summary of a note (``data_s``: the seconds the candidates took)
    and the per-label table."""
    x_tr, y_tr = np.concatenate([r.features for r in train]), np.concatenate([r.labels for r in train])
    x_he, y_he = np.concatenate([r.features for r in held]), np.concatenate([r.labels for r in held])
    log.info("%d train candidates (%d rooms), %d held-out candidates (%d rooms), data in %.0f s", len(y_tr),
             len(train), len(y_he), len(held), data_s)
    start = time.perf_counter()
    arrays = train_mlp(x_tr, y_tr, options)
    t_train = time.perf_counter() - start
    arrays.update(labels=np.array(CLASSIFIER_LABELS), feature_names=np.array(FEATURE_NAMES),
                  temperature=np.array(1.0))
    raw_clf = GeometricClassifier(arrays)
    temperature = fit_temperature(raw_clf.logits(x_he), y_he)
    arrays["temperature"] = np.array(temperature)
    clf = GeometricClassifier(arrays)
    p_tr, p_he = clf.probabilities(x_tr), clf.probabilities(x_he)
    pred = p_he.argmax(1)
    non = CLASSIFIER_LABELS.index(NON_OBJECT)
    obj = y_he != non
    summary = {
        "train_rooms": len(train), "held_rooms": len(held), "train_candidates": len(y_tr),
        "held_candidates": len(y_he), "train_accuracy": float(np.mean(p_tr.argmax(1) == y_tr)),
        "held_accuracy": float(np.mean(pred == y_he)),
        "held_accuracy_objects": float(np.mean(pred[obj] == y_he[obj])) if obj.any() else float("nan"),
        "held_object_vs_not_accuracy": float(np.mean((pred != non) == obj)), "temperature": temperature,
        "held_nll_t1": nll_of(raw_clf.probabilities(x_he), y_he), "held_nll": nll_of(p_he, y_he),
        "held_gt_found": sum(r.stats["gt_found"] for r in held), "held_gt": sum(r.stats["gt"] for r in held),
        **held_out_omq(held, clf, rooms), "data_s": round(data_s), "train_s": round(t_train),
        "render_s": round(sum(r.stats["render_s"] for r in train + held)),
        "rendered_rooms": sum(r.stats["render_s"] > 0 for r in train + held),
    }
    return arrays, summary, class_table(y_tr, y_he, pred)


def held_out_fields(summary: dict) -> dict:
    """A card's ``held_out`` of ``fit``'s summary."""
    return {"omq": summary["held_omq_mean"], "tp": summary["held_tp"], "fp": summary["held_fp"],
            "fn": summary["held_fn"], "accuracy": summary["held_accuracy"],
            "object_accuracy": summary["held_accuracy_objects"],
            "object_vs_not": summary["held_object_vs_not_accuracy"]}


def save_arrays(out: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write the classifier's arrays to ``out`` (``.npz``; float64 stored as float32)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **{k: (v.astype(np.float32) if v.dtype == np.float64 else v) for k, v in arrays.items()})
    log.info("wrote %s (%d bytes)", out, out.stat().st_size)


def time_segmentation(points: np.ndarray, colors: np.ndarray, options: GeometricTraining) -> dict:
    """Seconds of structure removal, of grid clustering and of Open3D's DBSCAN (the alternative) on one map,
    and of the whole segmentation, with what each found."""
    start = time.perf_counter()
    structure = find_structure(points)
    t_struct = time.perf_counter() - start
    rest = points[structure.keep]
    start = time.perf_counter()
    labels = cluster_points(rest)
    t_grid = time.perf_counter() - start
    eps = CLUSTER_VOXEL * np.sqrt(3)
    start = time.perf_counter()
    pcd = point_cloud(rest)
    db = np.asarray(pcd.cluster_dbscan(eps=eps, min_points=1))
    t_db = time.perf_counter() - start
    start = time.perf_counter()
    seg = segment(points, colors, options.min_points, options.bound_percentile)
    t_seg = time.perf_counter() - start
    return {"points": len(points), "after_structure": len(rest), "structure_s": t_struct,
            "grid_components": int(labels.max() + 1), "grid_s": t_grid, "dbscan_eps": eps,
            "dbscan_components": int(db.max() + 1), "dbscan_s": t_db,
            "clusters": int(np.sum(seg.role == WHOLE)), "candidates": len(seg), "segment_s": t_seg}


def render_note(out: Path, run: Run, rooms: RoomSet, splits: Splits, options: GeometricTraining, s: dict,
                table: str) -> str:
    """The ``.md`` note of a training: how the classifier at ``out`` was made, and its scores ``s``."""
    tr, he = splits.train, splits.held
    hidden = " -> ".join([str(options.hidden)] * options.layers)
    return f"""# `{out.name}`: the geometric detector's cluster classifier

Made by `{run.command}` (`experiments/train_geometric.py`, {s['data_s'] + s['train_s']} s).

- Data: random rooms only, never the miniroom/house twins: train layout seeds {tr[0]}-{tr[-1]}
  ({s['train_rooms']} rooms), held-out seeds {he[0]}-{he[-1]} ({s['held_rooms']} rooms). Active path, noisy
  Kinect-like sensor at 320x240 lifted at stride 1 (the rays of 640x480 at stride 2), one frame in
  {rooms.frame_step} fused with ground-truth poses into a 2 cm `WorldMap` (maps cached under `{rooms.cache}`).
  Layouts: {layout_text(rooms.layout)}.
- Segmentation: `semmap.detection.geometric.segment`, the code `detect` runs (min_points {options.min_points},
  bound_percentile {options.bound_percentile}). A candidate's label is the class of the GT box its cuboid
  overlaps most at 3D IoU > {options.label_iou}, else "not an object".
- Model: MLP {len(FEATURE_NAMES)} -> {hidden} -> {len(CLASSIFIER_LABELS)} (ReLU, dropout {options.dropout}), AdamW lr
  {options.lr}, weight decay {options.weight_decay}, {options.epochs} epochs, batch {options.batch}, cross-entropy
  weighted by the square root of the inverse class frequency, torch seed {options.train_seed}. Stored as float32
  numpy arrays; inference is numpy.
- Calibration: temperature {s['temperature']:.3f} fitted on the held-out rooms by minimum NLL ({s['held_nll_t1']:.3f}
  at T = 1 -> {s['held_nll']:.3f}). `detect` divides the logits by it, so the stored model gives calibrated
  probabilities; `detector.temperature` is applied on top of them by `finalise` (1 = as calibrated).

## Results

- Candidates (whole clusters and the parts of split ones): {s['train_candidates']} train,
  {s['held_candidates']} held-out.
- Accuracy over the 31 labels: train {s['train_accuracy']:.3f}, **held-out {s['held_accuracy']:.3f}**; held-out
  object candidates alone {s['held_accuracy_objects']:.3f}; object vs not-an-object
  {s['held_object_vs_not_accuracy']:.3f}.
- Held-out GT objects with some candidate above the label IoU (segmentation recall): {s['held_gt_found']} /
  {s['held_gt']}.
- `detect` on the held-out rooms (candidate selection included, ground-truth poses): mean OMQ
  {s['held_omq_mean']:.3f}; TP {s['held_tp']}, FP {s['held_fp']}, FN {s['held_fn']} in all (the temperature was fitted
  on these rooms, so this is slightly optimistic).
- Time on the shared 2-core CPU: data {s['data_s']} s, of which {s['render_s']} s rendering and fusing the
  {s['rendered_rooms']} rooms not in the cache (the rest is segmentation); training {s['train_s']} s.

Per-label candidate counts and held-out correct predictions:

{table}
"""
