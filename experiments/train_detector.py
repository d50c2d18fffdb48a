"""Train the learned map detector ``bev`` on random rooms (never a twin layout).

The rooms are the fused maps of ``experiments/train_geometric.py`` (its ``room_map``: the active path, the
Kinect-like noisy sensor, every ``--frame-step``-th frame fused with ground-truth poses; cached as
``<cache>/random_v<LAYOUT_VERSION>_<seed>.npz``, rendered when missing) with their layouts' ground truth
(``random_ground_truth``). A GT object with fewer than ``--min-gt-points`` map points inside its box was never
seen and is left out of the targets. Three disjoint seed ranges: ``--train-seeds`` for the network,
``--val-seeds`` to fit the calibration and pick the peak threshold, ``--held-seeds`` only to report.

Every step shows the network one training room, augmented afresh: a rotation by a multiple of 90 degrees and
flips (the boxes stay axis-aligned), an xy translation and a small z shift, a random share of the points kept
(``--keep-min``..1, as a point budget would), colour gain and offset. Loss: CenterNet's focal loss on the
heatmaps plus L1 on the box regression (``semmap.detection.bev.encode_targets``); AdamW with a one-cycle
(warm-up, then cosine) schedule, one thread. After training the calibration ``p(object) = sigmoid(a logit(s) + b)``,
``softmax(logit(h) / T)`` is fitted by maximum likelihood on the validation rooms' detections, each labelled as
OMQ's assignment sees it (the class of its GT object, or background), and the peak threshold with the best
mean validation OMQ is kept. The held-out rooms are then scored with OMQ as ``detect`` runs (point budget
500,000, calibrated labels), and the weights and their card (``card.json``, ``semmap.detection.models``) are
written to ``--out`` (default: the bundled model, ``semmap/data/models/bev/``), the note (``.md``) and the
training log to ``outputs/training/`` (``RUN_DIR``; a bundled model's note is kept in reports/training/notes/).
With ``--flips`` the calibration, the threshold and the
held-out scores are those of inference averaged over the grid's four flips (``BevModel.flips``, stored with
the weights; off by default, as in the bundled weights). ``--recalibrate`` trains nothing: it redoes that last
part for the weights at ``--out`` and appends to their note; ``--init`` starts the network from other weights,
a file or a git object ``REV:PATH`` (a longer schedule in two runs; the card names that parent).

    python experiments/train_detector.py                          # the bundled weights (about 1 h)
    python experiments/train_detector.py --epochs 2 --out /tmp/bev.pt    # a smoke run
    python experiments/train_detector.py --recalibrate [--flips]  # calibration and threshold again
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import logging
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import minimize
from tqdm import tqdm

from semmap.detection import DetectorConfig
from semmap.detection.base import OBJECT_CLASSES, finalise
from semmap.detection.bev import (CELL, CHANNELS, BevCalibration, BevModel, BevNet, Detections, bundled_weights_path,
                                  detect_objects, encode_targets, make_grid, rasterise, raw_scores)
from semmap.detection.models import write_card
from semmap.evaluation.omq import score_map
from semmap.sources.synthetic.random_scene import (LAYOUT_VERSION, RandomRoomConfig, class_counts, parse_room_config,
                                                   random_ground_truth)
from semmap.types import GroundTruthMap

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train_geometric import layout_text, parse_seeds, room_map  # noqa: E402  (experiments/ is not a package)

log = logging.getLogger("train_detector")

#: The pipeline's default ``mapping.point_budget``: held-out and validation maps are thinned to it, as detect is.
POINT_BUDGET = 500_000
#: Peak thresholds tried on the validation rooms; candidates for the calibration fit are taken at the lowest.
THRESHOLDS = (0.03, 0.05, 0.08, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)
#: Where a run's log and note go: outside the package, so only weights and cards are bundled.
RUN_DIR = Path("outputs/training")


@dataclass
class Room:
    """A random room's fused map and the GT boxes that were seen (targets), with its whole ground truth."""

    seed: int
    points: np.ndarray
    colors: np.ndarray
    centroids: np.ndarray
    extents: np.ndarray
    class_ids: np.ndarray
    gt: GroundTruthMap


