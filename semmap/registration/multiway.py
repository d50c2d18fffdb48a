"""Multiway registration: ICP odometry while streaming, then a pose graph with loop closures, optimised globally.

This is Open3D's multiway registration (its reconstruction system's "refine" stage) on semmap's frames:
every frame is a node; consecutive frames are joined by odometry edges (the streaming ICP's steps, and, with
an odometry prior, the wheel odometry's motions weighted by ``prior.odometry_sigma_m``/``_deg``);
with ``multiway.graph_window`` above 1 each frame is also joined to the next few by uncertain ICP edges, so that one bad
step is outvoted by the registrations that span it; keyframes that come back to a place seen at least
``multiway.loop_min_gap`` frames earlier get an uncertain loop-closure edge from ICP; Levenberg-Marquardt optimisation
with the first node fixed keeps the map anchored in the world frame.
"""

from __future__ import annotations

import logging

import numpy as np
import open3d as o3d

from semmap.registration.base import odometry_information, pose_difference
from semmap.registration.clouds import MIN_POINTS
from semmap.registration.local_model import Scan
from semmap.registration.variants import Icp, icp

log = logging.getLogger(__name__)
reg = o3d.pipelines.registration


class Multiway(Icp):
    """``icp`` while streaming; ``finish()`` adds loop closures and optimises the whole pose graph."""

    batch = True

    def __init__(self, config):
        super().__init__(config)
        self._scans: list[Scan] = []
        self._odometry: list[np.ndarray | None] = []
        self.loop_closures = 0
        self.window_edges = 0

    def _accepted(self, frame, pose, trusted):
        self._scans.append(self._current_scan(frame))   # one per frame: the pose graph has a node for each
        self._odometry.append(frame.pose_odom)
        super()._accepted(frame, pose, trusted)

    def fit_to_fuse(self) -> list[bool]:
        """Every frame: each is a node of the optimised graph, joined to its neighbours by ICP or odometry edges."""
        return [True] * len(self.reports)

    def _odometry_edges(self) -> list[reg.PoseGraphEdge]:
        """Edges of the wheel odometry's motion between consecutive frames (none without odometry for all)."""
        cfg = self.config
        if cfg.prior.kind != "odometry" or cfg.prior.odometry_sigma_m <= 0 or any(p is None for p in self._odometry):
            return []
        info = odometry_information(cfg.prior.odometry_sigma_m, cfg.prior.odometry_sigma_deg)
        odom = self._odometry
        return [reg.PoseGraphEdge(i, i + 1, np.linalg.inv(odom[i + 1]) @ odom[i], info, uncertain=False)
                for i in range(len(odom) - 1)]

    def _information(self, a: int, b: int, distance: float, transformation) -> np.ndarray:
        """The edge's information matrix from its clouds; a weak identity when a frame saw (almost) nothing."""
        if min(len(self._scans[a].cloud.points), len(self._scans[b].cloud.points)) < MIN_POINTS:
            return np.eye(6)
        return reg.get_information_matrix_from_point_clouds(self._scans[a].cloud, self._scans[b].cloud, distance,
                                                            transformation)

    def _edge(self, a: int, b: int, poses: np.ndarray, distance: float) -> reg.PoseGraphEdge | None:
        """An uncertain edge from ICP of frame ``a`` onto frame ``b`` from their streamed poses; None if it fails."""
        cfg = self.config
        if min(len(self._scans[a].cloud.points), len(self._scans[b].cloud.points)) < MIN_POINTS:
            return None
        init = np.linalg.inv(poses[b]) @ poses[a]
        result = icp(self._scans[a], self._scans[b].levels, init, cfg)
        if result is None:
            return None
        jump_m, jump_deg = pose_difference(init, np.asarray(result.transformation))
        if (result.fitness < cfg.multiway.loop_min_fitness or jump_m > cfg.guard.max_jump_m
                or jump_deg > cfg.guard.max_jump_deg):
            return None
        info = self._information(a, b, distance, result.transformation)
        return reg.PoseGraphEdge(a, b, result.transformation, info, uncertain=True)

    def finish(self) -> np.ndarray:
        poses = super().finish()
        if len(poses) < 2:
            return poses
        cfg = self.config
        distance = cfg.clouds.distance_voxels * cfg.clouds.voxel_size
        graph = reg.PoseGraph()
        for pose in poses:
            graph.nodes.append(reg.PoseGraphNode(pose))
        for i in range(len(poses) - 1):
            delta = np.linalg.inv(poses[i + 1]) @ poses[i]
            info = self._information(i, i + 1, distance, delta)
            graph.edges.append(reg.PoseGraphEdge(i, i + 1, delta, info, uncertain=False))
        odometry = self._odometry_edges()
        for edge in odometry:
            graph.edges.append(edge)
        self.loop_closures = self.window_edges = 0   # counts of this graph
        for a in range(len(poses)):
            for b in range(a + 2, min(a + cfg.multiway.graph_window + 1, len(poses))):
                edge = self._edge(a, b, poses, distance)
                if edge is not None:
                    graph.edges.append(edge)
                    self.window_edges += 1
        keys = list(range(0, len(poses), cfg.multiway.keyframe_every))
        centres = poses[keys, :3, 3]
        for a_pos, a in enumerate(keys):
            for b_pos in range(a_pos + 1, len(keys)):
                b = keys[b_pos]
                if (b - a < cfg.multiway.loop_min_gap
                        or np.linalg.norm(centres[a_pos] - centres[b_pos]) > cfg.multiway.loop_radius_m):
                    continue
                if b - a <= cfg.multiway.graph_window:
                    continue   # already joined
                edge = self._edge(a, b, poses, distance)
                if edge is not None:
                    graph.edges.append(edge)
                    self.loop_closures += 1
        option = reg.GlobalOptimizationOption(max_correspondence_distance=cfg.multiway.graph_distance_m or distance,
                                              edge_prune_threshold=0.25, preference_loop_closure=1.0, reference_node=0)
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                    reg.GlobalOptimizationConvergenceCriteria(), option)
        optimised = np.array([np.asarray(n.pose) for n in graph.nodes])
        log.info("multiway: %d loop closures among %d keyframes, %d window edges, %d odometry edges",
                 self.loop_closures, len(keys), self.window_edges, len(odometry))
        return optimised
