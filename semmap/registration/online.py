"""Online registration: tracking against a persistent Gaussian voxel model, a keyframe pose graph, loop closure.

The tracker (small_gicp's VGICP, PyPI ``small_gicp``) registers each frame against a local model that is
updated incrementally: the trusted frames' points are inserted into a voxel hash that keeps per-voxel Gaussian
statistics (mean and covariance), and voxels no frame has touched for ``model_horizon`` insertions are dropped,
so the model is bounded by age and never rebuilt. Each step is guarded and fused with the odometry as in the
other incremental variants. Each frame is preprocessed once (down-sampled, normals and covariances, k-d tree),
and that serves its tracking, the guard, its keyframe and its loop closures. The per-point work (k-d trees,
covariances, nearest neighbours) runs on ``threads`` threads (by default OpenMP's, ``DEFAULT_THREADS``): each
point's result is computed alone, so the poses do not depend on the thread count. GICP's own sums stay on one
thread: small_gicp adds them in an order that changes with the threads, and with it the last bits of every pose.

While the frames arrive, keyframes (every ``keyframe_m`` / ``keyframe_deg`` of motion) form a pose graph, each
joined to the previous one by the tracked motion. A new keyframe whose view constrains every motion
(``loop_min_conditioning``) looks for loops: keyframes at least ``loop_min_gap`` frames older whose world
position lies within ``loop_radius_m`` of it, widened by the drift the estimate may have gathered between the two
since a loop last closed (``loop_drift_per_m`` times that path). Each of the nearest that faces the same way
(``loop_max_view_deg``) is registered onto the old keyframe by VGICP from their relative pose: narrowly (the old
keyframe alone, the finest leaf) while the drift bound is within ``loop_max_correction_m``, widely beyond it (the
old keyframe's submap of its neighbours, coarse to fine over ``loop_leaves``, so an estimate that is decimetres
off is pulled in). A fit that passes
``loop_min_fitness``, the guard's RMSE and the correction bounds, and whose overlap with the old keyframe's points
constrains every motion (``loop_min_overlap_conditioning``), becomes an uncertain loop edge. A loop that
corrects more than ``loop_optimise_m`` / ``loop_optimise_deg`` has the graph (Open3D's pose graph,
Levenberg-Marquardt with a line process) optimised at once; the rest wait for ``finish()``.

The tracker keeps its own frame: a correction moves the keyframes' world poses, not the model, so nothing is
re-inserted. A frame's world pose is its keyframe's optimised pose composed with the frame's tracked offset from
it. The wheel odometry is not a graph edge: it is already fused into every tracked step, and adding it again
counts it twice and bends the graph along its systematic drift.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
import small_gicp

from semmap.geometry import point_cloud
from semmap.registration.base import Registrar, pose_difference
from semmap.registration.clouds import MIN_POINTS, registration_points
from semmap.registration.settings import OnlineConfig, RegistrationSettings
from semmap.registration.variants import MIN_PLANE_SIGMA_M, fgr, fpfh, without_degenerate
from semmap.threads import DEFAULT_THREADS
from semmap.types import Frame

log = logging.getLogger(__name__)
reg = o3d.pipelines.registration
#: The models drop the voxels past their age bound every this many insertions.
LRU_CLEAR_CYCLE = 10
#: The guard's RMSE is measured on every this-many-th point of a frame.
RMSE_STRIDE = 2
#: Loop verification: VGICP's iterations, and how many keyframes' voxel maps are kept for it.
LOOP_ITERATIONS = 30
LOOP_MAPS = 64


def per_point_threads(online: OnlineConfig) -> int:
    """The threads ``online``'s per-point work runs on: ``online.threads``, or ``DEFAULT_THREADS`` for 0."""
    return online.threads or DEFAULT_THREADS


