"""TUM RGB-D: trajectory files round trip and name bad lines; the bundled fr3/cabinet keyframes load with poses
in semmap's convention (camera-to-world, world z up); the TUM download layout is associated as associate.py does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
import yaml
from PIL import Image
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

import semmap
from semmap.errors import InputError
from semmap.io.tum import pose_from_tum, pose_to_tum, read_tum_trajectory, write_tum_trajectory
from semmap.registration import CloudsConfig
from semmap.registration.clouds import frame_cloud
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.tum import (
    associate_timestamps,
    bundled_tum_cabinet_dir,
    load_cabinet_cuboid,
    load_tum_sequence,
    load_yolo_boxes,
)
from semmap.types import Frame, Intrinsics, Trajectory, check_rigid


@pytest.fixture(scope="module")
def cabinet():
    return load_tum_sequence(bundled_tum_cabinet_dir())


def world_points(frame: Frame, step: int, pose: np.ndarray | None = None) -> np.ndarray:
    """Pinhole back-projection of every ``step``-th pixel with valid depth, moved by ``pose`` (default pose_gt)."""
    k = frame.intrinsics
    v, u = np.mgrid[0:k.height:step, 0:k.width:step]
    z = frame.depth[::step, ::step]
    valid = z > 0
    z = z[valid]
    camera = np.column_stack([(u[valid] - k.cx) * z / k.fx, (v[valid] - k.cy) * z / k.fy, z])
    pose = frame.pose_gt if pose is None else pose
    return camera @ pose[:3, :3].T + pose[:3, 3]


def median_nn(frame_a: Frame, frame_b: Frame, pose_a: np.ndarray, pose_b: np.ndarray) -> float:
    """Median distance from frame b's points (every 8th pixel) to the nearest of frame a's (every 2nd)."""
    dist, _ = cKDTree(world_points(frame_a, 2, pose_a)).query(world_points(frame_b, 8, pose_b))
    return float(np.median(dist))


# ---------------------------------------------------------------------------------------------- trajectories


def test_trajectory_round_trips_to_1e9_with_canonical_quaternions(tmp_path, rng):
    poses = np.tile(np.eye(4), (20, 1, 1))
    poses[:, :3, :3] = Rotation.random(20, random_state=rng).as_matrix()
    poses[:, :3, 3] = rng.uniform(-10, 10, (20, 3))
    traj = Trajectory(1341841278.8427 + 0.0333 * np.arange(20), poses)
    path = write_tum_trajectory(tmp_path / "poses.txt", traj, header="written by a test\nsecond line")

    back = read_tum_trajectory(path)
    assert np.array_equal(back.timestamps, traj.timestamps)
    assert np.abs(back.poses - traj.poses).max() < 1e-9
    lines = path.read_text().splitlines()
    assert lines[:3] == ["# written by a test", "# second line", "# timestamp tx ty tz qx qy qz qw"]
    assert all(float(line.split()[7]) >= 0 for line in lines[3:])
    t, q = pose_to_tum(poses[0])
    assert q[3] >= 0 and np.abs(pose_from_tum(t, -q) - poses[0]).max() < 1e-12


@pytest.mark.parametrize("bad_row, reason", [
    ("3.0 0 0 0 0 0 1", "expected 8 numbers, got 7"),
    ("3.0 0 0 x 0 0 0 1", "not a number: 'x'"),
    ("3.0 0 0 nan 0 0 0 1", "finite"),
    ("3.0 0 0 0 0 0 0 0", "quaternion is all zeros"),
    ("1.0 0 0 0 0 0 0 1", "before the previous row"),
])
def test_bad_trajectory_lines_name_file_and_line(tmp_path, bad_row, reason):
    path = tmp_path / "poses.txt"
    path.write_text(f"# timestamp tx ty tz qx qy qz qw\n\n2.0 1 2 3 0 0 0.7 0.7\n{bad_row}\n")
    with pytest.raises(InputError) as err:
        read_tum_trajectory(path)
    assert str(err.value).startswith(f"{path}: line 4: ")
    assert reason in str(err.value)


# ---------------------------------------------------------------------------------------------- bundled cabinet


def test_cabinet_has_58_frames_of_640x480_with_fr3_intrinsics_and_rigid_poses(cabinet):
    assert Path(cabinet.root) == Path(semmap.__file__).parent / "data" / "tum_fr3_cabinet"
    assert (cabinet.root / "LICENSE.md").is_file()
    assert len(cabinet) == 58 and len(cabinet.poses) == 58
    assert cabinet.intrinsics == Intrinsics(535.4, 539.2, 320.1, 247.6, 640, 480)
    check_rigid(cabinet.poses.poses)
    frame = cabinet.frame(57)
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (480, 640) and frame.depth.dtype == np.float32
    assert 0.5 < np.median(frame.depth[frame.depth > 0]) < 4.0  # metres, so value / 5000
    assert np.array_equal(frame.pose_gt, cabinet.poses.poses[57])
    assert frame.timestamp == cabinet.timestamps[57] == cabinet.poses.timestamps[57]


def test_frames_0_and_1_overlap_with_poses_as_camera_to_world(cabinet):
    f0, f1 = cabinet.frame(0), cabinet.frame(1)
    as_given = median_nn(f0, f1, f0.pose_gt, f1.pose_gt)  # frame 0's pose is the worst fit
    inverted = median_nn(f0, f1, np.linalg.inv(f0.pose_gt), np.linalg.inv(f1.pose_gt))
    assert as_given < 0.04
    assert inverted > 0.10 and inverted > 3 * as_given


@pytest.mark.parametrize("a, b", [(3, 6), (30, 33), (45, 48)])
def test_frames_three_apart_align_only_with_their_poses(cabinet, a, b):
    fa, fb = cabinet.frame(a), cabinet.frame(b)
    as_given = median_nn(fa, fb, fa.pose_gt, fb.pose_gt)
    no_motion = median_nn(fa, fb, np.eye(4), np.eye(4))
    inverted = median_nn(fa, fb, np.linalg.inv(fa.pose_gt), np.linalg.inv(fb.pose_gt))
    assert as_given < 0.015
    assert no_motion > 2 * as_given and no_motion > 0.025
    assert inverted > 0.15


def test_cabinet_cuboid_stands_on_the_floor_and_wraps_the_cabinet_points(cabinet):
    centroid, extent, yaw = load_cabinet_cuboid()
    assert np.allclose(extent, [0.79, 0.45, 0.55], atol=0.005)
    assert centroid[2] - extent[2] / 2 == pytest.approx(0.009, abs=0.001)
    for i in (10, 30):
        points = world_points(cabinet.frame(i), 4)
        assert np.mean(np.abs(points[:, 2]) < 0.03) > 0.3  # world z up, floor at z = 0
        rot = Rotation.from_euler("z", yaw).as_matrix()
        local = np.abs((points - centroid) @ rot)  # box frame
        near = np.all(local <= extent / 2 + 0.3, axis=1)
        on_box = np.all(local <= extent / 2 + 0.03, axis=1)
        deep_inside = np.all(local <= extent / 2 - 0.05, axis=1)
        assert on_box.sum() > 0.4 * near.sum()  # most points near the box lie on its faces
        assert deep_inside.sum() < 0.01 * near.sum()  # a solid cabinet: the camera sees only its surface


def test_yolo_boxes_are_0_based():
    root = bundled_tum_cabinet_dir()
    assert (root / "detections_2d_yolo" / "0000_yolo2_0.15.txt").read_text().split() == \
        ["175", "24", "385", "373", "0.42"]
    assert load_yolo_boxes(root, 0).tolist() == [[174.0, 23.0, 385.0, 373.0, 0.42]]
    assert load_yolo_boxes(root, 20).shape == (0, 5)  # an empty file: no detections


# ---------------------------------------------------------------------------------------------- download layout


def reference_associate(first: list[float], second: list[float], max_difference: float) -> list[tuple]:
    """TUM's associate.py ``associate`` (offset 0), on stamp lists."""
    first_keys, second_keys = list(first), list(second)
    candidates = sorted((abs(a - b), a, b) for a in first_keys for b in second_keys if abs(a - b) < max_difference)
    matches = []
    for _, a, b in candidates:
        if a in first_keys and b in second_keys:
            first_keys.remove(a)
            second_keys.remove(b)
            matches.append((a, b))
    return sorted(matches)


