"""Point-cloud geometry shared by the stages: back-projection, transforms, voxel down-sampling, voxel keys.

Back-projection is the student report's equations 1-3 in semmap's optical convention: pixel (u, v) with
z-depth d becomes the camera point ``((u - cx) d / fx, (v - cy) d / fy, d)``, then ``T_world_camera`` maps it
to the world. Invalid depth (0, NaN, inf, negative, beyond ``max_depth``) is dropped: the report's code
turned such pixels into points at the camera centre.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from semmap.types import Frame

#: Bits per axis of a packed voxel key; cells must lie within +-2^20 voxels of the origin (+-21 km at 2 cm).
KEY_BITS = 21
_KEY_OFFSET = 1 << (KEY_BITS - 1)
_KEY_MASK = (1 << KEY_BITS) - 1


def back_project(frame: Frame, pose: np.ndarray | None = None, max_depth: float = np.inf,
                 stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and their colours (N, 3, float in [0, 1]) of a frame's valid pixels.

    ``pose`` defaults to the frame's ground-truth pose; ``stride`` keeps every stride-th row and column.
    """
    pose = _pose_of(frame, pose)
    depth = frame.depth[::stride, ::stride]
    rows, cols = np.divmod(np.flatnonzero(_depth_valid(depth, max_depth)), depth.shape[1])
    full = rows * (stride * frame.depth.shape[1]) + cols * stride   # indices in the full-resolution image
    points = _to_world(frame, pose, stride, rows, cols, frame.depth.reshape(-1)[full].astype(np.float64))
    return points, frame.rgb.reshape(-1, 3)[full].astype(np.float64) / 255.0


def lift_mask(frame: Frame, pose: np.ndarray, mask: np.ndarray, max_depth: float,
              stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of ``mask`` (over the strided image) with valid depth, as flat indices into the strided image
    in row order, and their world points (N, 3), as ``back_project`` computes them.

    Only the mask's pixels are tested and lifted, and no colours are read: detectors lift a few segments'
    pixels per frame, thousands of times per map.
    """
    pixels = np.flatnonzero(mask)
    rows, cols = np.divmod(pixels, mask.shape[1])
    z = frame.depth.reshape(-1)[rows * (stride * frame.depth.shape[1]) + cols * stride]
    keep = _depth_valid(z, max_depth)
    points = _to_world(frame, _pose_of(frame, pose), stride, rows[keep], cols[keep], z[keep].astype(np.float64))
    return pixels[keep], points


def _pose_of(frame: Frame, pose: np.ndarray | None) -> np.ndarray:
    pose = frame.pose_gt if pose is None else pose
    if pose is None:
        raise ValueError(f"frame {frame.index} has no pose to back-project with")
    return pose


def _to_world(frame: Frame, pose: np.ndarray, stride: int, rows: np.ndarray, cols: np.ndarray,
              z: np.ndarray) -> np.ndarray:
    """World points of strided pixels (``rows``, ``cols``) at z-depths ``z``."""
    k = frame.intrinsics
    # camera point = (x_ray, y_ray, 1) * z per pixel; world = R camera + t, written out per axis: a third of the
    # passes over the points that a stacked (N, 3) array and a matrix product take, at 300,000 points a frame
    x_ray = ((np.arange(-(-frame.depth.shape[1] // stride)) * stride - k.cx) / k.fx)[cols]
    y_ray = ((np.arange(-(-frame.depth.shape[0] // stride)) * stride - k.cy) / k.fy)[rows]
    points = np.empty((len(z), 3))
    for axis in range(3):
        r = pose[axis, :3]
        points[:, axis] = (r[0] * x_ray + r[1] * y_ray + r[2]) * z + pose[axis, 3]
    return points


def _depth_valid(depth: np.ndarray, max_depth: float) -> np.ndarray:
    valid = (depth > 0) & (depth <= max_depth)   # NaN fails both tests
    if not np.isfinite(max_depth):
        valid &= np.isfinite(depth)
    return valid


def voxel_downsample(points: np.ndarray, colors: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """One averaged point (and colour) per occupied voxel of side ``voxel`` metres (Open3D)."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.colors = o3d.utility.Vector3dVector(colors)
    down = pcd.voxel_down_sample(voxel)
    return np.asarray(down.points), np.asarray(down.colors)


def pack_cells(cells: np.ndarray) -> np.ndarray:
    """One non-negative int64 key per integer voxel cell (N, 3), ``KEY_BITS`` bits per axis; ValueError out of range."""
    if len(cells) and (cells.min() < -_KEY_OFFSET or cells.max() >= _KEY_OFFSET):
        raise ValueError(f"voxel cells beyond +-2^{KEY_BITS - 1} of the origin cannot be keyed; "
                         "are the poses in metres?")
    cells = cells.astype(np.int64)
    cells += _KEY_OFFSET
    keys = cells[:, 0] << (2 * KEY_BITS)
    keys |= cells[:, 1] << KEY_BITS
    keys |= cells[:, 2]
    return keys


def unpack_cells(keys: np.ndarray) -> np.ndarray:
    """Integer voxel cells (N, 3) of packed keys (the inverse of ``pack_cells``)."""
    keys = np.asarray(keys, np.int64)
    cells = np.stack([(keys >> (2 * KEY_BITS)) & _KEY_MASK, (keys >> KEY_BITS) & _KEY_MASK, keys & _KEY_MASK], axis=1)
    return cells - _KEY_OFFSET
