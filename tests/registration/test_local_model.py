"""The ICP variants' scans and local model: made once per frame, and equal to a merge of the frames in the window."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial.transform import Rotation

from semmap.registration import IcpConfig, RegistrationConfig
from semmap.registration.local_model import LocalModel, make_scan, voxel_keys, voxel_sums
from semmap.registration.variants import icp, scan_of

VOXEL = 0.03


def _corner(seed: int, n: int = 6000) -> o3d.geometry.PointCloud:
    """A floor and two walls seen from the origin (camera frame), coloured by a pattern, normals towards the camera."""
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(-1, 1, n), rng.uniform(0, 2, n)
    face = rng.integers(0, 3, n)
    points = np.where(face[:, None] == 0, np.column_stack([u, np.full(n, 0.8), 1.5 + v]),       # floor (y down)
                      np.where(face[:, None] == 1, np.column_stack([u, -v + 0.8, np.full(n, 3.5)]),   # back wall
                               np.column_stack([np.full(n, 1.0), -v + 0.8, 1.5 + u + 1])))            # side wall
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    colors = 0.5 + 0.5 * np.sin(7 * points[:, [0, 1, 2]] + face[:, None])
    cloud.colors = o3d.utility.Vector3dVector(colors)
    cloud = cloud.voxel_down_sample(VOXEL)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * VOXEL, max_nn=30))
    cloud.orient_normals_towards_camera_location(np.zeros(3))
    return cloud


def _pose(yaw_deg: float, shift) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("y", yaw_deg, degrees=True).as_matrix()
    pose[:3, 3] = shift
    return pose


def _means(points: np.ndarray, voxel: float) -> np.ndarray:
    keys, sums, counts = voxel_sums(voxel_keys(points, voxel), points, np.ones(len(points)))
    return sums / counts[:, None]


def test_the_local_model_holds_the_voxel_means_of_exactly_the_last_frames_in_its_window():
    clouds = [_corner(seed) for seed in range(4)]
    poses = [_pose(3 * i, [0.05 * i, 0, 0.02 * i]) for i in range(4)]
    model = LocalModel(frames=2)
    for cloud, pose in zip(clouds, poses):
        model.add(make_scan(cloud, VOXEL, [4.0, 2.0, 1.0], gradients=False), pose)
    # the first two frames have left; the model is the voxel means of frames 2 and 3 together
    world = [np.asarray(c.points) @ p[:3, :3].T + p[:3, 3] for c, p in zip(clouds, poses)]
    expected = _means(np.vstack(world[2:]), VOXEL)
    fine = model.levels[-1]
    assert len(model) == len(expected) == len(fine)
    np.testing.assert_allclose(np.sort(fine.points, axis=0), np.sort(expected, axis=0), atol=1e-9)
    assert [level.voxel for level in model.levels] == pytest.approx([4 * VOXEL, 2 * VOXEL, VOXEL])
    assert len(model.levels[0]) < len(model.levels[1]) < len(fine)
    np.testing.assert_allclose(np.linalg.norm(fine.normals, axis=1), 1.0)
    assert len(model.cloud.points) == len(fine) and model.cloud.has_normals()


def test_a_scans_coarse_levels_average_its_points_and_normals_and_only_coloured_icp_gets_gradients():
    cloud = _corner(0)
    config = RegistrationConfig(icp=IcpConfig(method="colored"))
    scan = scan_of(cloud, config)
    assert [len(level) for level in scan.levels] == sorted(len(level) for level in scan.levels)
    assert len(scan.levels[-1]) == len(cloud.points)
    for level in scan.levels:
        np.testing.assert_allclose(np.linalg.norm(level.normals, axis=1), 1.0)
        assert np.all(np.einsum("ij,ij->i", level.normals, level.points) <= 1e-9)   # all face the camera
        assert level.gradients is not None and level.gradients.shape == level.points.shape
    plane = scan_of(cloud, RegistrationConfig(icp=IcpConfig(method="point_to_plane")))
    assert all(level.gradients is None for level in plane.levels)


@pytest.mark.parametrize("method", ["colored", "point_to_plane"])
def test_icp_onto_the_local_model_recovers_a_known_motion(method):
    config = RegistrationConfig(icp=IcpConfig(method=method))
    model = LocalModel(frames=8)
    model.add(scan_of(_corner(0), config), np.eye(4))
    truth = _pose(4.0, [0.06, 0.0, -0.04])
    moved = _corner(1)
    moved.transform(np.linalg.inv(truth))   # the same corner seen from the camera at ``truth``
    moved.orient_normals_towards_camera_location(np.zeros(3))
    fit = icp(scan_of(moved, config), model.levels, np.eye(4), config)
    assert fit is not None and fit.fitness > 0.8
    np.testing.assert_allclose(fit.transformation[:3, 3], truth[:3, 3], atol=0.01)
    rotation = Rotation.from_matrix(fit.transformation[:3, :3].T @ truth[:3, :3]).magnitude()
    assert np.degrees(rotation) < 0.5


def test_icp_finds_nothing_when_the_model_is_out_of_reach():
    config = RegistrationConfig()
    model = LocalModel(frames=8)
    model.add(scan_of(_corner(0), config), _pose(0, [50.0, 0, 0]))
    assert icp(scan_of(_corner(1), config), model.levels, np.eye(4), config) is None