def test_associate_timestamps_matches_tum_associate_py(rng):
    first = np.sort(rng.uniform(0, 10, 300))
    second = np.sort(rng.uniform(0, 10, 250))
    i, j = associate_timestamps(first, second, 0.02)
    assert list(zip(first[i], second[j])) == reference_associate(first.tolist(), second.tolist(), 0.02)
    assert len(i) > 50


RGB_STAMPS = [10.0, 10.1, 10.2, 10.3, 10.316, 10.4, 10.6]
DEPTH_STAMPS = [10.005, 10.092, 10.195, 10.213, 10.311, 10.5, 10.601]


def write_download_layout(root: Path) -> Path:
    """A tiny TUM download folder: 7 colour and 7 depth images with jittered stamps, 100 Hz ground truth.

    Colour image i is filled with 30 * i, depth image j with (j + 1) * 0.2 m; the ground-truth pose at stamp t
    has x = t. Pairs: rgb 0-2 with depth 0-2 and rgb 4 with depth 4 (it is closer to depth 4 than rgb 3 is);
    rgb 3 and 5 and depth 3 and 5 have no partner; the pair at 10.6 has no ground truth (it stops at 10.42).
    """
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    header = "# colour images\n# file: 'tiny.bag'\n# timestamp filename\n"
    rgb_rows, depth_rows = [], []
    for i, stamp in enumerate(RGB_STAMPS):
        Image.fromarray(np.full((480, 640, 3), 30 * i, dtype=np.uint8)).save(root / f"rgb/{stamp:.6f}.png")
        rgb_rows.append(f"{stamp:.6f} rgb/{stamp:.6f}.png")
    for j, stamp in enumerate(DEPTH_STAMPS):
        depth = np.full((480, 640), (j + 1) * 1000, dtype=np.uint16)
        Image.fromarray(depth).save(root / f"depth/{stamp:.6f}.png")
        depth_rows.append(f"{stamp:.6f} depth/{stamp:.6f}.png")
    (root / "rgb.txt").write_text(header + "\n".join(rgb_rows) + "\n")
    (root / "depth.txt").write_text(header + "\n".join(depth_rows) + "\n")
    gt_stamps = np.round(np.arange(9.99, 10.425, 0.01), 4)
    gt_rows = [f"{t!r} {t!r} 0 1.5 0 0 0 1" for t in gt_stamps.tolist()]
    (root / "groundtruth.txt").write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(gt_rows) + "\n")
    return root


