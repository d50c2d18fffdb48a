"""The fused world map: posed RGB-D frames averaged into a voxel-hashed coloured point map.

Each occupied voxel of side ``voxel_size`` keeps the running sum of the positions and colours of the points
that fell into it, a hit count (points, for the averages) and an observation count (frames that hit it, for
the ``min_observations`` noise filter). Memory therefore grows with the occupied part of the scene, not with
the number of frames: fusing a path twice over leaves the map's size as it was.

Why this structure: a frame's points are first reduced to the frame's own unique voxels (one sort of their
packed int64 keys, one key per run of equal keys along an image row), so everything after touches each
voxel once per frame and costs what the frame costs, whatever the map's size. Those keys are looked up in,
and new ones added to, a vectorised open-addressing hash table (``VoxelIndex``: numpy arrays, linear
probing, one numpy pass per probe round, never a Python loop over points) that maps a voxel to its slot in the
per-voxel sums. Open3D's CPU ``o3d.core.HashMap`` was timed first on the same key sequences (miniroom:1,
640x480): it was slower than the numpy table both single-threaded and with the cores shared, and it degrades
badly on packed int64 keys; a sorted key array would need O(map) merges to insert. Slots are handed out in
key order of each frame's new voxels, so the map's point order (and every random subset of it) is
deterministic.

With ``tsdf=True`` the frames are also integrated into an Open3D ``VoxelBlockGrid`` TSDF (with colour), for
a triangle mesh of the scene. The tensor grid integrates a frame far faster than the legacy
``ScalableTSDFVolume`` did.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d

from semmap.geometry import back_project, pack_cells, point_cloud
from semmap.io.files import atomic_write
from semmap.types import Frame, check_rigid

log = logging.getLogger(__name__)

_CPU = o3d.core.Device("CPU:0")
#: TSDF voxels per block side, and blocks allocated up front (10 MB; the block hash map grows as needed).
TSDF_BLOCK_RESOLUTION = 8
TSDF_INITIAL_BLOCKS = 1_000
#: Voxel slots allocated up front (the sums and the hash table grow by doubling from here).
INITIAL_CAPACITY = 1 << 16
#: The hash table is rebuilt twice as large when more than this fraction of its entries is taken.
MAX_LOAD = 0.5
#: Marks a free hash table entry (packed keys are never negative).
_FREE = -1
#: Fibonacci hashing: multiply by 2^64 / golden ratio and keep the top bits (spreads neighbouring cells apart).
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@dataclass(frozen=True)
class MappingConfig:
    """How posed frames are fused into the world map."""

    #: Voxel side, metres: the map's resolution (one averaged point per occupied voxel).
    voxel_size: float = 0.02
    #: Pixels with depth beyond this (metres) are not fused: far depth is the noisiest.
    max_depth: float = 5.0
    #: Fuse every stride-th pixel row and column. 2 (the default) is 4x less work and keeps the pixel spacing below
    #: 2 cm out to 5 m at 640x480 (525 px focal): on miniroom:1 it keeps nearly all of stride 1's voxels at several
    #: times its frame rate (``experiments/bench_mapping.py``; reports/mapping.md, "Time").
    stride: int = 2
    #: Most points ``budgeted_points`` hands to a detector (the student report used 500,000).
    point_budget: int = 500_000
    #: Also integrate a TSDF grid, for ``mesh()`` and mesh export (at a cost in time per frame).
    tsdf: bool = False
    #: TSDF voxel side, metres.
    tsdf_voxel_size: float = 0.02
    #: TSDF truncation distance, metres (a few TSDF voxels).
    tsdf_trunc: float = 0.08
    #: ``points()`` drops voxels hit in fewer frames than this (1 keeps all; 2 drops one-frame noise).
    min_observations: int = 1
    #: Every this many frames, voxels hit in a single frame at least this many frames ago are deleted: depth
    #: noise keeps scattering points into voxels no other frame confirms, so without it the map grows with
    #: the frame count even once the scene is seen; pruning slows that growth (``experiments/bench_mapping.py``;
    #: reports/mapping.md, "Memory"). 0 (the default) keeps every voxel: the learned detectors were trained on
    #: maps that keep them, and pruned maps lower bev's OMQ on the twins (reports/mapping.md, "Effect on the
    #: detectors").
    prune_after: int = 0

    def __post_init__(self) -> None:
        for name in ("voxel_size", "max_depth", "tsdf_voxel_size", "tsdf_trunc"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number of metres, got {value!r}")
        for name in ("stride", "point_budget", "min_observations"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if int(self.prune_after) != self.prune_after or self.prune_after < 0:
            raise ValueError(f"prune_after must be a whole number of frames (0: never), got {self.prune_after!r}")


class VoxelIndex:
    """Packed voxel key -> slot: a vectorised open-addressing hash table with linear probing.

    ``find`` and ``add`` take a batch of unique keys and run one numpy pass per probe round over the keys still
    probing (a round or two for most keys at load <= ``MAX_LOAD``), so a batch costs what the batch costs.
    """

    def __init__(self, capacity: int = INITIAL_CAPACITY):
        self._bits = max(int(np.ceil(np.log2(capacity / MAX_LOAD))), 4)
        self._keys = np.full(1 << self._bits, _FREE, np.int64)
        self._slots = np.zeros(1 << self._bits, np.int32)
        self.size = 0

    @property
    def nbytes(self) -> int:
        """Bytes of the table's arrays."""
        return self._keys.nbytes + self._slots.nbytes

    def retain(self, keep: np.ndarray) -> None:
        """Keep only the slots where ``keep`` (one bool per slot) is set, renumbered in order; the table is rebuilt."""
        taken = self._keys != _FREE
        keys, slots = self._keys[taken], self._slots[taken]
        kept = keep[slots]
        renumbered = (np.cumsum(keep) - 1).astype(np.int32)
        self._bits = max(int(np.ceil(np.log2(max(int(kept.sum()), INITIAL_CAPACITY) / MAX_LOAD))), 4)
        self._keys = np.full(1 << self._bits, _FREE, np.int64)
        self._slots = np.zeros(1 << self._bits, np.int32)
        self.size = 0
        self.add(keys[kept], renumbered[slots[kept]])

    def _home(self, keys: np.ndarray) -> np.ndarray:
        """Each key's first table entry."""
        return ((keys.view(np.uint64) * _GOLDEN) >> np.uint64(64 - self._bits)).astype(np.intp)

    def find(self, keys: np.ndarray) -> np.ndarray:
        """The slot of each key, -1 for keys not in the table."""
        slots = np.full(len(keys), -1, np.int64)
        pending, entry = np.arange(len(keys)), self._home(keys)
        while pending.size:
            stored = self._keys[entry]
            hit = stored == keys[pending]
            slots[pending[hit]] = self._slots[entry[hit]]
            probe = ~hit & (stored != _FREE)
            pending, entry = pending[probe], (entry[probe] + 1) & (len(self._keys) - 1)
        return slots

    def add(self, keys: np.ndarray, slots: np.ndarray) -> None:
        """Add unique ``keys`` that are not in the table yet, with their ``slots``; grows the table as needed."""
        self.size += len(keys)
        if self.size > MAX_LOAD * len(self._keys):
            taken = self._keys != _FREE
            keys, slots = np.concatenate([self._keys[taken], keys]), np.concatenate([self._slots[taken], slots])
            self._bits = int(np.ceil(np.log2(self.size / MAX_LOAD)))
            self._keys = np.full(1 << self._bits, _FREE, np.int64)
            self._slots = np.zeros(1 << self._bits, np.int32)
        entry = self._home(keys)
        while keys.size:
            free = np.flatnonzero(self._keys[entry] == _FREE)
            self._keys[entry[free]] = keys[free]
            # Keys that share a free entry: the one whose write stuck takes it, the others probe on.
            won = free[self._keys[entry[free]] == keys[free]]
            self._slots[entry[won]] = slots[won]
            rest = np.ones(len(keys), bool)
            rest[won] = False
            keys, slots, entry = keys[rest], slots[rest], (entry[rest] + 1) & (len(self._keys) - 1)


