"""The incremental registration variants, all on Open3D's registration pipelines."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d

from semmap.errors import InputError
from semmap.registration.base import Registrar, pose_difference
from semmap.registration.clouds import MIN_POINTS, frame_cloud, with_normals
from semmap.registration.local_model import Level, LocalModel, Scan, make_scan
from semmap.registration.settings import CloudsConfig, RegistrationSettings
from semmap.types import Frame

log = logging.getLogger(__name__)
reg = o3d.pipelines.registration
treg = o3d.t.pipelines.registration
#: The point-to-plane residuals' standard deviation is taken as at least this (metres): a near-perfect fit of a
#: few points must not outweigh the odometry in every direction.
MIN_PLANE_SIGMA_M = 0.002


def fpfh(pcd: o3d.geometry.PointCloud, voxel: float) -> reg.Feature:
    """FPFH features at the radius Open3D's global registration tutorial uses (5 voxels)."""
    return reg.compute_fpfh_feature(pcd, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100))


def fgr(source, target, voxel: float, distance_voxels: float, source_features: reg.Feature | None = None,
        target_features: reg.Feature | None = None) -> np.ndarray | None:
    """Fast Global Registration of ``source`` onto ``target`` from FPFH correspondences (no initial guess).

    The clouds' FPFH features are computed here unless given (a keyframe's are computed once). None when FGR finds
    no usable correspondences (Open3D raises then).
    """
    option = reg.FastGlobalRegistrationOption(maximum_correspondence_distance=distance_voxels * voxel)
    source_features = fpfh(source, voxel) if source_features is None else source_features
    target_features = fpfh(target, voxel) if target_features is None else target_features
    try:
        result = reg.registration_fgr_based_on_feature_matching(source, target, source_features, target_features,
                                                                option)
    except RuntimeError:
        return None
    return np.asarray(result.transformation)


@dataclass(frozen=True)
class Fit:
    """An ICP result: the source's pose in the target's frame, its fitness (inlier fraction) and inlier RMSE."""

    transformation: np.ndarray
    fitness: float
    inlier_rmse: float


def icp(source: Scan, target: list[Level], init: np.ndarray, config: RegistrationSettings) -> Fit | None:
    """Coarse-to-fine point-to-plane or coloured ICP of ``source`` onto ``target``'s levels from ``init``.

    Open3D's tensor pipeline, which takes the target's colour gradients as given (computed once per frame,
    ``semmap.registration.local_model``); the legacy pipeline fits them anew at every call. None when the clouds
    share no correspondences at some scale. The scales (``icp.scales`` x voxel size) follow Open3D's multi-scale
    ICP: a coarse pass with a wide correspondence distance pulls in priors that are tens of centimetres off, the
    finest pass is precise.
    """
    pose = np.asarray(init, float)
    result = None
    criteria = treg.ICPConvergenceCriteria(max_iteration=config.icp.iterations)
    for src, tgt in zip(source.levels, target):
        if not len(src) or not len(tgt):
            return None
        kernel = treg.robust_kernel.RobustKernel(treg.robust_kernel.RobustKernelMethod.TukeyLoss, tgt.voxel)
        estimation = (treg.TransformationEstimationForColoredICP(kernel=kernel) if config.icp.method == "colored"
                      else treg.TransformationEstimationPointToPlane(kernel))   # Tukey: robust to noise, new surfaces
        try:
            with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):   # no "0 correspondences"
                result = treg.icp(src.tensor, tgt.tensor, config.clouds.distance_voxels * tgt.voxel,
                                  o3d.core.Tensor(pose), estimation, criteria)
        except RuntimeError:
            return None
        if result.fitness <= 0:
            return None
        pose = result.transformation.numpy()
    return None if result is None else Fit(pose, float(result.fitness), float(result.inlier_rmse))


def scan_of(cloud: o3d.geometry.PointCloud, config: RegistrationSettings) -> Scan:
    """A frame's registration cloud at every ICP scale, with colour gradients where ICP is coloured."""
    return make_scan(cloud, config.clouds.voxel_size, config.icp.scales, config.icp.method == "colored")