def load_room(seed: int, args) -> Room:
    """Room ``seed``'s map (``room_map``: cached or rendered) and its ground truth, the unseen objects marked."""
    points, colors, _ = room_map(seed, args.cache, args.frame_step, args.layout)
    gt = random_ground_truth(seed, args.layout)
    lo, hi = gt.centroids - gt.extents / 2 - 0.02, gt.centroids + gt.extents / 2 + 0.02
    seen = np.array([np.count_nonzero(np.all((points >= a) & (points <= b), axis=1)) >= args.min_gt_points
                     for a, b in zip(lo, hi)], bool).reshape(len(gt))
    ids = np.array([OBJECT_CLASSES.index(c) for c in gt.classes], int).reshape(len(gt))
    return Room(seed, points.astype(np.float32), np.round(colors * 255).astype(np.uint8), gt.centroids[seen],
                gt.extents[seen], ids[seen], gt)


def budgeted(points: np.ndarray, colors: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """What ``WorldMap.budgeted_points`` hands ``detect``: at most ``POINT_BUDGET`` points, drawn by ``seed``."""
    points, colors = points.astype(float), colors.astype(float) / 255.0
    if len(points) <= POINT_BUDGET:
        return points, colors
    keep = np.sort(np.random.default_rng(seed).choice(len(points), POINT_BUDGET, replace=False))
    return points[keep], colors[keep]


def augment(room: Room, rng: np.random.Generator, keep_min: float):
    """One augmented view of a room: points, colours (0..1), box centroids and extents (module docstring)."""
    keep = rng.random(len(room.points), dtype=np.float32) < rng.uniform(keep_min, 1.0)
    p = room.points[keep]
    col = room.colors[keep].astype(np.float32) / 255.0
    c, e = room.centroids.copy(), room.extents.copy()
    for _ in range(int(rng.integers(4))):         # rotate by 90 degrees: (x, y) -> (-y, x), extents swap
        p[:, :2] = np.column_stack([-p[:, 1], p[:, 0]])
        c[:, :2] = np.column_stack([-c[:, 1], c[:, 0]])
        e[:, :2] = e[:, [1, 0]]
    for axis in (0, 1):
        if rng.random() < 0.5:
            p[:, axis], c[:, axis] = -p[:, axis], -c[:, axis]
    shift = np.r_[rng.uniform(-1.0, 1.0, 2), rng.uniform(-0.03, 0.03)].astype(np.float32)
    p, c = p + shift, c + shift
    gain = (rng.uniform(0.8, 1.2, 3) * rng.uniform(0.85, 1.15)).astype(np.float32)
    col = np.clip(col * gain + rng.uniform(-0.05, 0.05, 3).astype(np.float32), 0, 1)
    return p, col, c, e


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss (alpha 2, beta 4), normalised by the number of centres."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target >= 1.0
    pos_loss = -(torch.log(p) * (1 - p) ** 2)[pos].sum()
    neg_loss = -(torch.log(1 - p) * p ** 2 * (1 - target) ** 4)[~pos].sum()
    return (pos_loss + neg_loss) / pos.sum().clamp(min=1)


def train_step(net, opt, room: Room, rng, args) -> tuple[float, float]:
    """One augmented room through the network and the optimiser: (heatmap loss, regression loss)."""
    points, colors, centroids, extents = augment(room, rng, args.keep_min)
    grid = make_grid(points)
    x = torch.from_numpy(rasterise(points, colors, grid))[None]
    heat_t, reg_t, mask = (torch.from_numpy(a)[None] for a in encode_targets(grid, centroids, extents, room.class_ids))
    heat, reg = net(x)
    l_heat = focal_loss(heat, heat_t)
    l_reg = (torch.abs(reg - reg_t).sum(1) * mask).sum() / mask.sum().clamp(min=1)
    loss = l_heat + args.reg_weight * l_reg
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
    opt.step()
    return l_heat.item(), l_reg.item()


def room_detections(model: BevModel, room: Room, threshold: float) -> Detections:
    """The detections ``detect`` would decode on a room's budgeted map at peak ``threshold``."""
    model.threshold = threshold
    return model.predict(*budgeted(room.points, room.colors))[0]


def omq_of(room: Room, det: Detections, probs: np.ndarray):
    """OMQ's scores of one room's detections with the given (N, 30) class probabilities."""
    return score_map(room.gt, finalise(DetectorConfig(name="bev"), det.centroids, det.extents, probs))


def omq_targets(room: Room, det: Detections) -> np.ndarray:
    """Each detection's class as OMQ's assignment (on raw scores) sees it: its GT object's, or -1 (background)."""
    per_object = omq_of(room, det, raw_scores(det)).per_object
    targets = np.full(len(det), -1)
    tp = per_object[(per_object["kind"] == "gt") & (per_object["status"] == "TP")]
    for proposal, cls in zip(tp["proposal"], tp["gt_class"]):
        targets[int(proposal)] = OBJECT_CLASSES.index(cls)
    return targets


def fit_calibration(dets: list[Detections], targets: list[np.ndarray]) -> tuple[BevCalibration, float, float]:
    """Maximum-likelihood (a, b, T) over the detections (target class or background); with the NLL before/after."""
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


def evaluate(model, rooms: list[Room], labels: str = "calibrated", detect=detect_objects) -> dict:
    """Mean OMQ and summed TP/FP/FN of a detector's ``detect`` on the rooms, with seconds per map.

    ``model`` and ``detect`` are a learned detector's model and its ``detect_objects`` (bev's by default).
    """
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


def add_room_arguments(parser: argparse.ArgumentParser, out: Path) -> None:
    """The options every learned detector's training shares: room seeds, the room cache, the weights file."""
    parser.add_argument("--train-seeds", type=parse_seeds, default=parse_seeds("1000-1299"))
    parser.add_argument("--val-seeds", type=parse_seeds, default=parse_seeds("1300-1319"))
    parser.add_argument("--held-seeds", type=parse_seeds, default=parse_seeds("5000-5014"))
    parser.add_argument("--cache", type=Path, default=Path("outputs/geometric_rooms"))
    parser.add_argument("--out", type=Path, default=out)
    parser.add_argument("--frame-step", type=int, default=3, help="fuse every n-th frame (rooms not cached)")
    parser.add_argument("--min-gt-points", type=int, default=10)
    parser.add_argument("--layout", action="append", default=[], metavar="KEY=VALUE",
                        help="a RandomRoomConfig field for the random rooms (repeatable; default: the defaults)")


def start_run(parser: argparse.ArgumentParser, argv: list[str] | None, script: str,
              append_log: str | None = None) -> tuple[argparse.Namespace, str, Path, np.random.Generator]:
    """Parse the options, refuse overlapping seed sets, log to ``<out>_train.log`` beside the weights, seed
    torch and numpy from ``--train-seed`` on one thread (the log is appended to when the boolean option
    named ``append_log`` is set: a re-run that only re-evaluates); returns the options, the command line, the log's path
    and the numpy generator."""
    args = parser.parse_args(argv)
    train_s, val_s, held_s = set(args.train_seeds), set(args.val_seeds), set(args.held_seeds)
    if train_s & (val_s | held_s) or val_s & held_s:
        parser.error("train, validation and held-out seeds overlap")
    try:
        args.layout = parse_room_config(args.layout)
    except ValueError as err:
        parser.error(str(err))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    RUN_DIR.mkdir(parents=True, exist_ok=True)
    log_path = RUN_DIR / f"{args.out.stem}_train.log"
    mode = "a" if append_log and getattr(args, append_log) else "w"
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        handlers=[logging.StreamHandler(sys.stderr),
                                  logging.FileHandler(log_path, mode=mode)])
    command = " ".join([f"python experiments/{script}", *(argv if argv is not None else sys.argv[1:])])
    log.info("%s", command)
    torch.set_num_threads(1)
    torch.manual_seed(args.train_seed)
    return args, command, log_path, np.random.default_rng(args.train_seed)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--detector", default="bev", choices=["bev"])
    add_room_arguments(parser, bundled_weights_path())
    parser.add_argument("--epochs", type=int, default=25, help="passes over the training rooms")
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--weight-decay", type=float, default=1e-4)
    parser.add_argument("--reg-weight", type=float, default=1.0)
    parser.add_argument("--keep-min", type=float, default=0.3, help="smallest share of points kept per step")
    parser.add_argument("--eval-every", type=int, default=10, help="epochs between validation OMQs")
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--flips", action=argparse.BooleanOptionalAction, default=False,
                        help="average the network over the grid's four flips at inference (calibrated that way; "
                             "off by default: up to 4x the time for +0.01 on the twins)")
    parser.add_argument("--init", default=None, metavar="FILE|REV:PATH",
                        help="start from these weights (a file or a git object) instead of at random")
    parser.add_argument("--recalibrate", action="store_true",
                        help="no training: redo flips, calibration, threshold and evaluation of the weights at --out")
    parser.add_argument("--no-progress", action="store_true")
    args, command, log_path, rng = start_run(parser, argv, "train_detector.py", append_log="recalibrate")

    start = time.perf_counter()
    splits = (("val", args.val_seeds), ("held", args.held_seeds)) + ((("train", args.train_seeds),)
                                                                      if not args.recalibrate else ())
    rooms = {name: [load_room(s, args) for s in tqdm(seeds, desc=f"{name} rooms", disable=args.no_progress)]
             for name, seeds in splits}
    if args.recalibrate:
        model = BevModel.load(args.out)
        model.flips = args.flips
        post = finish(model, rooms)
        log.info("summary %s", json.dumps(post))
        save_recalibrated(model, args.out, command, post, results_text(post), "bev")
        return 0
    t_data = time.perf_counter() - start
    train = rooms["train"]
    log.info("rooms: %s; %d seen GT objects in the training rooms (of %d); data in %.0f s",
             {k: len(v) for k, v in rooms.items()}, sum(len(r.class_ids) for r in train),
             sum(len(r.gt) for r in train), t_data)

    parent = read_parent(args.init) if args.init else None
    net = BevModel.from_state(torch.load(io.BytesIO(parent), map_location="cpu", weights_only=True)).net \
        if parent is not None else BevNet()
    net.train()
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    steps = args.epochs * len(train)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, args.lr, total_steps=steps, pct_start=0.05)
    model = BevModel(net, BevCalibration(), THRESHOLDS[1], {})
    start = time.perf_counter()
    history = []
    with tqdm(total=steps, desc="train", unit="step", disable=args.no_progress) as bar:
        for epoch in range(args.epochs):
            net.train()
            losses = []
            for i in rng.permutation(len(train)):
                losses.append(train_step(net, opt, train[i], rng, args))
                sched.step()
                bar.update()
            heat, reg = np.mean(losses, axis=0)
            row = {"epoch": epoch, "heat": round(float(heat), 4), "reg": round(float(reg), 4),
                   "minutes": round((time.perf_counter() - start) / 60, 2)}
            if (epoch + 1) % args.eval_every == 0 or epoch == args.epochs - 1:
                net.eval()
                row["val_omq_raw"] = round(evaluate(model, rooms["val"], labels="scores")["omq"], 4)
            history.append(row)
            log.info("epoch %d: heatmap loss %.4f, regression loss %.4f%s (%.1f min)", epoch, heat, reg,
                     f", validation OMQ (raw scores, threshold {model.threshold}) {row['val_omq_raw']:.4f}"
                     if "val_omq_raw" in row else "", row["minutes"])
    t_train = time.perf_counter() - start
    net.eval()
    model.flips = args.flips
    post = finish(model, rooms)
    summary = {"train_rooms": len(train), "val_rooms": len(rooms["val"]), "held_rooms": len(rooms["held"]),
               "steps": steps, "data_s": round(t_data), "train_s": round(t_train),
               "s_per_step": round(t_train / steps, 3), **post}
    log.info("summary %s", json.dumps(summary))
    model.provenance = {"command": command, "train_seeds": f"{args.train_seeds[0]}-{args.train_seeds[-1]}",
                        "epochs": args.epochs, "held_omq": post["held"]["omq"],
                        **({"init": str(args.init)} if args.init else {})}
    card = card_fields(args, command, post["held"], parent, validation=validation_fields(post))
    save_trained(model, args.out, render_note(args, command, summary, history, log_path), "bev", card)
    return 0