@pytest.fixture
def download(tmp_path) -> Path:
    return write_download_layout(tmp_path / "rgbd_dataset_freiburg1_tiny")


def test_download_layout_pairs_nearest_stamps_and_drops_unmatched(download):
    seq = load_tum_sequence(download)
    assert seq.intrinsics == Intrinsics(517.3, 516.5, 318.6, 255.3, 640, 480)  # freiburg1, from the folder name
    assert seq.timestamps.tolist() == [10.0, 10.1, 10.2, 10.316]
    frames = list(seq)
    assert [int(f.rgb[0, 0, 0]) for f in frames] == [0, 30, 60, 120]
    assert [round(float(f.depth[0, 0]), 6) for f in frames] == [0.2, 0.4, 0.6, 1.0]
    assert [f.pose_gt[0, 3] for f in frames] == pytest.approx([10.0, 10.1, 10.2, 10.32])  # nearest row
    assert seq.poses.timestamps.tolist() == pytest.approx([10.0, 10.1, 10.2, 10.32])


def test_truncated_png_names_the_file(download):
    depth_file = download / f"depth/{DEPTH_STAMPS[1]:.6f}.png"
    data = depth_file.read_bytes()
    depth_file.write_bytes(data[: len(data) // 2])
    seq = load_tum_sequence(download)
    seq.frame(0)
    with pytest.raises(InputError) as err:
        seq.frame(1)
    assert str(err.value).startswith(f"{depth_file}: depth: cannot read image")


def test_missing_depth_file_names_the_file(download):
    depth_file = download / f"depth/{DEPTH_STAMPS[2]:.6f}.png"
    depth_file.unlink()
    with pytest.raises(InputError) as err:
        load_tum_sequence(download)
    assert str(err.value).startswith(f"{depth_file}: depth: no such file (listed in {download / 'depth.txt'}, line 6)")


def test_image_not_matching_the_intrinsics_names_the_file(download):
    rgb_file = download / f"rgb/{RGB_STAMPS[0]:.6f}.png"
    Image.fromarray(np.zeros((240, 320, 3), dtype=np.uint8)).save(rgb_file)
    with pytest.raises(InputError) as err:
        load_tum_sequence(download).frame(0)
    assert str(err.value) == f"{rgb_file}: rgb: image is 320x240, the intrinsics are for 640x480"


def test_folder_without_tum_lists_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="not a TUM sequence"):
        load_tum_sequence(tmp_path)
    with pytest.raises(InputError, match="no such folder"):
        load_tum_sequence(tmp_path / "missing")


@pytest.mark.slow
def test_snapping_the_kinects_floor_removes_the_yaw_bias_of_point_to_plane_icp(cabinet):
    # each of 12 consecutive keyframe pairs registered from its true motion: with the floor as measured, ICP turns
    # every step too far about the vertical; snapped flat, it does not (reports/tum_cabinet.md, "The floor of
    # frame-to-frame registration")
    reg = o3d.pipelines.registration
    biases = {}
    for snap in (0, 1):
        config = CloudsConfig(stride=1, snap_planes=snap)
        o3d.utility.random.seed(0)
        clouds = [frame_cloud(cabinet.frame(i), config, voxel=0.015) for i in range(1, 14)]
        poses = cabinet.poses.poses[1:14]
        yaw = []
        for (a, b), (pa, pb) in zip(zip(clouds, clouds[1:]), zip(poses, poses[1:])):
            true = np.linalg.inv(pa) @ pb
            step = np.asarray(reg.registration_icp(b, a, 0.03, true,
                                                   reg.TransformationEstimationPointToPlane()).transformation)
            error = Rotation.from_matrix((np.linalg.inv(true) @ step)[:3, :3]).as_rotvec()
            yaw.append(np.degrees(pb[:3, :3] @ error)[2])   # about the world's vertical
        biases[snap] = float(np.mean(yaw))
    assert biases[0] > 0.3
    assert abs(biases[1]) < 0.1


def test_sparse_keyframes_is_a_registration_preset_no_scene_sets_registration_and_the_command_line_wins():
    from semmap.config import compose_config, config_dir
    from semmap.pipeline import PipelineConfig

    def registration(*overrides):
        return compose_config("config", list(overrides), PipelineConfig).registration

    tum = registration("scene=tum_fr3_cabinet", "registration=sparse_keyframes", "registration.method=multiway")
    assert (tum.method, tum.clouds.snap_planes, tum.icp.method, tum.multiway.graph_window) == (
        "multiway", 1, "point_to_plane", 10)
    assert tum.icp.from_previous and tum.anchor.level_initial_pose
    overridden = registration("scene=tum", "scene.root=/data/seq", "registration=sparse_keyframes",
                              "registration.icp.method=colored", "registration.clouds.voxel_size=0.02")
    assert (overridden.method, overridden.icp.method, overridden.clouds.voxel_size, overridden.clouds.stride,
            overridden.clouds.average_blocks) == ("icp", "colored", 0.02, 3, True)
    plain = registration("scene=tum_fr3_cabinet", "registration=multiway")
    assert (plain.clouds.snap_planes, plain.icp.method, plain.multiway.graph_window, plain.icp.from_previous) == (
        0, "colored", 1, False)
    for scene in sorted((config_dir() / "scene").glob("*.yaml")):
        assert "registration" not in (yaml.safe_load(scene.read_text()) or {}), scene.name


def test_a_tum_scene_without_a_folder_is_refused_naming_scene_root_and_the_cabinet_needs_none():
    from semmap.config import compose_config
    from semmap.pipeline import PipelineConfig

    with pytest.raises(InputError, match="scene.root"):
        compose_config("config", ["scene=tum"], PipelineConfig)
    spec = compose_config("config", ["scene=tum", f"scene.root={bundled_tum_cabinet_dir()}"], PipelineConfig).scene
    assert open_source(spec).n_frames == open_source(SceneSpec(name="tum_fr3_cabinet", kind="tum")).n_frames == 58
