"""Per-object fusion of lifted 2D segments: the shared core of ``oracle`` and ``lift2d``.

Each object keeps the sorted packed keys of the world voxels its segments covered (so memory grows with the
objects' surface, not with the frames), a coarser key set for association, and a histogram of the class
scores its segments carried. The two detectors differ only in how a segment finds its object: ``oracle``
by the renderer's instance id, ``lift2d`` by 3D overlap with what is already fused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semmap.arrays import sorted_unique, union_sorted
from semmap.detection.base import OBJECT_CLASSES, DetectorSettings, box_from_points, rest_on_supports
from semmap.geometry import KEY_BITS, lift_mask, pack_cells, unpack_cells
from semmap.types import Frame


@dataclass
class FusedObject:
    """One object's fused voxels (fine and coarse packed keys) and its accumulated class scores."""

    keys: np.ndarray
    coarse: np.ndarray
    scores: np.ndarray = field(default_factory=lambda: np.zeros(len(OBJECT_CLASSES)))
    observations: int = 0

    def add(self, keys: np.ndarray, coarse: np.ndarray, scores: np.ndarray, observations: int = 1) -> None:
        """Fuse a segment (or, with its ``observations``, a whole other object) into this one."""
        self.keys = union_sorted(self.keys, keys)
        self.coarse = union_sorted(self.coarse, coarse)
        self.scores = self.scores + scores
        self.observations += observations