class WorldMap:
    """A voxel-hashed coloured point map fused from posed frames, optionally with a TSDF mesh beside it."""

    def __init__(self, config: MappingConfig = MappingConfig()):
        self.config = config
        self._index = VoxelIndex()
        self._frames = 0
        # Per slot: sums of x, y, z, r, g, b and the hit count, one row per voxel so a frame adds in one scatter.
        self._sums = np.zeros((INITIAL_CAPACITY, 7))
        self._observations = np.zeros(INITIAL_CAPACITY, np.int32)
        self._created = np.zeros(INITIAL_CAPACITY, np.int32)   # the frame count when each voxel was first hit
        self._tsdf = None
        if config.tsdf:
            self._tsdf = o3d.t.geometry.VoxelBlockGrid(
                attr_names=("tsdf", "weight", "color"), attr_dtypes=(o3d.core.float32,) * 3,
                attr_channels=(1, 1, 3), voxel_size=config.tsdf_voxel_size,
                block_resolution=TSDF_BLOCK_RESOLUTION, block_count=TSDF_INITIAL_BLOCKS, device=_CPU)

    @property
    def n_voxels(self) -> int:
        """Occupied voxels (before the ``min_observations`` filter)."""
        return self._index.size

    @property
    def n_frames(self) -> int:
        """Frames integrated so far."""
        return self._frames

    @property
    def nbytes(self) -> int:
        """Bytes of the map's own buffers: the voxel hash table and the per-voxel arrays (not the TSDF grid)."""
        return self._index.nbytes + self._sums.nbytes + self._observations.nbytes + self._created.nbytes

    def integrate(self, frame: Frame, pose: np.ndarray) -> None:
        """Fuse one frame taken at ``pose`` (T_world_camera) into the map (and the TSDF volume, if on)."""
        pose = np.asarray(pose, dtype=np.float64)
        check_rigid(pose)
        cfg = self.config
        points, colors = back_project(frame, pose, cfg.max_depth, cfg.stride)
        self._frames += 1
        if self._tsdf is not None:
            self._integrate_tsdf(frame, pose)
        if len(points):
            self._add_points(points, colors)
        if cfg.prune_after and self._frames % cfg.prune_after == 0:
            self._prune()

    def _add_points(self, points: np.ndarray, colors: np.ndarray) -> None:
        """Add one frame's world points and colours to their voxels."""
        cfg = self.config
        keys = pack_cells(np.floor(points / cfg.voxel_size))
        # Neighbouring pixels of a row often share a voxel (half of them at 640x480): one key per run of equal
        # keys is sorted, and each point takes its run's voxel.
        starts = np.flatnonzero(np.concatenate([[True], keys[1:] != keys[:-1]]))
        keys, run_voxel = np.unique(keys[starts], return_inverse=True)
        inverse = np.repeat(run_voxel, np.diff(np.append(starts, len(points))))
        slots = self._slots(keys)
        weights = [*points.T, *colors.T, None]   # None: bincount counts the hits
        self._sums[slots] += np.stack([np.bincount(inverse, w, len(keys)) for w in weights], axis=1)
        self._observations[slots] += 1

    def _integrate_tsdf(self, frame: Frame, pose: np.ndarray) -> None:
        """Integrate the frame into the TSDF grid (extrinsic = world-to-camera, the inverse of ``pose``)."""
        cfg = self.config
        intrinsic = o3d.core.Tensor(frame.intrinsics.matrix, o3d.core.float64)
        extrinsic = o3d.core.Tensor(np.linalg.inv(pose), o3d.core.float64)
        depth = o3d.t.geometry.Image(o3d.core.Tensor(frame.depth))
        color = o3d.t.geometry.Image(o3d.core.Tensor(frame.rgb.astype(np.float32) / 255.0))
        trunc = cfg.tsdf_trunc / cfg.tsdf_voxel_size
        blocks = self._tsdf.compute_unique_block_coordinates(depth, intrinsic, extrinsic, 1.0, cfg.max_depth, trunc)
        if blocks.shape[0]:
            self._tsdf.integrate(blocks, depth, color, intrinsic, intrinsic, extrinsic, 1.0, cfg.max_depth, trunc)

    def _slots(self, keys: np.ndarray) -> np.ndarray:
        """Slots of the sorted unique packed ``keys``, creating (in key order) those of voxels new to the map."""
        slots = self._index.find(keys)
        new = np.flatnonzero(slots < 0)
        if new.size:
            created = np.arange(self._index.size, self._index.size + new.size, dtype=np.int32)
            self._index.add(keys[new], created)
            slots[new] = created
            self._reserve(self._index.size)
            self._created[created] = self._frames
        return slots

    def _prune(self) -> None:
        """Delete the voxels hit in one frame only, ``prune_after`` or more frames ago (unconfirmed sensor noise)."""
        n = self.n_voxels
        stale = (self._observations[:n] < 2) & (self._created[:n] <= self._frames - self.config.prune_after)
        if not stale.any():
            return
        keep = ~stale
        self._index.retain(keep)
        m = self._index.size
        for name in ("_sums", "_observations", "_created"):
            values = getattr(self, name)
            values[:m] = values[:n][keep]
            values[m:n] = 0

    def _reserve(self, n: int) -> None:
        """Grow the per-voxel arrays (by doubling) to hold at least ``n`` voxels."""
        capacity = len(self._sums)
        if n <= capacity:
            return
        while capacity < n:
            capacity *= 2
        for name in ("_sums", "_observations", "_created"):
            old = getattr(self, name)
            grown = np.zeros((capacity, *old.shape[1:]), old.dtype)
            grown[:len(old)] = old
            setattr(self, name, grown)

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """Averaged voxel positions (N, 3) and colours (N, 3, in [0, 1]) of voxels seen ``min_observations`` times."""
        sums = self._sums[:self.n_voxels][self._seen()]   # a view when all are seen: a house holds millions
        hits = sums[:, 6:]
        return sums[:, :3] / hits, np.clip(sums[:, 3:6] / hits, 0.0, 1.0)

    def heights(self) -> np.ndarray:
        """The z of ``points()`` alone (N,): a detector that looks for the floor reads one column, not six."""
        sums = self._sums[:self.n_voxels]
        return (sums[:, 2] / sums[:, 6])[self._seen()]

    def _seen(self) -> slice | np.ndarray:
        """The voxels (of the first ``n_voxels``) seen ``min_observations`` times: all of them, or a mask."""
        if self.config.min_observations > 1:
            return self._observations[:self.n_voxels] >= self.config.min_observations
        return slice(None)

    def budgeted_points(self, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """At most ``point_budget`` of ``points()``: a random subset drawn by ``seed`` (kept in map order)."""
        points, colors = self.points()
        if len(points) <= self.config.point_budget:
            return points, colors
        keep = np.sort(np.random.default_rng(seed).choice(len(points), self.config.point_budget, replace=False))
        return points[keep], colors[keep]

    def point_cloud(self) -> o3d.geometry.PointCloud:
        """``points()`` as a coloured Open3D point cloud."""
        points, colors = self.points()
        return point_cloud(points, colors)

    def mesh(self) -> o3d.geometry.TriangleMesh:
        """The TSDF grid's coloured triangle mesh; ValueError unless the map was made with ``tsdf=True``.

        Like ``points()``, the mesh keeps only surfaces seen in at least ``min_observations`` frames (TSDF weight).
        """
        if self._tsdf is None:
            raise ValueError("this map keeps no TSDF volume; make it with MappingConfig(tsdf=True) for a mesh")
        # Open3D keeps voxels whose weight (frames) is strictly above the threshold.
        threshold = self.config.min_observations - 0.5
        return self._tsdf.extract_triangle_mesh(weight_threshold=threshold).to_legacy()

    def save(self, path_ply: Path, mesh_path: Path | None = None) -> None:
        """Write the point cloud to ``path_ply`` (and the TSDF mesh to ``mesh_path``), each atomically."""
        mesh = None if mesh_path is None else self.mesh()
        cloud = self.point_cloud()
        atomic_write(path_ply, lambda tmp: _o3d_write(o3d.io.write_point_cloud, tmp, cloud, path_ply))
        if mesh is not None:
            atomic_write(mesh_path, lambda tmp: _o3d_write(o3d.io.write_triangle_mesh, tmp, mesh, mesh_path))
        log.info("saved a map of %d points from %d frames to %s", len(cloud.points), self._frames, path_ply)


def _o3d_write(writer: Callable[[str, object], bool], tmp: str, geometry: object, path: Path) -> None:
    if not writer(tmp, geometry):
        raise OSError(f"Open3D could not write {path}")
