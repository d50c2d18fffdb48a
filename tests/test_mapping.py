"""The fused world map: averaging, bounded memory, fidelity to the scene, budgets, filters, TSDF and saving."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from semmap.geometry import BLOCK_MAX_SPREAD, back_project, block_means, lift_mask, pack_cells, point_cloud
from semmap.mapping import MappingConfig, VoxelIndex, WorldMap
from semmap.sources.synthetic.generate import RenderJob, build_job_scene
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import NoiseConfig, Renderer, SensorConfig
from semmap.types import Frame, Intrinsics

#: A small camera (a quarter of 640x480 in each direction) keeps the rendered tests fast.
SENSOR = SensorConfig(width=160, height=120, fx=131.25, fy=131.25, cx=79.5, cy=59.5, noise=NoiseConfig(enabled=False))
#: A camera 1.5 m above the floor looking straight down (optical x = world x, y = -y, z = -z).
LOOK_DOWN = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1.5], [0, 0, 0, 1]])


def floor_frame(pose: np.ndarray = LOOK_DOWN, depth: float = 1.5, index: int = 0) -> Frame:
    """A 64x48 frame of a flat floor at constant depth, with random colours."""
    k = Intrinsics(50.0, 50.0, 31.5, 23.5, 64, 48)
    rgb = np.random.default_rng(index).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    return Frame(index, float(index), rgb, np.full((48, 64), depth, np.float32), k, pose_gt=pose)


def shifted(dx: float) -> np.ndarray:
    """LOOK_DOWN moved ``dx`` metres along world x."""
    pose = LOOK_DOWN.copy()
    pose[0, 3] += dx
    return pose


@pytest.fixture(scope="module")
def rendered() -> list[Frame]:
    """Ten noise-free frames of miniroom:1's active path (every third pose, so they overlap and differ)."""
    scene, path = build_job_scene(RenderJob(path=PathConfig(max_frames=30)))
    renderer = Renderer(scene)
    return [renderer.frame(i, path.camera_poses[i], SENSOR, 0) for i in range(0, 30, 3)]


def fused(frames: list[Frame], config: MappingConfig = MappingConfig(), repeats: int = 1) -> WorldMap:
    """A map of ``frames`` fused ``repeats`` times over with their true poses."""
    world = WorldMap(config)
    for _ in range(repeats):
        for frame in frames:
            world.integrate(frame, frame.pose_gt)
    return world


