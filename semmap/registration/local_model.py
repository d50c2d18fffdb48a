"""The ICP variants' clouds: a frame's scan at every ICP scale, and the local model that frames register against.

``icp``, ``fgr_icp`` and ``multiway``'s streaming ICP register coarse to fine (``registration.icp.scales``). A
frame's ``Scan`` holds its registration cloud at every scale, made once per frame: a coarse level averages the
fine points, colours and normals per coarse voxel (no normals estimated again), and for coloured ICP each level's
colour gradients are computed once, on the frame's own points. The ``LocalModel`` holds the last
``clouds.local_map_frames`` trusted frames in the world as per-voxel sums at every scale: each frame is added
once and subtracted once when it ages out, so the model is never merged, down-sampled or given normals anew.
Its voxel means are those of the frames' points in the window, as a down-sampled merge of those frames would be;
only the coarse levels' normals are fitted anew, on their few points, once per added frame.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from semmap.geometry import point_cloud
from semmap.registration.clouds import NORMAL_RADIUS_VOXELS, with_normals

#: Tensor clouds for Open3D's tensor ICP are single precision: ample for indoor scenes tens of metres across.
DTYPE = o3d.core.float32
#: Neighbours of a point's colour gradient fit (Open3D's default), within ``NORMAL_RADIUS_VOXELS`` as its normal's.
GRADIENT_NEIGHBOURS = 30
_OFFSET = 1 << 20   # voxel indices are packed into 21 bits per axis: +-2^20 voxels (31 km at 3 cm)


def voxel_keys(points: np.ndarray, voxel: float) -> np.ndarray:
    """One int64 per point naming its voxel of side ``voxel`` on the world grid (origin at 0)."""
    index = np.floor(points / voxel).astype(np.int64) + _OFFSET
    if len(index) and (index.min() < 0 or index.max() >= 2 * _OFFSET):
        raise ValueError(f"points lie more than {_OFFSET * voxel:.0f} m from the origin: voxel keys would collide")
    return (index[:, 0] << 42) | (index[:, 1] << 21) | index[:, 2]


def voxel_sums(keys: np.ndarray, values: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per distinct key (sorted): the sums of ``values``' rows and of ``counts``."""
    if not len(keys):
        return keys, values[:0], counts[:0]
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])
    return keys[starts], np.add.reduceat(values[order], starts, axis=0), np.add.reduceat(counts[order], starts)


@dataclass(eq=False)
class Level:
    """One scale of a registration cloud: points, colours (0-1), unit normals and, for coloured ICP, the colours'
    gradients along the surface, N x 3 each."""

    voxel: float
    points: np.ndarray
    colors: np.ndarray
    normals: np.ndarray
    gradients: np.ndarray | None = None
    _tensor: o3d.t.geometry.PointCloud | None = None

    def __len__(self) -> int:
        return len(self.points)

    @property
    def tensor(self) -> o3d.t.geometry.PointCloud:
        """The level as Open3D's tensor cloud (made once), as ``o3d.t.pipelines.registration.icp`` reads it."""
        if self._tensor is None:
            cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(self.points, DTYPE))
            cloud.point.colors = o3d.core.Tensor(self.colors, DTYPE)
            cloud.point.normals = o3d.core.Tensor(self.normals, DTYPE)
            if self.gradients is not None:
                cloud.point.color_gradients = o3d.core.Tensor(self.gradients, DTYPE)
            self._tensor = cloud
        return self._tensor

    def values(self, pose: np.ndarray) -> np.ndarray:
        """Points, colours, normals (and gradients) moved by ``pose``, side by side (N x 9 or N x 12)."""
        rotation, translation = pose[:3, :3], pose[:3, 3]
        parts = [self.points @ rotation.T + translation, self.colors, self.normals @ rotation.T]
        if self.gradients is not None:
            parts.append(self.gradients @ rotation.T)
        return np.hstack(parts)


def level_from_sums(voxel: float, sums: np.ndarray, counts: np.ndarray) -> Level:
    """The voxel means of summed values (``Level.values`` layout); normals renormalised, those that cancel dropped."""
    means = sums / counts[:, None]
    normals = means[:, 6:9]
    length = np.linalg.norm(normals, axis=1)
    keep = length > 1e-6
    means, normals, length = means[keep], normals[keep], length[keep]
    return Level(voxel, means[:, :3], np.clip(means[:, 3:6], 0, 1), normals / length[:, None],
                 means[:, 9:12] if means.shape[1] == 12 else None)


def _normals(points: np.ndarray, guess: np.ndarray, voxel: float) -> np.ndarray:
    """Normals fitted to ``points`` as the fine cloud's are (``clouds.with_normals``), turned to agree with
    ``guess``."""
    normals = np.asarray(with_normals(point_cloud(points), voxel).normals)
    return np.where((np.einsum("ij,ij->i", normals, guess) < 0)[:, None], -normals, normals)


