"""``geometric``: objects as the clusters left over when the room's floor, ceiling and walls are removed.

No learning in the segmentation; a small classifier names the clusters. ``detect(world)`` runs four steps on
the map's points (``WorldMap.budgeted_points()``: averaged 2 cm voxels, at most ``mapping.point_budget``
of them, world frame, z up):

1. **Structure removal** (``find_structure``). Open3D ``segment_plane`` (RANSAC) runs repeatedly on a
   deterministic subsample of at most ``PLANE_SAMPLE`` points; each plane found is refitted by least squares
   to its inliers and its inliers leave the sample, until ``MAX_PLANES`` planes were tried or the best plane
   holds fewer than ``MIN_PLANE_SHARE`` of the sample. A plane is *structure* (and removed from all points)
   when it is

   - near-horizontal (normal within ``HORIZONTAL_DEG`` of z) and at floor height (within ``FLOOR_TOL`` of the
     1st percentile of the points' z: the lowest large plane is the floor; later floor planes must lie within
     ``FLOOR_BAND`` of the first, the floor height), which removes every point less than ``FLOOR_BAND`` above
     the floor; or at ceiling height (within ``FLOOR_TOL`` of the 99.5th percentile of z and at least
     ``MIN_CEILING`` above the floor), which removes everything above ``CEILING_BAND`` below it;
   - near-vertical (normal within ``VERTICAL_DEG`` of horizontal, the normal turned into the room) and at the
     room boundary: at most ``BOUNDARY_OUTSIDE`` of the sample lies more than ``BOUNDARY_GAP`` beyond it, and
     what does lies within ``MAX_ALCOVE`` of it (a doorway's alcove, 1 m deep in the synthetic rooms; a
     furniture face, or a plane through several objects, has metres of room behind it). It removes every
     point less than ``WALL_BAND`` inside it and everything beyond it (the alcoves go with their wall).

   Large planes that are neither (table tops, cabinet fronts) are kept: they belong to objects and supports.
2. **Clustering** (``cluster_points``): 26-connected components of the remaining points on a
   ``CLUSTER_VOXEL`` occupancy grid (scipy ``ndimage.label``). Points closer than one cell always join, points
   more than two cell diagonals apart never join directly. On a random room this was several times faster
   than Open3D's ``cluster_dbscan`` with eps one cell diagonal (``experiments/train_geometric.py --bench``
   times both). Clusters under
   ``config.min_points`` map points are dropped.
   **Support cuts** (``support_cut``, ``split_cluster``): a small object standing on a table or counter touches
   it and joins its cluster. A cluster that narrows sharply upwards (the xy footprint of the layers above a
   height under ``CUT_RATIO`` times that of the layers below) is also cut there into the part below and the
   connected parts above. The classifier arbitrates (``select_candidates``): the parts replace the whole
   cluster only if some part above is an object with probability at least ``SPLIT_CONFIDENCE`` (a cup on a
   table: yes; a chair's backrest or a person's head: no).
3. **Cuboids**: ``box_from_points(points, config.bound_percentile)`` per candidate; a box whose bottom lies
   within ``SNAP_FLOOR`` of the floor is extended down to the floor (the floor band cut the object's foot off),
   and a part above a cut likewise down to the cut.
4. **Classification** (``cluster_features`` + ``GeometricClassifier``): an MLP on shape, height and colour
   features scores 30 classes plus "not an object" (supports, clutter, wall remnants). Its probabilities are
   the softmax of the logits divided by the temperature fitted on held-out random rooms (stored with the
   weights), i.e. they are *calibrated probabilities*; the 30 object-class probabilities (summing to
   1 - p(not an object), the rest being background mass) go to ``finalise``, which applies
   ``config.temperature`` (default 1: unchanged), the class restriction and the label mode.

The weights (the bundled model ``geometric``, ``semmap/data/models/geometric/``, made by
``experiments/train_geometric.py``; its ``card.json`` says how) are plain numpy arrays, so inference needs
neither torch nor a network.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d
from scipy import ndimage

from semmap.detection.base import OBJECT_CLASSES, DetectorSettings, PointMapDetector, box_from_points, finalise
from semmap.geometry import point_cloud
from semmap.types import ObjectMap

log = logging.getLogger(__name__)

#: Labels the classifier scores: the 30 object classes, then "not an object".
NON_OBJECT = "not an object"
CLASSIFIER_LABELS: tuple[str, ...] = (*OBJECT_CLASSES, NON_OBJECT)

# --- structure removal ------------------------------------------------------------------------------------
#: Points RANSAC sees (a deterministic random subsample of the map).
PLANE_SAMPLE = 15_000
#: RANSAC inlier distance and iterations per plane.
PLANE_DISTANCE = 0.04
PLANE_ITERATIONS = 200
#: Planes tried at most, and the smallest share of the sample a plane must hold to count as large.
MAX_PLANES = 12
MIN_PLANE_SHARE = 0.02
#: Angle tolerances, degrees: horizontal planes (normal near z) and vertical ones (normal near horizontal).
HORIZONTAL_DEG = 10.0
VERTICAL_DEG = 10.0
#: A horizontal plane within this of the 1st (99.5th) percentile of z is the floor (ceiling), metres.
FLOOR_TOL = 0.15
#: A ceiling lies at least this far above the floor, metres.
MIN_CEILING = 1.8
#: Removed around the planes: above the floor, below the ceiling, inside a wall, metres.
FLOOR_BAND = 0.025
CEILING_BAND = 0.05
WALL_BAND = 0.06
#: A vertical plane with at most this share of the sample more than ``BOUNDARY_GAP`` beyond it, all of it
#: (99th percentile) within ``MAX_ALCOVE`` of it (a doorway's alcove), is a wall, metres.
BOUNDARY_OUTSIDE = 0.15
BOUNDARY_GAP = 0.10
MAX_ALCOVE = 1.4

# --- clustering -------------------------------------------------------------------------------------------
CLUSTER_VOXEL = 0.03
#: Box bottoms within this of the floor are extended down to it, metres.
SNAP_FLOOR = 0.05
#: Support cuts: layer height and window (layers), the largest footprint ratio above/below a cut, and the
#: smallest cluster (widest side, height) that is tried, metres.
CUT_BIN = 0.02
CUT_WINDOW = 2
CUT_RATIO = 0.5
MIN_CUT_WIDTH = 0.25
MIN_CUT_HEIGHT = 0.15
#: A cluster is reported as its parts when a part above its cut is an object at least this probably.
SPLIT_CONFIDENCE = 0.5
#: Largest grid (cells) the clustering allocates; bigger scenes are clustered at a coarser voxel.
MAX_GRID_CELLS = 40_000_000

def bundled_weights_path() -> Path:
    """Where the bundled classifier weights live (``semmap/data/models/geometric/``)."""
    return GeometricDetector.bundled_weights_path()


@dataclass(frozen=True)
class Plane:
    """A plane n . p + d = 0 (unit n) with what it was judged to be: floor, ceiling, wall or other."""

    normal: np.ndarray
    offset: float
    kind: str
    inliers: int


@dataclass(frozen=True)
class Structure:
    """The planes found in a map, the floor height, and which points are not structure."""

    planes: tuple[Plane, ...]
    floor_z: float
    keep: np.ndarray

    @property
    def walls(self) -> tuple[Plane, ...]:
        return tuple(p for p in self.planes if p.kind == "wall")


#: Candidate roles: a whole cluster, the part of a split cluster below its cut, or one part above it.
WHOLE, BELOW, ABOVE = 0, 1, 2


@dataclass(frozen=True)
class Segmentation:
    """The candidate objects of a map: whole clusters and, for clusters that split, their parts.

    Every candidate has its point indices (into the map's points), cuboid, features, the whole cluster it
    comes from (``parent``, an index into the candidates) and its ``role`` (``WHOLE``, ``BELOW``, ``ABOVE``).
    """

    structure: Structure
    clusters: tuple[np.ndarray, ...]
    centroids: np.ndarray
    extents: np.ndarray
    features: np.ndarray
    parent: np.ndarray
    role: np.ndarray

    def __len__(self) -> int:
        return len(self.clusters)


def _refit(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane (unit normal, offset) through ``points``."""
    centre = points.mean(0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[2]
    return normal, -float(normal @ centre)


def find_structure(points: np.ndarray, seed: int = 0) -> Structure:
    """The floor, ceiling and wall planes of a map and the mask of points that are none of them (rule above)."""
    n = len(points)
    if n < 100:
        return Structure((), float(points[:, 2].min()) if n else 0.0, np.ones(n, bool))
    rng = np.random.default_rng(seed)
    sample = points[rng.choice(n, PLANE_SAMPLE, replace=False)] if n > PLANE_SAMPLE else points
    z_lo, z_hi = np.percentile(points[:, 2], [1.0, 99.5])
    o3d.utility.random.seed(int(seed))
    free = np.ones(len(sample), bool)
    planes: list[Plane] = []
    cos_h, sin_v = np.cos(np.radians(HORIZONTAL_DEG)), np.sin(np.radians(VERTICAL_DEG))
    for _ in range(MAX_PLANES):
        idx = np.flatnonzero(free)
        if len(idx) < max(MIN_PLANE_SHARE * len(sample), 3):
            break
        cloud = point_cloud(sample[idx])
        _, inliers = cloud.segment_plane(PLANE_DISTANCE, 3, PLANE_ITERATIONS)
        inliers = idx[np.asarray(inliers, int)]
        if len(inliers) < MIN_PLANE_SHARE * len(sample):
            break
        free[inliers] = False
        normal, offset = _refit(sample[inliers])
        kind = "other"
        if abs(normal[2]) > cos_h:
            height = float(np.median(sample[inliers, 2]))
            main_floor = next((-p.offset for p in planes if p.kind == "floor"), None)
            if abs(height - z_lo) < FLOOR_TOL and (main_floor is None or abs(height - main_floor) < FLOOR_BAND):
                kind = "floor"
            elif abs(height - z_hi) < FLOOR_TOL and height - z_lo > MIN_CEILING:
                kind = "ceiling"
            normal, offset = np.array([0.0, 0.0, 1.0]), -height
        elif abs(normal[2]) < sin_v:
            normal = np.r_[normal[:2], 0.0] / np.linalg.norm(normal[:2])
            offset = -float(np.median(sample[inliers] @ normal))
            signed = sample @ normal + offset
            if np.mean(signed > 0) < 0.5:       # the normal points into the room
                normal, offset, signed = -normal, -offset, -signed
            beyond = -signed[signed < -BOUNDARY_GAP]
            if len(beyond) <= BOUNDARY_OUTSIDE * len(sample) and (
                    not len(beyond) or np.percentile(beyond, 99) <= MAX_ALCOVE):
                kind = "wall"
        planes.append(Plane(normal, offset, kind, len(inliers)))
    keep = np.ones(n, bool)
    floors = [-p.offset for p in planes if p.kind == "floor"]
    floor_z = floors[0] if floors else float(z_lo)
    if floors:
        keep &= points[:, 2] > floor_z + FLOOR_BAND
    for p in planes:
        if p.kind == "ceiling":
            keep &= points[:, 2] < -p.offset - CEILING_BAND
        elif p.kind == "wall":
            keep &= points @ p.normal + p.offset > WALL_BAND
    return Structure(tuple(planes), floor_z, keep)


def cluster_points(points: np.ndarray, voxel: float = CLUSTER_VOXEL) -> np.ndarray:
    """Cluster label of every point (26-connected components of a ``voxel`` occupancy grid), 0-based."""
    if not len(points):
        return np.zeros(0, int)
    lo = points.min(0)
    span = points.max(0) - lo
    while np.prod(np.floor(span / voxel) + 1) > MAX_GRID_CELLS:
        voxel *= 1.25
    cells = np.floor((points - lo) / voxel).astype(np.int64)
    shape = tuple(cells.max(0) + 1)
    grid = np.zeros(shape, bool)
    grid[cells[:, 0], cells[:, 1], cells[:, 2]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3, 3), bool))
    return labels[cells[:, 0], cells[:, 1], cells[:, 2]].astype(np.int64) - 1