@dataclass(eq=False)
class _Observation:
    """One frame's cloud, preprocessed once: camera-frame points with normals, covariances and their k-d tree."""

    cloud: small_gicp.PointCloud
    tree: small_gicp.KdTree
    _conditioning: float | None = None

    @property
    def size(self) -> int:
        return self.cloud.size()

    @property
    def conditioning(self) -> float:
        """``plane_conditioning`` of the whole view (computed once)."""
        if self._conditioning is None:
            self._conditioning = plane_conditioning(self.cloud.points()[:, :3], self.cloud.normals()[:, :3])
        return self._conditioning


@dataclass(eq=False)
class _Keyframe:
    frame: int
    #: Where tracking put it (the tracker's own frame, never changed) and where the pose graph puts it (world).
    tracked: np.ndarray
    pose: np.ndarray
    observation: _Observation
    #: The path the camera had driven when it was taken (metres, from the tracked poses).
    travelled: float = 0.0
    #: Its loop-check voxel maps, built the first time a loop is verified against it (``Online._loop_maps``):
    #: under ``True`` the wide check's submap (one map per ``loop_leaves`` leaf), under ``False`` the narrow
    #: check's map of its own observation (the finest leaf).
    loop_maps: dict[bool, list[tuple[float, small_gicp.GaussianVoxelMap]]] = field(default_factory=dict)
    #: FGR's cloud and FPFH features: of its own observation (``False``, computed once) and of its wide check's
    #: submap (``True``, dropped with the submap when the graph moves).
    features: dict[bool, tuple[o3d.geometry.PointCloud, reg.Feature]] = field(default_factory=dict)


def _nearest_squared(source: _Observation, target: _Observation, transformation: np.ndarray,
                     threads: int) -> np.ndarray:
    """Squared distances (m^2) from ``source``'s every ``RMSE_STRIDE``-th point, moved by ``transformation``, to
    the nearest ``target`` point."""
    points = source.cloud.points()[::RMSE_STRIDE, :3] @ transformation[:3, :3].T + transformation[:3, 3]
    return np.asarray(target.tree.batch_nearest_neighbor_search(points, num_threads=threads)[1])


def _rmse_of(squared: np.ndarray, distance: float) -> float:
    inliers = squared[squared <= distance ** 2]
    return float(np.sqrt(inliers.mean())) if len(inliers) else np.inf


def inlier_rmse(source: _Observation, target: _Observation, transformation: np.ndarray, distance: float,
                threads: int = 1) -> float:
    """RMS distance (metres) from ``source``'s points (every ``RMSE_STRIDE``-th, moved by ``transformation``) to
    their nearest ``target`` points, over those within ``distance``; inf when none is."""
    return _rmse_of(_nearest_squared(source, target, transformation, threads), distance)


def overlap_fit(source: _Observation, target: _Observation, transformation: np.ndarray, distance: float,
                threads: int = 1) -> tuple[float, float]:
    """``inlier_rmse``, and the ``plane_conditioning`` of the overlap: of the ``source`` points it measures whose
    nearest ``target`` point is within ``distance``. A loop fit whose overlap is a floor and one wall slides along
    the wall with a perfect RMSE, however well the rest of either view constrains the motion."""
    squared = _nearest_squared(source, target, transformation, threads)
    inside = squared <= distance ** 2
    points, normals = source.cloud.points()[::RMSE_STRIDE, :3], source.cloud.normals()[::RMSE_STRIDE, :3]
    return _rmse_of(squared, distance), plane_conditioning(points[inside], normals[inside])


