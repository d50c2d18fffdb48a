"""Registration variants: anchored in the world frame, guarded against bad steps, and accurate on a twin."""

from __future__ import annotations

import dataclasses

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial.transform import Rotation

from semmap.registration import (ESTIMATORS, AnchorConfig, CloudsConfig, FgrConfig, IcpConfig, MultiwayConfig,
                                 PriorConfig, RegistrationConfig, make_registrar)
from semmap.registration.base import fuse_with_odometry, se3_exp, se3_log
from semmap.registration.clouds import frame_cloud, registration_points, snap_planes
from semmap.registration.variants import point_to_plane_information, scan_of, without_degenerate
from semmap.errors import InputError
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import NoiseConfig, SensorConfig
from semmap.types import Frame, Intrinsics

HALF = dict(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)


@pytest.fixture(scope="module")
def frames():
    """The first 45 frames of the twin miniroom:1's active path (the 360 degree spin and a few moves), noisy."""
    source = open_source(SceneSpec(), PathConfig(max_frames=45), SensorConfig(**HALF), seed=0)
    return [source.frame(i) for i in range(source.n_frames)]


def run(method, frames, **kw):
    registrar = make_registrar(RegistrationConfig(method=method, **kw))
    for f in frames:
        registrar.step(f)
    return registrar, registrar.finish()


def ate(poses, frames):
    return float(np.sqrt(np.mean(np.sum((poses[:, :3, 3] - np.array([f.pose_gt[:3, 3] for f in frames])) ** 2, 1))))


@pytest.mark.parametrize("method", ESTIMATORS)
def test_every_variant_starts_at_the_known_initial_pose_and_gives_one_pose_per_frame(method, frames):
    some = frames[:4]
    registrar, poses = run(method, some)
    assert poses.shape == (4, 4, 4)
    np.testing.assert_allclose(poses[0], some[0].pose_gt, atol=1e-12)
    assert len(registrar.reports) == 4 and all(np.isfinite(r.fitness) for r in registrar.reports)


def test_ground_truth_and_dead_reckoning_return_their_poses(frames):
    _, gt = run("gt", frames)
    _, dr = run("dead_reckoning", frames)
    np.testing.assert_array_equal(gt, np.array([f.pose_gt for f in frames]))
    np.testing.assert_allclose(dr, np.array([f.pose_odom for f in frames]), atol=1e-9)


@pytest.mark.slow
def test_icp_tracks_the_noisy_twin_to_centimetres(frames):
    registrar, est = run("icp", frames[::2])
    assert ate(est, frames[::2]) < 0.02
    assert registrar.failures <= 2


def test_a_frame_without_depth_falls_back_to_the_odometry_prior_and_is_counted(frames):
    blind = list(frames[:10])
    f = blind[5]
    blind[5] = Frame(f.index, f.timestamp, f.rgb, np.zeros_like(f.depth), f.intrinsics, f.pose_gt, f.pose_odom)
    registrar, poses = run("icp", blind)
    report = registrar.reports[5]
    assert not report.accepted and report.fallback == "odometry" and registrar.failures >= 1
    expected = poses[4] @ np.linalg.inv(blind[4].pose_odom) @ blind[5].pose_odom
    np.testing.assert_allclose(poses[5], expected, atol=1e-9)
    assert ate(poses, blind) < 0.05


def test_a_wild_result_is_rejected_by_the_jump_guard(frames, monkeypatch):
    registrar = make_registrar(RegistrationConfig(method="icp"))
    registrar.step(frames[0])
    far = frames[1].pose_gt.copy()
    far[:3, 3] += [2.0, 0, 0]
    monkeypatch.setattr(registrar, "_register", lambda frame, prior: (far, 0.99, 0.001))
    report = registrar.step(frames[1])
    assert not report.accepted and np.linalg.norm(report.pose[:3, 3] - frames[1].pose_gt[:3, 3]) < 0.1


