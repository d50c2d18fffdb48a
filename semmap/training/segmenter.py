"""The learned 2D segmenter's data, training and held-out evaluation (``experiments/train_segmenter.py``).

Data: random rooms only (``semmap.sources.synthetic.random_scene``, never a twin), rendered along the active
path with the Kinect-like noisy sensor at ``HALF_SENSOR`` (320x240, as ``semmap.training.rooms`` renders
them), every ``frame_step``-th frame, and brought to the network's resolution by
``semmap.detection.segmenter.prepare`` (what inference does to a 640x480 frame). The label of a pixel is the
renderer's class mask at the pixel the depth was read from: 0 for background (walls, floor, supports, clutter,
nothing), else 1 + the class's index in ``OBJECT_CLASSES``. Each room's frames are cached as
``<cache>/random_<layout_key>_<seed>_<w>x<h>_step<n>.npz`` (colour, depth, labels), keyed by the layouts, the
seed, the resolution and the frame step (the sensor is always ``HALF_SENSOR``), so a rerun only retrains.

Training: per-pixel cross-entropy weighted by ``1 / sqrt`` of each class's pixel share in the training frames
(capped at ``max_weight`` times background's: small objects cover few pixels), Adam with a cosine schedule,
horizontal flips and colour jitter, one thread. The validation rooms pick the epoch kept; the held-out rooms
only report: per-class IoU over the pixels of the held-out frames, their mean over the object classes that
occur there (mIoU), and background's IoU apart.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from semmap.detection.base import OBJECT_CLASSES
from semmap.detection.segmenter import N_OUTPUTS, SegmenterModel, SegmenterNet, prepare
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.random_scene import RandomRoomConfig, layout_key
from semmap.training.rooms import HALF_SENSOR

log = logging.getLogger(__name__)

#: Where the rendered training frames are cached (relative to the working directory).
DEFAULT_CACHE = Path("outputs/segmenter_frames")


@dataclass(frozen=True)
class FrameSet:
    """Which frames of random rooms: where they are cached, which frames, the layouts, the resolution (w, h)."""

    cache: Path = DEFAULT_CACHE
    #: Every n-th frame of the active path.
    frame_step: int = 12
    layout: RandomRoomConfig = field(default_factory=RandomRoomConfig)
    size: tuple[int, int] = (160, 120)


@dataclass(frozen=True)
class SegmenterTraining:
    """The training's options."""

    epochs: int = 12
    batch: int = 16
    lr: float = 2e-3
    weight_decay: float = 1e-4
    widths: tuple[int, ...] = (32, 48, 64, 96, 128)
    #: A class's loss weight is at most this many times background's.
    max_weight: float = 10.0
    train_seed: int = 0


@dataclass
class Frames:
    """Frames at the network's resolution: colour (N, h, w, 3) uint8, depth (N, h, w) float16 metres, labels
    (N, h, w) uint8 (0 background, else 1 + class index)."""

    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray

    def __len__(self) -> int:
        return len(self.labels)