def evaluate(source, target, pose: np.ndarray, clouds: CloudsConfig) -> tuple[float, float]:
    """Fitness and inlier RMSE of ``pose`` at the ICP correspondence distance (comparable across methods)."""
    result = reg.evaluate_registration(source, target, clouds.distance_voxels * clouds.voxel_size, pose)
    return result.fitness, result.inlier_rmse


def point_to_plane_information(source, target, pose: np.ndarray, clouds: CloudsConfig) -> np.ndarray | None:
    """The 6x6 information (rotation, then translation; camera frame of ``pose``) of ``source`` registered onto ``target``.

    Each correspondence at the ICP distance constrains only the motion along the target's normal there, weighted
    by the inverse variance of the point-to-plane residuals. Open3D's ``get_information_matrix_from_point_clouds``
    is point-to-point: it lets every correspondence fix all three translations, so a single wall would look as
    well constrained along itself as across it, and the fusion with odometry would not know where ICP slides.
    On real walls the estimated normals' noise still gives the slide along them some information, and a few
    thousand noisy points outweigh one odometry step there: the ICP variants pass it through
    ``without_degenerate``. None with too few correspondences.
    """
    result = reg.evaluate_registration(source, target, clouds.distance_voxels * clouds.voxel_size, pose)
    pairs = np.asarray(result.correspondence_set)
    if len(pairs) < MIN_POINTS or not target.has_normals():
        return None
    to_camera = np.linalg.inv(pose)
    points = np.asarray(target.points)[pairs[:, 1]] @ to_camera[:3, :3].T + to_camera[:3, 3]
    normals = np.asarray(target.normals)[pairs[:, 1]] @ to_camera[:3, :3].T
    residuals = np.einsum("ij,ij->i", np.asarray(source.points)[pairs[:, 0]] - points, normals)
    variance = max(float(np.mean(residuals ** 2)), MIN_PLANE_SIGMA_M ** 2)
    jacobian = np.hstack([np.cross(points, normals), normals])
    return jacobian.T @ jacobian / variance


def without_degenerate(information: np.ndarray, ratio: float) -> np.ndarray:
    """``information`` with its eigen-directions weaker than ``ratio`` times the strongest set to zero.

    Rotations (radians) and translations (metres) share one eigen-decomposition, a rotation counting as the
    motion of a point 1 m away (the twins' and the Kinect's surfaces are 0.4-3 m off). Zeroed directions carry
    no information, so ``fuse_with_odometry`` takes them from the odometry alone: the slide along a lone
    wall or a corridor that ICP reports with a fitness of 1.
    """
    if ratio <= 0:
        return information
    strength, directions = np.linalg.eigh(information)
    strength = np.where(strength < ratio * strength.max(), 0.0, strength)
    return (directions * strength) @ directions.T


class GroundTruth(Registrar):
    """The frames' ground-truth poses."""

    def step(self, frame: Frame):
        if frame.pose_gt is None:
            raise ValueError(f"registration=gt needs ground-truth poses; frame {frame.index} has none")
        return self._record(frame, frame.pose_gt, 1.0, 0.0, True, None, time.perf_counter())


class Replay(Registrar):
    """Poses from a TUM trajectory file, matched to the frames by timestamp.

    Replays another run's ``trajectory_est.txt`` (or any SLAM system's output in the world frame), so that
    detectors and mappings can be compared on the same estimated poses without registering again.
    """

    estimator = False

    def __init__(self, config: RegistrationSettings):
        super().__init__(config)
        from semmap.io.tum import read_tum_trajectory

        self._path = Path(config.replay.trajectory)
        self._trajectory = read_tum_trajectory(self._path)
        if not len(self._trajectory.timestamps):
            raise InputError("holds no poses", path=self._path)

    def step(self, frame: Frame):
        stamps = self._trajectory.timestamps
        i = int(np.clip(np.searchsorted(stamps, frame.timestamp), 1, len(stamps) - 1)) if len(stamps) > 1 else 0
        if len(stamps) > 1 and abs(stamps[i - 1] - frame.timestamp) < abs(stamps[i] - frame.timestamp):
            i -= 1
        if abs(stamps[i] - frame.timestamp) > self.config.replay.max_dt_s:
            raise InputError(f"no pose within {self.config.replay.max_dt_s} s of frame {frame.index}'s timestamp "
                             f"{float(frame.timestamp)!r} (nearest {float(stamps[i])!r})", field="timestamp",
                             path=self._path)
        return self._record(frame, self._trajectory.poses[i], 1.0, 0.0, True, None, time.perf_counter())