def test_fgr_icp_best_keeps_the_better_fit_of_icp_from_fgr_and_from_the_prior(frames, monkeypatch):
    from types import SimpleNamespace

    from semmap.registration import variants

    shift = np.eye(4)
    shift[:3, 3] = [0.03, 0.0, 0.0]   # FGR lands 3 cm off: inside every jump bound, so it seeds ICP
    # FGR gives the frame's pose relative to the keyframe (frame 0)
    monkeypatch.setattr(variants, "fgr", lambda *args, **kwargs: np.linalg.inv(keyframe[0]) @ target_pose[0] @ shift)
    # ICP stays where it starts; from FGR's pose it fits worse than from the prior
    monkeypatch.setattr(variants, "icp", lambda source, target, init, config: SimpleNamespace(
        transformation=init, fitness=0.5 if np.allclose(init, target_pose[0] @ shift) else 0.9, inlier_rmse=0.01))
    poses = {}
    for init in ("fgr", "best"):
        # without the odometry fusion, which would pull the kept pose towards the prior
        # keyframe bounds below any step: FGR runs on every frame
        registrar = make_registrar(RegistrationConfig(method="fgr_icp",
                                                      fgr=FgrConfig(icp_init=init, keyframe_m=1e-9, keyframe_deg=1e-9),
                                                      prior=PriorConfig(odometry_sigma_m=0.0, odometry_sigma_deg=0.0)))
        registrar.step(frames[0])
        keyframe = [registrar.poses[0]]
        target_pose = [registrar._prior(frames[1])[0]]
        report = registrar.step(frames[1])
        poses[init] = (report.pose, report.fitness)
    np.testing.assert_allclose(poses["fgr"][0], target_pose[0] @ shift, atol=1e-12)
    np.testing.assert_allclose(poses["best"][0], target_pose[0], atol=1e-12)
    assert poses["fgr"][1] == 0.5 and poses["best"][1] == 0.9


def test_fgr_seed_accumulates_the_full_map_so_its_cost_grows(frames):
    registrar = make_registrar(RegistrationConfig(method="fgr_seed"))
    sizes = []
    for f in frames[:6]:
        registrar.step(f)
        sizes.append(len(registrar._map.points))
    assert all(b > a for a, b in zip(sizes[1:], sizes[2:]))
    assert not registrar.guarded


@pytest.mark.slow
def test_multiway_closes_the_loop_of_the_initial_spin(frames):
    # frame 35 is back at frame 0's pose
    registrar, poses = run("multiway", frames[:37], multiway=MultiwayConfig(loop_min_gap=30))
    assert registrar.loop_closures >= 1
    assert ate(poses, frames[:37]) < 0.03


@pytest.mark.slow
def test_multiway_holds_its_pose_graph_to_the_wheel_odometry_with_the_weight_its_sigmas_give(frames):
    # exact odometry, trusted far more than ICP, and four frames without depth: the graph follows the odometry
    exact = [dataclasses.replace(f, pose_odom=f.pose_gt) for f in frames[:16]]
    for i in range(8, 12):
        exact[i] = dataclasses.replace(exact[i], depth=np.zeros_like(exact[i].depth))
    trusted, poses = run("multiway", exact, prior=PriorConfig(odometry_sigma_m=1e-5, odometry_sigma_deg=1e-3))
    assert trusted.failures >= 4
    assert ate(poses, exact) < 1e-3
    _, untrusted = run("multiway", exact, prior=PriorConfig(odometry_sigma_m=0.0, odometry_sigma_deg=0.0))
    assert ate(untrusted, exact) > 2 * ate(poses, exact)
    with pytest.raises(ValueError, match="registration.prior.odometry_sigma_m"):
        PriorConfig(odometry_sigma_m=0.01, odometry_sigma_deg=0.0)


def test_se3_log_and_exp_are_inverse_for_motions_far_from_small():
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec([0.3, -1.2, 0.8]).as_matrix()
    pose[:3, 3] = [1.5, -0.4, 2.0]
    np.testing.assert_allclose(se3_exp(se3_log(pose)), pose, atol=1e-12)
    np.testing.assert_allclose(se3_log(se3_exp(np.array([0.1, 0.0, -0.2, 0.3, 0.5, -0.1]))),
                               [0.1, 0.0, -0.2, 0.3, 0.5, -0.1], atol=1e-12)


def _wall(pose: np.ndarray, noise_m: float):
    """A 3 x 2 m wall 1.5 m in front of a camera at ``pose``: its points in the camera and in the world (with
    normals)."""
    rng = np.random.default_rng(0)
    camera = np.column_stack([rng.uniform(-1.5, 1.5, 4000), rng.uniform(-1.0, 1.0, 4000),
                              1.5 + rng.normal(0, noise_m, 4000)])
    world = camera @ pose[:3, :3].T + pose[:3, 3]
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(camera))
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(world))
    target.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.08, max_nn=30))
    return source, target


