"""Synthetic twins: meshes fit their cuboids, renders are exact and consistent, paths and folders behave."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from semmap.config import compose_config
from semmap.errors import InputError
from semmap.io.benchbot import load_ground_truths
from semmap.sources.sequence import SequenceWriter, load_sequence
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.generate import RenderJob, build_job_scene, render_job, render_random_scenes
from semmap.sources.synthetic.paths import FloorView, FreeSpace, PathConfig, base_from_pose
from semmap.sources.synthetic.random_scene import (FURNITURE, RandomRoomConfig, benchbot_class_frequencies,
                                                   layout_key, parse_room_config, random_ground_truth)
from semmap.sources.synthetic.random_scene import SMALL as SMALL_CLASSES
from semmap.sources.synthetic.render import NoiseConfig, Renderer, SensorConfig
from semmap.sources.synthetic.scene import (
    KIND_CLUTTER, KIND_OBJECT, KIND_SUPPORT, WALL_MOUNTABLE, build_scene, floating_objects,
)

EXACT = SensorConfig(noise=NoiseConfig(enabled=False))
SMALL = SensorConfig(width=160, height=120, fx=131.25, fy=131.25, cx=79.5, cy=59.5)
TWINS = sorted(load_ground_truths())


def back_project(frame, mask=None):
    """World points of a frame's valid (and masked) pixels."""
    k = frame.intrinsics
    v, u = np.nonzero((frame.depth > 0) & (True if mask is None else mask))
    z = frame.depth[v, u].astype(np.float64)
    cam = np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], axis=1)
    return cam @ frame.pose_gt[:3, :3].T + frame.pose_gt[:3, 3]


@pytest.fixture(scope="module")
def miniroom():
    job = RenderJob(path=PathConfig(max_frames=150))
    return build_job_scene(job)


@pytest.mark.parametrize("env", TWINS)
def test_every_labelled_mesh_lies_within_2cm_of_its_cuboid(env):
    gt = load_ground_truths()[env]
    scene = build_scene(gt, seed=3)
    objects = [o for o in scene.objects if o.kind == KIND_OBJECT]
    assert len(objects) == len(gt)
    for o in objects:
        lo, hi = o.mesh.bounds()
        box_lo, box_hi = gt.centroids[o.gt_index] - gt.extents[o.gt_index] / 2, gt.centroids[o.gt_index] + gt.extents[o.gt_index] / 2
        assert np.abs(lo - box_lo).max() <= 0.02 and np.abs(hi - box_hi).max() <= 0.02, gt.classes[o.gt_index]


@pytest.mark.parametrize("env", TWINS)
def test_objects_resting_on_nothing_get_a_support_or_hang_on_a_wall(env):
    gt = load_ground_truths()[env]
    scene = build_scene(gt, seed=0)
    supports = [o for o in scene.objects if o.kind == KIND_SUPPORT]
    for i in floating_objects(gt):
        bottom = gt.centroids[i, 2] - gt.extents[i, 2] / 2
        under = [s for s in supports if -0.001 < bottom - (s.centroid[2] + s.extent[2] / 2) < 0.021
                 and np.all(np.abs(s.centroid[:2] - gt.centroids[i, :2]) <= s.extent[:2] / 2)]
        assert under or gt.classes[i] in WALL_MOUNTABLE, (env, gt.classes[i])


def test_supports_cut_no_labelled_object():
    for env in TWINS:
        gt = load_ground_truths()[env]
        for s in (o for o in build_scene(gt, seed=0).objects if o.kind == KIND_SUPPORT):
            overlap = np.all(np.abs(gt.centroids - s.centroid) < (gt.extents + s.extent) / 2 - 0.01, axis=1)
            assert not overlap.any(), env


def test_rooms_get_unlabelled_clutter_off_the_robot_path(miniroom):
    scene, path = miniroom
    clutter = [o for o in scene.objects if o.kind == KIND_CLUTTER]
    assert clutter and all(o.class_id == 0 for o in clutter)
    for o in clutter:
        if o.extent[2] > 0.03:
            inside = np.all(np.abs(path.base[:, :2] - o.centroid[:2]) < o.extent[:2] / 2 + 0.3, axis=1)
            assert not inside.any()


