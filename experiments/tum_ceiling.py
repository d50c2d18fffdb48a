"""How well can frame-to-frame registration do on the TUM cabinet keyframes, given a perfect start?

    python experiments/tum_ceiling.py [--voxel 0.015] [--distance 0.03] [--max-depth 3] [--snap-planes 1]

Each consecutive pair of the 58 bundled fr3/cabinet keyframes is registered by Open3D's point-to-plane,
coloured and generalized ICP, each started from the ground-truth relative motion (an initialisation no
real method has). The table gives each method's per-step error against the ground truth and the ATE of
the trajectory chained from its steps from the first ground-truth pose. A step error here is what the
data and the method leave when the start is already right, so the chained ATE is a floor for any
frame-to-frame variant on these keyframes: `registration=icp` starts from a constant-velocity guess 10-20 cm
and up to 17 degrees away and can only do worse.

The camera circles the cabinet once and keyframe 57 stands where keyframe 0 does, so the steps, with the last
keyframe registered back onto the first, compose to a closed loop. Their composition ("loop residual") does
not depend on the ground truth: unbiased registration would close it near the identity. The column
``yaw_bias_deg`` is the mean rotation error per step about the world's vertical (signed). A residual of tens of
degrees, all about the vertical, is a bias shared by every pair, which a pose graph over more pairs
cannot average away. The last columns test that directly: a pose graph (Open3D's) over every pair of
keyframes at most ``--graph-window`` apart around the circle, each registered from its ground-truth motion,
all edges kept, optimised starting from the ground-truth poses themselves.
"""

from __future__ import annotations

import argparse
import logging
import sys

import numpy as np
import open3d as o3d
import pandas as pd
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from semmap.evaluation.trajectory import trajectory_errors
from semmap.registration import CloudsConfig
from semmap.registration.base import pose_difference
from semmap.registration.clouds import frame_cloud
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.tables import markdown
from semmap.types import Trajectory

reg = o3d.pipelines.registration


def register(method: str, source, target, distance: float, init: np.ndarray) -> np.ndarray:
    """``source`` onto ``target`` by ``method`` from ``init``; the 4x4 result."""
    if method == "point_to_plane":
        result = reg.registration_icp(source, target, distance, init, reg.TransformationEstimationPointToPlane())
    elif method == "colored":
        result = reg.registration_colored_icp(source, target, distance, init)
    else:
        result = reg.registration_generalized_icp(source, target, distance, init)
    return np.asarray(result.transformation)


def world_yaw_error(pose_after: np.ndarray, true_step: np.ndarray, step: np.ndarray) -> float:
    """The rotation error of ``step`` about the world's vertical, degrees (right-handed about +z).

    ``pose_after`` is the true pose the step ends at: the error ``inv(true_step) @ step`` is a rotation in
    that camera's frame.
    """
    error = Rotation.from_matrix((np.linalg.inv(true_step) @ step)[:3, :3]).as_rotvec()
    return float(np.degrees(pose_after[:3, :3] @ error)[2])


