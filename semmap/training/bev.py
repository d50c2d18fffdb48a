"""Training of the learned map detector ``bev`` (``semmap.detection.bev``) on random rooms.

Every step shows the network one training room, augmented afresh (``semmap.training.augment``). Loss:
CenterNet's focal loss on the heatmaps plus L1 on the box regression (``semmap.detection.bev.encode_targets``);
AdamW with a one-cycle (warm-up, then cosine) schedule, one thread. After training (``finish``) the
calibration is fitted on the validation rooms' detections (``semmap.training.evaluate.fit_calibration``) and
the peak threshold with the best mean validation OMQ is kept; the held-out rooms are then scored as
``detect`` runs. With ``flips`` the calibration, the threshold and the held-out scores are those of inference
averaged over the grid's four flips (``BevModel.flips``, stored with the weights).
"""

from __future__ import annotations

import io
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from semmap.detection.bev import (CELL, CHANNELS, BevCalibration, BevModel, BevNet, Detections, detect_objects,
                                  encode_targets, make_grid, rasterise, raw_scores)
from semmap.training.augment import augment
from semmap.training.cards import Run
from semmap.training.evaluate import evaluate, fit_calibration, omq_targets
from semmap.training.rooms import POINT_BUDGET, Room, RoomSet, Splits, budgeted, layout_text

log = logging.getLogger(__name__)

#: Peak thresholds tried on the validation rooms; candidates for the calibration fit are taken at the lowest.
THRESHOLDS = (0.03, 0.05, 0.08, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)


@dataclass(frozen=True)
class BevTraining:
    """The schedule and loss of a ``bev`` training (``experiments/train_detector.py``'s options)."""

    #: Passes over the training rooms.
    epochs: int = 25
    lr: float = 2e-3
    weight_decay: float = 1e-4
    reg_weight: float = 1.0
    #: Smallest share of a room's points kept in a step's view.
    keep_min: float = 0.3
    #: Epochs between validation OMQs.
    eval_every: int = 10
    #: Seeds torch and numpy.
    train_seed: int = 0
    #: Average the network over the grid's four flips at inference (calibrated that way).
    flips: bool = False
    #: The weights the network starts from (a file or a git object ``REV:PATH``); None: at random.
    init: str | None = None


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss (alpha 2, beta 4), normalised by the number of centres."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target >= 1.0
    pos_loss = -(torch.log(p) * (1 - p) ** 2)[pos].sum()
    neg_loss = -(torch.log(1 - p) * p ** 2 * (1 - target) ** 4)[~pos].sum()
    return (pos_loss + neg_loss) / pos.sum().clamp(min=1)


def train_step(net: BevNet, opt, room: Room, rng: np.random.Generator, options: BevTraining) -> tuple[float, float]:
    """One augmented room through the network and the optimiser: (heatmap loss, regression loss)."""
    points, colors, centroids, extents = augment(room, rng, options.keep_min)
    grid = make_grid(points)
    x = torch.from_numpy(rasterise(points, colors, grid))[None]
    heat_t, reg_t, mask = (torch.from_numpy(a)[None] for a in encode_targets(grid, centroids, extents, room.class_ids))
    heat, reg = net(x)
    l_heat = focal_loss(heat, heat_t)
    l_reg = (torch.abs(reg - reg_t).sum(1) * mask).sum() / mask.sum().clamp(min=1)
    loss = l_heat + options.reg_weight * l_reg
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
    opt.step()
    return l_heat.item(), l_reg.item()


def initial_net(parent: bytes | None) -> BevNet:
    """The network a training starts from: the parent weights' (their bytes), or a fresh one."""
    if parent is None:
        return BevNet()
    return BevModel.from_state(torch.load(io.BytesIO(parent), map_location="cpu", weights_only=True)).net