def cluster_box(points: np.ndarray, percentile: float, floor_z: float,
                cut_z: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and extent of a cluster's cuboid; a bottom near the floor (or near ``cut_z``, the support top a
    part above a cut stands on) is extended down to it."""
    c, e = box_from_points(points, percentile)
    lo, hi = c - e / 2, c + e / 2
    if lo[2] - floor_z < SNAP_FLOOR:
        lo[2] = floor_z
    elif cut_z is not None and lo[2] - cut_z < SNAP_FLOOR:
        lo[2] = min(lo[2], cut_z)
    return (lo + hi) / 2, np.maximum(hi - lo, 1e-3)


def support_cut(points: np.ndarray, min_points: int) -> float | None:
    """The height at which a cluster narrows sharply upwards (the top of a support), or None.

    The cluster's points are binned in ``CUT_BIN`` layers; each layer's footprint is its count of occupied
    ``CLUSTER_VOXEL`` xy cells. The cut is the layer boundary with the smallest ratio of the footprint of the
    ``CUT_WINDOW`` layers above to that of the ``CUT_WINDOW`` layers below, if that ratio is under
    ``CUT_RATIO`` and at least ``min_points`` points lie above it.
    """
    lo, hi = points.min(0), points.max(0)
    if max(hi[0] - lo[0], hi[1] - lo[1]) < MIN_CUT_WIDTH or hi[2] - lo[2] < MIN_CUT_HEIGHT \
            or len(points) < 3 * min_points:
        return None
    layer = np.floor((points[:, 2] - lo[2]) / CUT_BIN).astype(np.int64)
    n_layers = int(layer.max()) + 1
    cells = np.floor((points[:, :2] - lo[:2]) / CLUSTER_VOXEL).astype(np.int64)
    ny = int(cells[:, 1].max()) + 1
    key = np.unique((layer * (cells[:, 0].max() + 1) + cells[:, 0]) * ny + cells[:, 1])
    footprint = np.bincount(key // ((cells[:, 0].max() + 1) * ny), minlength=n_layers).astype(float)
    counts = np.bincount(layer, minlength=n_layers)
    above_points = len(points) - np.cumsum(counts)          # points above boundary b (after layer b)
    cum = np.concatenate([[0.0], np.cumsum(footprint)])
    b = np.arange(n_layers - 1)
    below = cum[b + 1] - cum[np.maximum(b + 1 - CUT_WINDOW, 0)]             # layers b-W+1 .. b
    above = cum[np.minimum(b + 1 + CUT_WINDOW, n_layers)] - cum[b + 1]      # layers b+1 .. b+W
    ratio = np.where((above_points[:-1] >= min_points) & (b >= CUT_WINDOW - 1) & (below > 0),
                     above / np.maximum(below, 1e-9), np.inf)
    best = int(np.argmin(ratio)) if len(ratio) else 0
    if not len(ratio) or ratio[best] >= CUT_RATIO:
        return None
    return float(lo[2] + (best + 1) * CUT_BIN)


def split_cluster(points: np.ndarray, min_points: int) -> tuple[float, np.ndarray, list[np.ndarray]] | None:
    """A cluster cut at its ``support_cut``: (cut height, local indices below, local indices of each part above).

    Parts above are the connected components of the points over the cut; those under ``min_points`` stay with
    the part below. None if the cluster has no cut.
    """
    cut = support_cut(points, min_points)
    if cut is None:
        return None
    up = np.flatnonzero(points[:, 2] >= cut)
    labels = cluster_points(points[up])
    counts = np.bincount(labels)
    parts = [up[labels == k] for k in np.flatnonzero(counts >= min_points)]
    if not parts:
        return None
    below = np.ones(len(points), bool)
    for part in parts:
        below[part] = False
    below_idx = np.flatnonzero(below)
    if len(below_idx) < min_points:
        return None
    return cut, below_idx, parts


# --- features ---------------------------------------------------------------------------------------------
HUE_BINS = 8
VALUE_BINS = 4
FEATURE_NAMES: tuple[str, ...] = (
    "ext_x", "ext_y", "ext_z", "ext_long", "ext_short", "log_volume", "log_footprint", "aspect_short_long",
    "aspect_z_long", "bottom", "top", "center_z", "touches_floor", "log_points", "log_density",
    "pca_2_1", "pca_3_1", "pca_axis1_z", "pca_axis3_z", "fill_xy", "top_share",
    "z_q0", "z_q1", "z_q2", "z_q3", "wall_distance", "wall_thickness",
    "r_mean", "g_mean", "b_mean", "r_std", "g_std", "b_std", "sat_mean", "val_mean", "val_std", "grey_share",
    *(f"hue_{i}" for i in range(HUE_BINS)), *(f"val_{i}" for i in range(VALUE_BINS)),
)


def _hsv(colors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue in [0, 1), saturation and value of RGB colours in [0, 1]."""
    mx, mn = colors.max(1), colors.min(1)
    delta = mx - mn
    sat = np.where(mx > 0, delta / np.where(mx > 0, mx, 1.0), 0.0)
    r, g, b = colors.T
    safe = np.where(delta > 0, delta, 1.0)
    hue = np.select([mx == r, mx == g], [((g - b) / safe) % 6.0, (b - r) / safe + 2.0], (r - g) / safe + 4.0) / 6.0
    return np.where(delta > 0, hue, 0.0), sat, mx