class DeadReckoning(Registrar):
    """The odometry, anchored at the known initial pose."""

    def step(self, frame: Frame):
        if frame.pose_odom is None:
            raise ValueError(f"registration=dead_reckoning needs odometry; frame {frame.index} has none")
        if not self.poses:
            self._anchor = self._initial_pose(frame) @ np.linalg.inv(frame.pose_odom)
        return self._record(frame, self._anchor @ frame.pose_odom, 1.0, 0.0, True, None, time.perf_counter())


class LocalMapRegistrar(Registrar):
    """Registers each frame against a local model of the last ``clouds.local_map_frames`` trusted frames, in the
    world (``local_model.LocalModel``: each frame added once, never rebuilt)."""

    def __init__(self, config: RegistrationSettings):
        super().__init__(config)
        self._model = LocalModel(config.clouds.local_map_frames)
        self._scan: Scan | None = None   # the current frame's, made once

    def _current_scan(self, frame: Frame) -> Scan:
        if self._scan is None:
            self._scan = scan_of(frame_cloud(frame, self.config.clouds), self.config)
        return self._scan

    def _register(self, frame, prior):
        source = self._current_scan(frame)
        if len(source.cloud.points) < MIN_POINTS or len(self._model) < MIN_POINTS:
            return None
        return self._solve(source, prior)

    def _information(self, pose):
        information = point_to_plane_information(self._scan.cloud, self._model.cloud, pose, self.config.clouds)
        return None if information is None else without_degenerate(information, self.config.prior.degeneracy_ratio)

    def _solve(self, source: Scan, prior: np.ndarray) -> tuple[np.ndarray, float, float] | None:
        raise NotImplementedError

    def _best_icp(self, source: Scan, inits: list[np.ndarray], prior: np.ndarray, also: list = ()):
        """ICP onto the local model from each start, and with ``icp.from_previous`` from the previous pose too; the
        best (``best_fit``) of those and the results ``also`` (already run)."""
        bounds = None
        if self.config.icp.from_previous:
            bounds = (self.config.guard.max_jump_m, self.config.guard.max_jump_deg)
            if not also and not any(np.allclose(init, self.poses[-1]) for init in inits):
                inits = [*inits, self.poses[-1]]
        target = self._model.levels
        return best_fit([*also, *(icp(source, target, init, self.config) for init in inits)], prior, bounds)

    def _accepted(self, frame, pose, trusted):
        if trusted:
            scan = self._current_scan(frame)
            if len(scan.cloud.points) >= MIN_POINTS:
                self._model.add(scan, pose)
        self._scan = None


def best_fit(results, prior: np.ndarray | None = None, bounds: tuple[float, float] | None = None):
    """The result with the highest fitness, then the lowest inlier RMSE; None if there is none.

    With ``bounds`` (metres, degrees), results within them of ``prior`` come first: a wrong alignment that fits
    part of the view well is not preferred to a right one near the guess.
    """
    def key(result):
        near = True
        if bounds is not None:
            moved_m, moved_deg = pose_difference(prior, np.asarray(result.transformation))
            near = moved_m <= bounds[0] and moved_deg <= bounds[1]
        return near, result.fitness, -result.inlier_rmse

    results = [r for r in results if r is not None]
    return max(results, key=key) if results else None


class Icp(LocalMapRegistrar):
    """ICP against the local map from the motion prior (and, with ``icp.from_previous``, from the previous pose)."""

    def _solve(self, source, prior):
        result = self._best_icp(source, [prior], prior)
        return None if result is None else (np.asarray(result.transformation), result.fitness, result.inlier_rmse)


@dataclass(eq=False)
class _Keyframe:
    """A keyframe of the FGR variants: its world pose, its FGR cloud (camera frame) and that cloud's FPFH."""

    pose: np.ndarray
    cloud: o3d.geometry.PointCloud
    features: reg.Feature