def edge_information(source: _Observation, target: _Observation, transformation: np.ndarray,
                     distance: float, threads: int = 1) -> np.ndarray:
    """The 6x6 information (rotation, then translation) of a pose-graph edge registering ``source`` onto ``target``.

    Open3D's ``get_information_matrix_from_point_clouds`` (the information its multiway registration gives an
    edge), from the observations' own k-d trees instead of an Open3D copy of each cloud and a tree built per
    call: every correspondence within ``distance`` adds ``G^T G`` with ``G = [-[q]x | I]`` at its target point
    ``q``, rotation first as Open3D orders it.
    """
    moved = source.cloud.points()[:, :3] @ transformation[:3, :3].T + transformation[:3, 3]
    nearest, squared = target.tree.batch_nearest_neighbor_search(moved, num_threads=threads)
    q = target.cloud.points()[np.asarray(nearest)[np.asarray(squared) < distance ** 2], :3]
    s = q.sum(axis=0)
    cross = np.array([[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]])
    information = np.zeros((6, 6))
    information[:3, :3] = np.einsum("ij,ij", q, q) * np.eye(3) - q.T @ q
    information[:3, 3:], information[3:, :3] = cross, -cross
    information[3:, 3:] = len(q) * np.eye(3)
    return information


def _plane_information(points: np.ndarray, normals: np.ndarray, sigma: float) -> np.ndarray:
    jacobian = np.hstack([np.cross(points, normals), normals])
    return jacobian.T @ jacobian / sigma ** 2


def plane_information(cloud: small_gicp.PointCloud, sigma: float) -> np.ndarray:
    """The 6x6 point-to-plane information (rotation, then translation; the cloud's frame) of a registered cloud.

    Each point constrains only the motion along its normal, with residuals of standard deviation ``sigma``.
    GICP's own Hessian is not used: small_gicp regularises every covariance to a plane 1 m wide, which gives
    the slide along a lone wall information it does not have, so the odometry fusion could not take it over.
    """
    return _plane_information(cloud.points()[:, :3], cloud.normals()[:, :3], sigma)


def plane_conditioning(points: np.ndarray, normals: np.ndarray) -> float:
    """How well points with these normals constrain their weakest motion: the smallest eigenvalue of their
    point-to-plane information over the largest (a rotation counted as the motion of a point 1 m away); near 0
    where they leave a slide or a turn free, 0 for no points."""
    strength = np.linalg.eigvalsh(_plane_information(points, normals, 1.0))
    return float(strength[0] / strength[-1]) if strength[-1] > 0 else 0.0