def cluster_features(points: np.ndarray, colors: np.ndarray, centroid: np.ndarray, extent: np.ndarray,
                     floor_z: float, walls=()) -> np.ndarray:
    """The classifier's feature vector (``FEATURE_NAMES``) of one cluster with its cuboid."""
    p = points
    ext = extent
    long_, short = max(ext[0], ext[1]), min(ext[0], ext[1])
    bottom = centroid[2] - ext[2] / 2 - floor_z
    top = centroid[2] + ext[2] / 2 - floor_z
    n = len(p)
    area = 2.0 * (ext[0] * ext[1] + ext[1] * ext[2] + ext[0] * ext[2])
    centred = p - p.mean(0)
    cov = centred.T @ centred / max(n, 1)
    evals, evecs = np.linalg.eigh(cov)
    evals = np.maximum(evals[::-1], 1e-12)
    evecs = evecs[:, ::-1]
    cells = np.floor((p[:, :2] - p[:, :2].min(0)) / 0.05).astype(np.int64)
    nx, ny = cells.max(0) + 1
    fill = len(np.unique(cells[:, 0] * ny + cells[:, 1])) / float(nx * ny)
    z_rel = (p[:, 2] - (centroid[2] - ext[2] / 2)) / max(ext[2], 1e-3)
    top_share = np.mean(z_rel > 1.0 - 0.03 / max(ext[2], 1e-3))
    z_hist = np.histogram(np.clip(z_rel, 0, 1), bins=4, range=(0, 1))[0] / n
    wall_d, wall_t = 5.0, 0.0
    for w in walls:
        d = p @ w.normal + w.offset
        if np.percentile(d, 5) < wall_d:
            wall_d = float(np.percentile(d, 5))
            wall_t = float(np.percentile(d, 95) - wall_d)
    hue, sat, val = _hsv(colors)
    grey = sat < 0.15
    hue_hist = np.bincount(np.minimum((hue[~grey] * HUE_BINS).astype(int), HUE_BINS - 1),
                           minlength=HUE_BINS) / n
    val_hist = np.histogram(val, bins=VALUE_BINS, range=(0, 1))[0] / n
    feats = [
        ext[0], ext[1], ext[2], long_, short, np.log(np.prod(ext)), np.log(ext[0] * ext[1]), short / long_,
        ext[2] / max(long_, 1e-3), bottom, top, (bottom + top) / 2, float(bottom < SNAP_FLOOR), np.log(n),
        np.log(n / area), evals[1] / evals[0], evals[2] / evals[0], abs(evecs[2, 0]), abs(evecs[2, 2]), fill,
        top_share, *z_hist, min(wall_d, 5.0), min(wall_t, 5.0),
        *colors.mean(0), *colors.std(0), sat.mean(), val.mean(), val.std(), grey.mean(), *hue_hist, *val_hist,
    ]
    return np.asarray(feats, float)


