"""Train the ``geometric`` detector's cluster classifier on random rooms (never a twin layout).

For every layout seed a random room (``semmap.sources.synthetic.random_scene``) is rendered along the active
path with the Kinect-like noisy sensor and fused with ground-truth poses into a ``WorldMap``, as the pipeline
would: every ``--frame-step``-th frame. To save time the camera renders at 320x240 (half focal length) and the
map lifts every pixel (``stride=1``), which gives the same pixel rays as the pipeline's 640x480 at stride 2.
Each map is cached as ``<cache>/random_<layout_key>_<seed>.npz`` (points, colours; ``v<LAYOUT_VERSION>`` for the
default layouts, a digest appended for others), so reruns only retrain and a change of the random layouts never
reads a stale map. ``--layout KEY=VALUE`` (repeatable) sets a field of ``RandomRoomConfig`` for the training
and held-out rooms alike, e.g. ``--layout benchbot_class_share=0.5``.

The rooms' clouds go through exactly ``detect``'s segmentation (``semmap.detection.geometric.segment``); each
cluster is labelled with the class of the GT box its cuboid overlaps most (3D IoU above ``--label-iou``), else
"not an object". An MLP (torch) is trained on the training rooms' clusters, its temperature is fitted on the
held-out rooms (minimum NLL), the held-out accuracy and per-class table are printed, and the weights (numpy
arrays, ``.npz``) and their card (``card.json``) are written to ``--out`` (default: the bundled model,
``semmap/data/models/geometric/``), the note (``.md``) to ``outputs/training/``.

    python experiments/train_geometric.py                        # default seeds, writes the bundled weights
    python experiments/train_geometric.py --bench                # time segmentation (grid vs DBSCAN) on a room
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from semmap.detection.base import OBJECT_CLASSES
from semmap.detection.geometric import (CLASSIFIER_LABELS, CLUSTER_VOXEL, FEATURE_NAMES, NON_OBJECT, WHOLE,
                                        GeometricClassifier, bundled_weights_path, cluster_points, find_structure,
                                        segment)
from semmap.evaluation.omq import box_overlaps
from semmap.mapping import MappingConfig, WorldMap
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.random_scene import (RandomRoomConfig, layout_key, parse_room_config,
                                                   random_ground_truth)
from semmap.sources.synthetic.render import SensorConfig

log = logging.getLogger("train_geometric")

#: Half of the default 640x480 camera: with map stride 1 the same rays as 640x480 at stride 2.
HALF_SENSOR = SensorConfig(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)


def parse_seeds(text: str) -> list[int]:
    """``1000-1059`` or ``1,2,5-7`` -> a list of seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            seeds.extend(range(int(a), int(b) + 1))
        elif part:
            seeds.append(int(part))
    return seeds