def test_active_path_spins_360_in_10_degree_steps_then_moves_half_metres_in_free_space(miniroom):
    scene, path = miniroom
    start = base_from_pose(scene.ground_truth.start_pose)
    yaw_steps = np.diff(np.unwrap(path.base[:37, 2]))
    np.testing.assert_allclose(yaw_steps, np.deg2rad(10), atol=1e-9)
    np.testing.assert_allclose(path.base[:37, :2], np.broadcast_to(start[:2], (37, 2)), atol=1e-9)
    steps = np.linalg.norm(np.diff(path.base[36:, :2], axis=0), axis=1)
    turns = np.abs(np.diff(np.unwrap(path.base[36:, 2])))
    moved = steps > 1e-9
    assert moved.sum() >= 5
    np.testing.assert_allclose(steps[moved], 0.5, atol=1e-9)
    np.testing.assert_allclose(turns[~moved], np.deg2rad(10), atol=1e-9)
    assert np.all(turns[moved] < 1e-9)
    assert FreeSpace(scene, 0.29).is_free(path.base[:, :2]).all()


def test_passive_path_follows_the_ground_truth_trajectory():
    scene, path = build_job_scene(RenderJob(path=PathConfig(kind="passive")))
    traj = scene.ground_truth.trajectory_poses
    np.testing.assert_allclose(path.base[:, :2], traj[:, :2, 3])
    assert np.allclose(path.camera_poses[:, 2, 3], 0.6)


def test_smooth_path_is_continuous_and_free():
    scene, path = build_job_scene(RenderJob(path=PathConfig(kind="smooth", max_frames=200)))
    steps = np.linalg.norm(np.diff(path.base[:, :2], axis=0), axis=1)
    assert len(path.base) >= 100 and steps.max() < 0.15
    assert np.abs(np.diff(np.unwrap(path.base[:, 2]))).max() < np.deg2rad(15)
    assert FreeSpace(scene, 0.25).is_free(path.base[:, :2]).mean() > 0.95


def test_explore_path_sees_all_the_floor_with_the_active_paths_actions_and_stops_when_done():
    scene, path = build_job_scene(RenderJob(path=PathConfig(kind="explore", max_frames=300, explore_passes=1)))
    config = PathConfig(kind="explore")
    steps = np.linalg.norm(np.diff(path.base[:, :2], axis=0), axis=1)
    turns = np.abs(np.angle(np.exp(1j * np.diff(path.base[:, 2]))))
    moved = steps > 1e-9
    assert np.all(steps <= config.step + 1e-9) and moved.sum() >= 5
    np.testing.assert_allclose(turns[~moved], np.deg2rad(config.turn_deg), atol=1e-9)   # one action per frame
    assert np.all(turns[moved] < 1e-9)
    free = FreeSpace(scene, config.robot_radius)
    assert free.is_free(path.base[:, :2]).all()
    view = FloorView(scene, free, config)
    seen = np.zeros(free.free.size, bool)
    for x, y, yaw in path.base:
        seen[view.seen(np.array([x, y]), yaw)] = True
    assert seen[~view.blocked.ravel()].mean() > 0.95
    assert len(path.base) < 300   # no frontier left before the budget ran out


@pytest.mark.slow
def test_a_second_explore_pass_covers_the_floor_again_after_the_first_unchanged():
    one = build_job_scene(RenderJob(path=PathConfig(kind="explore", max_frames=1000, explore_passes=1)))[1].base
    scene, two = build_job_scene(RenderJob(path=PathConfig(kind="explore", max_frames=1000, explore_passes=2)))
    two = two.base
    assert len(one) < len(two) < 1000
    np.testing.assert_array_equal(two[:len(one)], one)   # the first pass is the one-pass path
    config = PathConfig(kind="explore")
    free = FreeSpace(scene, config.robot_radius)
    view = FloorView(scene, free, config)
    seen = np.zeros(free.free.size, bool)
    for x, y, yaw in two[len(one):]:
        seen[view.seen(np.array([x, y]), yaw)] = True
    assert seen[~view.blocked.ravel()].mean() > 0.95   # the second pass alone sees the floor again
    with pytest.raises(ValueError, match="explore_passes"):
        PathConfig(kind="explore", explore_passes=0)


