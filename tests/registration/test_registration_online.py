"""The online registration: a persistent voxel model tracked by VGICP, a keyframe pose graph closed online."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from semmap.registration import RegistrationConfig, make_registrar
from semmap.registration import OnlineConfig
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import SensorConfig
from semmap.types import Frame

HALF = dict(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)


@pytest.fixture(scope="module")
def frames():
    """The first 45 frames of the twin miniroom:1's active path (the 360 degree spin and a few moves), noisy."""
    source = open_source(SceneSpec(), PathConfig(max_frames=45), SensorConfig(**HALF), seed=0)
    return [source.frame(i) for i in range(source.n_frames)]


def run(frames, **online):
    registrar = make_registrar(RegistrationConfig(method="online", online=OnlineConfig(**online)))
    for f in frames:
        registrar.step(f)
    return registrar, registrar.finish()


def ate(poses, frames):
    return float(np.sqrt(np.mean(np.sum((poses[:, :3, 3] - np.array([f.pose_gt[:3, 3] for f in frames])) ** 2, 1))))


def test_online_tracks_the_noisy_twin_to_centimetres(frames):
    registrar, poses = run(frames)
    assert ate(poses, frames) < 0.02
    assert registrar.failures <= 3


def test_the_model_is_updated_in_place_and_bounded_by_age(frames):
    registrar = make_registrar(RegistrationConfig(method="online", online=OnlineConfig(model_horizon=3,
                                                                                       loop_candidates=0)))
    models = None
    sizes = []
    for f in frames[:30]:
        registrar.step(f)
        if models is None:
            models = registrar._models
        assert registrar._models is models   # never rebuilt
        sizes.append(len(models[-1]))
    unbounded = make_registrar(RegistrationConfig(method="online", online=OnlineConfig(model_horizon=1000,
                                                                                       loop_candidates=0)))
    for f in frames[:30]:
        unbounded.step(f)
    assert max(sizes) < len(unbounded._models[-1])


def test_the_spin_closes_loops_and_every_frame_moves_with_its_keyframe(frames):
    registrar, poses = run(frames, loop_min_gap=20)
    assert registrar.loop_closures > 0 and registrar.corrections > 0
    for (key, offset), pose in zip(registrar._anchor, poses):
        np.testing.assert_allclose(pose, registrar._keyframes[key].pose @ offset, atol=1e-12)
    # the tracker's own frame is never moved: its poses are what tracking decided
    np.testing.assert_allclose(np.array(registrar.poses), np.array([r.pose for r in registrar.reports]), atol=0)
    assert ate(poses, frames) < 0.02


def test_the_poses_do_not_depend_on_the_per_point_threads(frames):
    serial, one = run(frames, loop_min_gap=20, threads=1)
    parallel, two = run(frames, loop_min_gap=20, threads=2)
    assert (serial.threads, parallel.threads) == (1, 2)
    np.testing.assert_array_equal(one, two)


def test_per_point_threads_default_to_openmps():
    from semmap.threads import DEFAULT_THREADS, default_threads

    assert default_threads({"OMP_NUM_THREADS": "3"}) == 3
    assert default_threads({}) == len(os.sched_getaffinity(0))
    assert make_registrar(RegistrationConfig(method="online")).threads == DEFAULT_THREADS


def test_loop_candidates_facing_away_are_not_verified(frames, monkeypatch):
    from semmap.registration.online import Online

    checked = []
    verify = Online._verify_loop

    def spy(self, j, new, estimate, drift):
        checked.append(self._view_angle(j, new, self._wide(drift)))
        return verify(self, j, new, estimate, drift)

    monkeypatch.setattr(Online, "_verify_loop", spy)
    registrar, _ = run(frames, loop_min_gap=20, loop_max_view_deg=180.0)
    every = list(checked)
    checked.clear()
    facing, _ = run(frames, loop_min_gap=20, loop_max_view_deg=45.0)
    assert max(every) > 45.0 and checked and max(checked) <= 45.0 and len(checked) < len(every)
    assert facing.loop_checks == len(checked)
    assert facing.loop_closures > 0


def test_a_view_that_leaves_a_motion_free_is_tracked_but_not_inserted_into_the_model(frames):
    gated, poses = run(frames[:3], loop_candidates=0, insert_min_conditioning=0.999)
    first, _ = run(frames[:1], loop_candidates=0)
    every, _ = run(frames[:3], loop_candidates=0)
    assert len(gated._models[-1]) == len(first._models[-1]) < len(every._models[-1])
    assert gated._last is gated._keyframes[0].observation   # the guard's reference stays the inserted view
    assert all(r.accepted for r in gated.reports) and ate(poses, frames[:3]) < 0.005