def dense_graph(method: str, clouds, truth: Trajectory, distance: float, window: int,
                registered: dict[tuple[int, int], np.ndarray]) -> np.ndarray:
    """The poses a pose graph over every keyframe pair at most ``window`` apart (around the loop) settles on.

    Each edge is ``method`` started from the pair's ground-truth motion, weighted by Open3D's information matrix,
    and kept (no line process); the optimisation starts from the ground-truth poses with keyframe 0 fixed, so
    whatever it moves away from them is the edges' disagreement with the ground truth. ``registered`` holds the
    pairs ``(i, j)`` (keyframe j onto keyframe i) already registered that way, which are not registered again.
    """
    n = len(clouds)
    graph = reg.PoseGraph()
    for pose in truth.poses:
        graph.nodes.append(reg.PoseGraphNode(pose))
    for i in range(n):
        for j in range(i + 1, n):
            if min(j - i, n - (j - i)) > window:
                continue
            true = np.linalg.inv(truth.poses[i]) @ truth.poses[j]   # keyframe j's points into keyframe i
            step = registered.get((i, j))
            if step is None:
                step = register(method, clouds[j], clouds[i], distance, true)
            information = reg.get_information_matrix_from_point_clouds(clouds[j], clouds[i], distance, step)
            graph.edges.append(reg.PoseGraphEdge(j, i, step, information, uncertain=False))
    option = reg.GlobalOptimizationOption(max_correspondence_distance=distance, reference_node=0)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                reg.GlobalOptimizationConvergenceCriteria(), option)
    return np.stack([np.asarray(node.pose) for node in graph.nodes])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--voxel", type=float, default=0.015, help="registration voxel size, metres")
    parser.add_argument("--distance", type=float, default=0.03, help="ICP correspondence distance, metres")
    parser.add_argument("--max-depth", type=float, default=3.0)
    parser.add_argument("--snap-planes", type=int, default=0,
                        help="snap each keyframe's largest planes onto their fit (registration.clouds.snap_planes)")
    parser.add_argument("--graph-window", type=int, default=5,
                        help="the pose graph joins keyframes at most this many apart around the loop")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    source = open_source(SceneSpec(name="tum_fr3_cabinet", kind="tum"))
    frames = [source.frame(i) for i in range(source.n_frames)]
    settings = CloudsConfig(max_depth=args.max_depth, stride=1, snap_planes=args.snap_planes)
    clouds = [frame_cloud(f, settings, voxel=args.voxel) for f in tqdm(frames, desc="clouds", disable=args.no_progress)]
    truth = Trajectory(np.array([f.timestamp for f in frames]), np.stack([f.pose_gt for f in frames]))
    rows = []
    for method in ("point_to_plane", "colored", "generalized"):
        poses, errors, yaw_errors, loop, steps = [truth.poses[0]], [], [], np.eye(4), {}
        for i in tqdm(range(len(frames)), desc=method, disable=args.no_progress):
            j = (i + 1) % len(frames)   # the last step closes the loop onto keyframe 0
            true_step = np.linalg.inv(truth.poses[i]) @ truth.poses[j]
            step = register(method, clouds[j], clouds[i], args.distance, true_step)
            loop = loop @ step
            steps[i, j] = step
            yaw_errors.append(world_yaw_error(truth.poses[j], true_step, step))
            if j:
                errors.append(pose_difference(true_step, step))
                poses.append(poses[-1] @ step)
        err = np.array(errors)
        loop_m, loop_deg = pose_difference(np.eye(4), loop)
        chained = trajectory_errors(Trajectory(truth.timestamps, np.stack(poses)), truth)
        graph = trajectory_errors(Trajectory(truth.timestamps, dense_graph(method, clouds, truth, args.distance,
                                                                           args.graph_window, steps)), truth)
        rows.append({"method": method, "step_err_m_median": np.median(err[:, 0]),
                     "step_err_m_p90": np.percentile(err[:, 0], 90), "step_err_deg_median": np.median(err[:, 1]),
                     "step_err_deg_p90": np.percentile(err[:, 1], 90), "chained_ate_m": chained.ate_rmse_m,
                     "chained_ate_aligned_m": chained.ate_aligned_rmse_m,
                     "loop_residual_m": loop_m, "loop_residual_deg": loop_deg,
                     "yaw_bias_deg": float(np.mean(yaw_errors)), "graph_ate_m": graph.ate_rmse_m,
                     "graph_ate_aligned_m": graph.ate_aligned_rmse_m})
    motion = np.array([pose_difference(a, b) for a, b in zip(truth.poses, truth.poses[1:])])
    sys.stdout.write(f"TUM fr3/cabinet, {len(frames)} keyframes; true motion per step: median "
                     f"{np.median(motion[:, 0]):.3f} m, {np.median(motion[:, 1]):.1f} deg (max "
                     f"{motion[:, 0].max():.3f} m, {motion[:, 1].max():.1f} deg). Every step starts from the "
                     f"ground-truth motion; voxel {args.voxel} m, distance {args.distance} m; the pose graph joins keyframes "
                     f"up to {args.graph_window} apart.\n\n"
                     + markdown(pd.DataFrame(rows)) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