class KeyframeFgr(LocalMapRegistrar):
    """The FGR variants' shared part: FGR of a frame onto the last keyframe, whose FPFH is computed once.

    A trusted frame becomes the keyframe once the camera has moved ``fgr.keyframe_m`` or turned ``fgr.keyframe_deg``
    from the last one. A frame's own FPFH is computed at most once too, and reused if it becomes the keyframe.
    """

    def __init__(self, config: RegistrationSettings):
        super().__init__(config)
        self._keyframe: _Keyframe | None = None
        self._features: tuple[o3d.geometry.PointCloud, reg.Feature] | None = None   # the current frame's, once

    def _far_from_keyframe(self, pose: np.ndarray) -> bool:
        moved_m, moved_deg = pose_difference(self._keyframe.pose, pose)
        return moved_m >= self.config.fgr.keyframe_m or moved_deg >= self.config.fgr.keyframe_deg

    def _global(self, source: Scan) -> np.ndarray | None:
        """The frame's world pose by FGR onto the last keyframe; None when there is none or FGR finds nothing."""
        if self._keyframe is None:
            return None
        cloud, features = self._features_of(source)
        relative = fgr(cloud, self._keyframe.cloud, self._fgr_voxel, self.config.fgr.distance_voxels,
                       source_features=features, target_features=self._keyframe.features)
        return None if relative is None else self._keyframe.pose @ relative

    @property
    def _fgr_voxel(self) -> float:
        return self.config.fgr.voxel_scale * self.config.clouds.voxel_size

    def _features_of(self, source: Scan) -> tuple[o3d.geometry.PointCloud, reg.Feature]:
        """The current frame's FGR cloud (its registration cloud at ``fgr.voxel_scale``) and FPFH, made once."""
        if self._features is None:
            cloud = source.cloud
            if self.config.fgr.voxel_scale > 1:
                cloud = cloud.voxel_down_sample(self._fgr_voxel)
                cloud.normalize_normals()
            self._features = cloud, fpfh(cloud, self._fgr_voxel)
        return self._features

    def _accepted(self, frame, pose, trusted):
        scan = self._current_scan(frame)
        if (trusted and len(scan.cloud.points) >= MIN_POINTS
                and (self._keyframe is None or self._far_from_keyframe(pose))):
            self._keyframe = _Keyframe(np.asarray(pose, float).copy(), *self._features_of(scan))
        self._features = None
        super()._accepted(frame, pose, trusted)


class Fgr(KeyframeFgr):
    """FGR of each frame onto the last keyframe; the prior is only the guard's reference, the local map its fit's."""

    def _solve(self, source, prior):
        pose = self._global(source)
        return None if pose is None else (pose, *evaluate(source.cloud, self._model.cloud, pose, self.config.clouds))


class FgrIcp(KeyframeFgr):
    """ICP against the local map from the prior; FGR onto the last keyframe where it is needed, seeding ICP too.

    FGR runs where the prior reaches a new keyframe's bounds from the last keyframe, after a refused step, and
    when ICP from the prior alone would fail the guard's fitness or RMSE (relocalisation). ``fgr.icp_init=best``
    (the default) then keeps the better-fitting of ICP from FGR's result (when it lands inside the guard's jump
    bounds) and from the prior; ``fgr`` starts from the prior only when FGR's result is unusable.
    ``icp.from_previous`` adds a start at the previous pose and prefers the results inside the jump bounds.
    """

    def _solve(self, source, prior):
        refused = bool(self.reports) and not self.reports[-1].accepted
        due = self._keyframe is not None and (refused or self._far_from_keyframe(prior))
        inits = [coarse] if due and (coarse := self._usable(self._global(source), prior)) is not None else []
        if not inits or self.config.fgr.icp_init == "best":
            inits.append(prior)
        result = self._best_icp(source, inits, prior)
        guard = self.config.guard
        if not due and (result is None or result.fitness < guard.min_fitness or result.inlier_rmse > guard.max_rmse):
            coarse = self._usable(self._global(source), prior)   # relocalise
            if coarse is not None:
                result = self._best_icp(source, [coarse], prior, also=[result])
        return None if result is None else (np.asarray(result.transformation), result.fitness, result.inlier_rmse)

    def _usable(self, coarse: np.ndarray | None, prior: np.ndarray) -> np.ndarray | None:
        """FGR's pose if it lands inside the guard's jump bounds of the prior, else None."""
        if coarse is None:
            return None
        jump_m, jump_deg = pose_difference(prior, coarse)
        return coarse if jump_m <= self.config.guard.max_jump_m and jump_deg <= self.config.guard.max_jump_deg else None