def test_the_explorer_sees_over_low_furniture_but_not_through_tall_obstacles():
    scene, _ = build_job_scene(RenderJob(path=PathConfig(max_frames=1)))
    config = PathConfig(kind="explore", view_range=2.0, view_fov_deg=20.0)
    free = FreeSpace(scene, config.robot_radius)
    view = FloorView(scene, free, config)
    tall = [o for o in scene.objects if o.centroid[2] + o.extent[2] / 2 > config.mount.height]
    low = [o for o in scene.objects if o.centroid[2] + o.extent[2] / 2 <= config.mount.height]
    def blocked(o):
        return view.blocked[tuple(np.round((o.centroid[:2] - free.lo) / free.res).astype(int))]

    assert all(blocked(o) for o in tall) and not all(blocked(o) for o in low)
    view.blocked = np.zeros_like(view.blocked)
    view.blocked[:, [0, -1]] = view.blocked[[0, -1], :] = True
    middle = np.array(view.blocked.shape) // 2
    xy = free.lo + middle * free.res
    open_view = view.seen(xy, 0.0)
    view.blocked[middle[0] + 10, :] = True   # a wall 0.5 m ahead (+x), across the whole room
    walled = view.seen(xy, 0.0)
    rows = np.unravel_index(walled, view.blocked.shape)[0]
    assert rows.max() == middle[0] + 10 and len(walled) < len(open_view)
    assert np.unravel_index(open_view, view.blocked.shape)[0].max() >= middle[0] + 35   # 2 m of 5 cm cells


def test_odometry_starts_true_and_drifts(miniroom):
    _, path = miniroom
    np.testing.assert_allclose(path.odometry_poses[0], path.camera_poses[0])
    drift = np.linalg.norm(path.odometry_poses[-1][:3, 3] - path.camera_poses[-1][:3, 3])
    assert 0.005 < drift < 1.0


def test_back_projected_frames_overlap_with_the_true_poses(miniroom):
    scene, path = miniroom
    renderer = Renderer(scene)
    i, j = 40, 41
    fi, fj = (renderer.frame(k, path.camera_poses[k], EXACT, seed=0) for k in (i, j))

    def median_nn(pose_j):
        tree = cKDTree(back_project(fi))
        pts = back_project(replace(fj, pose_gt=pose_j))[::7]
        # keep the points of frame j that frame i sees too: project into frame i and compare depths
        cam = (pts - fi.pose_gt[:3, 3]) @ fi.pose_gt[:3, :3]
        k = fi.intrinsics
        u = np.round(cam[:, 0] / cam[:, 2] * k.fx + k.cx).astype(int)
        v = np.round(cam[:, 1] / cam[:, 2] * k.fy + k.cy).astype(int)
        ok = (cam[:, 2] > 0.1) & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
        seen = ok.copy()
        seen[ok] = np.abs(fi.depth[v[ok], u[ok]] - cam[ok, 2]) < 0.1
        assert seen.sum() > 1000
        return float(np.median(tree.query(pts[seen])[0]))

    assert median_nn(fj.pose_gt) < 0.005
    shifted = fj.pose_gt.copy()
    shifted[:3, 3] += [0.02, 0.02, 0.02]
    assert median_nn(shifted) > 0.01                      # the check can tell a 3.5 cm pose error


def test_object_pixels_back_project_inside_their_own_cuboid(miniroom):
    scene, path = miniroom
    renderer = Renderer(scene)
    gt = scene.ground_truth
    counted = 0
    for k in range(0, 36, 4):
        frame = renderer.frame(k, path.camera_poses[k], EXACT, seed=0)
        for inst in np.unique(frame.instance_ids):
            o = scene.objects[inst - 1] if inst else None
            if o is None or o.kind != KIND_OBJECT or (frame.instance_ids == inst).sum() < 20:
                continue
            pts = back_project(frame, frame.instance_ids == inst)
            lo = gt.centroids[o.gt_index] - gt.extents[o.gt_index] / 2 - 0.005
            hi = gt.centroids[o.gt_index] + gt.extents[o.gt_index] / 2 + 0.005
            inside = np.all((pts >= lo) & (pts <= hi), axis=1).mean()
            assert inside >= 0.95, (gt.classes[o.gt_index], inside)
            counted += 1
    assert counted >= 10


def test_masks_label_objects_and_leave_shell_supports_and_clutter_unlabelled(miniroom):
    scene, path = miniroom
    frame = Renderer(scene).frame(0, path.camera_poses[0], EXACT, seed=0)
    for inst in np.unique(frame.instance_ids):
        classes = np.unique(frame.class_ids[frame.instance_ids == inst])
        assert len(classes) == 1
        expected = 0 if inst == 0 else scene.objects[inst - 1].class_id
        assert classes[0] == expected