def train(net: BevNet, train_rooms: list[Room], val_rooms: list[Room], options: BevTraining,
          rng: np.random.Generator, progress: bool = True) -> tuple[BevModel, list[dict]]:
    """Train ``net`` on ``train_rooms`` (``options.epochs`` passes, in an order drawn from ``rng``), logging
    the losses and, every ``eval_every`` epochs, the validation OMQ with raw scores; returns the model (not yet
    calibrated, at threshold ``THRESHOLDS[1]``) and one row per epoch."""
    net.train()
    opt = torch.optim.AdamW(net.parameters(), lr=options.lr, weight_decay=options.weight_decay)
    steps = options.epochs * len(train_rooms)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, options.lr, total_steps=steps, pct_start=0.05)
    model = BevModel(net, BevCalibration(), THRESHOLDS[1], {})
    start = time.perf_counter()
    history = []
    with tqdm(total=steps, desc="train", unit="step", disable=not progress) as bar:
        for epoch in range(options.epochs):
            net.train()
            losses = []
            for i in rng.permutation(len(train_rooms)):
                losses.append(train_step(net, opt, train_rooms[i], rng, options))
                sched.step()
                bar.update()
            heat, reg = np.mean(losses, axis=0)
            row = {"epoch": epoch, "heat": round(float(heat), 4), "reg": round(float(reg), 4),
                   "minutes": round((time.perf_counter() - start) / 60, 2)}
            if (epoch + 1) % options.eval_every == 0 or epoch == options.epochs - 1:
                net.eval()
                row["val_omq_raw"] = round(evaluate(model, val_rooms, detect_objects, labels="scores")["omq"], 4)
            history.append(row)
            log.info("epoch %d: heatmap loss %.4f, regression loss %.4f%s (%.1f min)", epoch, heat, reg,
                     f", validation OMQ (raw scores, threshold {model.threshold}) {row['val_omq_raw']:.4f}"
                     if "val_omq_raw" in row else "", row["minutes"])
    net.eval()
    return model, history


def room_detections(model: BevModel, room: Room, threshold: float) -> Detections:
    """The detections ``detect`` would decode on a room's budgeted map at peak ``threshold``."""
    model.threshold = threshold
    return model.predict(*budgeted(room.points, room.colors))[0]


def finish(model: BevModel, rooms: dict[str, list[Room]]) -> dict:
    """Fit the calibration on the validation rooms' detections (as ``model.predict`` gives them, flips
    included), pick the peak threshold by validation OMQ, and score the held-out rooms with calibrated and
    with raw labels; the model is left calibrated at that threshold."""
    dets = [room_detections(model, room, THRESHOLDS[0]) for room in rooms["val"]]
    targets = [omq_targets(r, d, raw_scores) for r, d in zip(rooms["val"], dets)]
    calibration, nll_before, nll_after = fit_calibration(dets, targets)
    model.calibration = calibration
    log.info("calibration %s: validation NLL %.4f -> %.4f over %d detections", calibration, nll_before, nll_after,
             sum(len(d) for d in dets))
    sweep = {}
    for threshold in THRESHOLDS:
        model.threshold = threshold
        sweep[threshold] = evaluate(model, rooms["val"], detect_objects)["omq"]
        log.info("validation OMQ at threshold %.2f: %.4f", threshold, sweep[threshold])
    model.threshold = max(sweep, key=sweep.get)
    return {"flips": model.flips, "threshold": model.threshold, "calibration": vars(calibration),
            "val_nll_raw": nll_before, "val_nll": nll_after, "val_omq_by_threshold": sweep,
            "held": evaluate(model, rooms["held"], detect_objects),
            "held_raw_scores": evaluate(model, rooms["held"], detect_objects, labels="scores")}