class FgrSeed(Registrar):
    """The report's Algorithm 1: FGR of each new frame onto the accumulated map, full clouds merged, no guard."""

    guarded = False

    def __init__(self, config: RegistrationSettings):
        super().__init__(config)
        self._map = o3d.geometry.PointCloud()
        self._source: o3d.geometry.PointCloud | None = None

    def _register(self, frame, prior):
        voxel = self.config.fgr.seed_voxel_size
        full = frame_cloud(frame, self.config.clouds, voxel=self.config.clouds.voxel_size / 2)
        self._source = full
        source = full.voxel_down_sample(voxel)
        target = self._map.voxel_down_sample(voxel)
        if len(source.points) < MIN_POINTS or len(target.points) < MIN_POINTS:
            return None
        source, target = with_normals(source, voxel), with_normals(target, voxel)
        pose = fgr(source, target, voxel, self.config.fgr.distance_voxels)
        return None if pose is None else (pose, *evaluate(source, target, pose, self.config.clouds))

    def _accepted(self, frame, pose, trusted):   # unguarded: every frame is trusted
        full = self._source if self._source is not None else frame_cloud(frame, self.config.clouds,
                                                                          voxel=self.config.clouds.voxel_size / 2)
        self._map += o3d.geometry.PointCloud(full).transform(pose)   # the map grows with every frame
        self._source = None


class RgbdOdometry(Registrar):
    """Open3D's RGB-D odometry (hybrid photometric and geometric term) between consecutive frames.

    Its fitness and RMSE for the guard are measured geometrically against the previous frame's cloud.
    """

    def __init__(self, config: RegistrationSettings):
        super().__init__(config)
        self._previous: tuple[o3d.geometry.RGBDImage, o3d.geometry.PointCloud] | None = None
        self._previous_pose = np.eye(4)
        self._current: tuple[o3d.geometry.RGBDImage, o3d.geometry.PointCloud] | None = None
        self._target: o3d.geometry.PointCloud | None = None

    def _observe(self, frame: Frame) -> tuple[o3d.geometry.RGBDImage, o3d.geometry.PointCloud]:
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(np.ascontiguousarray(frame.rgb)), o3d.geometry.Image(frame.depth),
            depth_scale=1.0, depth_trunc=self.config.clouds.max_depth, convert_rgb_to_intensity=True)
        return rgbd, frame_cloud(frame, self.config.clouds)

    def _register(self, frame, prior):
        self._current = self._observe(frame)
        if len(self._current[1].points) < MIN_POINTS or len(self._previous[1].points) < MIN_POINTS:
            return None
        k = frame.intrinsics
        intrinsic = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        last = self._previous_pose
        option = o3d.pipelines.odometry.OdometryOption(depth_max=self.config.clouds.max_depth)
        # the result maps the new frame's points into the previous frame: T_previous_new
        ok, delta, _ = o3d.pipelines.odometry.compute_rgbd_odometry(
            self._current[0], self._previous[0], intrinsic, np.linalg.inv(last) @ prior,
            o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm(), option)
        if not ok:
            return None
        pose = last @ np.asarray(delta)
        self._target = o3d.geometry.PointCloud(self._previous[1]).transform(last)
        return (pose, *evaluate(self._current[1], self._target, pose, self.config.clouds))

    def _information(self, pose):
        """The geometric information as computed: the photometric term also constrains what geometry leaves free.

        Dropping the weak geometric directions here (``without_degenerate``) made the steps worse on every twin
        measured (reports/registration_options.md), as the odometry then decided the motions that the images'
        texture had fixed.
        """
        return point_to_plane_information(self._current[1], self._target, pose, self.config.clouds)

    def _accepted(self, frame, pose, trusted):
        """The next frame registers against this one, unless its pose is a guess: then the last trusted one."""
        if trusted:
            self._previous = self._current if self._current is not None else self._observe(frame)
            self._previous_pose = pose
        self._current = None