def room_frames(seed: int, frames: FrameSet) -> Frames:
    """Random room ``seed``'s frames at the network's resolution (rendered once, then read from the cache)."""
    w, h = frames.size
    file = frames.cache / f"random_{layout_key(frames.layout)}_{seed:05d}_{w}x{h}_step{frames.frame_step}.npz"
    if file.exists():
        with np.load(file) as data:
            return Frames(data["rgb"], data["depth"], data["labels"])
    source = open_source(SceneSpec(name=f"random_{seed}", kind="random", layout_seed=seed, random_room=frames.layout),
                         sensor=HALF_SENSOR, seed=seed)
    rgb, depth, labels = [], [], []
    for i in range(0, source.n_frames, frames.frame_step):
        frame = source.frame(i)
        x, small, f = prepare(frame.rgb, frame.depth, frames.size)
        rgb.append(np.round((x[:3].transpose(1, 2, 0) + 0.5) * 255).astype(np.uint8))
        depth.append(small.astype(np.float16))
        labels.append(frame.class_ids[f // 2::f, f // 2::f].astype(np.uint8))
    out = Frames(np.stack(rgb), np.stack(depth), np.stack(labels))
    frames.cache.mkdir(parents=True, exist_ok=True)
    tmp = file.with_name(f".{file.stem}.tmp.npz")
    np.savez_compressed(tmp, rgb=out.rgb, depth=out.depth, labels=out.labels)
    tmp.replace(file)
    return out


def load_frames(seeds, frames: FrameSet, desc: str, progress: bool = True) -> Frames:
    """``room_frames`` of every seed, concatenated, with a progress bar named ``desc``."""
    parts = [room_frames(seed, frames) for seed in tqdm(seeds, desc=desc, unit="room", disable=not progress)]
    return Frames(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("rgb", "depth", "labels")))


def network_input(rgb: np.ndarray, depth: np.ndarray) -> torch.Tensor:
    """The network's input (N, 5, h, w) of frames already at its resolution (``prepare`` with factor 1)."""
    return torch.from_numpy(np.stack([prepare(c, d.astype(np.float32), (d.shape[1], d.shape[0]))[0]
                                      for c, d in zip(rgb, depth)]))


def class_weights(labels: np.ndarray, max_weight: float) -> torch.Tensor:
    """Loss weight per output: ``1 / sqrt(pixel share)``, relative to background's, capped at ``max_weight``
    (classes absent from ``labels`` get the cap)."""
    counts = np.bincount(labels.ravel(), minlength=N_OUTPUTS).astype(float)
    share = counts / counts.sum()
    weights = np.where(share > 0, np.sqrt(share[0] / np.maximum(share, 1e-12)), max_weight)
    return torch.tensor(np.minimum(weights, max_weight), dtype=torch.float32)


def augment(rgb: np.ndarray, depth: np.ndarray, labels: np.ndarray, rng: np.random.Generator):
    """A batch flipped left-right at random per frame and its colours scaled and shifted (per frame)."""
    flip = rng.random(len(rgb)) < 0.5
    rgb, depth, labels = rgb.copy(), depth.copy(), labels.copy()
    rgb[flip], depth[flip], labels[flip] = rgb[flip, :, ::-1], depth[flip, :, ::-1], labels[flip, :, ::-1]
    gain = rng.uniform(0.8, 1.2, (len(rgb), 1, 1, 3))
    shift = rng.uniform(-15, 15, (len(rgb), 1, 1, 1))
    rgb = np.clip(rgb * gain + shift, 0, 255).astype(np.uint8)
    return rgb, depth, labels


def predict(net: SegmenterNet, data: Frames, batch: int = 32) -> np.ndarray:
    """The arg-max class (N, h, w) of every frame."""
    net.eval()
    out = []
    with torch.inference_mode():
        for i in range(0, len(data), batch):
            out.append(net(network_input(data.rgb[i:i + batch], data.depth[i:i + batch])).argmax(1).numpy())
    return np.concatenate(out).astype(np.uint8)


def confusion(predicted: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(``N_OUTPUTS``, ``N_OUTPUTS``) pixel counts: row = label, column = prediction."""
    return np.bincount(labels.ravel().astype(int) * N_OUTPUTS + predicted.ravel(),
                       minlength=N_OUTPUTS ** 2).reshape(N_OUTPUTS, N_OUTPUTS)


def iou_scores(matrix: np.ndarray) -> dict:
    """Per-class IoU (``OBJECT_CLASSES`` that occur in the labels), their mean (``miou``), background's IoU,
    pixel accuracy, and each class's pixel count, from a confusion matrix."""
    tp = np.diag(matrix).astype(float)
    union = matrix.sum(0) + matrix.sum(1) - tp
    present = matrix.sum(1) > 0
    per_class = {OBJECT_CLASSES[k - 1]: round(float(tp[k] / union[k]), 4) for k in range(1, N_OUTPUTS) if present[k]}
    return {"miou": round(float(np.mean(list(per_class.values()))), 4) if per_class else 0.0,
            "background_iou": round(float(tp[0] / union[0]), 4) if union[0] else 0.0,
            "pixel_accuracy": round(float(tp.sum() / matrix.sum()), 4),
            "per_class_iou": per_class,
            "pixels": {OBJECT_CLASSES[k - 1]: int(matrix[k].sum()) for k in range(1, N_OUTPUTS) if present[k]}}


def evaluate(net: SegmenterNet, data: Frames) -> dict:
    """``iou_scores`` of the network's predictions on ``data``."""
    return iou_scores(confusion(predict(net, data), data.labels))


def train(train_data: Frames, val_data: Frames, options: SegmenterTraining, rng: np.random.Generator,
          progress: bool = True) -> tuple[SegmenterNet, list[dict]]:
    """Train a ``SegmenterNet`` on ``train_data``; returns the network of the epoch with the best validation
    mIoU and the per-epoch history (loss, validation mIoU, seconds)."""
    torch.manual_seed(options.train_seed)
    net = SegmenterNet(options.widths)
    weights = class_weights(train_data.labels, options.max_weight)
    opt = torch.optim.AdamW(net.parameters(), lr=options.lr, weight_decay=options.weight_decay)
    steps = options.epochs * int(np.ceil(len(train_data) / options.batch))
    schedule = torch.optim.lr_scheduler.OneCycleLR(opt, options.lr, total_steps=steps, pct_start=0.1)
    history, best, best_state = [], -1.0, None
    bar = tqdm(total=steps, desc="segmenter", unit="step", disable=not progress)
    for epoch in range(options.epochs):
        start = time.perf_counter()
        net.train()
        order = rng.permutation(len(train_data))
        losses = []
        for i in range(0, len(order), options.batch):
            idx = np.sort(order[i:i + options.batch])
            rgb, depth, labels = augment(train_data.rgb[idx], train_data.depth[idx], train_data.labels[idx], rng)
            loss = F.cross_entropy(net(network_input(rgb, depth)), torch.from_numpy(labels.astype(np.int64)),
                                   weight=weights)
            opt.zero_grad()
            loss.backward()
            opt.step()
            schedule.step()
            losses.append(float(loss.detach()))
            bar.update()
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.3f}")
        val = evaluate(net, val_data)
        history.append({"epoch": epoch + 1, "loss": round(float(np.mean(losses)), 4), "val_miou": val["miou"],
                        "seconds": round(time.perf_counter() - start, 1)})
        log.info("epoch %d: loss %.4f, validation mIoU %.4f", epoch + 1, history[-1]["loss"], val["miou"])
        if val["miou"] > best:
            best, best_state = val["miou"], {k: v.clone() for k, v in net.state_dict().items()}
    bar.close()
    net.load_state_dict(best_state)
    net.eval()
    return net, history


def benchmark_frames(seed: int, n: int, frames: FrameSet) -> list:
    """``n`` frames of random room ``seed`` as the pipeline renders them (640x480, noisy sensor), spread over its
    active path: what the provider's time is measured on."""
    source = open_source(SceneSpec(name=f"random_{seed}", kind="random", layout_seed=seed, random_room=frames.layout),
                         seed=seed)
    return [source.frame(int(i)) for i in np.linspace(0, source.n_frames - 1, n)]


def time_provider(provider, frames: list, repeats: int = 3) -> dict:
    """Milliseconds per frame of ``provider`` (network pass, instance split, masks) on one thread: the median and
    the largest over ``frames``, each the best of ``repeats`` calls (after one warm-up call)."""
    torch.set_num_threads(1)
    provider(frames[0])
    times = []
    for frame in frames:
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            provider(frame)
            best = min(best, time.perf_counter() - start)
        times.append(best * 1000)
    h, w = frames[0].depth.shape
    return {"frame": f"{w}x{h}", "network_input": "x".join(map(str, provider.model.size)), "threads": 1,
            "frames": len(frames), "ms_median": round(float(np.median(times)), 2),
            "ms_max": round(float(np.max(times)), 2)}