def segment(points: np.ndarray, colors: np.ndarray, min_points: int, percentile: float,
            seed: int = 0) -> Segmentation:
    """Steps 1-3 of ``detect``: the candidates (whole clusters and their parts) with their features.

    This is what training and inference share.
    """
    structure = find_structure(points, seed)
    rest = np.flatnonzero(structure.keep)
    labels = cluster_points(points[rest])
    min_points = max(int(min_points), 5)
    clusters: list[np.ndarray] = []
    boxes: list[tuple[np.ndarray, np.ndarray]] = []
    parent: list[int] = []
    role: list[int] = []
    if len(labels):
        order = np.argsort(labels, kind="stable")
        counts = np.bincount(labels)
        for idx, count in zip(np.split(rest[order], np.cumsum(counts)[:-1]), counts):
            if count < min_points:
                continue
            whole = len(clusters)
            clusters.append(idx)
            boxes.append(cluster_box(points[idx], percentile, structure.floor_z))
            parent.append(whole)
            role.append(WHOLE)
            split = split_cluster(points[idx], min_points)
            if split is None:
                continue
            cut, below, parts = split
            for local, kind in ((below, BELOW), *((part, ABOVE) for part in parts)):
                clusters.append(idx[local])
                boxes.append(cluster_box(points[idx[local]], percentile, structure.floor_z,
                                         cut if kind == ABOVE else None))
                parent.append(whole)
                role.append(kind)
    centroids = np.array([b[0] for b in boxes]).reshape(-1, 3)
    extents = np.array([b[1] for b in boxes]).reshape(-1, 3)
    feats = np.array([cluster_features(points[idx], colors[idx], centroids[i], extents[i], structure.floor_z,
                                       structure.walls) for i, idx in enumerate(clusters)])
    return Segmentation(structure, tuple(clusters), centroids, extents,
                        feats.reshape(len(clusters), len(FEATURE_NAMES)), np.array(parent, int),
                        np.array(role, int))


