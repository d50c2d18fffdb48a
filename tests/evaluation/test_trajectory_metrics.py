"""Trajectory metrics: evo's ATE/RPE as semmap reports them agree with hand-written numpy on known motions,
tell a misplaced map (anchored) from a misshapen one (aligned), associate poses by timestamp and leave the
inputs alone.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from semmap.errors import InputError
from semmap.evaluation.trajectory import TrajectoryErrors, per_frame_errors, trajectory_errors
from semmap.types import Trajectory

N = 40


def pose(rot: Rotation, t) -> np.ndarray:
    """4x4 camera-to-world matrix from a rotation and a translation."""
    out = np.eye(4)
    out[:3, :3] = rot.as_matrix()
    out[:3, 3] = t
    return out


def spiral(n: int = N, stamps: np.ndarray | None = None) -> Trajectory:
    """A camera on a rising spiral (positions span 3D, so Umeyama is well posed), turning as it goes."""
    s = np.linspace(0.0, 2.0, n)
    positions = np.stack([np.cos(s), np.sin(s), 0.3 * s + 1.0], axis=1)
    rots = Rotation.from_euler("zyx", np.stack([s, 0.2 * np.sin(3 * s), 0.1 * s], axis=1))
    stamps = 0.1 * np.arange(n) if stamps is None else stamps
    return Trajectory(stamps, np.array([pose(r, p) for r, p in zip(rots, positions)]))


def left_multiplied(traj: Trajectory, transform: np.ndarray, start: int = 0) -> Trajectory:
    """``traj`` with ``transform`` applied in the world frame to poses ``start`` onwards."""
    poses = np.array(traj.poses)
    poses[start:] = transform @ poses[start:]
    return Trajectory(traj.timestamps, poses)


def rotation_about(point: np.ndarray, rot: Rotation) -> np.ndarray:
    """World-frame rigid transform rotating by ``rot`` about an axis through ``point``."""
    point = np.array(point)  # a writable copy: scipy's apply rejects read-only arrays such as Trajectory's
    return pose(rot, point - rot.apply(point))


def hand_rpe(gt: Trajectory, est: Trajectory) -> tuple[float, float]:
    """Translation (m) and rotation (deg) RMSE of E_i = (Q_i^-1 Q_i+1)^-1 (P_i^-1 P_i+1), written out in numpy."""
    q_rel = np.linalg.inv(gt.poses[:-1]) @ gt.poses[1:]
    p_rel = np.linalg.inv(est.poses[:-1]) @ est.poses[1:]
    err = np.linalg.inv(q_rel) @ p_rel
    trans = np.linalg.norm(err[:, :3, 3], axis=1)
    rot = Rotation.from_matrix(err[:, :3, :3]).magnitude()
    return float(np.sqrt(np.mean(trans**2))), float(np.degrees(np.sqrt(np.mean(rot**2))))


def test_identical_trajectories_give_all_zeros():
    traj = spiral()
    errors = trajectory_errors(traj, traj)
    assert errors.n_poses == N
    for name, value in errors.as_dict().items():
        if name != "n_poses":
            assert value == pytest.approx(0.0, abs=1e-9), name


def test_constant_5cm_offset_is_anchored_error_only():
    gt = spiral()
    est = left_multiplied(gt, pose(Rotation.identity(), [0.03, 0.0, 0.04]))
    errors = trajectory_errors(est, gt)
    assert errors.ate_rmse_m == pytest.approx(0.05, abs=1e-12)
    assert errors.ate_max_m == pytest.approx(0.05, abs=1e-12)
    assert errors.ate_aligned_rmse_m == pytest.approx(0.0, abs=1e-9)
    assert errors.rpe_trans_m == pytest.approx(0.0, abs=1e-9)
    assert errors.rpe_rot_deg == pytest.approx(0.0, abs=1e-6)


def test_rotating_whole_trajectory_about_world_z_is_removed_by_alignment():
    gt = spiral()
    est = left_multiplied(gt, rotation_about(gt.positions[0], Rotation.from_euler("z", 10, degrees=True)))
    errors = trajectory_errors(est, gt)
    assert errors.ate_rmse_m > 0.05
    assert errors.ate_aligned_rmse_m == pytest.approx(0.0, abs=1e-9)
    assert errors.rpe_trans_m == pytest.approx(0.0, abs=1e-9)
    frames = per_frame_errors(est, gt)
    assert frames.trans_err_m.iloc[0] == pytest.approx(0.0, abs=1e-12)  # the pivot stays put
    assert frames.rot_err_deg.to_numpy() == pytest.approx(np.full(N, 10.0), abs=1e-6)


def test_rpe_of_one_2cm_jump_equals_hand_computed_rmse():
    gt = spiral()
    est = left_multiplied(gt, pose(Rotation.identity(), [0.0, 0.02, 0.0]), start=N // 2)
    errors = trajectory_errors(est, gt)
    trans, rot = hand_rpe(gt, est)
    assert errors.rpe_trans_m == pytest.approx(trans, rel=1e-9)
    assert trans == pytest.approx(0.02 / math.sqrt(N - 1), rel=1e-9)  # one pair in N - 1 is off by 2 cm
    assert errors.rpe_rot_deg == pytest.approx(rot, abs=1e-6)


def test_rpe_rotation_of_one_1_degree_jump_equals_hand_value():
    gt = spiral()
    pivot = gt.positions[N // 2]
    est = left_multiplied(gt, rotation_about(pivot, Rotation.from_euler("z", 1, degrees=True)), start=N // 2)
    errors = trajectory_errors(est, gt)
    trans, rot = hand_rpe(gt, est)
    assert errors.rpe_rot_deg == pytest.approx(rot, rel=1e-9)
    assert rot == pytest.approx(1.0 / math.sqrt(N - 1), rel=1e-9)
    assert errors.rpe_trans_m == pytest.approx(trans, abs=1e-12)


def test_anchored_ate_matches_numpy_rmse_on_random_trajectory():
    rng = np.random.default_rng(7)
    n = 200
    gt_poses = np.array([pose(Rotation.random(random_state=rng), rng.uniform(-5, 5, 3)) for _ in range(n)])
    est_poses = gt_poses.copy()
    est_poses[:, :3, 3] += rng.normal(scale=0.1, size=(n, 3))
    est_poses[:, :3, :3] = Rotation.from_rotvec(rng.normal(scale=0.05, size=(n, 3))).as_matrix() @ gt_poses[:, :3, :3]
    stamps = np.cumsum(rng.uniform(0.05, 0.2, n))
    gt, est = Trajectory(stamps, gt_poses), Trajectory(stamps, est_poses)
    distances = np.linalg.norm(est.positions - gt.positions, axis=1)
    errors = trajectory_errors(est, gt)
    assert errors.ate_rmse_m == pytest.approx(np.sqrt(np.mean(distances**2)), abs=1e-9)
    assert errors.ate_max_m == pytest.approx(distances.max(), abs=1e-9)
    assert errors.ate_aligned_rmse_m <= errors.ate_rmse_m


def test_extra_and_missing_estimated_poses_associate_by_timestamp():
    gt = spiral()
    offset = pose(Rotation.identity(), [0.05, 0.0, 0.0])
    keep = np.setdiff1d(np.arange(N), [3, 4, 17])  # the estimate lost three frames
    jittered = gt.timestamps[keep] + 0.004  # and stamps them slightly late
    est_kept = left_multiplied(Trajectory(jittered, gt.poses[keep]), offset)
    # extra poses 50 ms after each kept one, far from any GT stamp and 1 m off: they must not associate
    extra_stamps = jittered + 0.05
    far = left_multiplied(Trajectory(extra_stamps, est_kept.poses), pose(Rotation.identity(), [1.0, 0.0, 0.0]))
    order = np.argsort(np.concatenate([jittered, extra_stamps]), kind="stable")
    est = Trajectory(np.concatenate([jittered, extra_stamps])[order],
                     np.concatenate([est_kept.poses, far.poses])[order])
    errors = trajectory_errors(est, gt)
    assert errors.n_poses == len(keep)
    assert errors.ate_rmse_m == pytest.approx(0.05, abs=1e-12)
    frames = per_frame_errors(est, gt)
    assert frames.timestamp.to_numpy() == pytest.approx(jittered)


def test_trajectories_without_overlapping_timestamps_raise_input_error():
    gt = spiral()
    late = Trajectory(gt.timestamps + 100.0, gt.poses)
    with pytest.raises(InputError) as err:
        trajectory_errors(late, gt)
    assert err.value.field == "timestamps"
    with pytest.raises(InputError, match="timestamps"):
        per_frame_errors(late, gt)


def test_empty_trajectory_and_bad_time_difference_raise_input_error():
    gt = spiral()
    with pytest.raises(InputError) as err:
        trajectory_errors(Trajectory(np.zeros(0), np.zeros((0, 4, 4))), gt)
    assert err.value.field == "estimated.poses"
    with pytest.raises(InputError) as err:
        trajectory_errors(gt, gt, max_time_difference=-1.0)
    assert err.value.field == "max_time_difference"


def test_single_pose_gives_its_ate_and_zero_rpe():
    gt = spiral()
    est = Trajectory(gt.timestamps[5:6], left_multiplied(gt, pose(Rotation.identity(), [0.0, 0.0, 0.05])).poses[5:6])
    errors = trajectory_errors(est, gt)
    assert errors.n_poses == 1
    assert errors.ate_rmse_m == pytest.approx(0.05, abs=1e-12)
    assert errors.ate_max_m == pytest.approx(0.05, abs=1e-12)
    assert (errors.rpe_trans_m, errors.rpe_rot_deg) == (0.0, 0.0)
    assert math.isnan(errors.ate_aligned_rmse_m)  # one position fixes no rotation


def test_straight_line_cannot_be_aligned_and_says_so(caplog):
    stamps = 0.1 * np.arange(10)
    gt = Trajectory(stamps, np.array([pose(Rotation.identity(), [x, 0.0, 0.0]) for x in stamps]))
    est = left_multiplied(gt, pose(Rotation.identity(), [0.0, 0.05, 0.0]))
    with caplog.at_level(logging.WARNING, logger="semmap.evaluation.trajectory"):
        errors = trajectory_errors(est, gt)
    assert math.isnan(errors.ate_aligned_rmse_m)
    assert "aligned ATE is NaN" in caplog.text
    assert errors.ate_rmse_m == pytest.approx(0.05, abs=1e-12)


def test_inputs_are_unchanged_and_nothing_is_printed(capsys):
    gt = spiral()
    est = left_multiplied(gt, rotation_about(gt.positions[0], Rotation.from_euler("z", 10, degrees=True)))
    before = [np.array(a) for a in (est.timestamps, est.poses, gt.timestamps, gt.poses)]
    trajectory_errors(est, gt)
    per_frame_errors(est, gt)
    for old, new in zip(before, (est.timestamps, est.poses, gt.timestamps, gt.poses)):
        np.testing.assert_array_equal(old, new)
    assert capsys.readouterr() == ("", "")


def test_per_frame_errors_has_one_row_per_associated_pose_with_hand_values():
    rng = np.random.default_rng(3)
    gt = spiral()
    est_poses = np.array(gt.poses)
    est_poses[:, :3, 3] += rng.normal(scale=0.05, size=(N, 3))
    turn = Rotation.from_rotvec(rng.normal(scale=0.05, size=(N, 3)))
    est_poses[:, :3, :3] = est_poses[:, :3, :3] @ turn.as_matrix()
    est = Trajectory(gt.timestamps, est_poses)
    frames = per_frame_errors(est, gt)
    assert list(frames.columns) == ["timestamp", "trans_err_m", "rot_err_deg"]
    assert frames.shape == (N, 3)
    np.testing.assert_allclose(frames.timestamp, gt.timestamps)
    np.testing.assert_allclose(frames.trans_err_m, np.linalg.norm(est.positions - gt.positions, axis=1), atol=1e-12)
    np.testing.assert_allclose(frames.rot_err_deg, np.degrees(turn.magnitude()), atol=1e-6)
    errors = trajectory_errors(est, gt)
    assert errors.ate_rmse_m == pytest.approx(np.sqrt(np.mean(frames.trans_err_m**2)), abs=1e-12)
    assert errors.ate_max_m == pytest.approx(frames.trans_err_m.max(), abs=1e-12)


def test_as_dict_is_one_flat_row_of_the_fields():
    errors = TrajectoryErrors(0.1, 0.05, 0.2, 0.01, 0.5, 12)
    assert errors.as_dict() == {"ate_rmse_m": 0.1, "ate_aligned_rmse_m": 0.05, "ate_max_m": 0.2,
                                "rpe_trans_m": 0.01, "rpe_rot_deg": 0.5, "n_poses": 12}