def test_same_seed_renders_identical_frames_and_another_seed_differs(miniroom):
    scene, path = miniroom
    renderer = Renderer(scene)
    a, b = (renderer.frame(5, path.camera_poses[5], SMALL, seed=1) for _ in range(2))
    c = renderer.frame(5, path.camera_poses[5], SMALL, seed=2)
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.rgb, b.rgb)
    assert not np.array_equal(a.depth, c.depth)
    s1, p1 = build_job_scene(RenderJob(path=PathConfig(max_frames=150)))
    assert all(np.array_equal(x.mesh.vertices, y.mesh.vertices) for x, y in zip(s1.objects, scene.objects))
    np.testing.assert_array_equal(p1.odometry_poses, path.odometry_poses)


def test_noise_model_drops_far_and_edge_depth_and_grows_with_distance(miniroom):
    scene, path = miniroom
    renderer = Renderer(scene)
    pose = path.camera_poses[10]
    exact = renderer.frame(10, pose, EXACT, seed=0)
    noisy = renderer.frame(10, pose, SensorConfig(noise=NoiseConfig(max_depth=3.0, random_dropout=0.0)), seed=0)
    both = (exact.depth > 0) & (noisy.depth > 0)
    assert not np.any(noisy.depth > 3.0)
    assert (noisy.depth == 0).sum() > (exact.depth == 0).sum()
    err = np.abs(noisy.depth - exact.depth)[both]
    near, far = exact.depth[both] < 1.5, exact.depth[both] > 2.0
    assert near.any() and far.any() and err[far].mean() > err[near].mean()


def test_sequence_folder_round_trips_frames(tmp_path, miniroom):
    scene, path = miniroom
    renderer = Renderer(scene)
    writer = SequenceWriter(tmp_path / "seq", SMALL.intrinsics, {"scene": "x"}, scene.ground_truth)
    frames = [renderer.frame(k, path.camera_poses[k], SMALL, seed=0, pose_odom=path.odometry_poses[k])
              for k in range(3)]
    for f in frames:
        writer.add(f)
    writer.close()
    seq = load_sequence(tmp_path / "seq")
    assert len(seq) == 3 and seq.has_masks and seq.ground_truth.environment.key == "miniroom:1"
    for f, g in zip(frames, seq):
        assert np.array_equal(f.rgb, g.rgb) and np.array_equal(f.instance_ids, g.instance_ids)
        assert np.abs(f.depth - g.depth).max() <= 0.0005 + 1e-6
        np.testing.assert_allclose(g.pose_gt, f.pose_gt, atol=1e-9)
        np.testing.assert_allclose(g.pose_odom, f.pose_odom, atol=1e-9)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "seq"
    job = compose_config("render", ["path.max_frames=4", "sensor.width=160", "sensor.height=120", "sensor.fx=131.25",
                                    "sensor.fy=131.25", "sensor.cx=79.5", "sensor.cy=59.5", f"out={out}"], RenderJob)
    return render_job(job, progress=False)


def test_render_job_writes_a_complete_folder_the_reader_loads(rendered):
    seq = load_sequence(rendered)
    assert len(seq) == 4 and seq.odometry is not None and seq.instances
    assert json.loads((rendered / "sequence.json").read_text())["path"] == "active"
    frame = seq.frame(3)
    assert frame.depth.shape == (120, 160) and frame.depth.max() > 0


@pytest.mark.parametrize("break_it, where", [
    (lambda d: (d / "depth" / "000002.png").unlink(), "depth"),
    (lambda d: shutil.copy(d / "rgb" / "000000.png", d / "rgb" / "000009.png"), "rgb"),
    (lambda d: (d / "poses.txt").write_text((d / "poses.txt").read_text() + "9 0 0 0 0 0 0 1\n"), "poses.txt"),
    (lambda d: (d / "odometry.txt").write_text("\n".join((d / "odometry.txt").read_text().splitlines()[:-1])),
     "odometry.txt"),
    (lambda d: (d / "intrinsics.json").write_text(json.dumps({"fx": 0, "fy": 1, "cx": 1, "cy": 1, "width": 160,
                                                             "height": 120})), "intrinsics.json: fx"),
    (lambda d: (d / "intrinsics.json").unlink(), "intrinsics.json"),
])
def test_reader_rejects_missing_or_mismatched_files_naming_them(tmp_path, rendered, break_it, where):
    broken = tmp_path / "broken"
    shutil.copytree(rendered, broken)
    break_it(broken)
    with pytest.raises(InputError) as err:
        load_sequence(broken)
    assert where in str(err.value)