def test_an_ideal_single_wall_leaves_the_motion_along_it_to_the_odometry_and_fixes_the_rest():
    truth = np.eye(4)
    truth[:3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    truth[:3, 3] = [2.0, 1.0, 0.6]
    source, target = _wall(truth, noise_m=0.0)
    config = RegistrationConfig()
    information = point_to_plane_information(source, target, truth, config.clouds)
    strength = np.linalg.eigvalsh(information)   # the wall fixes 3 motions (depth, 2 tilts), the others are free
    assert strength[2] < 1e-9 * strength[3]
    # registration slid 4 cm along the wall (camera x) and is exact across it; the odometry is 1 cm off in both
    slid = truth @ se3_exp(np.array([0, 0, 0, 0.04, 0, 0]))
    prior = truth @ se3_exp(np.array([0, 0, 0, 0.01, 0, 0.01]))
    fused = fuse_with_odometry(slid, information, prior, config.prior.odometry_sigma_m, config.prior.odometry_sigma_deg)
    along, _, across = (np.linalg.inv(truth) @ fused)[:3, 3]
    assert abs(along - 0.01) < 1e-3 and abs(across) < 1e-3
    # the noise of a real wall's normals gives the slide some information, and 4000 points outweigh one step ...
    source, target = _wall(truth, noise_m=0.003)
    noisy = point_to_plane_information(source, target, truth, config.clouds)
    fused = fuse_with_odometry(slid, noisy, prior, config.prior.odometry_sigma_m, config.prior.odometry_sigma_deg)
    assert (np.linalg.inv(truth) @ fused)[0, 3] > 0.035
    # ... unless the degenerate directions are dropped: then the slide is the odometry's again
    dropped = without_degenerate(noisy, 0.003)
    fused = fuse_with_odometry(slid, dropped, prior, config.prior.odometry_sigma_m, config.prior.odometry_sigma_deg)
    along, _, across = (np.linalg.inv(truth) @ fused)[:3, 3]
    assert abs(along - 0.01) < 2e-3 and abs(across) < 1e-3
    # a registration constrained in every direction is left where it is
    full = np.eye(6) * 1e9
    np.testing.assert_allclose(fuse_with_odometry(slid, full, prior, 0.015, 0.5), slid, atol=1e-5)


def test_the_icp_variants_fuse_without_a_noisy_walls_slide_and_rgbd_odometry_keeps_its_information():
    truth = np.eye(4)
    source, target = _wall(truth, noise_m=0.003)
    for method, ratio, free in (("icp", 0.003, 3), ("fgr_icp", 0.003, 3), ("icp", 0.0, 0), ("rgbd_odometry", 0.003, 0)):
        registrar = make_registrar(RegistrationConfig(method=method, prior=PriorConfig(degeneracy_ratio=ratio)))
        if method == "rgbd_odometry":
            registrar._current, registrar._target = (None, source), target
        else:   # the frame's scan, and the wall in its local model
            registrar._scan = scan_of(source, registrar.config)
            registrar._model.add(scan_of(target, registrar.config), np.eye(4))
        strength = np.linalg.eigvalsh(registrar._information(truth))
        assert np.sum(strength < 1e-6 * strength.max()) == free, (method, ratio)


def test_without_degenerate_drops_only_the_directions_weaker_than_the_ratio():
    rng = np.random.default_rng(1)
    basis, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    information = (basis * np.array([1e8, 5e7, 1e7, 2e5, 1e5, 1e3])) @ basis.T
    kept = np.linalg.eigvalsh(without_degenerate(information, 0.003))
    np.testing.assert_allclose(np.sort(kept)[3:], [1e7, 5e7, 1e8], rtol=1e-6)
    assert np.all(np.abs(np.sort(kept)[:3]) < 1e-3)   # 2e5 and below are under 0.003 x 1e8
    np.testing.assert_array_equal(without_degenerate(information, 0.0), information)
    with pytest.raises(ValueError, match="registration.prior.degeneracy_ratio"):
        PriorConfig(degeneracy_ratio=1.5)


@pytest.mark.slow
def test_icp_fused_with_exact_odometry_follows_it_more_closely_than_icp_alone(frames):
    # exact odometry trusted to a millimetre: ICP's accepted steps are pulled onto it, and without fusion they are not
    exact = [dataclasses.replace(f, pose_odom=f.pose_gt) for f in frames[::2]]
    fused, poses = run("icp", exact, prior=PriorConfig(odometry_sigma_m=1e-3, odometry_sigma_deg=0.01))
    assert fused.fuses_odometry and fused.failures < len(exact) // 2
    _, alone = run("icp", exact, prior=PriorConfig(odometry_sigma_m=0.0, odometry_sigma_deg=0.0))
    assert ate(poses, exact) < 0.5 * ate(alone, exact)
    assert not make_registrar(RegistrationConfig(method="multiway")).fuses_odometry
    assert not make_registrar(RegistrationConfig(method="fgr_seed")).fuses_odometry


def test_unknown_method_is_rejected_with_the_known_ones():
    with pytest.raises(InputError, match="registration.method: unknown method 'magic'; known: gt, dead_reckoning, "):
        RegistrationConfig(method="magic")


@pytest.mark.slow
def test_exact_frames_register_to_millimetres():
    source = open_source(SceneSpec(), PathConfig(max_frames=12), SensorConfig(**HALF, noise=NoiseConfig(enabled=False)))
    exact = [source.frame(i) for i in range(source.n_frames)]
    _, est = run("icp", exact)
    assert ate(est, exact) < 0.005


def test_averaged_pixel_blocks_give_a_noisy_wall_a_thinner_registration_cloud_than_strided_pixels():
    # a wall 3 m ahead with 2 cm of depth noise (the twins' sensor has about 1.4 cm there): strided pixels scatter
    # it over voxels in front of and behind it, block means average the noise out first
    k = Intrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
    depth = (3.0 + np.random.default_rng(4).normal(0.0, 0.02, (480, 640))).astype(np.float32)
    frame = Frame(0, 0.0, np.zeros((480, 640, 3), np.uint8), depth, k, pose_gt=np.eye(4))
    strided = CloudsConfig(max_depth=4.0, stride=3)
    averaged = dataclasses.replace(strided, average_blocks=True)
    assert len(registration_points(frame, averaged)) == 160 * 213   # whole blocks only
    assert len(registration_points(frame, strided)) == 160 * 214
    thick = np.asarray(frame_cloud(frame, strided).points)[:, 2]
    thin = np.asarray(frame_cloud(frame, averaged).points)[:, 2]
    assert np.sqrt(np.mean((thin - 3.0) ** 2)) < np.sqrt(np.mean((thick - 3.0) ** 2)) / 2
    assert len(thin) < 0.75 * len(thick)   # fewer voxels hold the same wall
    with pytest.raises(ValueError, match="registration.clouds.stride"):
        CloudsConfig(stride=0)


def test_snap_planes_flattens_the_largest_plane_onto_its_fit_with_normals_towards_the_camera():
    rng = np.random.default_rng(3)
    # a floor 1.2 m below the camera (optical y down), bent by up to 1.5 cm, and a box standing on it
    x, z = rng.uniform(-2, 2, 6000), rng.uniform(0.5, 4, 6000)
    floor = np.column_stack([x, 1.2 - 0.015 * (x / 2) ** 2, z])
    box = np.column_stack([rng.uniform(-0.3, 0.3, 1500), rng.uniform(0.6, 1.1, 1500), rng.uniform(2, 2.4, 1500)])
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.vstack([floor, box])))
    pcd.estimate_normals()
    o3d.utility.random.seed(0)
    assert snap_planes(pcd, np.zeros(3), 1, 0.02, 0.1) == 1
    points, normals = np.asarray(pcd.points), np.asarray(pcd.normals)
    flat = points[:6000]
    assert np.ptp(flat[:, 1]) < 2e-3 < 0.01 < np.ptp(floor[:, 1])   # the bend is gone
    np.testing.assert_allclose(normals[:6000], np.tile([0.0, -1.0, 0.0], (6000, 1)), atol=5e-3)  # towards the camera
    np.testing.assert_array_equal(points[6000:], box)   # off the plane: untouched
    # a second plane is taken only while it holds enough of the cloud
    again = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.vstack([floor, box])))
    again.estimate_normals()
    assert snap_planes(again, np.zeros(3), 3, 0.02, 0.5) == 1
    with pytest.raises(ValueError, match="registration.clouds.snap_planes"):
        CloudsConfig(snap_planes=-1)


