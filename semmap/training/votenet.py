"""Training of the learned point detector ``votenet`` (``semmap.detection.votenet``) on random rooms.

The data, seed ranges and augmentation are ``bev``'s (``semmap.training.rooms``, ``semmap.training.augment``).
Every step shows the network one augmented room, sampled as ``detect`` samples it
(``semmap.detection.votenet.prepare``); the room's structure is removed once, before augmenting it
(``object_points``: the augmentation is rigid, so the same points are structure after it), and its floor
height stays that of the unshifted room (the shift of a few centimetres is then an error in the floor, which
``detect`` makes too). The proposals are drawn at random among the votes in training
(``VoteNet(random_proposals=True)``), by FPS in ``detect``.

Loss, as VoteNet's (Qi et al., 2019) with axis-aligned boxes and no heading:

- **vote**: for each seed inside a GT box (widened by ``BOX_MARGIN``; the smallest box when several hold it),
  the L1 distance of its vote from that box's centre;
- **objectness**: a proposal's cluster centre (the vote it was sampled at) is positive when it lies within
  ``near`` of a GT centre and negative beyond ``FAR_RATIO`` x ``near``, ignored between; ``near`` is
  ``NEAR_SHARE`` of the object's largest side, clipped to ``NEAR_RANGE`` (VoteNet's 0.3 m suits furniture,
  not a cup on a table). Binary cross-entropy weighted 0.8 (positive) to 0.2 (negative), as VoteNet's;
- **box** (positives, against the GT they are nearest to): L1 of the centre, in units of that GT's ``near``,
  and L1 of the log extents; **semantic**: cross-entropy of the 30 class logits.

Total: vote + 0.5 objectness + centre + ``size_weight`` size + ``sem_weight`` semantic; AdamW on one thread
with a one-cycle schedule (``learning_rate``) over the training's progress, the larger of the share of the
epochs' steps done and the share of ``minutes`` spent: on a machine shared with other jobs the run ends within
its time (annealed, with fewer steps; the note says how many) instead of overrunning. After training
(``finish``), the calibration is fitted on the validation rooms' detections
(``semmap.training.evaluate.fit_calibration``); the pair of calibration (that fit, or the identity: the raw
scores ``s * softmax(logits)``) and objectness threshold with the best mean validation OMQ is stored (the fit
maximises likelihood, not OMQ, and can lose to the raw scores). The held-out rooms are scored as ``detect``
runs, and reference twins are mapped with ground-truth poses and scored for reference only.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from semmap.detection import DetectorConfig
from semmap.detection.bev import BevCalibration, Detections
from semmap.detection.votenet import (N_POINTS, SA_LAYERS, VoteNet, VoteNetModel, detect_objects, object_points,
                                      prepare, raw_scores)
from semmap.evaluation.omq import score_map
from semmap.mapping import MappingConfig, WorldMap
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.training.augment import augment
from semmap.training.cards import Run
from semmap.training.evaluate import evaluate, fit_calibration, omq_of, omq_targets
from semmap.training.rooms import HALF_SENSOR, POINT_BUDGET, Room, RoomSet, Splits, budgeted

log = logging.getLogger(__name__)

#: Seeds within this of a GT box count as inside it (as ``load_room``'s test of what was seen), metres.
BOX_MARGIN = 0.02
#: A proposal is positive within ``near`` = ``NEAR_SHARE`` x the object's largest side (clipped to
#: ``NEAR_RANGE``, metres) of its centre, negative beyond ``FAR_RATIO`` x ``near``.
NEAR_SHARE = 0.5
NEAR_RANGE = (0.1, 0.3)
FAR_RATIO = 2.0
#: Objectness thresholds tried on the validation rooms; candidates for the calibration fit are taken at the lowest.
THRESHOLDS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
#: The threshold of the validation OMQs logged during training (raw scores).
TRAINING_THRESHOLD = 0.3
#: One-cycle schedule: warm-up over this share of training from 1/25 of the peak rate, then cosine to 1/1000 of it.
WARMUP = 0.05


@dataclass(frozen=True)
class VoteNetTraining:
    """The schedule and loss of a ``votenet`` training (``experiments/train_votenet.py``'s options)."""

    #: Passes over the training rooms, at most.
    epochs: int = 36
    #: Training time at most (0: no limit).
    minutes: float = 34.0
    lr: float = 2e-3
    weight_decay: float = 1e-4
    size_weight: float = 0.5
    sem_weight: float = 0.5
    #: Smallest share of a room's points kept in a step's view.
    keep_min: float = 0.3
    #: Epochs between validation OMQs.
    eval_every: int = 4
    #: Seeds torch and numpy.
    train_seed: int = 0



def learning_rate(progress: float, peak: float) -> float:
    """The learning rate at ``progress`` (0..1) through training."""
    if progress < WARMUP:
        return peak * (0.04 + 0.96 * progress / WARMUP)
    cosine = 0.5 * (1.0 + np.cos(np.pi * (progress - WARMUP) / (1.0 - WARMUP)))
    return peak * (0.001 + 0.999 * cosine)


def votenet_loss(out: dict[str, torch.Tensor], centroids: np.ndarray, extents: np.ndarray,
                 class_ids: np.ndarray, options: VoteNetTraining) -> dict[str, torch.Tensor]:
    """The loss terms of one room's network output against its GT boxes (map-relative), and their total."""
    c = torch.as_tensor(centroids, dtype=torch.float32)
    e = torch.as_tensor(extents, dtype=torch.float32)
    zero = out["objectness"].sum() * 0.0
    seeds, votes = out["seed_xyz"][0], out["vote_xyz"][0]
    cluster = out["cluster_xyz"][0].detach()
    if len(c):
        inside = torch.all((seeds[:, None] - c[None]).abs() <= e[None] / 2 + BOX_MARGIN, dim=-1)
        volume = torch.where(inside, e.prod(1)[None], torch.full((), float("inf")))
        has_box = inside.any(1)
        target = c[volume.argmin(1)]
        vote = (votes[has_box] - target[has_box]).abs().sum(-1).mean() if has_box.any() else zero
        near = (NEAR_SHARE * e.max(1).values).clamp(*NEAR_RANGE)
        ratio = torch.cdist(cluster, c) / near[None]
        best_ratio, gt = ratio.min(1)
    else:
        vote = zero
        best_ratio = torch.full((cluster.shape[0],), float("inf"))
        gt = torch.zeros(cluster.shape[0], dtype=torch.long)
        near = torch.ones(1)
    positive, negative = best_ratio < 1.0, best_ratio > FAR_RATIO
    weight = 0.8 * positive.float() + 0.2 * negative.float()
    objectness = (F.binary_cross_entropy_with_logits(out["objectness"][0], positive.float(), reduction="none")
                  * weight).sum() / weight.sum().clamp(min=1e-6)
    if positive.any():
        g = gt[positive]
        centre = ((out["centre"][0][positive] - c[g]).abs().sum(-1) / near[g]).mean()
        size = (out["log_extent"][0][positive] - torch.log(e[g].clamp(min=0.01))).abs().sum(-1).mean()
        sem = F.cross_entropy(out["class_logits"][0][positive], torch.as_tensor(class_ids, dtype=torch.long)[g])
    else:
        centre = size = sem = zero
    total = vote + 0.5 * objectness + centre + options.size_weight * size + options.sem_weight * sem
    return {"total": total, "vote": vote, "objectness": objectness, "centre": centre, "size": size, "sem": sem,
            "positives": positive.sum().float()}


def without_structure(room: Room) -> tuple[Room, float]:
    """The room with only the points ``detect`` gives the network (``object_points``), and its floor height."""
    points, colors, floor = object_points(room.points, room.colors)
    return replace(room, points=points.astype(np.float32), colors=colors), floor


def train_step(net: VoteNet, opt, room: Room, floor: float, rng: np.random.Generator,
               options: VoteNetTraining) -> dict[str, float]:
    """One augmented room (structure removed) through the network and the optimiser: its loss terms."""
    points, colors, centroids, extents = augment(room, rng, options.keep_min)
    xyz, feats, origin = prepare(points, colors, floor, rng)
    out = net(torch.from_numpy(xyz)[None], torch.from_numpy(feats)[None], random_proposals=True)
    losses = votenet_loss(out, centroids - origin, extents, room.class_ids, options)
    opt.zero_grad()
    losses["total"].backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
    opt.step()
    return {k: float(v.detach()) for k, v in losses.items()}


def train(net: VoteNet, train_rooms: list[tuple[Room, float]], val_rooms: list[Room], options: VoteNetTraining,
          rng: np.random.Generator, progress: bool = True) -> tuple[VoteNetModel, list[dict], int]:
    """Train ``net`` on ``train_rooms`` (each room without its structure, and its floor height:
    ``without_structure``) until ``options.epochs`` passes or ``options.minutes`` are done, logging the losses
    and, every ``eval_every`` epochs, the validation OMQ with raw scores. Returns the model (not yet calibrated,
    at threshold ``TRAINING_THRESHOLD``), one row per epoch and the number of steps run."""
    opt = torch.optim.AdamW(net.parameters(), lr=options.lr, weight_decay=options.weight_decay)
    planned = options.epochs * len(train_rooms)
    model = VoteNetModel(net, BevCalibration(), TRAINING_THRESHOLD, {})
    start = time.perf_counter()
    history, steps, out_of_time = [], 0, False
    with tqdm(total=planned, desc="train", unit="step", disable=not progress) as bar:
        for epoch in range(options.epochs):
            net.train()
            losses = []
            for i in rng.permutation(len(train_rooms)):
                spent = (time.perf_counter() - start) / (options.minutes * 60) if options.minutes else 0.0
                progress_share = max(steps / planned, spent)
                if progress_share >= 1.0:
                    out_of_time = True
                    break
                for group in opt.param_groups:
                    group["lr"] = learning_rate(progress_share, options.lr)
                losses.append(train_step(net, opt, *train_rooms[i], rng, options))
                steps += 1
                bar.update()
            if not losses:
                break
            row = {k: round(float(np.mean([step[k] for step in losses])), 4) for k in losses[0]}
            row.update(epoch=epoch, steps=len(losses), minutes=round((time.perf_counter() - start) / 60, 2))
            if (epoch + 1) % options.eval_every == 0 or epoch == options.epochs - 1 or out_of_time:
                net.eval()
                raw = evaluate(model, val_rooms, detect_objects, labels="scores")
                row["val_omq_raw"] = round(raw["omq"], 4)
            history.append(row)
            log.info("epoch %d: loss %.4f (vote %.4f, objectness %.4f, centre %.4f, size %.4f, semantic %.4f; "
                     "%.1f positives a room)%s (%.1f min)", epoch, row["total"], row["vote"], row["objectness"],
                     row["centre"], row["size"], row["sem"], row["positives"],
                     f", validation OMQ (raw scores, threshold {TRAINING_THRESHOLD}) {row['val_omq_raw']:.4f}"
                     if "val_omq_raw" in row else "", row["minutes"])
            if out_of_time:
                log.info("training stopped at its time limit (%.0f min) after %d of %d steps", options.minutes, steps,
                         planned)
                break
    net.eval()
    return model, history, steps


def above(det: Detections, threshold: float) -> Detections:
    """The detections scoring at least ``threshold`` (after NMS at a lower threshold, the same as NMS after)."""
    keep = det.score >= threshold
    return Detections(det.centroids[keep], det.extents[keep], det.score[keep], det.class_logits[keep])


def mean_omq(rooms: list[Room], dets: list[Detections], calibration: BevCalibration) -> float:
    """Mean OMQ of the rooms' detections with ``calibration``'s class probabilities."""
    return float(np.mean([omq_of(r, d, calibration.apply(d)).omq for r, d in zip(rooms, dets)]))


def twin_omq(model: VoteNetModel, name: str, progress: bool = True) -> dict:
    """OMQ of ``detect`` on twin ``name`` (e.g. ``miniroom_1``) mapped as ``semmap run registration=gt`` maps it:
    the default active path and Kinect-like noise, every frame fused at its ground-truth pose (rendered at
    320x240 and lifted at stride 1: the pipeline's 640x480 rays at stride 2, as ``rooms.room_map``)."""
    env = name.replace("_", ":", 1) if ":" not in name else name
    source = open_source(SceneSpec(name=name, kind="twin", environment=env), sensor=HALF_SENSOR)
    world = WorldMap(MappingConfig(stride=1))
    for frame in tqdm(source, total=source.n_frames, desc=name, unit="frame", leave=False, disable=not progress):
        world.integrate(frame, frame.pose_gt)
    points, colors = world.budgeted_points()
    start = time.perf_counter()
    objects = detect_objects(model, DetectorConfig(), points, colors)
    seconds = time.perf_counter() - start
    s = score_map(source.ground_truth, objects)
    return {"scene": name, "omq": float(s.omq), "tp": s.tp, "fp": s.fp, "fn": s.fn, "s": seconds,
            "raw_omq": float(score_map(source.ground_truth,
                                       detect_objects(model, DetectorConfig(labels="scores"), points, colors)).omq)}


def choose_labels(model: VoteNetModel, val: list[Room]) -> dict:
    """Fit the calibration on the validation rooms' detections, then set the model's calibration (the fit or the
    identity) and objectness threshold to the pair with the best mean validation OMQ."""
    model.threshold = THRESHOLDS[0]
    dets = [model.predict(*budgeted(room.points, room.colors)) for room in val]
    fitted, nll_before, nll_after = fit_calibration(dets, [omq_targets(r, d, raw_scores) for r, d in zip(val, dets)])
    log.info("calibration %s: validation NLL %.4f -> %.4f over %d detections", fitted, nll_before, nll_after,
             sum(len(d) for d in dets))
    candidates = {"fitted": fitted, "identity": BevCalibration()}
    sweep = {name: {t: mean_omq(val, [above(d, t) for d in dets], cal) for t in THRESHOLDS}
             for name, cal in candidates.items()}
    for name, by_threshold in sweep.items():
        log.info("validation OMQ by threshold, %s calibration: %s", name,
                 ", ".join(f"{t}: {v:.4f}" for t, v in by_threshold.items()))
    name, threshold = max(((n, t) for n in sweep for t in THRESHOLDS), key=lambda nt: sweep[nt[0]][nt[1]])
    model.calibration, model.threshold = candidates[name], threshold
    log.info("kept the %s calibration at threshold %.2f", name, threshold)
    return {"calibration": name, "fitted": vars(fitted), "threshold": threshold, "val_nll_raw": nll_before,
            "val_nll": nll_after, "val_omq": sweep}


def finish(model: VoteNetModel, rooms: dict[str, list[Room]], twins: list[str], progress: bool = True) -> dict:
    """``choose_labels`` on the validation rooms, then OMQ on the held-out rooms and the reference twins."""
    labels = choose_labels(model, rooms["val"])
    held = evaluate(model, rooms["held"], detect_objects)
    held_raw = evaluate(model, rooms["held"], detect_objects, labels="scores")
    log.info("held-out OMQ %.4f (raw scores %.4f), %.2f s per map", held["omq"], held_raw["omq"], held["s_per_map"])
    scored = [twin_omq(model, name, progress) for name in twins]
    for t in scored:
        log.info("twin %s (reference only, ground-truth poses): OMQ %.4f (raw scores %.4f), %.2f s", t["scene"],
                 t["omq"], t["raw_omq"], t["s"])
    return {**labels, "val_rooms": len(rooms["val"]), "held_rooms": len(rooms["held"]), "held": held,
            "held_raw_scores": held_raw, "twins": scored}


def render_note(out: Path, run: Run, rooms: RoomSet, splits: Splits, options: VoteNetTraining, s: dict,
                history: list[dict], log_path: Path) -> str:
    """The ``.md`` note of a training: how the weights at ``out`` were made, and their scores ``s``."""
    tr, va, he = splits.train, splits.val, splits.held
    curve = "\n".join(f"| {h['epoch']} | {h['total']:.4f} | {h['vote']:.4f} | {h['objectness']:.4f} | "
                      f"{h['centre']:.4f} | {h['size']:.4f} | {h['sem']:.4f} | {h.get('val_omq_raw', '')} | "
                      f"{h['minutes']} |" for h in history if "val_omq_raw" in h or h["epoch"] == 0)
    net = VoteNet()
    return f"""# `{out.name}`: the `votenet` detector's network

Made by `{run.command}` (`experiments/train_votenet.py`; data {s['data_s']} s, training {s['train_s']} s =
{s['train_s'] / 60:.1f} min on one thread of the shared 2-core CPU, {s['s_per_step']} s a step). The log of that
run is `{log_path.name}`.

- Data: random rooms only, never the miniroom/house twins: train layout seeds {tr[0]}-{tr[-1]} ({s['train_rooms']}
  rooms), validation seeds {va[0]}-{va[-1]} ({s['val_rooms']} rooms: calibration and threshold), held-out seeds
  {he[0]}-{he[-1]} ({s['held_rooms']} rooms: these numbers only); the maps and targets of
  `semmap.training.rooms.load_room` (cached under `{rooms.cache}`; GT objects with fewer than {rooms.min_gt_points} map
  points in their box are not targets).
- Input: {N_POINTS:,} points drawn from the map's points that are not floor, ceiling or wall
  (`geometric.find_structure`), colour and height above the floor. Network: `VoteNet` (set abstraction
  {[(n, r, k) for n, r, k, _ in SA_LAYERS]} as (centres, radius, neighbours), two feature propagations to
  {SA_LAYERS[1][0]} seeds, voting, 256 proposals: drawn at random among the votes in training, by FPS in
  `detect`), {sum(p.numel() for p in net.parameters()):,} parameters, stored in float16.
- Training: {s['steps']} steps ({s['epochs_run']} epochs of the {s['train_rooms']} rooms; {s['planned_steps']}
  planned, at most {options.minutes:.0f} min) of one freshly augmented room
  (`semmap.training.augment`: rotation by k x 90 degrees, flips, shifts, {options.keep_min:.0%}-100% of the points
  kept, colour gain and offset); vote + 0.5 objectness + centre + {options.size_weight} size + {options.sem_weight}
  semantic loss; AdamW lr {options.lr} (one cycle over the progress), weight decay {options.weight_decay}, torch and
  numpy seed {options.train_seed}.

{labels_and_results(s)}
## Training curve (mean losses over each epoch; validation OMQ with raw scores at threshold {TRAINING_THRESHOLD})

| epoch | total | vote | objectness | centre | size | semantic | validation OMQ | minutes |
|---:|---:|---:|---:|---:|---:|---:|---:|---:|
{curve}
"""


def labels_and_results(s: dict) -> str:
    """The note's calibration, held-out and twin paragraphs of ``finish``'s results ``s``."""
    cal, h, hr = s["fitted"], s["held"], s["held_raw_scores"]
    sweeps = "; ".join(f"{name}: " + ", ".join(f"{t}: {v:.4f}" for t, v in by_threshold.items())
                       for name, by_threshold in s["val_omq"].items())
    twins = "\n".join(f"- twin `{t['scene']}` (one map, 300 active-path frames fused at ground-truth poses; never "
                      f"used to train or choose anything): OMQ {t['omq']:.4f} (raw scores {t['raw_omq']:.4f}); "
                      f"TP {t['tp']}, FP {t['fp']}, FN {t['fn']}; {t['s']:.2f} s" for t in s["twins"])
    return f"""- Calibration fitted on the validation rooms' detections (objectness >= {THRESHOLDS[0]}, labelled by
  OMQ's assignment): a = {cal['a']:.3f}, b = {cal['b']:.3f}, T = {cal['temperature']:.3f}; NLL {s['val_nll_raw']:.3f}
  with the raw scores -> {s['val_nll']:.3f}. Validation OMQ by calibration and objectness threshold: {sweeps};
  kept **the {s['calibration']} calibration at threshold {s['threshold']}** (what `labels=calibrated` applies).

## Held-out random rooms ({s['held_rooms']}, ground-truth poses, point budget {POINT_BUDGET:,}, as `detect` runs)

- calibrated labels (the default): **mean OMQ {h['omq']:.4f}**; TP {h['tp']}, FP {h['fp']}, FN {h['fn']} in all;
  {h['s_per_map']:.2f} s per map on average, {h['s_per_map_max']:.2f} s at most.
- raw scores (`detector.labels=scores`): mean OMQ {hr['omq']:.4f}; TP {hr['tp']}, FP {hr['fp']}, FN {hr['fn']}.
- per room (calibrated): {h['omq_per_room']}
{twins}
"""


