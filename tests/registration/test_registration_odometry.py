"""Online calibration of the odometry: its heading drift fitted from registered steps and removed."""

from __future__ import annotations

import numpy as np
import pytest

from semmap.registration import PriorConfig, RegistrationConfig, make_registrar
from semmap.registration.odometry import OdometryCalibration, heading_difference, turn_about_vertical
from semmap.types import Frame, Intrinsics

DRIFT = 0.01   # radians per metre
SCALE = 0.02   # the odometry reports 2 % more than driven


def camera(x: float, y: float, heading: float) -> np.ndarray:
    """A camera 0.6 m up looking along ``heading`` (optical axes: x right, y down, z forward; world z up)."""
    c, s = np.cos(heading), np.sin(heading)
    pose = np.eye(4)
    pose[:3, :3] = np.array([[s, 0.0, c], [-c, 0.0, s], [0.0, -1.0, 0.0]])
    pose[:3, 3] = [x, y, 0.6]
    return pose


def drive(steps: int, seed: int = 0):
    """True camera poses of a robot driving 0.5 m steps with small random turns, and its drifting odometry's
    prior for each step (from the true previous pose)."""
    rng = np.random.default_rng(seed)
    x = y = heading = 0.0
    truth, priors = [camera(x, y, heading)], []
    for _ in range(steps):
        turn = rng.normal(0.0, 0.2)
        step = 0.5
        heading_odometry = heading + turn + DRIFT * step * (1 + SCALE)
        x_odometry, y_odometry = x + np.cos(heading) * step * (1 + SCALE), y + np.sin(heading) * step * (1 + SCALE)
        priors.append(camera(x_odometry, y_odometry, heading_odometry))
        x, y, heading = x + np.cos(heading) * step, y + np.sin(heading) * step, heading + turn
        truth.append(camera(x, y, heading))
    return truth, priors


def test_heading_difference_is_the_turn_about_the_vertical():
    pose = camera(1.0, 2.0, 0.3)
    assert heading_difference(pose, turn_about_vertical(pose, 0.05)) == pytest.approx(0.05)
    assert np.allclose(turn_about_vertical(pose, 0.05)[:3, 3], pose[:3, 3])
    assert heading_difference(camera(0, 0, 0.1), camera(0, 0, -0.2)) == pytest.approx(-0.3)


def test_the_calibration_recovers_the_odometrys_heading_drift_from_registered_steps_despite_its_scale():
    truth, priors = drive(40)
    calibration = OdometryCalibration()
    for last, prior, registered in zip(truth[:-1], priors, truth[1:]):
        calibration.observe(last, prior, registered)
    assert calibration.heading_drift_per_m == pytest.approx(DRIFT, rel=0.05)


def test_the_corrected_prior_takes_the_true_heading_where_the_raw_one_misses():
    truth, priors = drive(40)
    calibration = OdometryCalibration()
    for last, prior, registered in zip(truth[:-1], priors, truth[1:]):
        calibration.observe(last, prior, registered)
    new_truth, new_priors = drive(5, seed=1)
    for last, prior, true in zip(new_truth[:-1], new_priors, new_truth[1:]):
        corrected = calibration.correct(last, prior)
        assert abs(heading_difference(true, corrected)) < 0.1 * abs(heading_difference(true, prior))
        assert np.array_equal(corrected[:3, 3], prior[:3, 3])   # the step's length is the odometry's


def test_the_prior_is_left_as_it_is_until_enough_registered_motion_backs_the_fit():
    truth, priors = drive(3)
    calibration = OdometryCalibration(min_distance_m=2.0)
    for last, prior, registered in zip(truth[:-1], priors, truth[1:]):
        calibration.observe(last, prior, registered)
        assert not calibration.ready
        assert np.array_equal(calibration.correct(last, prior), prior)


def test_turns_in_place_and_steps_far_from_the_odometry_do_not_inform_the_fit():
    calibration = OdometryCalibration()
    start = camera(0.0, 0.0, 0.0)
    calibration.observe(start, camera(0.0, 0.0, 0.2), camera(0.0, 0.0, 0.17))      # a turn in place
    calibration.observe(start, camera(0.5, 0.0, 0.0), camera(0.5, 0.0, 0.2))       # 11 degrees off: a bad step
    assert calibration.heading_drift_per_m == 0.0
    assert not calibration.ready


def blind_frames(poses: list[np.ndarray], odometry: list[np.ndarray]) -> list[Frame]:
    """Frames without depth (every step falls back to its prior) at these true and odometry poses."""
    intrinsics = Intrinsics(fx=50.0, fy=50.0, cx=15.5, cy=11.5, width=32, height=24)
    return [Frame(i, float(i), np.zeros((24, 32, 3), np.uint8), np.zeros((24, 32), np.float32), intrinsics, true, odom)
            for i, (true, odom) in enumerate(zip(poses, odometry))]


def test_a_registrar_with_calibration_falls_back_to_the_corrected_odometry_and_without_to_the_raw():
    truth, priors = drive(12)
    odometry = [truth[0]]   # the odometry's own poses: each prior's step chained from the last odometry pose
    for last, prior in zip(truth[:-1], priors):
        odometry.append(odometry[-1] @ np.linalg.inv(last) @ prior)
    frames = blind_frames(truth, odometry)
    calibrated = make_registrar(RegistrationConfig(method="icp", prior=PriorConfig(odometry_calibration=True)))
    raw = make_registrar(RegistrationConfig(method="icp"))
    for last, prior, registered in zip(truth[:-1], priors, truth[1:]):   # as if registered earlier
        calibrated._calibration.observe(last, prior, registered)
    for registrar in (calibrated, raw):
        for frame in frames:
            registrar.step(frame)
    assert raw._calibration is None
    assert all(r.fallback == "odometry" for r in calibrated.reports[1:])
    heading_calibrated = abs(heading_difference(truth[-1], calibrated.poses[-1]))
    heading_raw = abs(heading_difference(truth[-1], raw.poses[-1]))
    assert heading_raw > np.radians(3) and heading_calibrated < 0.05 * heading_raw
    end_calibrated = np.linalg.norm(calibrated.poses[-1][:3, 3] - truth[-1][:3, 3])
    assert end_calibrated < np.linalg.norm(raw.poses[-1][:3, 3] - truth[-1][:3, 3])