def select_candidates(seg: Segmentation, p_object: np.ndarray) -> np.ndarray:
    """Indices of the candidates ``detect`` reports: for each cluster, its parts if some part above its cut is
    an object with probability at least ``SPLIT_CONFIDENCE`` (something stands on a support), else the whole."""
    keep = []
    for whole in np.flatnonzero(seg.role == WHOLE):
        family = np.flatnonzero(seg.parent == whole)
        parts = family[seg.role[family] != WHOLE]
        above = parts[seg.role[parts] == ABOVE]
        if len(above) and p_object[above].max() >= SPLIT_CONFIDENCE:
            keep.extend(parts)
        else:
            keep.append(whole)
    return np.array(keep, int)


# --- classifier -------------------------------------------------------------------------------------------
class GeometricClassifier:
    """The MLP (numpy inference): standardised features -> ReLU layers -> logits / temperature -> softmax."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        labels = tuple(str(s) for s in arrays["labels"])
        names = tuple(str(s) for s in arrays["feature_names"])
        if labels != CLASSIFIER_LABELS:
            raise ValueError(f"geometric weights score {labels}, expected {CLASSIFIER_LABELS}")
        if names != FEATURE_NAMES:
            raise ValueError("geometric weights were trained on other features; retrain them "
                             "(experiments/train_geometric.py)")
        self.mean = np.asarray(arrays["feature_mean"], float)
        self.std = np.asarray(arrays["feature_std"], float)
        n_layers = int(arrays["n_layers"])
        self.layers = [(np.asarray(arrays[f"w{i}"], float), np.asarray(arrays[f"b{i}"], float))
                       for i in range(n_layers)]
        self.temperature = float(arrays["temperature"])

    @classmethod
    def load(cls, path: str | Path = "") -> "GeometricClassifier":
        """The classifier at ``path``; empty: the bundled weights."""
        with np.load(Path(path) if path else bundled_weights_path(), allow_pickle=False) as data:
            return cls(dict(data))

    def logits(self, features: np.ndarray) -> np.ndarray:
        x = (np.asarray(features, float) - self.mean) / self.std
        for i, (w, b) in enumerate(self.layers):
            x = x @ w + b
            if i < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return x

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """(N, 31) calibrated probabilities over ``CLASSIFIER_LABELS``."""
        z = self.logits(features) / self.temperature
        z -= z.max(1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(1, keepdims=True)


class GeometricDetector(PointMapDetector):
    """Plane removal, connected-component clusters, cuboids, and an MLP over shape and colour features."""

    bundled_model = "geometric"
    ensemble_member = True

    def __init__(self, config: DetectorSettings):
        super().__init__(config)
        self.classifier = GeometricClassifier.load(config.weights)

    def detect_points(self, points: np.ndarray, colors: np.ndarray) -> ObjectMap:
        start = time.perf_counter()
        seg = segment(points, colors, self.config.min_points, self.config.bound_percentile, self.config.seed)
        segmented = time.perf_counter()
        probs = self.classifier.probabilities(seg.features) if len(seg) else np.zeros((0, len(CLASSIFIER_LABELS)))
        keep = select_candidates(seg, 1.0 - probs[:, -1])
        scores = probs[keep, :len(OBJECT_CLASSES)]
        result = finalise(self.config, seg.centroids[keep], seg.extents[keep], scores, prior=self.fitted_prior)
        log.debug("geometric: %d points, %d structure planes (%s), %d clusters, %d objects in %.2f s "
                  "(segmentation %.2f s)", len(points), len(seg.structure.planes),
                  ",".join(p.kind for p in seg.structure.planes), int(np.sum(seg.role == WHOLE)), len(result),
                  time.perf_counter() - start, segmented - start)
        return result
