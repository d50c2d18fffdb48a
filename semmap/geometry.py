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
                 mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and their colours (N, 3, float in [0, 1]) of a frame's valid pixels.

    ``pose`` defaults to the frame's ground-truth pose; ``stride`` keeps every stride-th row and column;
    ``mask`` (H, W) bool keeps only those pixels.
    """
    pose = frame.pose_gt if pose is None else pose
    if pose is None:
        raise ValueError(f"frame {frame.index} has no pose to back-project with")
    k = frame.intrinsics
    depth = frame.depth[::stride, ::stride]
    if mask is None:
        v, u = np.nonzero(np.isfinite(depth) & (depth > 0) & (depth <= max_depth))
    else:   # a segment's mask: test the depth of its pixels only (detectors lift many masks per frame)
        v, u = np.nonzero(mask[::stride, ::stride])
        d = depth[v, u]
        valid = np.isfinite(d) & (d > 0) & (d <= max_depth)
        v, u = v[valid], u[valid]
    z = depth[v, u].astype(np.float64)
    u, v = u * stride, v * stride
    cam = np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], axis=1)
    # einsum, not BLAS matmul: multi-threaded BLAS on (N,3)x(3,3) stalls badly when the cores are shared
    points = np.einsum("nj,ij->ni", cam, pose[:3, :3]) + pose[:3, 3]
    colors = frame.rgb[v, u].astype(np.float64) / 255.0
    return points, colors


def voxel_downsample(points: np.ndarray, colors: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """One averaged point (and colour) per occupied voxel of side ``voxel`` metres (Open3D)."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.colors = o3d.utility.Vector3dVector(colors)
    down = pcd.voxel_down_sample(voxel)
    return np.asarray(down.points), np.asarray(down.colors)