@pytest.mark.slow
def test_multiway_window_edges_outvote_one_slipped_step(frames):
    # the streamed poses slip 6 cm sideways at frame 10; only frame 9 -> 10's consecutive edge carries the slip,
    # and the edges that span it (frames up to 4 apart) pull the graph back (no wheel-odometry edges here)
    some = frames[:20]
    slip = np.eye(4)
    slip[:3, 3] = [0.0, 0.06, 0.0]
    results = {}
    for window in (1, 4):
        registrar = make_registrar(RegistrationConfig(
            method="multiway", multiway=MultiwayConfig(graph_window=window, graph_distance_m=0.1),
            prior=PriorConfig(odometry_sigma_m=0.0, odometry_sigma_deg=0.0)))
        for f in some:
            registrar.step(f)
        registrar.poses[10:] = [slip @ p for p in registrar.poses[10:]]
        results[window] = (registrar, ate(registrar.finish(), some))
    assert results[1][0].window_edges == 0 and results[4][0].window_edges > 30
    assert results[1][1] > 0.03
    assert results[4][1] < 0.5 * results[1][1]
    with pytest.raises(ValueError, match="registration.multiway.graph_window"):
        MultiwayConfig(graph_window=0)


def _tilted(pose: np.ndarray, degrees: float) -> np.ndarray:
    """``pose`` turned about the world x axis through its camera centre."""
    out = np.asarray(pose, float).copy()
    out[:3, :3] = Rotation.from_euler("x", degrees, degrees=True).as_matrix() @ out[:3, :3]
    return out