@pytest.mark.parametrize("damage, where", [
    (lambda p: p.write_bytes(p.read_bytes()[:100]), "depth/000001.png"),
    (lambda p: __import__("PIL.Image").Image.fromarray(np.zeros((10, 10), np.uint16)).save(p), "depth/000001.png"),
])
def test_reader_rejects_truncated_or_wrongly_sized_images(tmp_path, rendered, damage, where):
    broken = tmp_path / "broken"
    shutil.copytree(rendered, broken)
    damage(broken / "depth" / "000001.png")
    seq = load_sequence(broken)
    with pytest.raises(InputError, match=where):
        seq.frame(1)


def test_render_config_is_typed_so_random_layout_fields_can_be_overridden():
    job = compose_config("render", ["scene=random", "scene.layout_seed=4", "scene.random_room.max_small=20",
                                    "scene.random_room.benchbot_class_share=0.25"], RenderJob)
    assert job.scene.random_room == RandomRoomConfig(max_small=20, benchbot_class_share=0.25)
    assert job.out == "outputs/scenes/random_4_active"
    with pytest.raises(InputError, match="max_small"):
        compose_config("render", ["scene=random", "scene.random_room.max_small=many"], RenderJob)


def test_unknown_scene_option_names_the_options():
    with pytest.raises(InputError) as err:
        compose_config("render", ["scene=nowhere"], RenderJob)
    assert "override scene=nowhere" in str(err.value) and "miniroom_1" in str(err.value)


def test_random_rooms_differ_by_seed_cover_all_classes_and_never_copy_a_twin():
    rooms = [random_ground_truth(s) for s in range(40)]
    assert {c for r in rooms for c in r.classes} == set(load_ground_truths()["miniroom:1"].class_list[:-1])
    assert not np.array_equal(rooms[0].centroids, rooms[1].centroids)
    twins = np.concatenate([g.centroids for g in load_ground_truths().values()])
    for r in rooms[:5]:
        assert cKDTree(twins).query(r.centroids)[0].min() > 1e-6
    again = random_ground_truth(3)
    assert again.classes == rooms[3].classes and np.array_equal(again.centroids, rooms[3].centroids)


def test_random_rooms_draw_the_low_and_raised_objects_benchbot_has():
    """BenchBot's maps hold seat-height chairs, coffee tables, toilet bowls, and TVs, plants and basin sinks
    above the floor; the random layouts must draw each of these, not only floor-standing catalogue sizes."""
    objects = [(c, cen[2] - ext[2] / 2, ext[2]) for r in (random_ground_truth(s) for s in range(60))
               for c, cen, ext in zip(r.classes, r.centroids, r.extents)]

    def some(cls, test):
        return any(c == cls and test(z0, h) for c, z0, h in objects)

    assert some("chair", lambda z0, h: h < 0.6) and some("chair", lambda z0, h: h > 0.75)
    assert some("table", lambda z0, h: h < 0.4) and some("toilet", lambda z0, h: h < 0.5)
    for cls in ("tv", "potted plant"):
        assert some(cls, lambda z0, h: z0 > 0.3) and some(cls, lambda z0, h: z0 == 0.0)
    assert some("sink", lambda z0, h: z0 > 0.7 and h < 0.3) and some("sink", lambda z0, h: z0 == 0.0)


def test_random_rooms_push_chairs_in_at_tables_and_keep_other_furniture_apart():
    """BenchBot's dining chairs stand partly under their tables (15 of its 57 chairs overlap a table's
    footprint); the random layouts draw that, and no other two pieces of floor furniture overlap."""
    tucked, other = 0, []
    for room in (random_ground_truth(s) for s in range(60)):
        lo, hi = room.centroids - room.extents / 2, room.centroids + room.extents / 2
        floor = [i for i, c in enumerate(room.classes) if c in FURNITURE and lo[i, 2] == 0.0]
        for a, i in enumerate(floor):
            for j in floor[a + 1:]:
                if np.all(np.minimum(hi[i], hi[j]) > np.maximum(lo[i], lo[j])):
                    pair = {room.classes[i], room.classes[j]}
                    tucked += pair == {"chair", "table"}
                    other += [] if pair == {"chair", "table"} else [(room.environment.key, *sorted(pair))]
    assert tucked >= 20 and other == []