def _gradients(level: Level) -> np.ndarray:
    cloud = level.tensor
    cloud.estimate_color_gradients(max_nn=GRADIENT_NEIGHBOURS, radius=NORMAL_RADIUS_VOXELS * level.voxel)
    return cloud.point.color_gradients.numpy().astype(float)


@dataclass(eq=False)
class Scan:
    """A frame's registration cloud (camera frame) at every ICP scale, coarse to fine as ``icp.scales`` lists them.

    ``cloud`` is the finest, as Open3D's legacy pipeline reads it: fitness and information are measured on it, FGR
    registers it.
    """

    cloud: o3d.geometry.PointCloud
    levels: list[Level]


def make_scan(cloud: o3d.geometry.PointCloud, voxel_size: float, scales: list[float], gradients: bool) -> Scan:
    """The scan of a frame's registration cloud (camera frame, with normals) at ``scales`` x ``voxel_size``; a scale
    of 1 or less is the cloud itself, its normals turned to face the camera. With ``gradients``, each level's colour
    gradients (coloured ICP)."""
    points, colors = np.asarray(cloud.points), np.asarray(cloud.colors)
    normals = np.asarray(cloud.normals) if cloud.has_normals() else np.zeros_like(points)
    away = np.einsum("ij,ij->i", normals, points) > 0
    if away.any():   # facing the camera, so that normals of one surface seen from different frames average
        normals = np.where(away[:, None], -normals, normals)
    if not cloud.has_colors():
        colors = np.zeros_like(points)
    fine = Level(voxel_size, points, colors, normals)
    levels = []
    for scale in scales:
        if scale <= 1 or not len(points):
            level = Level(scale * voxel_size, points, colors, normals)
        else:
            voxel = scale * voxel_size
            keys, sums, counts = voxel_sums(voxel_keys(points, voxel), fine.values(np.eye(4)), np.ones(len(points)))
            level = level_from_sums(voxel, sums, counts)
        if gradients and len(level):
            level.gradients = _gradients(level)
        levels.append(level)
    return Scan(cloud, levels)


class LocalModel:
    """The last ``frames`` scans added, in the world, as per-voxel sums at every scale of the scans."""

    def __init__(self, frames: int):
        self.frames = frames
        self._window: deque[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = deque()
        self._sums: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []   # per level: keys, sums, counts
        self._voxels: list[float] = []
        self._levels: list[Level] | None = None
        self._cloud: o3d.geometry.PointCloud | None = None

    def __len__(self) -> int:
        """Voxels at the finest scale."""
        return len(self._sums[-1][0]) if self._sums else 0

    def add(self, scan: Scan, pose: np.ndarray) -> None:
        """Add ``scan`` at ``pose`` (camera to world); the oldest scan leaves once more than ``frames`` are held."""
        pose = np.asarray(pose, float)
        contribution = []
        for level in scan.levels:
            values = level.values(pose)
            contribution.append(voxel_sums(voxel_keys(values[:, :3], level.voxel), values, np.ones(len(values))))
        if self._sums and len(self._sums) != len(contribution):
            raise ValueError("a scan's levels must match the local model's")
        self._voxels = [level.voxel for level in scan.levels]
        self._window.append(contribution)
        expired = self._window.popleft() if len(self._window) > self.frames else None
        merged = []
        for i, (keys, sums, counts) in enumerate(contribution):
            parts = [(keys, sums, counts)]
            if self._sums:
                parts.append(self._sums[i])
            if expired is not None:
                old_keys, old_sums, old_counts = expired[i]
                parts.append((old_keys, -old_sums, -old_counts))
            keys, sums, counts = voxel_sums(*(np.concatenate(column) for column in zip(*parts)))
            keep = counts > 0.5
            merged.append((keys[keep], sums[keep], counts[keep]))
        self._sums = merged
        self._levels = self._cloud = None

    @property
    def levels(self) -> list[Level]:
        """The model at every scale (voxel means), coarse to fine; made once per added scan.

        The finest level's normals are the frames' normals averaged per voxel. A coarse level's are fitted to its
        own points, its surface at its own scale (few points, so little cost): averaged fine normals keep the
        noise of real Kinect depth, and on the TUM cabinet's sparse keyframes that lost tracks the fitted ones
        keep (reports/registration.md, "The ICP family on a persistent local model")."""
        if self._levels is None:
            levels = [level_from_sums(voxel, sums, counts) for voxel, (_, sums, counts) in zip(self._voxels, self._sums)]
            finest = min(self._voxels, default=0.0)
            for level in levels:
                if level.voxel > finest and len(level):
                    level.normals = _normals(level.points, level.normals, level.voxel)
            self._levels = levels
        return self._levels

    @property
    def cloud(self) -> o3d.geometry.PointCloud:
        """The finest level as Open3D's legacy cloud, with normals: fitness and information are measured on it."""
        if self._cloud is None:
            fine = self.levels[-1] if self._sums else Level(0.0, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
            self._cloud = point_cloud(fine.points, fine.colors, fine.normals)
        return self._cloud