def git_commit() -> str | None:
    """The short hash of the checkout's HEAD (``+`` appended when it has changes), or None outside git."""
    run = [subprocess.run(cmd, capture_output=True, text=True) for cmd in
           (["git", "rev-parse", "--short", "HEAD"], ["git", "status", "--porcelain", "--untracked-files=no"])]
    if run[0].returncode:
        return None
    return run[0].stdout.strip() + ("+" if run[1].stdout.strip() else "")


def read_parent(spec: str) -> bytes:
    """The bytes of the weights ``spec``: a file, or a git object ``REV:PATH`` (so a card's command names its
    parent without a machine path)."""
    if Path(spec).is_file():
        return Path(spec).read_bytes()
    result = subprocess.run(["git", "show", spec], capture_output=True)
    if result.returncode:
        raise SystemExit(f"--init {spec}: neither a file nor a git object ({result.stderr.decode().strip()})")
    return result.stdout


def counted_prior(seeds: list[int], layout: RandomRoomConfig) -> dict:
    """A card's ``class_prior`` for a model trained on the random layouts ``seeds`` (a contiguous range)."""
    return {"kind": "counts", "layout_version": LAYOUT_VERSION, "layout": layout_fields(layout),
            "seeds": [seeds[0], seeds[-1]], "counts": class_counts(seeds, layout)}