def results_text(s: dict) -> str:
    """The inference, calibration, threshold and held-out lines of a note (training or recalibration)."""
    cal, h, hr = s["calibration"], s["held"], s["held_raw_scores"]
    sweep = ", ".join(f"{t}: {v:.4f}" for t, v in s["val_omq_by_threshold"].items())
    flips = "averaged over the grid's four flips (`BevModel.flips`)" if s["flips"] else "one pass, no flips"
    return f"""- Inference: {flips}.
- Calibration on the validation rooms' detections (peak score >= {THRESHOLDS[0]}, labelled by OMQ's assignment):
  a = {cal['a']:.3f}, b = {cal['b']:.3f}, T = {cal['temperature']:.3f}; NLL {s['val_nll_raw']:.3f} with the raw
  scores -> {s['val_nll']:.3f}. Validation OMQ by peak threshold: {sweep}; kept **{s['threshold']}**.

## Held-out random rooms ({len(h['omq_per_room'])}, ground-truth poses, point budget {POINT_BUDGET:,}, as `detect` runs)

- calibrated labels (the default): **mean OMQ {h['omq']:.4f}**; TP {h['tp']}, FP {h['fp']}, FN {h['fn']} in all;
  {h['s_per_map']:.2f} s per map.
- raw scores (`detector.labels=scores`): mean OMQ {hr['omq']:.4f}; TP {hr['tp']}, FP {hr['fp']}, FN {hr['fn']}.
- per room (calibrated): {h['omq_per_room']}
"""


def render_note(out: Path, run: Run, rooms: RoomSet, splits: Splits, options: BevTraining, s: dict,
                history: list[dict], log_path: Path) -> str:
    """The ``.md`` note of a training: how the weights at ``out`` were made, and their scores ``s``."""
    tr, va, he = splits.train, splits.val, splits.held
    curve = "\n".join(f"| {h['epoch']} | {h['heat']:.4f} | {h['reg']:.4f} | {h.get('val_omq_raw', '')} | "
                      f"{h['minutes']} |" for h in history if (h["epoch"] + 1) % options.eval_every == 0
                      or h["epoch"] in (0, len(history) - 1))
    init = f"; started from the weights `{options.init}`, not at random" if options.init else ""
    return f"""# `{out.name}`: the `bev` detector's network

Made by `{run.command}` (`experiments/train_detector.py`; data {s['data_s']} s, training {s['train_s']} s =
{s['train_s'] / 60:.1f} min on one thread of the shared 2-core CPU, {s['s_per_step']} s a step). The log of that
run is `{log_path.name}`.

- Data: random rooms only, never the miniroom/house twins: train layout seeds {tr[0]}-{tr[-1]} ({s['train_rooms']}
  rooms), validation seeds {va[0]}-{va[-1]} ({s['val_rooms']} rooms: calibration and threshold), held-out seeds
  {he[0]}-{he[-1]} ({s['held_rooms']} rooms: these numbers only). Maps from `semmap.training.rooms.room_map`
  (active path, noisy Kinect-like sensor at 320x240 lifted at stride 1, one frame in {rooms.frame_step} fused
  with ground-truth poses into a 2 cm `WorldMap`, cached under `{rooms.cache}`; layouts
  {layout_text(rooms.layout)}). GT objects with fewer than {rooms.min_gt_points} map points in their box are not
  targets.
- Input: {len(CHANNELS)} channels on a {CELL * 100:.0f} cm grid (`semmap.detection.bev.CHANNELS`). Network:
  `BevNet`, widths {list(BevNet().widths)}, {sum(p.numel() for p in BevNet().parameters()):,} parameters, stored in
  float16.
- Training: {options.epochs} epochs x {s['train_rooms']} rooms = {s['steps']} steps of one freshly augmented room
  (rotation by k x 90 degrees, flips, xy shift up to 1 m, z shift up to 3 cm, {options.keep_min:.0%}-100% of the
  points kept, colour gain and offset); focal loss + {options.reg_weight} x L1 regression; AdamW lr {options.lr}
  (one cycle), weight decay {options.weight_decay}, torch and numpy seed {options.train_seed}{init}.
{results_text(s)}
## Training curve (mean losses over each epoch; validation OMQ with raw scores at peak threshold {THRESHOLDS[1]})

| epoch | heatmap loss | regression loss | validation OMQ | minutes |
|---:|---:|---:|---:|---:|
{curve}
"""