@pytest.mark.slow
def test_benchbot_class_share_moves_the_class_mix_towards_benchbots():
    """At share 1 only classes BenchBot's ground truths hold are drawn; the default (half) gives the common
    BenchBot classes a share between the uniform draws' and BenchBot's."""
    common = {"chair", "bowl", "potted plant", "book", "table", "cup", "bottle"}
    bench = benchbot_class_frequencies()
    assert abs(sum(bench.values()) - 1.0) < 1e-9 and sum(bench[c] for c in common) > 0.7

    def classes(share):
        config = RandomRoomConfig(benchbot_class_share=share)
        return [c for s in range(60) for c in random_ground_truth(s, config).classes]

    uniform, half, full = (np.mean([c in common for c in classes(x)]) for x in (0.0, 0.5, 1.0))
    assert uniform < 0.4 < half < full
    assert RandomRoomConfig().benchbot_class_share == 0.5
    assert {c for c in classes(1.0)} <= {c for c, f in bench.items() if f > 0}


def test_version_3_layouts_are_reproduced_seed_for_seed_by_its_settings():
    """The uniform draws and version 3's count ranges give the rooms the version 3 weights were trained on
    (seed 1000's classes as version 3 drew them)."""
    v3 = RandomRoomConfig(benchbot_class_share=0.0, benchbot_size_share=0.0, cluster_share=0.0, min_furniture=4,
                          max_furniture=10, min_small=6, max_small=16)
    assert random_ground_truth(1000, v3).classes == (
        "sink", "oven", "chair", "toilet", "refrigerator", "banana", "cup", "cell phone", "wine glass", "banana",
        "wine glass")
    assert len(random_ground_truth(1000)) > len(random_ground_truth(1000, v3))


def test_version_4_layouts_are_reproduced_seed_for_seed_without_benchbot_boxes():
    """``benchbot_size_share=0`` (and no clusters) gives the rooms the version 4 weights were trained on (seed
    1000 as version 4 drew it: its classes and its first boxes)."""
    v4 = random_ground_truth(1000, RandomRoomConfig(benchbot_size_share=0.0, cluster_share=0.0))
    assert v4.classes == ("tv", "chair", "table", "couch", "toilet", "refrigerator", "chair", "chair", "cup", "book",
                          "bottle", "banana", "cup", "spoon", "apple", "bowl", "wine glass")
    assert np.allclose(v4.extents[:3], [[1.405, 0.0682, 0.7946], [0.4428, 0.5759, 0.572], [0.9476, 1.5641, 0.7045]],
                       atol=1e-4)
    assert not v4.isgroup.any()


def test_version_5_layouts_are_reproduced_seed_for_seed_without_clusters():
    """``cluster_share=0`` gives the rooms the version 5 weights were trained on (seed 1000 as version 5 drew it)."""
    v5 = random_ground_truth(1000, RandomRoomConfig(cluster_share=0.0))
    assert v5.classes == ("tv", "table", "potted plant", "chair", "chair", "person", "oven", "sink", "bottle", "cup",
                          "book", "bottle", "mouse", "bowl", "banana", "cup", "spoon", "apple", "wine glass", "bottle",
                          "spoon", "fork", "bottle")
    assert np.allclose(v5.extents[:3], [[0.551, 0.2145, 0.4565], [1.2766, 0.7235, 0.4399], [0.8293, 0.5233, 1.8561]],
                       atol=1e-4)