def test_without_loop_candidates_no_loop_is_closed(frames):
    registrar, _ = run(frames[:20], loop_candidates=0, loop_min_gap=5)
    assert registrar.loop_closures == 0


def test_a_blind_frame_falls_back_to_the_odometry_and_the_track_goes_on(frames):
    blind = list(frames[:8])
    f = blind[4]
    blind[4] = Frame(f.index, f.timestamp, f.rgb, np.zeros_like(f.depth), f.intrinsics, f.pose_gt, f.pose_odom)
    registrar, poses = run(blind)
    report = registrar.reports[4]
    assert not report.accepted and report.fallback == "odometry"
    assert ate(poses, blind) < 0.03


@pytest.mark.parametrize("field, value", [("model_leaves", []), ("model_horizon", 0), ("keyframe_m", 0.0),
                                          ("loop_optimise_m", -1.0), ("loop_leaves", []), ("loop_drift_per_m", -0.1),
                                          ("loop_submap_keyframes", -1), ("loop_min_conditioning", 1.0),
                                          ("insert_min_conditioning", 1.0),
                                          ("loop_min_overlap_conditioning", -0.1),
                                          ("loop_max_view_deg", 0.0), ("threads", -1)])
def test_bad_online_settings_are_rejected_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"registration.online.{field}"):
        dataclasses.replace(OnlineConfig(), **{field: value})


def test_edge_information_is_open3d_multiway_information():
    import open3d as o3d
    import small_gicp

    from semmap.registration.online import _Observation, edge_information

    rng = np.random.default_rng(3)
    source_points = rng.uniform(-2.0, 2.0, (3000, 3))
    target_points = source_points + rng.normal(0.0, 0.02, source_points.shape)
    transformation = np.eye(4)
    transformation[:3, 3] = [0.01, -0.02, 0.005]

    def observation(points):
        cloud = small_gicp.PointCloud(points)
        return _Observation(cloud, small_gicp.KdTree(cloud))

    ours = edge_information(observation(source_points), observation(target_points), transformation, 0.045)
    clouds = [o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p)) for p in (source_points, target_points)]
    open3d = o3d.pipelines.registration.get_information_matrix_from_point_clouds(*clouds, 0.045, transformation)
    assert ours[3, 3] > 100   # the clouds do correspond
    np.testing.assert_allclose(ours, open3d, rtol=1e-9, atol=1e-6)


def planes_points(*normals) -> np.ndarray:
    """2 m squares through the origin's neighbourhood, one per normal, sampled 2 cm apart."""
    u, v = np.meshgrid(np.arange(-1.0, 1.0, 0.02), np.arange(-1.0, 1.0, 0.02))
    points = []
    for normal in normals:
        normal = np.asarray(normal, float)
        a = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(normal, a)
        points.append(u.reshape(-1, 1) * a + v.reshape(-1, 1) * b + normal + [0.0, 0.0, 2.0])
    return np.vstack(points)


def observation_of(points: np.ndarray):
    """``points`` preprocessed as ``online`` preprocesses a frame's cloud."""
    import small_gicp

    from semmap.registration.online import _Observation

    cloud = small_gicp.PointCloud(points)
    tree = small_gicp.KdTree(cloud)
    small_gicp.estimate_normals_covariances(cloud, tree, 10)
    return _Observation(cloud, tree)


def planes_observation(*normals):
    """An observation of ``planes_points``."""
    return observation_of(planes_points(*normals))


def test_a_view_of_floor_and_one_wall_is_badly_conditioned_and_a_corner_is_not():
    corner = planes_observation([0, 0, 1], [1, 0, 0], [0, 1, 0]).conditioning
    floor_and_wall = planes_observation([0, 0, 1], [1, 0, 0]).conditioning
    assert floor_and_wall < 1e-4 < corner


