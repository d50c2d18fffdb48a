"""How well can frame-to-frame registration do on the TUM cabinet keyframes, given a perfect start?

    python experiments/tum_ceiling.py [--voxel 0.015] [--distance 0.03] [--max-depth 3]

Each consecutive pair of the 58 bundled fr3/cabinet keyframes is registered by Open3D's point-to-plane,
coloured and generalized ICP, each started from the ground-truth relative motion (an initialisation no
real method has). The table gives each method's per-step error against the ground truth and the ATE of
the trajectory chained from its steps from the first ground-truth pose. A step error here is what the
data and the method leave when the start is already right, so the chained ATE is a floor for any
frame-to-frame variant on these keyframes: `registration=icp` starts from a constant-velocity guess 10-20 cm
and up to 17 degrees away and can only do worse. Beating the floor needs constraints between frames that
are not neighbours (a pose graph over many overlapping pairs), not a better pairwise step.
"""

from __future__ import annotations

import argparse
import logging
import sys

import numpy as np
import open3d as o3d
import pandas as pd
from tqdm import tqdm

from semmap.evaluation.trajectory import trajectory_errors
from semmap.registration import RegistrationConfig
from semmap.registration.base import pose_difference
from semmap.registration.variants import frame_cloud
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--voxel", type=float, default=0.015, help="registration voxel size, metres")
    parser.add_argument("--distance", type=float, default=0.03, help="ICP correspondence distance, metres")
    parser.add_argument("--max-depth", type=float, default=3.0)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    source = open_source(SceneSpec(name="tum_fr3_cabinet", kind="tum"))
    frames = [source.frame(i) for i in range(source.n_frames)]
    config = RegistrationConfig(max_depth=args.max_depth, stride=1)
    clouds = [frame_cloud(f, config, voxel=args.voxel) for f in tqdm(frames, desc="clouds", disable=args.no_progress)]
    truth = Trajectory(np.array([f.timestamp for f in frames]), np.stack([f.pose_gt for f in frames]))
    rows = []
    for method in ("point_to_plane", "colored", "generalized"):
        poses, errors = [truth.poses[0]], []
        for i in tqdm(range(len(frames) - 1), desc=method, disable=args.no_progress):
            true_step = np.linalg.inv(truth.poses[i]) @ truth.poses[i + 1]
            step = register(method, clouds[i + 1], clouds[i], args.distance, true_step)
            errors.append(pose_difference(true_step, step))
            poses.append(poses[-1] @ step)
        err = np.array(errors)
        chained = trajectory_errors(Trajectory(truth.timestamps, np.stack(poses)), truth)
        rows.append({"method": method, "step_err_m_median": np.median(err[:, 0]),
                     "step_err_m_p90": np.percentile(err[:, 0], 90), "step_err_deg_median": np.median(err[:, 1]),
                     "step_err_deg_p90": np.percentile(err[:, 1], 90), "chained_ate_m": chained.ate_rmse_m,
                     "chained_ate_aligned_m": chained.ate_aligned_rmse_m})
    motion = np.array([pose_difference(a, b) for a, b in zip(truth.poses, truth.poses[1:])])
    sys.stdout.write(f"TUM fr3/cabinet, {len(frames)} keyframes; true motion per step: median "
                     f"{np.median(motion[:, 0]):.3f} m, {np.median(motion[:, 1]):.1f} deg (max "
                     f"{motion[:, 0].max():.3f} m, {motion[:, 1].max():.1f} deg). Every step starts from the "
                     f"ground-truth motion; voxel {args.voxel} m, distance {args.distance} m.\n\n"
                     + markdown(pd.DataFrame(rows)) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