def labelled_instances(ids: np.ndarray, classes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The instances of an image of non-negative integer instance ids whose most frequent class (over their
    pixels in ``classes``, the same shape) is not 0 (unlabelled: walls, floor), sorted (int64), and those
    classes. Ties go to the lower class."""
    if ids.dtype.kind != "u" and ids.size and ids.min() < 0:
        raise ValueError(f"instance ids must be non-negative, got {ids.min()}")
    labelled = sorted_unique(ids[classes > 0]).astype(np.int64)
    if not len(labelled):
        return labelled, labelled
    rank = np.full(int(ids.max()) + 1, -1, np.int32)   # each id's row among ``labelled``
    rank[labelled] = np.arange(len(labelled))
    pixel_rank = rank.take(ids)   # ``take``: faster than indexing by a 2-D array
    inside = pixel_rank >= 0
    base = int(classes.max()) + 1
    counts = np.bincount(pixel_rank[inside] * base + classes[inside], minlength=len(labelled) * base)
    best = counts.reshape(len(labelled), base).argmax(1)
    keep = best > 0
    return labelled[keep], best[keep]


def instance_mask(ids: np.ndarray, instances: np.ndarray) -> np.ndarray:
    """The pixels of an image of non-negative integer instance ids that belong to one of ``instances``."""
    member = np.zeros(int(ids.max()) + 1 if ids.size else 1, bool)
    member[instances[instances < len(member)]] = True
    return member.take(ids)


@dataclass
class LiftedFrame:
    """A frame's segment pixels lifted to the world once, so that each of its segments only selects keys.

    ``pixels`` are the lifted pixels (flat indices into the strided image, in row order) and ``fine`` their
    packed detector-voxel keys; ``slot`` (strided H, W) is each pixel's row in them (-1: not lifted);
    ``coarse_ratio`` is the coarse voxel in detector voxels (0: no coarse keys).
    """

    stride: int
    pixels: np.ndarray
    slot: np.ndarray
    fine: np.ndarray
    coarse_ratio: int

    def keys(self, mask: np.ndarray, row: int = 0, col: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Sorted unique fine and coarse keys of the pixels of ``mask``, a part of the strided image whose
        top-left pixel is (``row``, ``col``)."""
        rows = self.slot[row:row + mask.shape[0], col:col + mask.shape[1]][mask]
        return self.keys_of_rows(rows[rows >= 0])

    def keys_of_rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sorted unique fine and coarse keys of the lifted pixels ``rows`` (coarse: of the fine cells, far
        fewer than the pixels)."""
        fine = sorted_unique(self.fine[rows])
        if not self.coarse_ratio:
            return fine, fine[:0]
        return fine, sorted_unique(pack_cells(np.floor_divide(unpack_cells(fine), self.coarse_ratio)))


def lift_frame(frame: Frame, pose: np.ndarray, config: DetectorSettings, mask: np.ndarray,
               coarse_voxel: float | None) -> LiftedFrame:
    """The pixels of ``mask`` with valid depth, lifted to the world at ``pose`` and keyed at the detector's voxel.

    ``mask`` covers the strided image (every ``config.stride``-th row and column: the union of the frame's
    segments there). ``coarse_voxel`` is the association grid, a whole multiple of that voxel
    (``DetectorSettings`` checks); None gives no coarse keys, for callers that do not associate by overlap.
    """
    ratio = 0 if coarse_voxel is None else int(round(coarse_voxel / config.voxel_size))
    stride = config.stride
    pixels, points = lift_mask(frame, pose, mask, config.max_depth, stride)
    slot = np.full(mask.shape, -1, np.int32)
    slot.reshape(-1)[pixels] = np.arange(len(pixels), dtype=np.int32)
    return LiftedFrame(stride, pixels, slot, pack_cells(np.floor(points / config.voxel_size)), ratio)


def object_boxes(objects: list[FusedObject], config: DetectorSettings, floor_z: float | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centroids, extents and class scores (the mean of their segments') of the objects worth reporting.

    An object is reported with at least ``min_points`` voxels seen in at least ``min_observations`` frames;
    the fourth array is each reported object's support (the frames that saw it).

    The box spans the voxel centres' robust bounds: a surface's outermost voxel centres lie, on average, on
    the surface, so adding a voxel would overstate small objects (a 6 cm cup by a third). Boxes then rest on
    the floor (``floor_z``, when known) or the box beneath them, within ``config.support_gap``
    (``rest_on_supports``).
    """
    centroids, extents, scores, support = [], [], [], []
    for obj in objects:
        if len(obj.keys) < config.min_points or obj.observations < config.min_observations or obj.scores.sum() <= 0:
            continue
        points = (unpack_cells(obj.keys) + 0.5) * config.voxel_size
        centre, extent = box_from_points(points, config.bound_percentile)
        centroids.append(centre)
        extents.append(extent)
        scores.append(obj.scores / obj.observations)
        support.append(obj.observations)
    n = len(centroids)
    centroids, extents = rest_on_supports(np.reshape(centroids, (n, 3)), np.reshape(extents, (n, 3)), floor_z,
                                          config.support_gap)
    return centroids, extents, np.reshape(scores, (n, len(OBJECT_CLASSES))), np.asarray(support, float)


def merge_overlapping(objects: list[FusedObject], min_overlap: float) -> list[FusedObject]:
    """Objects merged while two of them share at least ``min_overlap`` of the smaller one's coarse voxels.

    Frame-by-frame association splits a large object seen in parts (a bed from its foot, then its side)
    into fragments that only overlap once both are complete; this joins them. Larger objects absorb smaller.
    """
    objects = sorted(objects, key=lambda o: -len(o.coarse))
    # only objects whose coarse bounding boxes meet can share a voxel: the box test skips most pairs
    boxes = [coarse_box(o.coarse) for o in objects]
    alive = [True] * len(objects)
    merged = True
    while merged:
        merged = False
        for i, big in enumerate(objects):
            if not alive[i]:
                continue
            for j in range(len(objects) - 1, i, -1):
                if not alive[j] or not all(a <= d and c <= b for a, b, c, d in zip(boxes[i][0], boxes[i][1],
                                                                                   boxes[j][0], boxes[j][1])):
                    continue
                small = objects[j]
                shared = np.intersect1d(big.coarse, small.coarse, assume_unique=True).size
                if shared and shared / min(len(big.coarse), len(small.coarse)) >= min_overlap:
                    big.add(small.keys, small.coarse, small.scores, small.observations)
                    boxes[i] = tuple(map(min, boxes[i][0], boxes[j][0])), tuple(map(max, boxes[i][1], boxes[j][1]))
                    alive[j] = False
                    merged = True
    return [o for o, keep in zip(objects, alive) if keep]


def coarse_box(coarse: np.ndarray) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The lowest and highest corner of the cells of packed coarse keys (no keys: an empty box)."""
    if not len(coarse):
        return (1 << KEY_BITS,) * 3, (-(1 << KEY_BITS),) * 3
    cells = unpack_cells(coarse)
    return tuple(cells.min(0).tolist()), tuple(cells.max(0).tolist())
