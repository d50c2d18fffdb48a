"""Per-object fusion of lifted 2D segments: the shared core of ``oracle`` and ``lift2d``.

Each object keeps the sorted packed keys of the world voxels its segments covered (so memory grows with the
objects' surface, not with the frames), a coarser key set for association, and a histogram of the class
scores its segments carried. The two detectors differ only in how a segment finds its object: ``oracle``
by the renderer's instance id, ``lift2d`` by 3D overlap with what is already fused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semmap.detection.base import OBJECT_CLASSES, DetectorConfig, box_from_points, rest_on_supports
from semmap.geometry import back_project
from semmap.mapping import KEY_BITS, pack_cells
from semmap.types import Frame

_OFFSET = 1 << (KEY_BITS - 1)
_MASK = (1 << KEY_BITS) - 1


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


def union_sorted(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The sorted union of two sorted unique key arrays (a merge: ``np.union1d`` re-hashes both every time)."""
    if not len(a) or not len(b):
        return (b if not len(a) else a).copy()
    merged = np.concatenate([a, b])
    merged.sort(kind="stable")   # two sorted runs: timsort merges them in linear time
    keep = np.empty(len(merged), bool)
    keep[0] = True
    np.not_equal(merged[1:], merged[:-1], out=keep[1:])
    return merged[keep]


def unpack_cells(keys: np.ndarray) -> np.ndarray:
    """Integer voxel cells (N, 3) of packed keys (the inverse of ``semmap.mapping.pack_cells``)."""
    keys = np.asarray(keys, np.int64)
    cells = np.stack([(keys >> (2 * KEY_BITS)) & _MASK, (keys >> KEY_BITS) & _MASK, keys & _MASK], axis=1)
    return cells - _OFFSET


@dataclass
class LiftedFrame:
    """A frame's segment pixels lifted to the world once, so that each of its segments only selects keys.

    ``slot`` (strided H, W) is each pixel's row in ``fine`` (-1: not lifted); ``fine`` holds the packed
    detector-voxel keys of the lifted pixels; ``coarse_ratio`` is the coarse voxel in detector voxels (0: no
    coarse keys).
    """

    stride: int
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
        fine = np.unique(self.fine[rows])
        if not self.coarse_ratio:
            return fine, fine[:0]
        return fine, np.unique(pack_cells(np.floor_divide(unpack_cells(fine), self.coarse_ratio)))


def lift_frame(frame: Frame, pose: np.ndarray, config: DetectorConfig, mask: np.ndarray,
               coarse_voxel: float | None) -> LiftedFrame:
    """The pixels of ``mask`` with valid depth, lifted to the world at ``pose`` and keyed at the detector's voxel.

    ``mask`` covers the strided image (every ``config.stride``-th row and column: the union of the frame's
    segments there). ``coarse_voxel`` is the association grid, a whole multiple of that voxel
    (``DetectorConfig`` checks); None gives no coarse keys, for callers that do not associate by overlap.
    """
    ratio = 0 if coarse_voxel is None else int(round(coarse_voxel / config.voxel_size))
    stride = config.stride
    depth = frame.depth[::stride, ::stride]
    valid = mask & np.isfinite(depth) & (depth > 0) & (depth <= config.max_depth)
    full = np.zeros(frame.depth.shape, bool)
    full[::stride, ::stride] = mask
    points, _ = back_project(frame, pose, config.max_depth, stride, mask=full)   # ``valid``, in row order
    slot = np.full(depth.shape, -1, np.int64)
    slot[valid] = np.arange(len(points))
    return LiftedFrame(stride, slot, pack_cells(np.floor(points / config.voxel_size)), ratio)


def object_boxes(objects: list[FusedObject], config: DetectorConfig, floor_z: float | None = None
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
    merged = True
    while merged:
        merged = False
        for i, big in enumerate(objects):
            for j in range(len(objects) - 1, i, -1):
                small = objects[j]
                shared = np.intersect1d(big.coarse, small.coarse, assume_unique=True).size
                if shared and shared / min(len(big.coarse), len(small.coarse)) >= min_overlap:
                    big.add(small.keys, small.coarse, small.scores, small.observations)
                    del objects[j]
                    merged = True
    return objects
