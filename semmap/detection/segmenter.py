"""``learned``: a small learned 2D segmenter as ``lift2d``'s mask provider, for frames without renderer masks.

The network (``SegmenterNet``) is a compact encoder-decoder (a U-Net whose every level halves the resolution,
the first included: two conv-BN-ReLU blocks per level at 1/2, 1/4, ... of its input, skips concatenated back up
to 1/2, logits upsampled to the input) over
RGB, depth and a valid-depth channel at a reduced resolution (``SegmenterModel.size``, stored with the
weights). It predicts, per pixel, a probability over background (walls, floor, clutter, nothing) and the 30
``OBJECT_CLASSES``. A frame is brought to that resolution by ``prepare``: colour averaged over each block of
pixels, depth taken at one pixel per block (an average would invent depths between an object and what lies
behind it), so a 640x480 frame and a 320x240 training render give the network the same kind of input.

Instances (``split_instances``): semantic segmentation names classes, not objects, so each class's region is
cut where the depth jumps between neighbouring pixels of the class (by more than ``DEPTH_EDGE`` of the depth:
the farther pixel is cut) and where depth is missing (the sensor loses it at object edges), and split into
4-connected components; components
under ``detector.masks.min_pixels`` (counted at the frame's resolution) are dropped. A component's class
scores are the mean of its pixels' probabilities over the 30 classes (they sum to at most 1: the rest is
background). Its mask is brought back to the frame's resolution inside its bounding box, keeping only the
pixels whose depth lies within ``DEPTH_EDGE`` of the network-resolution depth they were read from, so the
blocky edges of an upsampled mask lift no wall behind the object.

The weights (the bundled model ``segmenter``, ``semmap/data/models/segmenter/``: a ``torch.save`` of the state
dict in float16 with the architecture, class list and resolution, loaded with ``weights_only=True``; its
``card.json`` says how it was made and its held-out mIoU) come from ``experiments/train_segmenter.py`` on
renders of random rooms only (``semmap.training.segmenter``). ``detector.weights`` names other weights.
Inference is pure PyTorch on the CPU; this module is imported only when the provider is built, so ``import
semmap`` loads no PyTorch.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage
from torch import nn
from torch.nn import functional as F

from semmap.detection.base import OBJECT_CLASSES, DetectorSettings
from semmap.detection.models import bundled_file, loaded_net, save_weights
from semmap.detection.segments import SEGMENTER_MODEL, Segment
from semmap.errors import InputError
from semmap.types import Frame

log = logging.getLogger(__name__)

#: The bundled model's name (``semmap/data/models/segmenter/``).
MODEL = SEGMENTER_MODEL
#: Output channels: background first, then ``OBJECT_CLASSES`` in order (class id = 1 + index, as the renderer's
#: class masks).
N_OUTPUTS = 1 + len(OBJECT_CLASSES)
#: Input channels: RGB, depth, valid depth.
IN_CHANNELS = 5
#: Depth is fed as ``depth / DEPTH_SCALE - 0.5`` (metres).
DEPTH_SCALE = 4.0
#: Neighbouring pixels whose depths differ by more than this fraction of the nearer one belong to different
#: instances; also the band a full-resolution pixel's depth must lie in to stay in its instance's mask.
DEPTH_EDGE = 0.05


def block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    """Conv 3x3, batch norm, ReLU."""
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class SegmenterNet(nn.Module):
    """RGB-D (``IN_CHANNELS``, H, W) -> per-pixel logits (``N_OUTPUTS``, H, W); ``widths``: channels per level."""

    def __init__(self, widths: tuple[int, ...]):
        super().__init__()
        self.widths = tuple(widths)
        self.down = nn.ModuleList()
        c_in = IN_CHANNELS
        for c in self.widths:
            self.down.append(nn.Sequential(block(c_in, c, 2), block(c, c)))
            c_in = c
        self.up = nn.ModuleList(block(self.widths[i + 1] + self.widths[i], self.widths[i])
                                for i in reversed(range(len(self.widths) - 1)))
        self.head = nn.Conv2d(self.widths[0], N_OUTPUTS, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-2:]
        skips = []
        for stage in self.down:
            x = stage(x)
            skips.append(x)
        x = skips.pop()
        for up in self.up:
            skip = skips.pop()
            x = up(torch.cat([F.interpolate(x, size=skip.shape[-2:], mode="nearest"), skip], 1))
        return F.interpolate(self.head(x), size=size, mode="bilinear", align_corners=False)


def prepare(rgb: np.ndarray, depth: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, int]:
    """The network's input (``IN_CHANNELS``, h, w) float32 of a frame at ``size`` (w, h), the depth it was read
    from (h, w), and the frame's factor over it. The frame's width and height must be the same whole multiple
    of ``size``'s."""
    w, h = size
    f = depth.shape[1] // w
    total = np.zeros((h, w, 3), np.uint16 if f <= 16 else np.uint32)
    for i in range(f):          # a sum of f * f strided views: several times faster than a reshaped mean
        for j in range(f):
            total += rgb[i::f, j::f]
    colour = total.astype(np.float32) / (255.0 * f * f) - 0.5
    small = np.ascontiguousarray(depth[f // 2::f, f // 2::f], dtype=np.float32)
    valid = (small > 0).astype(np.float32)
    x = np.concatenate([colour.transpose(2, 0, 1), (small / DEPTH_SCALE - 0.5 * valid)[None], valid[None] - 0.5])
    return np.ascontiguousarray(x, dtype=np.float32), small, f


def depth_cuts(depth: np.ndarray, classes: np.ndarray, jump: float = DEPTH_EDGE) -> np.ndarray:
    """Pixels (h, w) where instances of one class are cut apart: those without depth, and of two 4-neighbours of
    the same class whose depths differ by more than ``jump`` of the nearer one, the farther (so the nearer
    object keeps its outline; an object against the background loses nothing)."""
    cut = depth <= 0
    for one, other in (((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
                       ((slice(None), slice(None, -1)), (slice(None), slice(1, None)))):
        a, b = depth[one], depth[other]       # each pixel and its neighbour below (to its right)
        jumps = (classes[one] == classes[other]) & (np.abs(a - b) > jump * np.minimum(a, b))
        cut[one] |= jumps & (a > b)
        cut[other] |= jumps & (b >= a)
    return cut


def split_instances(probs: np.ndarray, depth: np.ndarray, min_pixels: float) -> list[tuple[tuple[slice, slice],
                                                                                            np.ndarray, np.ndarray]]:
    """Instances of per-pixel class probabilities ``probs`` (``N_OUTPUTS``, h, w; background first) over a
    depth image (h, w): each class's region of the arg-max, cut at ``depth_cuts``, split into 4-connected
    components of at least ``min_pixels`` pixels. Returns, per instance, its bounding box (slices), its mask
    inside the box and its scores over ``OBJECT_CLASSES`` (the mean probabilities over its pixels)."""
    classes = probs.argmax(0)
    classes[depth_cuts(depth, classes)] = 0
    instances = []
    for class_id in np.unique(classes):
        if class_id == 0:
            continue
        labels, n = ndimage.label(classes == class_id)
        for i, box in enumerate(ndimage.find_objects(labels), 1):
            if box is None:
                continue
            mask = labels[box] == i
            count = np.count_nonzero(mask)
            if count < min_pixels:
                continue
            scores = probs[1:, box[0], box[1]][:, mask].sum(1) / count
            instances.append((box, mask, scores))
    return instances


@dataclass
class SegmenterModel:
    """The network, the resolution it runs at (w, h) and the training provenance stored with its weights."""

    net: SegmenterNet
    size: tuple[int, int] = (160, 120)
    provenance: dict | None = None

    def state(self) -> dict:
        """What ``save`` writes: float16 weights, the architecture, the classes and the resolution."""
        return {"weights": {k: (v.half() if v.is_floating_point() else v) for k, v in self.net.state_dict().items()},
                "widths": list(self.net.widths), "classes": list(OBJECT_CLASSES), "size": list(self.size),
                "in_channels": IN_CHANNELS, "depth_scale": DEPTH_SCALE, "provenance": self.provenance or {}}

    def save(self, path: str | Path) -> None:
        save_weights(self.state(), path)

    @classmethod
    def from_state(cls, state: dict) -> SegmenterModel:
        expected = {"classes": list(OBJECT_CLASSES), "in_channels": IN_CHANNELS, "depth_scale": DEPTH_SCALE}
        net = loaded_net(SegmenterNet(tuple(state["widths"])), state, expected, "segmenter",
                         "experiments/train_segmenter.py")
        return cls(net, tuple(state["size"]), state.get("provenance"))

    @classmethod
    def load(cls, path: str | Path = "") -> SegmenterModel:
        """The model at ``path``; empty: the bundled weights."""
        return cls.from_state(torch.load(Path(path) if path else bundled_file(MODEL), map_location="cpu",
                                         weights_only=True))

    def probabilities(self, rgb: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Per-pixel probabilities (``N_OUTPUTS``, h, w) of a frame at the model's resolution, the depth they
        were read at and the frame's factor over it (``prepare``)."""
        x, small, f = prepare(rgb, depth, self.size)
        with torch.inference_mode():
            probs = torch.softmax(self.net(torch.from_numpy(x)[None]), 1)[0].numpy()
        return probs, small, f


class LearnedMasks:
    """``learned``: instance segments of the bundled segmenter (or ``detector.weights``; ``model``, when given)
    on a frame's RGB-D."""

    def __init__(self, config: DetectorSettings, model: SegmenterModel | None = None):
        self.model = model if model is not None else SegmenterModel.load(config.weights)
        self.min_pixels = config.masks.min_pixels

    def check(self, frame: Frame) -> None:
        """Raise ``InputError`` naming the field unless the frame's size is one whole multiple of the model's
        resolution in both directions (its RGB has the depth's size: ``Frame`` checks that)."""
        w, h = self.model.size
        rows, cols = frame.depth.shape
        if rows % h or cols % w or rows // h != cols // w:
            raise InputError(f"frame {frame.index} is {cols}x{rows}; the learned mask provider's segmenter reads "
                             f"{w}x{h} and needs a frame of a whole multiple of it ({2 * w}x{2 * h}, "
                             f"{4 * w}x{4 * h}, ...)", field="depth")

    def __call__(self, frame: Frame) -> list[Segment]:
        self.check(frame)
        probs, small, f = self.model.probabilities(frame.rgb, frame.depth)
        segments = []
        for box, mask, scores in split_instances(probs, small, self.min_pixels / f ** 2):
            rows, cols = box
            full = np.repeat(np.repeat(mask, f, 0), f, 1)
            crop = (slice(rows.start * f, rows.stop * f), slice(cols.start * f, cols.stop * f))
            near = np.repeat(np.repeat(small[box], f, 0), f, 1)
            full &= np.abs(frame.depth[crop] - near) <= DEPTH_EDGE * near
            if full.any():
                segments.append(Segment(full, scores, (crop[0].start, crop[1].start)))
        return segments