def layout_fields(layout: RandomRoomConfig) -> dict:
    """The ``RandomRoomConfig`` fields that differ from the defaults (a card's layout settings)."""
    default = RandomRoomConfig()
    return {k: getattr(layout, k) for k in vars(default) if getattr(layout, k) != getattr(default, k)}


def card_fields(args, command: str, held: dict | None, parent: bytes | None = None, prior: bool = True,
                **extra) -> dict:
    """The card of weights trained on the random rooms of ``args`` (``semmap.detection.models.REQUIRED_FIELDS``
    but the name, file and hash): ``held`` the held-out scores, ``parent`` the bytes of the weights it started
    from, ``prior`` whether its class prior is its training layouts' counts (else none)."""
    commit = git_commit()
    seeds = {f"{split}_seeds": [getattr(args, f"{split}_seeds")[0], getattr(args, f"{split}_seeds")[-1]]
             for split in ("train", "val", "held") if getattr(args, f"{split}_seeds", None)}
    return {"parent": hashlib.sha256(parent).hexdigest() if parent is not None else None,
            "parent_source": str(args.init) if parent is not None else None, "commit": commit,
            "training_data": {"kind": "random_rooms", "layout_version": LAYOUT_VERSION,
                              "layout": layout_fields(args.layout), **seeds,
                              **{k: getattr(args, k) for k in ("frame_step", "min_gt_points") if hasattr(args, k)}},
            "seeds": {"train_seed": args.train_seed}, "command": command,
            "held_out": {"measured_at": commit, **held} if held is not None else None,
            "class_prior": counted_prior(args.train_seeds, args.layout) if prior else None, **extra}