def test_fusing_the_same_frame_twice_keeps_the_map_and_the_floor_where_it_is():
    frame, config = floor_frame(), MappingConfig()
    world = fused([frame], config)
    once = world.n_voxels
    points_once, colors_once = world.points()
    world.integrate(frame, frame.pose_gt)
    points, colors = world.points()
    assert world.n_voxels == once > 0 and world.n_frames == 2
    np.testing.assert_allclose(points[:, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(points, points_once, atol=1e-12)
    np.testing.assert_allclose(colors, colors_once, atol=1e-12)
    raw, _ = back_project(frame, stride=config.stride)
    assert np.allclose(points.min(0)[:2], raw.min(0)[:2], atol=0.02)
    assert np.allclose(points.max(0)[:2], raw.max(0)[:2], atol=0.02)


def test_back_projection_is_the_pinhole_equations_pixel_by_pixel_and_drops_invalid_depth():
    frame = floor_frame()
    depth = np.random.default_rng(1).uniform(0.5, 4.0, frame.depth.shape).astype(np.float32)
    depth[3, :10] = 0.0      # missing
    depth[5, 20:30] = 6.0    # beyond max_depth
    pose = shifted(0.7) @ np.array([[0.0, -1, 0, 0.1], [1, 0, 0, -0.2], [0, 0, 1, 0.3], [0, 0, 0, 1]])
    frame = replace(frame, depth=depth, pose_gt=pose)
    mask = np.zeros(depth.shape, bool)
    mask[2:20, 5:40] = True
    k = frame.intrinsics
    for stride in (1, 2, 3):
        for segment in (None, mask):   # a segment's mask: its valid pixels on the strided grid are lifted
            if segment is None:
                points, colors = back_project(frame, pose, 5.0, stride)
            else:
                pixels, points = lift_mask(frame, pose, segment[::stride, ::stride], 5.0, stride)
            expected, expected_colors, expected_pixels = [], [], []
            for v in range(0, k.height, stride):
                for u in range(0, k.width, stride):
                    z = float(depth[v, u])
                    if 0 < z <= 5.0 and (segment is None or segment[v, u]):
                        camera = np.array([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z, 1.0])
                        expected.append((pose @ camera)[:3])
                        expected_colors.append(frame.rgb[v, u] / 255.0)
                        expected_pixels.append(v // stride * len(range(0, k.width, stride)) + u // stride)
            np.testing.assert_allclose(points, np.array(expected), atol=1e-12)
            if segment is None:
                np.testing.assert_array_equal(colors, np.array(expected_colors))
            else:
                np.testing.assert_array_equal(pixels, expected_pixels)


def test_a_pixel_block_becomes_the_mean_of_its_valid_points_unless_it_spans_a_depth_edge_or_is_mostly_missing():
    frame = floor_frame()
    rng = np.random.default_rng(2)
    depth = (2.0 + rng.normal(0.0, 0.005, frame.depth.shape)).astype(np.float32)
    depth[:4, :4] = 0.0                  # block (0, 0): no valid pixel
    depth[4:8, 0:3] = 0.0                # block (1, 0): 4 of 16 valid
    depth[8:10, 4:8] = 3.0               # block (2, 1): half of it 1 m behind the rest, an edge
    depth[12, 12] = 0.0                  # block (3, 3): one pixel missing, still a point
    pose = shifted(0.3)
    frame = replace(frame, depth=depth, pose_gt=pose)
    block = 4
    points, colors = block_means(frame, pose, 5.0, block)
    full, _ = back_project(frame, pose, 5.0, 1)
    valid = (depth > 0).reshape(-1)
    index = np.full(depth.size, -1)
    index[valid] = np.arange(valid.sum())
    expected, expected_colors = [], []
    for row in range(0, 48, block):
        for col in range(0, 64, block):
            pixels = (np.arange(row, row + block)[:, None] * 64 + np.arange(col, col + block)).reshape(-1)
            inside = index[pixels][index[pixels] >= 0]
            z = depth.reshape(-1)[pixels][valid[pixels]]
            if len(inside) >= block * block / 2 and z.std() <= BLOCK_MAX_SPREAD * z.mean():
                expected.append(full[inside].mean(axis=0))
                expected_colors.append(frame.rgb.reshape(-1, 3)[pixels].mean(axis=0) / 255.0)
    assert len(points) == len(expected) == 12 * 16 - 3
    np.testing.assert_allclose(points, np.array(expected), atol=1e-5)
    np.testing.assert_allclose(colors, np.array(expected_colors), atol=1e-6)


def test_open3d_clouds_keep_the_values_of_single_precision_and_sliced_arrays():
    rng = np.random.default_rng(0)
    wide = rng.random((50, 4))
    colors = rng.random((50, 3)).astype(np.float32)
    cloud = point_cloud(wide[:, :3], colors, normals=wide[:, 1:])
    np.testing.assert_array_equal(np.asarray(cloud.points), wide[:, :3])
    np.testing.assert_array_equal(np.asarray(cloud.colors), colors.astype(np.float64))
    np.testing.assert_array_equal(np.asarray(cloud.normals), wide[:, 1:])


def test_a_plane_s_pixel_blocks_average_to_points_on_it():
    frame = floor_frame()
    k = frame.intrinsics
    v = np.arange(k.height, dtype=float)[:, None]
    u = np.arange(k.width, dtype=float)[None, :]
    normal, offset = np.array([0.2, -0.5, 0.84]), 1.3   # plane n . x = offset in the camera frame
    ray = np.stack(np.broadcast_arrays((u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)), axis=-1)
    frame = replace(frame, depth=(offset / (ray @ normal)).astype(np.float32), pose_gt=np.eye(4))
    for block in (2, 3, 4):
        points, _ = block_means(frame, np.eye(4), 10.0, block)
        assert len(points) == (48 // block) * (64 // block)
        np.testing.assert_allclose(points @ normal, offset, atol=1e-5)


def test_each_voxel_holds_the_mean_of_exactly_the_points_that_fell_into_it(rendered):
    config = MappingConfig(voxel_size=0.05, stride=1)
    world = fused(rendered[:3], config)
    sums = {}
    for frame in rendered[:3]:
        points, colors = back_project(frame, frame.pose_gt, config.max_depth, 1)
        for key, point, color in zip(pack_cells(np.floor(points / config.voxel_size)), points, colors):
            total = sums.setdefault(int(key), np.zeros(7))
            total += [*point, *color, 1.0]
    means = np.array([total[:6] / total[6] for _, total in sorted(sums.items())])
    points, colors = world.points()
    order = np.argsort(pack_cells(np.floor(points / config.voxel_size)))
    assert world.n_voxels == len(sums)
    np.testing.assert_allclose(points[order], means[:, :3], atol=1e-9)
    np.testing.assert_allclose(colors[order], means[:, 3:], atol=1e-9)


def test_memory_depends_on_the_scene_not_on_the_number_of_frames(rendered):
    once = fused(rendered)
    ten_times = fused(rendered, repeats=10)
    assert ten_times.n_frames == 10 * once.n_frames
    assert ten_times.n_voxels == once.n_voxels
    assert abs(ten_times.nbytes - once.nbytes) <= 0.1 * once.nbytes
    np.testing.assert_allclose(ten_times.points()[0], once.points()[0], atol=1e-9)


def test_fused_map_of_rendered_frames_lies_on_the_scene(rendered):
    config = MappingConfig()
    world = fused(rendered, config)
    raw = np.vstack([back_project(f, max_depth=config.max_depth)[0] for f in rendered])
    distance = np.asarray(world.point_cloud().compute_point_cloud_distance(
        o3d.geometry.PointCloud(o3d.utility.Vector3dVector(raw))))
    assert world.n_voxels > 1000
    assert np.median(distance) < config.voxel_size
    assert np.percentile(distance, 95) < config.voxel_size


def test_budgeted_points_are_exactly_the_budget_and_deterministic(rendered):
    world = fused(rendered, MappingConfig(point_budget=1000))
    points, _ = world.points()
    first, first_colors = world.budgeted_points(seed=3)
    again, again_colors = world.budgeted_points(seed=3)
    other, _ = world.budgeted_points(seed=4)
    assert len(points) > 1000 and first.shape == (1000, 3) and first_colors.shape == (1000, 3)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first_colors, again_colors)
    assert not np.array_equal(first, other)
    assert set(map(tuple, first)) <= set(map(tuple, points))
    small = fused(rendered[:1], MappingConfig(point_budget=10 ** 9))
    assert len(small.budgeted_points()[0]) == small.n_voxels


def test_min_observations_drops_voxels_seen_in_one_frame_only():
    left, right = floor_frame(), floor_frame(shifted(0.5), index=1)
    config = MappingConfig(min_observations=2, stride=1)   # the floor frame's pixels are 3 cm apart
    assert len(fused([left], config).points()[0]) == 0
    seen_once = fused([left], replace(config, min_observations=1))
    assert len(fused([left], config, repeats=2).points()[0]) == seen_once.n_voxels == len(seen_once.points()[0])
    both = fused([left, right], config)
    cells = [np.unique(pack_cells(np.floor(back_project(f, stride=config.stride)[0] / config.voxel_size)))
             for f in (left, right)]
    assert both.n_voxels == len(np.union1d(*cells))
    assert len(both.points()[0]) == len(np.intersect1d(*cells)) > 0
    for world in (both, seen_once):   # the heights the detectors read are those same voxels' z
        np.testing.assert_array_equal(world.heights(), world.points()[0][:, 2])


def test_voxels_hit_in_one_frame_are_deleted_once_prune_after_frames_pass_and_the_others_kept_exactly():
    left, right = floor_frame(), floor_frame(shifted(0.5), index=1)
    frames = [left] + [right] * 29   # left's voxels outside right's view are hit once, at frame 1
    config = MappingConfig(stride=1, prune_after=10)
    cells = [np.unique(pack_cells(np.floor(back_project(f, stride=1)[0] / config.voxel_size))) for f in (left, right)]
    early = fused(frames[:19], config)   # frame 10's pass: left's voxels only 9 frames old, all kept
    assert early.n_voxels == len(np.union1d(*cells))
    pruned = fused(frames, config)   # frame 20's pass deletes them
    assert pruned.n_voxels == len(cells[1]) < len(np.union1d(*cells))
    kept = fused(frames, replace(config, prune_after=0, min_observations=2))   # the same voxels, never deleted
    for a, b in zip(pruned.points(), kept.points()):
        np.testing.assert_array_equal(a, b)   # sums, colours and order survive the compaction
    pruned.integrate(left, left.pose_gt)   # the rebuilt index still finds, and adds, voxels
    assert pruned.n_voxels == len(np.union1d(*cells))
    index = VoxelIndex()
    index.add(np.array([5, 9, 7]), np.array([0, 1, 2], np.int32))
    index.retain(np.array([True, False, True]))
    np.testing.assert_array_equal(index.find(np.array([5, 9, 7])), [0, -1, 1])
    with pytest.raises(ValueError, match="prune_after"):
        MappingConfig(prune_after=-1)


def test_tsdf_mesh_is_near_the_map_points_and_needs_tsdf(rendered):
    config = MappingConfig(tsdf=True)
    world = fused(rendered, config)
    mesh = world.mesh()
    assert len(mesh.triangles) > 1000 and mesh.has_vertex_colors()
    vertex_to_map = np.asarray(o3d.geometry.PointCloud(mesh.vertices).compute_point_cloud_distance(world.point_cloud()))
    surfaces = o3d.t.geometry.RaycastingScene()
    surfaces.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    map_to_mesh = surfaces.compute_distance(o3d.core.Tensor(world.points()[0].astype(np.float32))).numpy()
    assert np.median(vertex_to_map) < config.voxel_size and np.median(map_to_mesh) < config.voxel_size / 2
    assert len(fused(rendered[:1], config).mesh().triangles) > 0
    with pytest.raises(ValueError, match="tsdf=True"):
        fused(rendered[:1]).mesh()


def test_save_writes_a_ply_open3d_reads_back_atomically(rendered, tmp_path: Path, monkeypatch):
    world = fused(rendered[:3], MappingConfig(tsdf=True))
    out, mesh_out = tmp_path / "maps" / "map.ply", tmp_path / "maps" / "mesh.ply"
    world.save(out, mesh_out)
    assert len(o3d.io.read_point_cloud(str(out)).points) == len(world.points()[0])
    assert len(o3d.io.read_triangle_mesh(str(mesh_out)).triangles) == len(world.mesh().triangles)
    assert sorted(p.name for p in out.parent.iterdir()) == ["map.ply", "mesh.ply"]
    before = out.read_bytes()
    monkeypatch.setattr(o3d.io, "write_point_cloud", lambda path, cloud: Path(path).write_bytes(b"partial") and False)
    with pytest.raises(OSError):
        fused(rendered[:1]).save(out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["map.ply", "mesh.ply"]
    with pytest.raises(ValueError):
        fused(rendered[:1]).save(tmp_path / "other.ply", tmp_path / "other_mesh.ply")
    assert not (tmp_path / "other.ply").exists()


def test_frames_without_valid_depth_count_but_add_nothing():
    world = fused([floor_frame(depth=0.0), floor_frame(depth=9.0)])
    assert world.n_frames == 2 and world.n_voxels == 0 and world.points()[0].shape == (0, 3)


def test_voxel_keys_are_distinct_per_cell_and_cells_out_of_range_are_refused():
    cells = np.array([[0, 0, 0], [-1, 2, -3], [2 ** 20 - 1, -2 ** 20, 5], [0, 0, 1], [0, 1, 0], [1, 0, 0]])
    keys = pack_cells(cells)
    assert len(np.unique(keys)) == len(cells) and keys.min() >= 0
    with pytest.raises(ValueError, match="metres"):
        pack_cells(np.array([[2 ** 20, 0, 0]]))


def test_voxel_index_finds_every_added_key_as_it_grows():
    index = VoxelIndex(capacity=16)
    keys = np.unique(pack_cells(np.random.default_rng(0).integers(-500, 500, (5000, 3))))
    for batch in np.array_split(np.arange(len(keys)), 5):
        assert np.all(index.find(keys[batch]) == -1)
        index.add(keys[batch], batch.astype(np.int32))
    np.testing.assert_array_equal(index.find(keys), np.arange(len(keys)))
    assert index.size == len(keys) and index.nbytes >= len(keys) * 12 / 0.5