def test_a_tilted_initial_pose_is_levelled_on_the_first_frames_floor_keeping_its_position_and_heading(frames):
    first = dataclasses.replace(frames[0], pose_gt=_tilted(frames[0].pose_gt, 3.0))
    _, poses = run("icp", [first], anchor=AnchorConfig(level_initial_pose=True))
    true = frames[0].pose_gt
    turn = Rotation.from_matrix(poses[0][:3, :3] @ true[:3, :3].T)
    assert np.degrees(turn.magnitude()) < 0.3          # the 3 degrees of tilt are gone (the floor's noise stays)
    np.testing.assert_allclose(poses[0][:3, 3], true[:3, 3])   # the known position is kept
    _, unlevelled = run("icp", [first])
    np.testing.assert_allclose(unlevelled[0], first.pose_gt)   # off by default: the start pose as given


def test_a_first_frame_without_a_floor_keeps_its_initial_pose_and_says_so(caplog):
    k = dict(HALF)
    depth = np.full((k["height"], k["width"]), 1.5, np.float32)   # a wall square in front of a level camera
    level = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]])
    wall = Frame(index=0, timestamp=0.0, rgb=np.zeros((k["height"], k["width"], 3), np.uint8), depth=depth,
                 intrinsics=Intrinsics(**k), pose_gt=_tilted(level, 4.0))
    _, poses = run("icp", [wall], anchor=AnchorConfig(level_initial_pose=True))
    np.testing.assert_allclose(poses[0], wall.pose_gt)
    assert "no floor" in caplog.text
    with pytest.raises(ValueError, match="registration.anchor.level_max_tilt_deg"):
        AnchorConfig(level_max_tilt_deg=0)


@pytest.mark.parametrize("method", ["icp", "fgr_icp"])
def test_icp_from_the_previous_pose_keeps_a_track_that_a_diverged_constant_velocity_start_would_lose(method, frames,
                                                                                                    monkeypatch):
    from types import SimpleNamespace

    from semmap.registration import variants

    blind = [dataclasses.replace(f, pose_odom=None) for f in frames[:3]]   # no odometry: constant velocity
    far = np.eye(4)
    far[:3, 3] = [1.5, 0.0, 0.0]
    started = {}

    def fake_icp(source, target, init, config):
        # from the constant-velocity guess ICP slides 1.5 m onto a wrong fit; from the last pose it stays put
        if np.allclose(init, started["previous"]):
            return SimpleNamespace(transformation=init, fitness=0.7, inlier_rmse=0.01)
        return SimpleNamespace(transformation=init @ far, fitness=0.9, inlier_rmse=0.01)

    reports = {}
    for on in (False, True):
        registrar = make_registrar(RegistrationConfig(method=method, icp=IcpConfig(from_previous=on)))
        for f in blind[:2]:
            registrar.step(f)
        started["previous"] = registrar.poses[-1]
        monkeypatch.setattr(variants, "icp", fake_icp)
        monkeypatch.setattr(variants, "fgr", lambda *args, **kwargs: None)   # FGR finds nothing
        reports[on] = registrar.step(blind[2])
        monkeypatch.undo()
    assert not reports[False].accepted and reports[False].fallback == "constant_velocity"
    assert reports[True].accepted and reports[True].fitness == 0.7   # the fit near the guess, not the better far one
    np.testing.assert_allclose(reports[True].pose, started["previous"])