class Online(Registrar):
    """VGICP tracking against a persistent voxel model, with a keyframe pose graph closed online."""

    #: The poses of earlier frames move when a loop closes: the map is fused from ``finish()``'s poses.
    batch = True

    def __init__(self, config: RegistrationSettings):
        super().__init__(config)
        self.online = config.online
        #: Threads for the per-point work.
        self.threads = per_point_threads(config.online)
        self._models = self._new_models()
        self._current: _Observation | None = None
        self._last: _Observation | None = None   # the last trusted frame, for the guard's RMSE
        self._last_pose = np.eye(4)
        self._last_information: np.ndarray | None = None
        self._keyframes: list[_Keyframe] = []
        #: Per frame: its keyframe's index and its pose relative to that keyframe when it was tracked.
        self._anchor: list[tuple[int, np.ndarray]] = []
        self._graph = reg.PoseGraph()
        self._pending = False   # loop edges added since the graph was last optimised
        self._mapped: list[_Keyframe] = []   # the keyframes whose loop maps are kept, least recently used first
        self._loop_travelled = 0.0   # the path driven when the last loop closed
        self.loop_checks = 0   # loop candidates verified
        self.loop_closures = 0
        self.corrections = 0

    # -- tracking -------------------------------------------------------------------------------------------

    def _new_models(self) -> list[small_gicp.GaussianVoxelMap]:
        models = []
        for leaf in self.online.model_leaves:
            model = small_gicp.GaussianVoxelMap(leaf * self.config.clouds.voxel_size)
            model.set_lru(horizon=self.online.model_horizon, clear_cycle=LRU_CLEAR_CYCLE)
            models.append(model)
        return models

    def _observe(self, frame: Frame) -> _Observation:
        points = registration_points(frame, self.config.clouds)
        # One thread: small_gicp's parallel down-sampling keeps other points from one run to the next.
        cloud = small_gicp.voxelgrid_sampling(points, self.config.clouds.voxel_size)
        tree = small_gicp.KdTree(cloud, num_threads=self.threads)
        small_gicp.estimate_normals_covariances(cloud, tree, self.online.neighbours, num_threads=self.threads)
        return _Observation(cloud, tree)

    def _register(self, frame, prior):
        self._current = self._observe(frame)
        if self._current.size < MIN_POINTS or self._last is None or not len(self._models[-1]):
            return None
        pose = np.asarray(prior, float)
        result = None
        for model, leaf in zip(self._models, self.online.model_leaves):
            result = small_gicp.align(model, self._current.cloud, pose,
                                      max_correspondence_distance=self.config.clouds.distance_voxels * leaf
                                      * self.config.clouds.voxel_size, max_iterations=self.online.iterations)
            pose = np.asarray(result.T_target_source)
        fitness = result.num_inliers / self._current.size
        rmse = self._rmse(self._current, pose)
        self._last_information = plane_information(self._current.cloud, max(rmse, MIN_PLANE_SIGMA_M))
        return pose, fitness, rmse

    def _rmse(self, observation: _Observation, pose: np.ndarray) -> float:
        """Inlier RMSE (metres) of ``observation`` at ``pose`` against the last trusted frame's points."""
        return inlier_rmse(observation, self._last, np.linalg.inv(self._last_pose) @ pose,
                           self.config.clouds.distance_voxels * self.config.clouds.voxel_size, self.threads)

    @property
    def fuses_odometry(self) -> bool:
        """Tracking is incremental: each accepted step is fused with the odometry, as in the guarded variants."""
        return self.config.prior.odometry_sigma_m > 0

    def _information(self, pose):
        if self._last_information is None:
            return None
        return without_degenerate(self._last_information, self.config.prior.degeneracy_ratio)

    def _accepted(self, frame, pose, trusted):
        observation = self._current if self._current is not None else self._observe(frame)
        self._current = None
        self._last_information = None
        index = len(self.poses) - 1
        usable = trusted and observation.size >= MIN_POINTS
        gate = self.online.insert_min_conditioning
        if usable and (self._last is None or gate <= 0 or observation.conditioning >= gate):   # 0: not computed
            for model in self._models:
                model.insert(observation.cloud, pose)
            self._last, self._last_pose = observation, pose
        keyframe = not self._keyframes or (usable and self._far_from_keyframe(pose))
        if keyframe:
            self._add_keyframe(index, pose, observation)
        key = len(self._keyframes) - 1
        self._anchor.append((key, np.linalg.inv(self._keyframes[key].tracked) @ pose))
        if keyframe and key > 0 and self._close_loops(key):
            self._optimise()

    # -- the pose graph -------------------------------------------------------------------------------------

    def _far_from_keyframe(self, pose: np.ndarray) -> bool:
        moved_m, moved_deg = pose_difference(self._keyframes[-1].pose, pose)
        return moved_m >= self.online.keyframe_m or moved_deg >= self.online.keyframe_deg

    def _add_keyframe(self, index: int, pose: np.ndarray, observation: _Observation) -> None:
        world = pose.copy() if not self._keyframes else self._to_world(len(self._keyframes) - 1, pose)
        travelled = 0.0 if not self._keyframes else self._keyframes[-1].travelled + pose_difference(
            self._keyframes[-1].tracked, pose)[0]
        keyframe = _Keyframe(index, pose.copy(), world, observation, travelled)
        self._graph.nodes.append(reg.PoseGraphNode(world))
        self._keyframes.append(keyframe)
        k = len(self._keyframes) - 1
        if k == 0:
            return
        previous = self._keyframes[k - 1]
        delta = np.linalg.inv(pose) @ previous.tracked   # the previous keyframe's points into this one's frame
        information = self._edge_information(previous.observation, keyframe.observation, delta)
        self._graph.edges.append(reg.PoseGraphEdge(k - 1, k, delta, information, uncertain=False))

    def _close_loops(self, k: int) -> bool:
        """Register keyframe ``k`` onto older keyframes near it; whether a correction worth optimising was found.

        Every verified loop becomes an edge; the graph is optimised at once only when one corrects the estimate
        by more than ``loop_optimise_m`` / ``loop_optimise_deg`` (smaller ones wait for ``finish()``).
        """
        online = self.online
        new = self._keyframes[k]
        if online.loop_min_conditioning > 0 and new.observation.conditioning < online.loop_min_conditioning:
            return False
        candidates = []
        for j, old in enumerate(self._keyframes[:k]):
            distance = float(np.linalg.norm(new.pose[:3, 3] - old.pose[:3, 3]))
            drift = online.loop_drift_per_m * (new.travelled - max(old.travelled, self._loop_travelled))
            if new.frame - old.frame >= online.loop_min_gap and distance <= online.loop_radius_m + drift:
                candidates.append((distance, j, drift))
        optimise = False
        for _, j, drift in sorted(candidates)[:online.loop_candidates]:
            if self._view_angle(j, new, self._wide(drift)) > online.loop_max_view_deg:
                continue
            old = self._keyframes[j]
            estimate = np.linalg.inv(old.pose) @ new.pose
            self.loop_checks += 1
            verified = self._verify_loop(j, new, estimate, drift)
            if verified is None:
                continue
            transformation, fitness, rmse, overlap = verified
            moved_m, moved_deg = pose_difference(estimate, transformation)
            information = self._edge_information(new.observation, old.observation, transformation)
            self._graph.edges.append(reg.PoseGraphEdge(k, j, transformation, information, uncertain=True))
            self.loop_closures += 1
            self._loop_travelled = new.travelled
            self._pending = True
            optimise |= moved_m > online.loop_optimise_m or moved_deg > online.loop_optimise_deg
            log.debug("loop closed: keyframe %d (frame %d) onto %d (frame %d), %s check, fitness %.2f, overlap's "
                      "conditioning %.1e, correction %.3f m %.2f deg", k, new.frame, j, old.frame,
                      "wide" if self._wide(drift) else "narrow", fitness, overlap, moved_m, moved_deg)
        return optimise

    def _wide(self, drift: float) -> bool:
        """Whether a loop candidate whose relative pose may have drifted by ``drift`` gets the wide check."""
        return drift > self.online.loop_max_correction_m

    def _view_angle(self, j: int, new: _Keyframe, wide: bool) -> float:
        """The angle (degrees) between keyframe ``new``'s optical axis and the nearest of keyframe ``j``'s (with
        ``wide``, of the keyframes of its submap), by the graph's poses."""
        reach = self.online.loop_submap_keyframes if wide else 0
        axes = np.array([keyframe.pose[:3, 2] for keyframe in self._keyframes[max(j - reach, 0):j + reach + 1]])
        return float(np.degrees(np.arccos(np.clip(axes @ new.pose[:3, 2], -1.0, 1.0))).min())

    def _edge_information(self, source: _Observation, target: _Observation, transformation: np.ndarray) -> np.ndarray:
        return edge_information(source, target, transformation,
                                self.config.clouds.distance_voxels * self.config.clouds.voxel_size, self.threads)

    def _verify_loop(self, j: int, new: _Keyframe, estimate: np.ndarray,
                     drift: float) -> tuple[np.ndarray, float, float, float] | None:
        """VGICP of keyframe ``new`` onto keyframe ``j`` from their estimated relative pose; the fit, its fitness,
        inlier RMSE and overlap's conditioning (against keyframe ``j``'s own points) if it passes
        ``loop_min_fitness``, the guard's ``max_rmse``, the correction bounds and ``loop_min_overlap_conditioning``,
        else None.

        Where the drift gathered since the two were last tied (``drift``) may exceed ``loop_max_correction_m``,
        the check is wide: coarse to fine over ``loop_leaves`` against keyframe ``j``'s submap, the correction
        bounded by ``loop_max_correction_m`` plus ``drift``, and (``loop_global``) where that fails, again from
        FGR's alignment of the two. Otherwise it is narrow: the finest leaf against keyframe ``j`` alone, within
        ``loop_max_correction_m``.
        """
        wide = self._wide(drift)
        verified = self._loop_fit(j, new.observation, estimate, estimate, drift, wide)
        if verified is None and wide and self.online.loop_global:
            start = self._global_start(j, new, estimate, drift)
            if start is not None:
                verified = self._loop_fit(j, new.observation, start, estimate, drift, wide)
        return verified

    def _loop_fit(self, j: int, source: _Observation, start: np.ndarray, estimate: np.ndarray, drift: float,
                  wide: bool) -> tuple[np.ndarray, float, float, float] | None:
        """VGICP of ``source`` onto keyframe ``j``'s loop maps from ``start``; the fit if it passes the checks."""
        online, voxel = self.online, self.config.clouds.voxel_size
        transformation, result = start, None
        for leaf, model in self._loop_maps(j, wide):
            result = small_gicp.align(model, source.cloud, transformation,
                                      max_correspondence_distance=self.config.clouds.distance_voxels * leaf * voxel,
                                      max_iterations=LOOP_ITERATIONS)
            transformation = np.asarray(result.T_target_source)
        fitness = result.num_inliers / max(source.size, 1)
        if fitness < online.loop_min_fitness or not self._within_bounds(estimate, transformation, drift, wide):
            return None
        rmse, overlap = overlap_fit(source, self._keyframes[j].observation, transformation,
                                    self.config.clouds.distance_voxels * voxel, self.threads)
        if rmse > self.config.guard.max_rmse or overlap < online.loop_min_overlap_conditioning:
            return None
        return transformation, fitness, rmse, overlap

    def _within_bounds(self, estimate: np.ndarray, transformation: np.ndarray, drift: float, wide: bool) -> bool:
        """Whether a loop fit corrects the estimated relative pose by no more than a loop may."""
        moved_m, moved_deg = pose_difference(estimate, transformation)
        return (moved_m <= self.online.loop_max_correction_m + (drift if wide else 0.0)
                and moved_deg <= self.online.loop_max_correction_deg)

    def _global_start(self, j: int, new: _Keyframe, estimate: np.ndarray, drift: float) -> np.ndarray | None:
        """FGR of keyframe ``new`` onto keyframe ``j``'s submap: a start for VGICP that does not rely on the
        estimate, if it lands within the loop's correction bounds; else None."""
        source_cloud, source_features = self._features(self._keyframes.index(new), submap=False)
        target_cloud, target_features = self._features(j, submap=True)
        if min(len(source_cloud.points), len(target_cloud.points)) < MIN_POINTS:
            return None
        voxel = self.config.fgr.voxel_scale * self.config.clouds.voxel_size
        start = fgr(source_cloud, target_cloud, voxel, self.config.fgr.distance_voxels, source_features,
                    target_features)
        return start if start is not None and self._within_bounds(estimate, start, drift, True) else None

    def _features(self, j: int, submap: bool) -> tuple[o3d.geometry.PointCloud, reg.Feature]:
        """FGR's cloud (in keyframe ``j``'s frame, at ``fgr.voxel_scale`` voxels, with normals) and its FPFH: of
        the keyframe's observation, or of its wide check's submap; made once (a submap's until the graph moves)."""
        keyframe = self._keyframes[j]
        if submap not in keyframe.features:
            voxel = self.config.fgr.voxel_scale * self.config.clouds.voxel_size
            reach = self.online.loop_submap_keyframes if submap else 0
            to_keyframe = np.linalg.inv(keyframe.pose)
            cloud = o3d.geometry.PointCloud()
            for other in self._keyframes[max(j - reach, 0):j + reach + 1]:
                part = point_cloud(other.observation.cloud.points()[:, :3],
                                   normals=other.observation.cloud.normals()[:, :3])
                cloud += part.transform(np.eye(4) if other is keyframe else to_keyframe @ other.pose)
            cloud = cloud.voxel_down_sample(voxel)
            cloud.normalize_normals()
            keyframe.features[submap] = cloud, fpfh(cloud, voxel)
        return keyframe.features[submap]

    def _loop_maps(self, j: int, wide: bool) -> list[tuple[float, small_gicp.GaussianVoxelMap]]:
        """Keyframe ``j``'s loop-check voxel maps in its own frame, coarse to fine, each with its leaf (in voxel
        sizes). Wide: its submap, one map per ``loop_leaves`` leaf, of its observation and those of the
        ``loop_submap_keyframes`` keyframes on either side placed by the graph's poses. Narrow: its own observation
        at the finest leaf. Built once; the maps of at most ``LOOP_MAPS`` keyframes are kept (the least recently
        verified are dropped)."""
        keyframe = self._keyframes[j]
        if wide not in keyframe.loop_maps:
            leaves = self.online.loop_leaves if wide else self.online.loop_leaves[-1:]
            reach = self.online.loop_submap_keyframes if wide else 0
            maps = [(leaf, small_gicp.GaussianVoxelMap(leaf * self.config.clouds.voxel_size)) for leaf in leaves]
            to_keyframe = np.linalg.inv(keyframe.pose)
            for other in self._keyframes[max(j - reach, 0):j + reach + 1]:
                placed = np.eye(4) if other is keyframe else to_keyframe @ other.pose
                for _, model in maps:
                    model.insert(other.observation.cloud, placed)
            keyframe.loop_maps[wide] = maps
        if keyframe in self._mapped:
            self._mapped.remove(keyframe)
        self._mapped.append(keyframe)
        while len(self._mapped) > LOOP_MAPS:
            self._mapped.pop(0).loop_maps.clear()
        return keyframe.loop_maps[wide]

    def _optimise(self) -> None:
        """Optimise the keyframe graph: every keyframe's world pose moves, the tracker's frame does not."""
        distance = self.config.clouds.distance_voxels * self.config.clouds.voxel_size
        option = reg.GlobalOptimizationOption(max_correspondence_distance=distance, edge_prune_threshold=0.25,
                                              preference_loop_closure=1.0, reference_node=0)
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            reg.global_optimization(self._graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                    reg.GlobalOptimizationConvergenceCriteria(), option)
        for keyframe, node in zip(self._keyframes, self._graph.nodes):
            keyframe.pose = np.asarray(node.pose).copy()
        for keyframe in self._keyframes:   # a submap was placed by the poses that just moved
            keyframe.loop_maps.pop(True, None)
            keyframe.features.pop(True, None)
        self._pending = False
        self.corrections += 1

    def _to_world(self, k: int, tracked: np.ndarray) -> np.ndarray:
        """A pose in the tracker's frame carried into the world by keyframe ``k``'s correction."""
        keyframe = self._keyframes[k]
        return keyframe.pose @ np.linalg.inv(keyframe.tracked) @ tracked

    def _final_poses(self) -> np.ndarray:
        return np.array([self._keyframes[k].pose @ offset for k, offset in self._anchor]).reshape(-1, 4, 4)

    def finish(self) -> np.ndarray:
        if self._pending:
            self._optimise()
        log.info("online: %d keyframes, %d loop candidates verified, %d loop closures, %d corrections",
                 len(self._keyframes), self.loop_checks, self.loop_closures, self.corrections)
        return self._final_poses()