def validation_fields(post: dict) -> dict:
    """A card's ``validation``: what ``finish`` fitted on the validation rooms."""
    return {k: post[k] for k in ("flips", "threshold", "calibration", "val_nll_raw", "val_nll") if k in post}


def save_trained(model, out: Path, note: str, name: str, card: dict) -> None:
    """Write a learned detector's weights to ``out`` with their ``card`` beside them, and its note to
    ``RUN_DIR``."""
    model.save(out)
    log.info("wrote %s (%d bytes)", out, out.stat().st_size)
    write_card(out, name, **card)
    note_path = RUN_DIR / f"{out.stem}.md"
    note_path.write_text(note)
    log.info("wrote %s", note_path)


def save_recalibrated(model, out: Path, command: str, post: dict, results: str, name: str) -> None:
    """Write recalibrated weights to ``out``, their card updated (the command, held-out scores and validation
    fits of the recalibration), and append a section with ``results`` to their note."""
    from semmap.detection.models import card_beside

    model.provenance = {**model.provenance, "recalibrated": command, "held_omq": post["held"]["omq"]}
    card = {k: v for k, v in (card_beside(out) or {}).items() if k not in ("name", "file", "sha256")}
    commit = git_commit()
    card.update(recalibrated={"command": command, "commit": commit}, validation=validation_fields(post),
                held_out={"measured_at": commit, **post["held"]})
    for key in ("parent", "parent_source", "commit", "training_data", "seeds", "command", "class_prior"):
        card.setdefault(key, None)
    note = RUN_DIR / f"{out.stem}.md"
    before = note.read_text() if note.exists() else ""
    save_trained(model, out, before + f"\n## Recalibrated by `{command}`\n\n{results}", name, card)