def test_a_loop_fit_is_judged_by_how_well_its_overlap_constrains_the_motion_not_the_whole_view():
    from semmap.registration.online import overlap_fit

    floor_and_wall = planes_observation([0, 0, 1], [1, 0, 0])
    # The same floor and wall, and a second wall 3 m away that the old keyframe never saw.
    view = observation_of(np.vstack([planes_points([0, 0, 1], [1, 0, 0]), planes_points([0, 1, 0]) + [0, 3, 0]]))
    assert view.conditioning > 1e-4 > floor_and_wall.conditioning
    rmse, overlap = overlap_fit(view, floor_and_wall, np.eye(4), 0.05)
    assert rmse < 1e-6 and overlap < 1e-4
    rmse, overlap = overlap_fit(view, view, np.eye(4), 0.05)
    assert rmse < 1e-6 and overlap == pytest.approx(view.conditioning, rel=0.05)
    far = np.eye(4)
    far[0, 3] = 20.0
    assert overlap_fit(view, view, far, 0.05) == (np.inf, 0.0)   # no overlap at all


def test_a_badly_conditioned_overlap_closes_no_loop(frames):
    closing, _ = run(frames, loop_min_gap=20)
    registrar, _ = run(frames, loop_min_gap=20, loop_min_overlap_conditioning=0.999)
    assert closing.loop_closures > 0
    assert registrar.loop_checks > 0 and registrar.loop_closures == 0


def test_a_badly_conditioned_keyframe_looks_for_no_loops(frames):
    registrar, _ = run(frames, loop_min_gap=20, loop_min_conditioning=0.999)
    assert registrar.loop_closures == 0


def _return_to_first_view(registrar, frames):
    """The spin's return to its first view: the keyframe pair (new, old) at least 20 frames apart that is closest
    in truth, and the true pose of the new one in the old one's frame."""
    from semmap.registration.base import pose_difference

    keyframes = registrar._keyframes

    def truth(a, b):
        return np.linalg.inv(frames[keyframes[b].frame].pose_gt) @ frames[keyframes[a].frame].pose_gt

    pairs = [(a, b) for a in range(len(keyframes)) for b in range(a) if keyframes[a].frame - keyframes[b].frame >= 20]
    a, b = min(pairs, key=lambda p: sum(pose_difference(np.eye(4), truth(*p))))
    return a, b, truth(a, b)


def _off(turn_deg: float, shift) -> np.ndarray:
    """A motion by ``turn_deg`` about z and by ``shift``: how far a loop's estimate is from the truth."""
    turn = np.radians(turn_deg)
    off = np.eye(4)
    off[:3, :3] = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0, 0, 1]])
    off[:3, 3] = shift
    return off


def test_a_submap_pulls_in_a_loop_estimate_many_centimetres_off(frames):
    """The coarse-to-fine check against a keyframe's submap closes a loop whose estimate is 12 cm and 3 degrees
    off, which the fine check against the keyframe alone, within the fixed correction bound, refuses."""
    from semmap.registration.base import pose_difference

    wide, _ = run(frames, loop_min_gap=20, loop_leaves=[4.0, 1.5], loop_submap_keyframes=2)
    narrow, _ = run(frames, loop_min_gap=20)
    a, b, truth = _return_to_first_view(wide, frames)
    estimate = truth @ _off(np.degrees(0.05), [0.08, 0.0, 0.09])
    verified = wide._verify_loop(b, wide._keyframes[a], estimate, drift=0.2)
    assert verified is not None
    moved_m, moved_deg = pose_difference(verified[0], truth)
    assert moved_m < 0.01 and moved_deg < 0.5
    assert narrow._verify_loop(b, narrow._keyframes[a], estimate, drift=0.0) is None


def test_global_registration_closes_a_wide_loop_whose_estimate_is_too_far_off_for_vgicp(frames):
    """An estimate 71 cm and 8 degrees off: VGICP from it (the wide check alone) refuses the loop; FGR of the
    keyframe onto the old keyframe's submap gives a start from which VGICP closes it."""
    import open3d as o3d

    from semmap.registration.base import pose_difference

    o3d.utility.random.seed(0)
    with_fgr, _ = run(frames, loop_min_gap=20, loop_global=True)
    without, _ = run(frames, loop_min_gap=20, loop_global=False)
    a, b, truth = _return_to_first_view(with_fgr, frames)
    estimate = truth @ _off(8.0, [0.5, 0.0, 0.5])
    assert without._verify_loop(b, without._keyframes[a], estimate, drift=0.8) is None
    verified = with_fgr._verify_loop(b, with_fgr._keyframes[a], estimate, drift=0.8)
    assert verified is not None
    moved_m, moved_deg = pose_difference(verified[0], truth)
    assert moved_m < 0.01 and moved_deg < 0.5
