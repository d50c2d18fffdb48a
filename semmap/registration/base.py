"""The registration interface: the motion prior, the acceptance guard, the odometry fusion and the first pose."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from semmap.registration.clouds import level_on_floor
from semmap.registration.odometry import OdometryCalibration
from semmap.registration.settings import RegistrationSettings
from semmap.types import Frame

log = logging.getLogger(__name__)

#: The report's hard-coded start: the optical frame turned to z-up world axes (looking along +x) at the
#: world origin, 1 m up, wherever the robot really starts.
FIXED_CAMERA_TO_WORLD = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0],
                                  [0.0, 0.0, 0.0, 1.0]])

@dataclass(frozen=True)
class StepReport:
    """What registering one frame gave: the pose used, the raw result's quality, and whether it was kept."""

    index: int
    pose: np.ndarray
    fitness: float
    inlier_rmse: float
    accepted: bool
    fallback: str | None
    seconds: float
    #: Whether the pose is fit to fuse: registered and accepted, or the odometry's when registration failed.
    #: A failed step without odometry keeps a constant-velocity guess, which is neither fused into the map
    #: nor registered against, so one lost frame cannot corrupt the map.
    trusted: bool = True
    #: The pose moved further from the previous one than a frame normally moves (``guard.jump_m`` / ``jump_deg``):
    #: dropped frames, a stalled camera, a kidnapped robot.
    jump: bool = False


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _se3_jacobian(w: np.ndarray) -> np.ndarray:
    """The V of SE(3)'s exponential, exp((w, v)) = [R(w), V(w) v]."""
    theta = float(np.linalg.norm(w))
    k = _hat(w)
    if theta < 1e-9:
        return np.eye(3) + k / 2
    return np.eye(3) + (1 - np.cos(theta)) / theta ** 2 * k + (theta - np.sin(theta)) / theta ** 3 * k @ k


def se3_log(pose: np.ndarray) -> np.ndarray:
    """The twist (rotation vector, then translation) whose exponential is ``pose``."""
    w = Rotation.from_matrix(pose[:3, :3]).as_rotvec()
    return np.concatenate([w, np.linalg.solve(_se3_jacobian(w), pose[:3, 3])])


def se3_exp(twist: np.ndarray) -> np.ndarray:
    """The rigid motion of a twist (rotation vector, then translation), the inverse of ``se3_log``."""
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(twist[:3]).as_matrix()
    pose[:3, 3] = _se3_jacobian(twist[:3]) @ twist[3:]
    return pose


def odometry_information(sigma_m: float, sigma_deg: float) -> np.ndarray:
    """The 6x6 information of one odometry step (rotation, then translation: Open3D's pose-graph order)."""
    return np.diag([np.deg2rad(sigma_deg) ** -2] * 3 + [sigma_m ** -2] * 3)


def fuse_with_odometry(pose: np.ndarray, information: np.ndarray, prior: np.ndarray, sigma_m: float,
                       sigma_deg: float) -> np.ndarray:
    """The pose that agrees best with a registration result and the odometry prior, each by its information.

    ``information`` is the registration's (rotation, then translation, for a perturbation in the camera frame of
    ``pose``); the prior's is one odometry step's, in the same frame. The points decide the directions they
    constrain (thousands of correspondences against one wheel step), the odometry those they leave free,
    such as the slide along an ideal single wall (on real walls normal noise constrains it a little: see
    ``variants.point_to_plane_information``). One Gauss-Newton step of the two-term least squares, exact to
    first order in their difference, which the guard keeps to centimetres.
    """
    odometry = odometry_information(sigma_m, sigma_deg)
    disagreement = se3_log(np.linalg.inv(prior) @ pose)   # pose = prior exp(disagreement)
    correction = -np.linalg.solve(information + odometry, odometry @ disagreement)
    return pose @ se3_exp(correction)