def _small_neighbour_share(room, radius: float = 0.35) -> float:
    """The share of a room's small objects with another small object's centre within ``radius`` (xy and z)."""
    c = room.centroids[[i for i, cls in enumerate(room.classes) if cls in SMALL_CLASSES]]
    if len(c) < 2:
        return np.nan
    d = np.linalg.norm(c[:, None] - c[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return float(np.mean(d.min(axis=1) < radius))


def test_clusters_set_small_objects_close_together_as_benchbot_does():
    """Half of the small objects in BenchBot's houses have a neighbour within 0.35 m (a set table, a kitchen
    counter); version 5 rooms almost never did. Small objects stay apart by at least ``cluster_gap``."""
    houses = [g for k, g in load_ground_truths().items() if k.startswith("house")]
    assert np.mean([_small_neighbour_share(g) for g in houses]) > 0.4
    clustered = [random_ground_truth(s) for s in range(1000, 1040)]
    spread = [random_ground_truth(s, RandomRoomConfig(cluster_share=0.0)) for s in range(1000, 1040)]
    assert np.nanmean([_small_neighbour_share(r) for r in spread]) < 0.1
    assert np.nanmean([_small_neighbour_share(r) for r in clustered]) > 0.25
    for room in clustered:
        lo, hi = room.centroids - room.extents / 2, room.centroids + room.extents / 2
        small = [i for i, cls in enumerate(room.classes) if cls in SMALL_CLASSES]
        for a, i in enumerate(small):
            for j in small[a + 1:]:
                gap = np.maximum(lo[i] - hi[j], lo[j] - hi[i]).max()
                assert gap >= RandomRoomConfig().cluster_gap - 1e-9, (room.environment.key, i, j)


def test_benchbot_boxes_cover_the_boxes_the_catalogue_ranges_miss_and_bring_book_stacks():
    """Half of the objects take a jittered BenchBot box of their class, so BenchBot's cups (0.11-0.15 m, beyond the
    catalogue's 0.1-0.13), its small basins and its book stacks (29 of 38 books) occur in the training rooms."""
    from semmap.sources.synthetic.random_scene import benchbot_boxes

    boxes = benchbot_boxes()
    assert len(boxes["book"][0]) == 38 and int(boxes["book"][1].sum()) == 29
    rooms = [random_ground_truth(seed) for seed in range(1000, 1040)]
    books = [bool(g) for r in rooms for c, g in zip(r.classes, r.isgroup) if c == "book"]
    assert 0.2 < np.mean(books) < 0.6   # half of the books from BenchBot's boxes, three in four of those stacks
    assert all(not g for r in rooms for c, g in zip(r.classes, r.isgroup) if c != "book")
    cups = np.array([e for r in rooms for c, e in zip(r.classes, r.extents) if c == "cup"])
    assert (cups[:, :2].max(axis=1) > 0.135).any()   # wider than any catalogue cup


def test_layout_keys_name_each_configuration_and_bad_layout_options_are_refused():
    assert layout_key() == layout_key(RandomRoomConfig()) == "v6"
    mixed = parse_room_config(["benchbot_class_share=0.5", "max_small=28", "tuck_depth=[0.2, 0.4]"])
    assert mixed == RandomRoomConfig(benchbot_class_share=0.5, max_small=28, tuck_depth=(0.2, 0.4))
    assert layout_key(mixed).startswith("v6-") and layout_key(mixed) != layout_key(replace(mixed, max_small=27))
    with pytest.raises(ValueError, match="colour_share"):
        parse_room_config(["colour_share=1"])
    with pytest.raises(ValueError, match="max_small"):
        parse_room_config(["max_small=many"])
    with pytest.raises(ValueError, match="benchbot_class_share"):
        RandomRoomConfig(benchbot_class_share=1.5)
    with pytest.raises(ValueError, match="min_"):
        RandomRoomConfig(min_small=9, max_small=3)
    with pytest.raises(ValueError, match="cluster_share"):
        RandomRoomConfig(cluster_share=-0.1)
    with pytest.raises(ValueError, match="clusters"):
        RandomRoomConfig(clusters=(3, 2))


def test_random_room_renders_like_a_twin(tmp_path):
    job = RenderJob(scene=SceneSpec(name="random_5", kind="random", layout_seed=5), path=PathConfig(max_frames=3),
                    sensor=SMALL, out=str(tmp_path / "r"))
    seq = load_sequence(render_job(job, progress=False))
    assert seq.ground_truth.environment.key == "random:5" and len(seq) == 3


def test_random_training_scenes_come_with_a_fused_cloud_inside_the_room(tmp_path):
    import open3d as o3d

    job = RenderJob(path=PathConfig(max_frames=4), sensor=SMALL)
    (folder,) = render_random_scenes(job, tmp_path, [11], progress=False)
    seq = load_sequence(folder)
    cloud = np.asarray(o3d.io.read_point_cloud(str(folder / "cloud.ply")).points)
    assert len(cloud) > 500 and seq.ground_truth.environment.key == "random:11"
    extent = np.abs(seq.ground_truth.centroids).max() + 5.0
    assert np.all(np.abs(cloud[:, :2]) < extent) and cloud[:, 2].min() > -0.2
