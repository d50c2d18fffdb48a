"""Registration clouds: a frame's points as Open3D registers them, its planes snapped, its floor levelled."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import open3d as o3d
from scipy.spatial.transform import Rotation

from semmap.geometry import back_project, block_means, point_cloud, vectors
from semmap.registration.settings import CloudsConfig
from semmap.types import Frame

log = logging.getLogger(__name__)
#: Fewer points than this in a registration cloud make the step fail (fall back to the prior).
MIN_POINTS = 300
#: RANSAC trials per plane in ``snap_planes`` (Open3D stops earlier once a plane is found with 99.999999 % confidence).
PLANE_ITERATIONS = 1000
#: ``level_on_floor`` looks at most this many of a frame's largest planes for its floor.
PLANE_SEARCH_LIMIT = 4
#: A normal is fitted to at most this many neighbours within ``NORMAL_RADIUS_VOXELS`` voxels of its point.
NORMAL_NEIGHBOURS = 30
NORMAL_RADIUS_VOXELS = 2.5


def with_normals(pcd: o3d.geometry.PointCloud, voxel: float) -> o3d.geometry.PointCloud:
    """``pcd`` (in place) given unit normals at ``voxel``, each the plane fitted to its neighbours; their sign is
    arbitrary. Every registration cloud's normals (a frame's, a coarse level's, FGR's) are fitted so."""
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=NORMAL_RADIUS_VOXELS * voxel,
                                                              max_nn=NORMAL_NEIGHBOURS))
    return pcd


def registration_points(frame: Frame, clouds: CloudsConfig, pose: np.ndarray | None = None) -> np.ndarray:
    """The points (camera frame unless ``pose`` is given) a frame's registration clouds are made of: every
    ``clouds.stride``-th pixel's, or with ``clouds.average_blocks`` each pixel block's mean."""
    return _points_and_colors(frame, clouds, pose, colors=False)[0]


def _points_and_colors(frame: Frame, clouds: CloudsConfig, pose: np.ndarray | None,
                       colors: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    pose = np.eye(4) if pose is None else pose
    if clouds.average_blocks:
        return block_means(frame, pose, clouds.max_depth, clouds.stride, colors)
    return back_project(frame, pose, clouds.max_depth, clouds.stride)


def frame_cloud(frame: Frame, clouds: CloudsConfig, voxel: float | None = None,
                pose: np.ndarray | None = None) -> o3d.geometry.PointCloud:
    """The frame's registration points (camera frame unless ``pose`` is given), voxel-down-sampled, with normals."""
    voxel = voxel or clouds.voxel_size
    points, colors = _points_and_colors(frame, clouds, pose)
    pcd = point_cloud(points, colors).voxel_down_sample(voxel)
    if len(pcd.points) < MIN_POINTS:   # nothing (close enough) in view: callers treat it as a failed step
        return pcd
    with_normals(pcd, voxel)
    camera = np.zeros(3) if pose is None else np.asarray(pose, float)[:3, 3]
    if pose is None:
        pcd.orient_normals_towards_camera_location(camera)
    if clouds.snap_planes:
        snap_planes(pcd, camera, clouds.snap_planes, clouds.snap_plane_distance_m, clouds.snap_plane_min_share)
    return pcd
def snap_planes(pcd: o3d.geometry.PointCloud, camera: np.ndarray, n_planes: int, distance: float,
                min_share: float) -> int:
    """Snap the ``n_planes`` largest planes of ``pcd`` (in place) onto their RANSAC fit; the number snapped.

    Each plane's inliers (within ``distance``) are projected onto it and take its normal, turned towards
    ``camera``. A plane is taken only while it holds at least ``min_share`` of the cloud's points. Why: a real
    Kinect's floor is not flat in its depth (on the TUM cabinet keyframes it departs from its best plane by
    millimetres to 1.5 cm), and point-to-plane ICP reads in-plane constraints from that which a flat floor
    does not have. On those keyframes the floor turned every registered step too far about the vertical;
    snapped, it does not (reports/tum_cabinet.md).
    """
    points, normals = np.asarray(pcd.points).copy(), np.asarray(pcd.normals).copy()
    free = np.arange(len(points))
    snapped = 0
    for _ in range(n_planes):
        if len(free) < MIN_POINTS:
            break
        model, inliers = pcd.select_by_index(free).segment_plane(distance, 3, PLANE_ITERATIONS)
        if len(inliers) < max(MIN_POINTS, min_share * len(points)):
            break
        normal, offset = np.asarray(model[:3]), float(model[3])
        scale = np.linalg.norm(normal)
        normal, offset = normal / scale, offset / scale
        if normal @ camera + offset < 0:   # the camera on the side the normal points to
            normal, offset = -normal, -offset
        idx = free[np.asarray(inliers)]
        points[idx] -= (points[idx] @ normal + offset)[:, None] * normal
        normals[idx] = normal
        free = np.setdiff1d(free, idx, assume_unique=True)
        snapped += 1
    pcd.points, pcd.normals = vectors(points), vectors(normals)
    return snapped


def level_on_floor(frame: Frame, pose: np.ndarray, clouds: CloudsConfig, max_tilt_deg: float) -> np.ndarray:
    """``pose`` turned about its camera centre so that the frame's floor is level (world z up); unchanged if none.

    The floor is the largest of the frame's planes (RANSAC on its registration cloud, up to ``PLANE_SEARCH_LIMIT``
    planes, each holding ``clouds.snap_plane_min_share`` of the points) whose normal is within ``max_tilt_deg``
    (``registration.anchor.level_max_tilt_deg``) of vertical at ``pose`` and which lies below the camera. The turn
    is the smallest rotation taking its normal to +z, so it changes roll and pitch only: the start's position and
    heading stay.
    """
    pcd = frame_cloud(frame, dataclasses.replace(clouds, snap_planes=0), pose=pose)
    camera = np.asarray(pose, float)[:3, 3]
    enough = max(MIN_POINTS, clouds.snap_plane_min_share * len(pcd.points))
    free = np.arange(len(pcd.points))
    for _ in range(PLANE_SEARCH_LIMIT):
        if len(free) < enough:
            break
        model, inliers = pcd.select_by_index(free).segment_plane(clouds.snap_plane_distance_m, 3, PLANE_ITERATIONS)
        if len(inliers) < enough:
            break
        scale = np.linalg.norm(model[:3])
        normal, offset = np.asarray(model[:3]) / scale, model[3] / scale
        if normal[2] < 0:
            normal, offset = -normal, -offset
        tilt = float(np.degrees(np.arccos(np.clip(normal[2], -1.0, 1.0))))
        if tilt <= max_tilt_deg and normal @ camera + offset > 0:   # horizontal, camera above it
            axis = np.cross(normal, [0.0, 0.0, 1.0])   # |axis| = sin(tilt): the smallest turn of normal onto +z
            levelled = np.asarray(pose, float).copy()
            if np.linalg.norm(axis) > 0:
                turn = Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(tilt)).as_matrix()
                levelled[:3, :3] = turn @ levelled[:3, :3]
            log.info("frame %d: initial pose levelled on its floor (%.2f deg of tilt, %d points)", frame.index, tilt,
                     len(inliers))
            return levelled
        free = np.setdiff1d(free, free[np.asarray(inliers)], assume_unique=True)
    log.warning("frame %d: no floor within %.0f deg of level below the camera; the initial pose is kept as given",
                frame.index, max_tilt_deg)
    return np.asarray(pose, float)
