"""The registration interface, its configuration, the motion prior and the acceptance guard."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from semmap.registration.odometry import OdometryCalibration
from semmap.types import Frame

log = logging.getLogger(__name__)

#: The report's hard-coded start: the optical frame turned to z-up world axes (looking along +x) at the
#: world origin, 1 m up, wherever the robot really starts.
FIXED_CAMERA_TO_WORLD = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0],
                                  [0.0, 0.0, 0.0, 1.0]])

#: The variants that estimate poses from the frames (or take the frames' own ground truth or odometry).
ESTIMATORS = ("gt", "dead_reckoning", "fgr_seed", "fgr", "fgr_icp", "icp", "rgbd_odometry", "multiway", "online")
#: Every ``registration.method``: the estimators and ``replay`` (poses from a trajectory file).
METHODS = (*ESTIMATORS, "replay")


@dataclass(frozen=True)
class OnlineConfig:
    """``registration=online``'s own fields (the clouds, the guard and the prior are ``RegistrationConfig``'s)."""

    #: Leaf sizes of the persistent voxel models, coarse to fine, in voxel sizes (``registration.voxel_size``).
    #: Tracking registers against each in turn: the coarse model pulls in priors that are many centimetres off
    #: (no odometry, sparse keyframes), the fine one is precise.
    model_leaves: list[float] = field(default_factory=lambda: [1.5])
    #: A voxel that no insertion has touched in this many trusted frames leaves the models (the age bound).
    model_horizon: int = 100
    #: Neighbours for each point's covariance.
    neighbours: int = 10
    #: GICP iterations per model.
    iterations: int = 20
    #: A new keyframe once the camera has moved this far (metres, degrees) from the last keyframe.
    keyframe_m: float = 0.3
    keyframe_deg: float = 15.0
    #: Loop-closure candidates: keyframes at least this many frames older whose estimated camera centres are
    #: within ``loop_radius_m``, at most ``loop_candidates`` of them (the nearest) per new keyframe.
    loop_min_gap: int = 30
    loop_radius_m: float = 1.0
    loop_candidates: int = 3
    #: A loop candidate's GICP result becomes an edge only with at least this fitness (and the guard's RMSE).
    loop_min_fitness: float = 0.8
    #: A loop edge may correct the estimated relative pose by at most this much (metres, degrees).
    loop_max_correction_m: float = 0.1
    loop_max_correction_deg: float = 10.0
    #: A loop that corrects more than this (metres, degrees) has the graph optimised and the models rebuilt at
    #: once; smaller corrections are optimised in ``finish()``.
    loop_optimise_m: float = 0.03
    loop_optimise_deg: float = 1.0

    def __post_init__(self) -> None:
        if not self.model_leaves or any(leaf <= 0 for leaf in self.model_leaves):
            raise ValueError(f"registration.online.model_leaves must be positive voxel sizes, got {self.model_leaves!r}")
        for name, low in (("model_horizon", 1), ("neighbours", 3), ("iterations", 1), ("loop_min_gap", 1),
                          ("loop_candidates", 0)):
            if getattr(self, name) < low:
                raise ValueError(f"registration.online.{name} must be >= {low}, got {getattr(self, name)!r}")
        for name in ("keyframe_m", "keyframe_deg", "loop_radius_m", "loop_max_correction_m", "loop_max_correction_deg"):
            if getattr(self, name) <= 0:
                raise ValueError(f"registration.online.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("loop_optimise_m", "loop_optimise_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"registration.online.{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class RegistrationConfig:
    """Which registration variant runs and how it is guarded."""

    #: One of ``METHODS``.
    method: str = "fgr_icp"
    #: Voxel size of the clouds that are registered, metres.
    voxel_size: float = 0.03
    #: ``fgr_seed`` voxel size: the report's 8e-5 in millimetre-scaled units is 8 cm.
    fgr_seed_voxel_size: float = 0.08
    #: Pixels farther than this are not used for registration, metres.
    max_depth: float = 3.0
    #: Use every stride-th pixel row and column for registration clouds.
    stride: int = 2
    #: ``point_to_plane`` or ``colored`` ICP.
    icp_method: str = "colored"
    #: ICP correspondence distance, in voxel sizes.
    icp_distance_voxels: float = 1.5
    icp_iterations: int = 30
    #: Coarse-to-fine ICP scales, in voxel sizes (the last should be 1).
    icp_scales: list[float] = field(default_factory=lambda: [4.0, 2.0, 1.0])
    #: FGR correspondence distance, in voxel sizes.
    fgr_distance_voxels: float = 1.5
    #: ``fgr_icp``: where ICP starts: ``best`` (from FGR's result and from the prior, the result with the higher
    #: fitness, then lower RMSE, kept) or ``fgr`` (FGR's result when it lands near the prior, else the prior).
    #: ``best`` drifted less on all three twins measured (miniroom:1-3, 300 frames: mean ATE 0.114 against
    #: 0.137 m) for 5 % fewer frames/s: a wrong FGR match inside the jump bounds no longer decides the step.
    fgr_icp_init: str = "best"
    #: Motion prior: ``odometry`` (falls back to constant velocity without odometry), ``constant_velocity``
    #: or ``none`` (the previous pose).
    prior: str = "odometry"
    #: ``icp``, ``fgr_icp`` (and ``multiway``'s streaming ICP): also run ICP from the previous pose (no motion) beside
    #: its other starts and keep the best fit among the results inside the guard's jump bounds. Without odometry the
    #: constant-velocity guess can be far off where the camera slows or turns (TUM's keyframes: up to 15 cm and 17
    #: degrees), and one result refused there loses the track: every later guess extrapolates the refused one.
    icp_from_previous: bool = False
    #: Frames in the local map that ``fgr``, ``fgr_icp`` and ``icp`` register against.
    local_map_frames: int = 8
    #: Guard: a result is accepted only with at least this fitness (inlier fraction) ...
    min_fitness: float = 0.3
    #: ... at most this inlier RMSE (metres) ...
    max_rmse: float = 0.05
    #: ... and no further than this from a constant-velocity prior (metres, degrees) ...
    max_jump_m: float = 0.25
    max_jump_deg: float = 15.0
    #: ... or from an odometry prior, which is far more precise over one step (metres, degrees).
    max_jump_odometry_m: float = 0.04
    max_jump_odometry_deg: float = 5.0
    #: A step whose pose moves further than this from the previous frame's is reported as a jump (dropped
    #: frames, a stalled camera, a kidnapped robot); the twins' active path moves 0.5 m or turns 10 degrees.
    jump_m: float = 1.0
    jump_deg: float = 30.0
    #: Where the first frame is placed: ``initial_pose`` (the known start pose: the map is in the world
    #: frame) or ``fixed`` (the student report's hard-coded camera-to-world matrix, ``FIXED_CAMERA_TO_WORLD``,
    #: whatever the robot's start pose: the map is off by the start pose's error).
    anchor: str = "initial_pose"
    #: With ``anchor=initial_pose``: turn the known initial pose about its camera centre until the first frame's
    #: floor (its largest plane within ``level_max_tilt_deg`` of horizontal, below the camera) is level, as the
    #: world frame's z-up floor is. For starts whose tilt is less certain than a floor fit: the TUM cabinet's
    #: motion-capture pose of keyframe 0 is about 2 degrees off (README, "The real TUM cabinet"). BenchBot's
    #: start pose is exact, so the twins leave it off.
    level_initial_pose: bool = False
    level_max_tilt_deg: float = 10.0
    #: ``multiway``: a keyframe every this many frames; loop-closure candidates are keyframes at least
    #: ``loop_min_gap`` frames apart whose camera centres are within ``loop_radius_m``.
    keyframe_every: int = 5
    loop_min_gap: int = 30
    loop_radius_m: float = 1.0
    #: ``multiway``: each frame is also joined to the frames up to ``graph_window`` after it (beyond the next one)
    #: by uncertain ICP edges, started from the streamed poses; 1 adds none. On sparse keyframes (TUM's, 0.67 s
    #: apart) one slipped step otherwise bends the whole trajectory.
    graph_window: int = 1
    #: ``multiway``: the distance (metres) that Open3D's global optimisation sets its line process by: an uncertain
    #: edge that disagrees with the rest by much more is pruned. 0: the ICP correspondence distance (Open3D's
    #: reconstruction system's choice), which prunes edges that correct more than a few centimetres of drift.
    graph_distance_m: float = 0.0
    #: ``multiway``: pose-graph edges below this fitness are not added.
    loop_min_fitness: float = 0.4
    #: The wheel odometry's 1-sigma error over one step (metres, degrees). With an odometry prior,
    #: ``multiway``'s pose graph joins consecutive frames by an edge of the odometry's motion with this
    #: weight, and the guarded incremental variants (``fgr``, ``fgr_icp``, ``icp``, ``rgbd_odometry``) fuse
    #: each accepted result with the prior by the two information matrices (``fuse_with_odometry``): the
    #: points decide the motions they constrain well, the odometry those they leave weak. The defaults are
    #: the twins' odometry over one step (2 % of a 0.5 m move plus its 1 % scale error, about 1.5 cm; 2 % of
    #: a 10 degree turn plus yaw drift, about 0.5 degrees); set your robot's. 0 leaves the odometry out (the
    #: prior then only seeds and guards).
    odometry_sigma_m: float = 0.015
    odometry_sigma_deg: float = 0.5
    #: Fit the odometry's heading drift per metre from the accepted steps as they arrive and remove it from
    #: every later odometry prior (``odometry.OdometryCalibration``): where the points leave the heading free,
    #: the fused step then no longer takes the odometry's bias.
    odometry_calibration: bool = False
    #: Fusion of the ICP variants (``fgr``, ``fgr_icp``, ``icp``) with the odometry: the motions that the
    #: registration's point-to-plane information constrains less than this fraction of its best-constrained one
    #: (a rotation counted as the motion of a point 1 m away) are left to the odometry alone (degeneracy-aware
    #: fusion, after Zhang, Kaess and Singh, ICRA 2016). On a real wall the normals' noise gives the free slide
    #: along it more information than one odometry step has; a ratio removes it. 0 (the default) keeps the
    #: information as computed. 0.003 lowered the mean ATE on the minirooms (icp 0.126 -> 0.104 m, fgr_icp
    #: 0.125 -> 0.094 m over miniroom:1-5) but raised it in the houses (icp 1.03 -> 1.54 m over house:1-3;
    #: probably because the odometry's systematic drift then decides more of each step; README, "Degenerate
    #: motions").
    #: ``rgbd_odometry`` ignores it: its photometric term constrains those motions.
    degeneracy_ratio: float = 0.0
    #: Snap this many of each frame's largest planes (RANSAC, Open3D) onto their fit in its registration cloud:
    #: points projected, normals the plane's (``variants.snap_planes``). 0 leaves the cloud as measured.
    snap_planes: int = 0
    #: A point within this of a plane is snapped onto it (metres) ...
    snap_plane_distance_m: float = 0.02
    #: ... and a plane is snapped only while it holds at least this share of the cloud's points.
    snap_plane_min_share: float = 0.1
    #: ``replay``: a TUM trajectory file (camera-to-world, world frame), e.g. another run's
    #: ``trajectory_est.txt``; each frame takes the pose whose timestamp is within ``replay_max_dt_s`` of its own.
    trajectory: str = ""
    replay_max_dt_s: float = 0.005
    #: ``online``'s own settings.
    online: OnlineConfig = field(default_factory=OnlineConfig)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"registration.method must be one of {METHODS}, got {self.method!r}")
        if self.icp_method not in ("point_to_plane", "colored"):
            raise ValueError(f"registration.icp_method must be point_to_plane or colored, got {self.icp_method!r}")
        if self.odometry_sigma_m < 0 or self.odometry_sigma_deg < 0 or (self.odometry_sigma_m > 0) != (
                self.odometry_sigma_deg > 0):
            raise ValueError("registration.odometry_sigma_m and odometry_sigma_deg must both be positive, or both 0 "
                             f"(no odometry edges); got {self.odometry_sigma_m!r} and {self.odometry_sigma_deg!r}")
        if not 0 <= self.degeneracy_ratio < 1:
            raise ValueError(f"registration.degeneracy_ratio must be in [0, 1), got {self.degeneracy_ratio!r}")
        if self.anchor not in ("initial_pose", "fixed"):
            raise ValueError(f"registration.anchor must be initial_pose or fixed, got {self.anchor!r}")
        if not 0 < self.level_max_tilt_deg < 90:
            raise ValueError(f"registration.level_max_tilt_deg must be in (0, 90), got {self.level_max_tilt_deg!r}")
        if self.method == "replay" and not self.trajectory:
            raise ValueError("registration=replay needs registration.trajectory=PATH (a TUM trajectory file)")
        if self.fgr_icp_init not in ("fgr", "best"):
            raise ValueError(f"registration.fgr_icp_init must be fgr or best, got {self.fgr_icp_init!r}")
        if self.graph_window < 1 or self.graph_distance_m < 0:
            raise ValueError("registration.graph_window must be >= 1 and graph_distance_m >= 0; got "
                             f"{self.graph_window!r} and {self.graph_distance_m!r}")
        if self.snap_planes < 0 or self.snap_plane_distance_m <= 0 or not 0 <= self.snap_plane_min_share <= 1:
            raise ValueError("registration.snap_planes must be >= 0, snap_plane_distance_m > 0 and "
                             f"snap_plane_min_share in [0, 1]; got {self.snap_planes!r}, {self.snap_plane_distance_m!r}, "
                             f"{self.snap_plane_min_share!r}")
        if self.prior not in ("odometry", "constant_velocity", "none"):
            raise ValueError(f"registration.prior must be odometry, constant_velocity or none, got {self.prior!r}")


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
    #: The pose moved further from the previous one than a frame normally moves (``jump_m`` / ``jump_deg``):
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

    def __init__(self, config: RegistrationConfig):
        self.config = config
        self.poses: list[np.ndarray] = []
        self.reports: list[StepReport] = []
        self._odom: list[np.ndarray | None] = []
        self._calibration = OdometryCalibration() if config.odometry_calibration else None
        self._raw_prior: np.ndarray | None = None   # the last odometry prior before calibration

    # -- public ---------------------------------------------------------------------------------------------

    def step(self, frame: Frame) -> StepReport:
        """Register the next frame (the first one is placed at its known initial pose)."""
        start = time.perf_counter()
        if not self.poses:
            return self._record(frame, self._initial_pose(frame), 1.0, 0.0, True, None, start)
        prior, prior_name = self._prior(frame)
        result = self._register(frame, prior)
        if result is None:
            return self._record(frame, prior, 0.0, np.inf, False, prior_name, start, prior_name == "odometry")
        pose, fitness, rmse = result
        jump_m, jump_deg = pose_difference(prior, pose)
        max_m, max_deg = self.max_jump(prior_name)
        ok = (fitness >= self.config.min_fitness and rmse <= self.config.max_rmse
              and jump_m <= max_m and jump_deg <= max_deg)
        if ok and prior_name == "odometry" and self._calibration is not None:
            self._calibration.observe(self.poses[-1], self._raw_prior, pose)
        if ok and prior_name == "odometry" and self.fuses_odometry:
            information = self._information(pose)
            if information is not None:
                pose = fuse_with_odometry(pose, information, prior, self.config.odometry_sigma_m,
                                          self.config.odometry_sigma_deg)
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
            return self.config.max_jump_odometry_m, self.config.max_jump_odometry_deg
        return self.config.max_jump_m, self.config.max_jump_deg

    @property
    def fuses_odometry(self) -> bool:
        """Whether accepted results are fused with an odometry prior (guarded incremental variants, sigmas set).

        ``multiway`` weighs the odometry in its pose graph instead, and the unguarded ``fgr_seed`` is the
        report's method as written.
        """
        return self.guarded and not self.batch and self.config.odometry_sigma_m > 0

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
        if self.config.anchor == "fixed":
            return FIXED_CAMERA_TO_WORLD.copy()
        if frame.pose_gt is not None:
            pose = np.asarray(frame.pose_gt, float)
        elif frame.pose_odom is not None:
            pose = np.asarray(frame.pose_odom, float)
        else:
            log.warning("frame %d has no initial pose: the map starts at the identity, not in the world frame",
                        frame.index)
            return np.eye(4)
        if self.config.level_initial_pose:
            from semmap.registration.variants import level_on_floor

            pose = level_on_floor(frame, pose, self.config)
        return pose

    def _prior(self, frame: Frame) -> tuple[np.ndarray, str]:
        last = self.poses[-1]
        if self.config.prior == "odometry" and frame.pose_odom is not None and self._odom[-1] is not None:
            self._raw_prior = last @ np.linalg.inv(self._odom[-1]) @ frame.pose_odom
            if self._calibration is None:
                return self._raw_prior, "odometry"
            return self._calibration.correct(last, self._raw_prior), "odometry"
        if self.config.prior != "none" and len(self.poses) >= 2:
            return last @ np.linalg.inv(self.poses[-2]) @ last, "constant_velocity"
        return last.copy(), "previous"

    def _record(self, frame, pose, fitness, rmse, accepted, fallback, start, trusted=True) -> StepReport:
        pose = np.asarray(pose, float)
        jump = False
        if self.poses:
            moved_m, moved_deg = pose_difference(self.poses[-1], pose)
            jump = moved_m > self.config.jump_m or moved_deg > self.config.jump_deg
            if jump:
                log.warning("frame %d: the camera moved %.2f m and %.0f deg since the last frame (%s), more than "
                            "a frame normally moves (%.2f m, %.0f deg)", frame.index, moved_m, moved_deg,
                            "registered" if accepted else f"{fallback} fallback", self.config.jump_m,
                            self.config.jump_deg)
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


def make_registrar(config: RegistrationConfig) -> Registrar:
    """The registrar for ``config.method``."""
    from semmap.registration import multiway, online, variants

    classes = {"gt": variants.GroundTruth, "dead_reckoning": variants.DeadReckoning,
               "fgr_seed": variants.FgrSeed, "fgr": variants.Fgr, "fgr_icp": variants.FgrIcp,
               "icp": variants.Icp, "rgbd_odometry": variants.RgbdOdometry, "multiway": multiway.Multiway,
               "online": online.Online,
               "replay": variants.Replay}
    return classes[config.method](config)