def pose_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Translation (metres) and rotation (degrees) between two poses."""
    delta = np.linalg.inv(a) @ b
    angle = np.degrees(np.arccos(np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1.0, 1.0)))
    return float(np.linalg.norm(delta[:3, 3])), float(angle)


class Registrar:
    """Base of every variant: keeps the trajectory, predicts with the motion prior and guards each result.

    Subclasses implement ``_register(frame, prior)`` returning ``(pose, fitness, inlier_rmse)`` or None when
    the method found nothing; ``gt`` and ``dead_reckoning`` override ``step`` directly.
    """

    #: Batch methods revise their poses in ``finish()``; the map must be fused after it.
    batch = False
    #: Whether results go through the guard (the faithful ``fgr_seed`` has none).
    guarded = True
    #: Whether the variant estimates the poses from the frames (or takes their own ground truth or odometry), one of
    #: ``registry.ESTIMATORS``; ``replay`` reads them from a file.
    estimator = True

    def __init__(self, config: RegistrationSettings):
        self.config = config
        self.poses: list[np.ndarray] = []
        self.reports: list[StepReport] = []
        self._odom: list[np.ndarray | None] = []
        self._calibration = OdometryCalibration() if config.prior.odometry_calibration else None

    # -- public ---------------------------------------------------------------------------------------------

    def step(self, frame: Frame) -> StepReport:
        """Register the next frame (the first one is placed at its known initial pose)."""
        start = time.perf_counter()
        if not self.poses:
            return self._record(frame, self._initial_pose(frame), 1.0, 0.0, True, None, start)
        prior, prior_name = self._prior(frame)
        odometry = prior   # the odometry's own step, before calibration
        if prior_name == "odometry" and self._calibration is not None:
            prior = self._calibration.correct(self.poses[-1], odometry)
        result = self._register(frame, prior)
        if result is None:
            return self._record(frame, prior, 0.0, np.inf, False, prior_name, start, prior_name == "odometry")
        pose, fitness, rmse = result
        jump_m, jump_deg = pose_difference(prior, pose)
        max_m, max_deg = self.max_jump(prior_name)
        ok = (fitness >= self.config.guard.min_fitness and rmse <= self.config.guard.max_rmse
              and jump_m <= max_m and jump_deg <= max_deg)
        if ok and prior_name == "odometry" and self._calibration is not None:
            self._calibration.observe(self.poses[-1], odometry, pose)
        if ok and prior_name == "odometry" and self.fuses_odometry:
            information = self._information(pose)
            if information is not None:
                pose = fuse_with_odometry(pose, information, prior, self.config.prior.odometry_sigma_m,
                                          self.config.prior.odometry_sigma_deg)
        if ok or not self.guarded:
            return self._record(frame, pose, fitness, rmse, ok, None, start)
        log.debug("frame %d rejected (fitness %.2f, rmse %.3f, jump %.2f m %.1f deg): %s prior", frame.index,
                  fitness, rmse, jump_m, jump_deg, prior_name)
        return self._record(frame, prior, fitness, rmse, False, prior_name, start, prior_name == "odometry")

    def finish(self) -> np.ndarray:
        """All poses (N, 4, 4), final (batch methods re-optimise here)."""
        return np.array(self.poses).reshape(-1, 4, 4)

    def max_jump(self, prior_name: str) -> tuple[float, float]:
        """How far (metres, degrees) a result may land from a prior of this kind and still be trusted."""
        if prior_name == "odometry":
            return self.config.guard.max_jump_odometry_m, self.config.guard.max_jump_odometry_deg
        return self.config.guard.max_jump_m, self.config.guard.max_jump_deg

    @property
    def fuses_odometry(self) -> bool:
        """Whether accepted results are fused with an odometry prior (guarded incremental variants, sigmas set).

        ``multiway`` weighs the odometry in its pose graph instead, and the unguarded ``fgr_seed`` is the
        report's method as written.
        """
        return self.guarded and not self.batch and self.config.prior.odometry_sigma_m > 0

    @property
    def failures(self) -> int:
        """Steps whose result failed the guard (or found nothing)."""
        return sum(not r.accepted for r in self.reports)

    @property
    def jumps(self) -> int:
        """Steps whose pose moved further than a frame normally moves."""
        return sum(r.jump for r in self.reports)

    @property
    def untrusted(self) -> int:
        """Steps left with a guessed pose (registration failed, no odometry): not fused into the map."""
        return sum(not fit for fit in self.fit_to_fuse())

    def fit_to_fuse(self) -> list[bool]:
        """Per frame, whether its final pose may be fused: the step's ``trusted`` (a guess is not)."""
        return [r.trusted for r in self.reports]

    # -- for subclasses -------------------------------------------------------------------------------------

    def _register(self, frame: Frame, prior: np.ndarray) -> tuple[np.ndarray, float, float] | None:
        raise NotImplementedError

    def _information(self, pose: np.ndarray) -> np.ndarray | None:
        """Hook: the 6x6 information of the last ``_register`` result at ``pose`` (camera frame), if known."""
        return None

    def _accepted(self, frame: Frame, pose: np.ndarray, trusted: bool) -> None:
        """Hook: a pose for ``frame`` was decided (update local maps with it when ``trusted``)."""

    def _initial_pose(self, frame: Frame) -> np.ndarray:
        if self.config.anchor.kind == "fixed":
            return FIXED_CAMERA_TO_WORLD.copy()
        if frame.pose_gt is not None:
            pose = np.asarray(frame.pose_gt, float)
        elif frame.pose_odom is not None:
            pose = np.asarray(frame.pose_odom, float)
        else:
            log.warning("frame %d has no initial pose: the map starts at the identity, not in the world frame",
                        frame.index)
            return np.eye(4)
        if self.config.anchor.level_initial_pose:
            pose = level_on_floor(frame, pose, self.config.clouds, self.config.anchor.level_max_tilt_deg)
        return pose

    def _prior(self, frame: Frame) -> tuple[np.ndarray, str]:
        last = self.poses[-1]
        if self.config.prior.kind == "odometry" and frame.pose_odom is not None and self._odom[-1] is not None:
            return last @ np.linalg.inv(self._odom[-1]) @ frame.pose_odom, "odometry"
        if self.config.prior.kind != "none" and len(self.poses) >= 2:
            return last @ np.linalg.inv(self.poses[-2]) @ last, "constant_velocity"
        return last.copy(), "previous"

    def _record(self, frame, pose, fitness, rmse, accepted, fallback, start, trusted=True) -> StepReport:
        pose = np.asarray(pose, float)
        jump = False
        if self.poses:
            moved_m, moved_deg = pose_difference(self.poses[-1], pose)
            jump = moved_m > self.config.guard.jump_m or moved_deg > self.config.guard.jump_deg
            if jump:
                log.warning("frame %d: the camera moved %.2f m and %.0f deg since the last frame (%s), more than "
                            "a frame normally moves (%.2f m, %.0f deg)", frame.index, moved_m, moved_deg,
                            "registered" if accepted else f"{fallback} fallback", self.config.guard.jump_m,
                            self.config.guard.jump_deg)
        if not trusted:
            log.debug("frame %d: registration failed and there is no odometry: its %s guess is not fused",
                      frame.index, fallback)
        self.poses.append(pose)
        self._odom.append(None if frame.pose_odom is None else np.asarray(frame.pose_odom, float))
        self._accepted(frame, pose, trusted)
        report = StepReport(frame.index, pose, float(fitness), float(rmse), bool(accepted), fallback,
                            time.perf_counter() - start, bool(trusted), bool(jump))
        self.reports.append(report)
        return report