def room_map(seed: int, cache: Path, frame_step: int,
             layout: RandomRoomConfig | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """The fused map points and colours of random room ``seed`` of ``layout`` (rendered once, then read from
    ``cache``), and the seconds spent rendering and fusing it now (0 when it came from the cache)."""
    layout = layout or RandomRoomConfig()
    file = cache / f"random_{layout_key(layout)}_{seed:05d}.npz"
    if file.exists():
        with np.load(file) as data:
            return data["points"].astype(float), data["colors"].astype(float) / 255.0, 0.0
    start = time.perf_counter()
    source = open_source(SceneSpec(name=f"random_{seed}", kind="random", layout_seed=seed, random_room=layout),
                         sensor=HALF_SENSOR, seed=seed)
    world = WorldMap(MappingConfig(stride=1))
    for i in range(0, source.n_frames, frame_step):
        frame = source.frame(i)
        world.integrate(frame, frame.pose_gt)
    points, colors = world.points()
    cache.mkdir(parents=True, exist_ok=True)
    tmp = file.with_name(f".{file.stem}.tmp.npz")
    np.savez(tmp, points=points.astype(np.float32), colors=np.round(colors * 255).astype(np.uint8))
    tmp.replace(file)
    return points, colors, time.perf_counter() - start


@dataclass
class Room:
    """One room's candidates: features, labels, and what is needed to score ``detect``'s selection with OMQ."""

    seed: int
    features: np.ndarray
    labels: np.ndarray
    centroids: np.ndarray
    extents: np.ndarray
    parent: np.ndarray
    role: np.ndarray
    stats: dict


def room_candidates(seed: int, args) -> Room:
    """Segment random room ``seed`` as ``detect`` does and label each candidate by the GT box it overlaps most."""
    points, colors, render_s = room_map(seed, args.cache, args.frame_step, args.layout)
    gt = random_ground_truth(seed, args.layout)
    seg = segment(points, colors, args.min_points, args.bound_percentile, seed=0)
    labels = np.full(len(seg), CLASSIFIER_LABELS.index(NON_OBJECT))
    best_gt_iou = np.zeros(len(gt))
    if len(seg) and len(gt):
        _, iou = box_overlaps(gt.centroids, gt.extents, seg.centroids, seg.extents)
        best = iou.argmax(0)
        hit = iou[best, np.arange(iou.shape[1])] > args.label_iou
        labels[hit] = [CLASSIFIER_LABELS.index(gt.classes[g]) for g in best[hit]]
        best_gt_iou = iou.max(1)
    stats = {"seed": seed, "points": len(points), "candidates": len(seg), "clusters": int(np.sum(seg.role == WHOLE)),
             "gt": len(gt), "gt_found": int(np.sum(best_gt_iou > args.label_iou)), "render_s": render_s}
    return Room(seed, seg.features, labels, seg.centroids, seg.extents, seg.parent, seg.role, stats)


def collect(seeds: list[int], args, desc: str) -> list[Room]:
    return [room_candidates(seed, args) for seed in tqdm(seeds, desc=desc, unit="room", disable=args.no_progress)]


def held_out_omq(rooms: list[Room], clf, layout: RandomRoomConfig) -> dict:
    """OMQ of ``detect``'s output (selection included) on the held-out random rooms, summed over rooms."""
    from semmap.detection import DetectorConfig
    from semmap.detection.base import finalise
    from semmap.detection.geometric import Segmentation, select_candidates
    from semmap.evaluation.omq import ClassVocabulary, score_map

    omqs, tp, fp, fn = [], 0, 0, 0
    for room in rooms:
        gt = random_ground_truth(room.seed, layout)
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


# --- training ---------------------------------------------------------------------------------------------
def train_mlp(x: np.ndarray, y: np.ndarray, args) -> dict[str, np.ndarray]:
    """Train the MLP (torch, CPU) and return its arrays (without the temperature)."""
    import torch

    torch.manual_seed(args.train_seed)
    torch.set_num_threads(1)
    mean, std = x.mean(0), x.std(0) + 1e-6
    xt = torch.tensor((x - mean) / std, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.long)
    k = len(CLASSIFIER_LABELS)
    sizes = [x.shape[1], *([args.hidden] * args.layers), k]
    mods: list = []
    for i in range(len(sizes) - 1):
        mods.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            mods += [torch.nn.ReLU(), torch.nn.Dropout(args.dropout)]
    net = torch.nn.Sequential(*mods)
    # Rare classes are weighted up (square root of inverse frequency), so the MLP does not drop them outright.
    counts = np.bincount(y, minlength=k).astype(float)
    weight = np.where(counts > 0, (counts.max() / np.maximum(counts, 1)) ** 0.5, 0.0)
    loss_fn = torch.nn.CrossEntropyLoss(weight=torch.tensor(weight / weight[y].mean(), dtype=torch.float32))
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, args.epochs)
    gen = torch.Generator().manual_seed(args.train_seed)
    for epoch in range(args.epochs):
        net.train()
        order = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for start in range(0, len(xt), args.batch):
            idx = order[start:start + args.batch]
            opt.zero_grad()
            loss = loss_fn(net(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        if epoch % max(args.epochs // 5, 1) == 0 or epoch == args.epochs - 1:
            log.info("epoch %d: train loss %.3f", epoch, total / len(xt))
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    arrays = {"feature_mean": mean, "feature_std": std, "n_layers": np.array(len(linears))}
    for i, lin in enumerate(linears):
        arrays[f"w{i}"] = lin.weight.detach().numpy().T.astype(np.float32)
        arrays[f"b{i}"] = lin.bias.detach().numpy().astype(np.float32)
    return arrays


def fit_temperature(logits: np.ndarray, y: np.ndarray) -> float:
    """The temperature minimising the NLL of ``softmax(logits / T)`` (bounded scalar search)."""
    from scipy.optimize import minimize_scalar

    def nll(log_t: float) -> float:
        z = logits / np.exp(log_t)
        z = z - z.max(1, keepdims=True)
        return float(np.mean(np.log(np.exp(z).sum(1)) - z[np.arange(len(y)), y]))

    return float(np.exp(minimize_scalar(nll, bounds=(np.log(0.05), np.log(20.0)), method="bounded").x))


def nll_of(probs: np.ndarray, y: np.ndarray) -> float:
    return float(-np.mean(np.log(np.maximum(probs[np.arange(len(y)), y], 1e-12))))


def class_table(y_train: np.ndarray, y_held: np.ndarray, pred: np.ndarray) -> str:
    lines = [f"| {'class':<14} | train | held-out | held-out correct |", "|---|---:|---:|---:|"]
    k = len(CLASSIFIER_LABELS)
    tr, he = np.bincount(y_train, minlength=k), np.bincount(y_held, minlength=k)
    ok = np.bincount(y_held[pred == y_held], minlength=k)
    for i, name in enumerate(CLASSIFIER_LABELS):
        lines.append(f"| {name:<14} | {tr[i]} | {he[i]} | {ok[i]} |")
    return "\n".join(lines)


def bench(args) -> None:
    """Time structure removal and grid clustering against Open3D DBSCAN on one cached room."""
    import open3d as o3d

    points, colors, _ = room_map(args.train_seeds[0], args.cache, args.frame_step, args.layout)
    start = time.perf_counter()
    structure = find_structure(points)
    t_struct = time.perf_counter() - start
    rest = points[structure.keep]
    start = time.perf_counter()
    labels = cluster_points(rest)
    t_grid = time.perf_counter() - start
    start = time.perf_counter()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(rest))
    db = np.asarray(pcd.cluster_dbscan(eps=CLUSTER_VOXEL * np.sqrt(3), min_points=1))
    t_db = time.perf_counter() - start
    start = time.perf_counter()
    seg = segment(points, colors, args.min_points, args.bound_percentile)
    t_seg = time.perf_counter() - start
    print(f"{len(points)} points, {len(rest)} after structure removal ({t_struct:.2f} s)")
    print(f"grid components: {labels.max() + 1} in {t_grid:.3f} s; DBSCAN eps={CLUSTER_VOXEL * np.sqrt(3):.3f}: "
          f"{db.max() + 1} in {t_db:.2f} s")
    print(f"full segmentation: {int(np.sum(seg.role == WHOLE))} clusters, {len(seg)} candidates in {t_seg:.2f} s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    # The defaults were chosen by the held-out rooms' OMQ (2026-12-15, reports/training.md, "geometric's
    # classifier"): 300 training rooms instead of 75 (0.420 -> 0.436), a cluster labelled an object from IoU
    # 0.15 instead of 0.25 (0.440), an MLP of 3 layers of 256 instead of 2 of 128 (0.448).
    parser.add_argument("--train-seeds", type=parse_seeds, default=parse_seeds("1000-1299"))
    parser.add_argument("--held-seeds", type=parse_seeds, default=parse_seeds("5000-5014"))
    parser.add_argument("--cache", type=Path, default=Path("outputs/geometric_rooms"))
    parser.add_argument("--out", type=Path, default=bundled_weights_path())
    parser.add_argument("--layout", action="append", default=[], metavar="KEY=VALUE",
                        help="a RandomRoomConfig field for the random rooms (repeatable; default: the defaults)")
    parser.add_argument("--frame-step", type=int, default=3, help="fuse every n-th frame of the active path")
    parser.add_argument("--label-iou", type=float, default=0.15)
    parser.add_argument("--min-points", type=int, default=30)
    parser.add_argument("--bound-percentile", type=float, default=1.0)
    parser.add_argument("--hidden", type=int, default=256)
    parser.add_argument("--layers", type=int, default=3)
    parser.add_argument("--dropout", type=float, default=0.3)
    parser.add_argument("--epochs", type=int, default=100)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--lr", type=float, default=3e-3)
    parser.add_argument("--weight-decay", type=float, default=1e-2)
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--bench", action="store_true", help="only time the segmentation on the first room")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        stream=sys.stderr)
    if set(args.train_seeds) & set(args.held_seeds):
        parser.error("train and held-out seeds overlap")
    try:
        args.layout = parse_room_config(args.layout)
    except ValueError as err:
        parser.error(str(err))
    if args.bench:
        bench(args)
        return 0
    start = time.perf_counter()
    train = collect(args.train_seeds, args, "train rooms")
    held = collect(args.held_seeds, args, "held-out rooms")
    t_data = time.perf_counter() - start
    x_tr, y_tr = np.concatenate([r.features for r in train]), np.concatenate([r.labels for r in train])
    x_he, y_he = np.concatenate([r.features for r in held]), np.concatenate([r.labels for r in held])
    log.info("%d train candidates (%d rooms), %d held-out candidates (%d rooms), data in %.0f s", len(y_tr),
             len(train), len(y_he), len(held), t_data)
    start = time.perf_counter()
    arrays = train_mlp(x_tr, y_tr, args)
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
    acc_tr, acc_he = float(np.mean(p_tr.argmax(1) == y_tr)), float(np.mean(pred == y_he))
    obj = y_he != non
    acc_obj = float(np.mean(pred[obj] == y_he[obj])) if obj.any() else float("nan")
    is_obj_acc = float(np.mean((pred != non) == obj))
    summary = {
        "train_rooms": len(train), "held_rooms": len(held), "train_candidates": len(y_tr),
        "held_candidates": len(y_he), "train_accuracy": acc_tr, "held_accuracy": acc_he,
        "held_accuracy_objects": acc_obj, "held_object_vs_not_accuracy": is_obj_acc, "temperature": temperature,
        "held_nll_t1": nll_of(raw_clf.probabilities(x_he), y_he), "held_nll": nll_of(p_he, y_he),
        "held_gt_found": sum(r.stats["gt_found"] for r in held), "held_gt": sum(r.stats["gt"] for r in held),
        **held_out_omq(held, clf, args.layout), "data_s": round(t_data), "train_s": round(t_train),
        "render_s": round(sum(r.stats["render_s"] for r in train + held)),
        "rendered_rooms": sum(r.stats["render_s"] > 0 for r in train + held),
    }
    table = class_table(y_tr, y_he, pred)
    print(json.dumps(summary, indent=1))
    print(table)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **{k: (v.astype(np.float32) if v.dtype == np.float64 else v)
                                     for k, v in arrays.items()})
    log.info("wrote %s (%d bytes)", args.out, args.out.stat().st_size)
    from train_detector import RUN_DIR, card_fields  # noqa: E402  (it imports this module)
    from semmap.detection.models import write_card

    held = {"omq": summary["held_omq_mean"], "tp": summary["held_tp"], "fp": summary["held_fp"],
            "fn": summary["held_fn"], "accuracy": acc_he, "object_accuracy": acc_obj, "object_vs_not": is_obj_acc}
    write_card(args.out, "geometric",
               **card_fields(args, command_of(argv), held, validation={"temperature": temperature}))
    RUN_DIR.mkdir(parents=True, exist_ok=True)
    note = RUN_DIR / f"{args.out.stem}.md"
    note.write_text(render_note(args, argv, summary, table))
    log.info("wrote %s", note)
    return 0


def command_of(argv: list[str] | None) -> str:
    """The command line of this run, as a card and a note give it."""
    return " ".join(["python experiments/train_geometric.py", *(argv if argv is not None else sys.argv[1:])])


def layout_text(layout: RandomRoomConfig) -> str:
    """The random layouts' settings for a note: the fields that differ from the defaults."""
    default = RandomRoomConfig()
    changed = [f"{k}={v}" for k, v in vars(layout).items() if getattr(default, k) != v]
    key = layout_key(layout)
    return f"`{key}`, the default ranges" if not changed else f"`{key}`, the defaults but " + ", ".join(changed)


def render_note(args, argv, summary: dict, table: str) -> str:
    """The ``.md`` note written beside the weights."""
    command = command_of(argv)
    tr, he = args.train_seeds, args.held_seeds
    s = summary
    hidden = " -> ".join([str(args.hidden)] * args.layers)
    return f"""# `{args.out.name}`: the geometric detector's cluster classifier

Made by `{command}` (`experiments/train_geometric.py`, {s['data_s'] + s['train_s']} s).

- Data: random rooms only, never the miniroom/house twins: train layout seeds {tr[0]}-{tr[-1]}
  ({s['train_rooms']} rooms), held-out seeds {he[0]}-{he[-1]} ({s['held_rooms']} rooms). Active path, noisy
  Kinect-like sensor at 320x240 lifted at stride 1 (the rays of 640x480 at stride 2), one frame in
  {args.frame_step} fused with ground-truth poses into a 2 cm `WorldMap` (maps cached under `{args.cache}`).
  Layouts: {layout_text(args.layout)}.
- Segmentation: `semmap.detection.geometric.segment`, the code `detect` runs (min_points {args.min_points},
  bound_percentile {args.bound_percentile}). A candidate's label is the class of the GT box its cuboid overlaps
  most at 3D IoU > {args.label_iou}, else "not an object".
- Model: MLP {len(FEATURE_NAMES)} -> {hidden} -> {len(CLASSIFIER_LABELS)} (ReLU, dropout {args.dropout}), AdamW lr {args.lr},
  weight decay {args.weight_decay}, {args.epochs} epochs, batch {args.batch}, cross-entropy weighted by the square
  root of the inverse class frequency, torch seed {args.train_seed}. Stored as float32 numpy arrays; inference is
  numpy.
- Calibration: temperature {s['temperature']:.3f} fitted on the held-out rooms by minimum NLL ({s['held_nll_t1']:.3f}
  at T = 1 -> {s['held_nll']:.3f}). `detect` divides the logits by it, so the stored model gives calibrated
  probabilities; `detector.temperature` is applied on top of them by `finalise` (1 = as calibrated).

## Results

- Candidates (whole clusters and the parts of split ones): {s['train_candidates']} train, {s['held_candidates']} held-out.
- Accuracy over the 31 labels: train {s['train_accuracy']:.3f}, **held-out {s['held_accuracy']:.3f}**; held-out
  object candidates alone {s['held_accuracy_objects']:.3f}; object vs not-an-object {s['held_object_vs_not_accuracy']:.3f}.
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


if __name__ == "__main__":
    raise SystemExit(main())
