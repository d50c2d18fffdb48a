"""Point-cloud geometry shared by the stages: back-projection, transforms, voxel down-sampling.

Back-projection is the student report's equations 1-3 in semmap's optical convention: pixel (u, v) with
z-depth d becomes the camera point ``((u - cx) d / fx, (v - cy) d / fy, d)``, then ``T_world_camera`` maps it
to the world. Invalid depth (0, NaN, inf, negative, beyond ``max_depth``) is dropped: the report's code
turned such pixels into points at the camera centre.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from semmap.types import Frame


def back_project(frame: Frame, pose: np.ndarray | None = None, max_depth: float = np.inf, stride: int = 1,
                 pixels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and their colours (N, 3, float in [0, 1]) of a frame's valid pixels.

    ``pose`` defaults to the frame's ground-truth pose; ``stride`` keeps every stride-th row and column;
    ``pixels`` lifts only those pixels instead, in that order: flat indices into the strided image whose depth
    the caller has found valid (``valid_pixels``; detectors lift a few segments' pixels per frame).
    """
    pose = frame.pose_gt if pose is None else pose
    if pose is None:
        raise ValueError(f"frame {frame.index} has no pose to back-project with")
    k = frame.intrinsics
    height, width = frame.depth.shape
    depth = frame.depth[::stride, ::stride]
    if pixels is None:
        pixels = np.flatnonzero(_depth_valid(depth, max_depth))
    rows, cols = np.divmod(pixels, depth.shape[1])
    full = rows * (stride * width) + cols * stride   # the pixels' indices in the full-resolution image
    z = frame.depth.reshape(-1)[full].astype(np.float64)
    # camera point = (x_ray, y_ray, 1) * z per pixel; world = R camera + t, written out per axis: a third of the
    # passes over the points that a stacked (N, 3) array and a matrix product take, at 300,000 points a frame
    x_ray = ((np.arange(depth.shape[1]) * stride - k.cx) / k.fx)[cols]
    y_ray = ((np.arange(depth.shape[0]) * stride - k.cy) / k.fy)[rows]
    points = np.empty((len(z), 3))
    for axis in range(3):
        r = pose[axis, :3]
        points[:, axis] = (r[0] * x_ray + r[1] * y_ray + r[2]) * z + pose[axis, 3]
    colors = frame.rgb.reshape(-1, 3)[full].astype(np.float64) / 255.0
    return points, colors


def valid_pixels(frame: Frame, mask: np.ndarray, max_depth: float, stride: int = 1) -> np.ndarray:
    """Flat indices of the pixels of ``mask`` (over the strided image) with valid depth, in row order: what
    ``back_project(..., pixels=...)`` lifts. Only the mask's pixels are tested."""
    pixels = np.flatnonzero(mask)
    rows, cols = np.divmod(pixels, mask.shape[1])
    return pixels[_depth_valid(frame.depth[rows * stride, cols * stride], max_depth)]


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