def finish(model: BevModel, rooms: dict[str, list[Room]]) -> dict:
    """Fit the calibration on the validation rooms' detections (as ``model.predict`` gives them, flips
    included), pick the peak threshold by validation OMQ, and score the held-out rooms with calibrated and
    with raw labels; the model is left calibrated at that threshold."""
    dets = [room_detections(model, room, THRESHOLDS[0]) for room in rooms["val"]]
    calibration, nll_before, nll_after = fit_calibration(dets, [omq_targets(r, d) for r, d in zip(rooms["val"], dets)])
    model.calibration = calibration
    log.info("calibration %s: validation NLL %.4f -> %.4f over %d detections", calibration, nll_before, nll_after,
             sum(len(d) for d in dets))
    sweep = {}
    for threshold in THRESHOLDS:
        model.threshold = threshold
        sweep[threshold] = evaluate(model, rooms["val"])["omq"]
        log.info("validation OMQ at threshold %.2f: %.4f", threshold, sweep[threshold])
    model.threshold = max(sweep, key=sweep.get)
    return {"flips": model.flips, "threshold": model.threshold, "calibration": vars(calibration),
            "val_nll_raw": nll_before, "val_nll": nll_after, "val_omq_by_threshold": sweep,
            "held": evaluate(model, rooms["held"]), "held_raw_scores": evaluate(model, rooms["held"], labels="scores")}


def results_text(s: dict) -> str:
    """The inference, calibration, threshold and held-out lines of a note (training or ``--recalibrate``)."""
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


def render_note(args, command: str, s: dict, history: list[dict], log_path: Path) -> str:
    """The ``.md`` note written beside the weights."""
    tr, va, he = args.train_seeds, args.val_seeds, args.held_seeds
    curve = "\n".join(f"| {h['epoch']} | {h['heat']:.4f} | {h['reg']:.4f} | {h.get('val_omq_raw', '')} | "
                      f"{h['minutes']} |" for h in history if (h["epoch"] + 1) % args.eval_every == 0
                      or h["epoch"] in (0, len(history) - 1))
    init = f"; started from the weights `{args.init}`, not at random" if args.init else ""
    return f"""# `{args.out.name}`: the `bev` detector's network

Made by `{command}` (`experiments/train_detector.py`; data {s['data_s']} s, training {s['train_s']} s =
{s['train_s'] / 60:.1f} min on one thread of the shared 2-core CPU, {s['s_per_step']} s a step). The log of that
run is `{log_path.name}`.

- Data: random rooms only, never the miniroom/house twins: train layout seeds {tr[0]}-{tr[-1]} ({s['train_rooms']}
  rooms), validation seeds {va[0]}-{va[-1]} ({s['val_rooms']} rooms: calibration and threshold), held-out seeds
  {he[0]}-{he[-1]} ({s['held_rooms']} rooms: these numbers only). Maps from `train_geometric.room_map` (active path,
  noisy Kinect-like sensor at 320x240 lifted at stride 1, one frame in {args.frame_step} fused with ground-truth
  poses into a 2 cm `WorldMap`, cached under `{args.cache}`; layouts {layout_text(args.layout)}). GT objects with
  fewer than {args.min_gt_points} map points in their box are not targets.
- Input: {len(CHANNELS)} channels on a {CELL * 100:.0f} cm grid (`semmap.detection.bev.CHANNELS`). Network:
  `BevNet`, widths {list(BevNet().widths)}, {sum(p.numel() for p in BevNet().parameters()):,} parameters, stored in
  float16.
- Training: {args.epochs} epochs x {s['train_rooms']} rooms = {s['steps']} steps of one freshly augmented room
  (rotation by k x 90 degrees, flips, xy shift up to 1 m, z shift up to 3 cm, {args.keep_min:.0%}-100% of the
  points kept, colour gain and offset); focal loss + {args.reg_weight} x L1 regression; AdamW lr {args.lr} (one
  cycle), weight decay {args.weight_decay}, torch and numpy seed {args.train_seed}{init}.
{results_text(s)}
## Training curve (mean losses over each epoch; validation OMQ with raw scores at peak threshold {THRESHOLDS[1]})

| epoch | heatmap loss | regression loss | validation OMQ | minutes |
|---:|---:|---:|---:|---:|
{curve}
"""


if __name__ == "__main__":
    raise SystemExit(main())
