"""Benchmark: every registration variant side by side on the twin miniroom:1 and on the real TUM cabinet.

``python experiments/bench_registration.py [--frames 300] [--methods ...]`` (``make bench`` runs the defaults).
For the twin (active path, Kinect-like noise on, 640x480) the frames are rendered once and every variant runs
on the same frames: ATE (anchored and aligned), RPE, guard failures, frames/s, and the time per frame over
frames 270-300 divided by that over frames 30-60 (cost flat = about 1). Then the 58 real TUM fr3/cabinet
keyframes, each method under the ``sparse_keyframes`` preset (``--tum-presets``). Each twin also gets a ceiling
row: the true motion at every step except those into or out of a frame without depth to register, which take
the odometry's (``incremental_ceiling``), the best any incremental variant can do without relocalising. Each
row's registration settings are composed as ``semmap run scene=... registration=METHOD`` composes them
(``--ablate`` adds rows under other settings), and each variant runs through the pipeline's own loop
(``semmap.pipeline.register``), nothing fused. The variants that revise their poses at the end (``online``'s
pose graph, ``multiway``) also get the ATE of the poses they streamed before (``ate_streamed_m``): what the
graph changed. The targets are printed beside the measured values. Threads as in ``semmap run``: Open3D's OpenMP
loops on one (``deterministic=true``), small_gicp's per-point work on ``registration.online.threads`` (by default
OpenMP's as the process started), in ``online`` and in the small_gicp backend rows alike.

Open3D's FGR draws its tuple test from Open3D's global random generator, unseeded a different draw in every
process. Before each variant the bench seeds it as ``semmap run`` does (``seed``, 0 by default), so a row is
what ``semmap run ... registration=METHOD`` gives on the same frames. ``--seeds 0 1 2`` runs the variants that
use FGR (``fgr_seed``, ``fgr``, ``fgr_icp``) once per seed on the same frames and adds their mean and range: one
300-frame FGR trajectory is one draw, and its ATE moves by centimetres from one seed to the next. So does every
variant whose planes RANSAC fits (``registration.clouds.snap_planes``, ``registration.anchor.level_initial_pose``:
the TUM scene's): on the TUM keyframes one draw decides whether ``icp`` keeps its track.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import pandas as pd
import small_gicp

from semmap.config import compose_config
from semmap.evaluation.trajectory import trajectory_errors
from semmap.pipeline import PipelineConfig, openmp_threads, register
from semmap.registration import ESTIMATORS, RegistrationConfig, make_registrar
from semmap.registration.clouds import MIN_POINTS, frame_cloud, registration_points
from semmap.registration.online import per_point_threads
from semmap.reports import checkout_commit
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.paths import PathConfig
from semmap.tables import markdown
from semmap.types import Trajectory

log = logging.getLogger("bench_registration")

#: The variants whose results depend on Open3D's random generator (FGR's tuple test).
RANDOM_METHODS = ("fgr_seed", "fgr", "fgr_icp")


def registration_config(scene: str, method: str, overrides: list[str]) -> RegistrationConfig:
    """The registration settings ``semmap run scene=SCENE registration=METHOD OVERRIDES...`` runs with."""
    return compose_config("config", [f"scene={scene}", f"registration={method}", *overrides],
                          PipelineConfig).registration


def evaluate(config: RegistrationConfig, frames, times_window: bool, seed: int) -> dict:
    """One variant on ``frames`` through the pipeline's own loop (``semmap.pipeline.register``, nothing fused):
    its trajectory errors, guard failures, frames/s and, with ``times_window``, the cost growth."""
    o3d.utility.random.seed(seed)   # as semmap run seeds it
    registrar = make_registrar(config)
    registered = register(registrar, frames)
    truth = registered.truth()
    err = trajectory_errors(registered.estimated(), truth)
    row = {"method": config.method, "seed": seed, "frames": len(frames),
           **{k: v for k, v in err.as_dict().items() if k != "n_poses"},
           "failures": registrar.failures, "loop_closures": getattr(registrar, "loop_closures", 0),
           "loop_checks": getattr(registrar, "loop_checks", np.nan),
           "frames_per_s": len(frames) / registered.seconds}
    if registrar.batch:   # the streamed poses before finish() revised them: what the pose graph changed
        row["ate_streamed_m"] = trajectory_errors(Trajectory(registered.stamps, registered.streamed), truth).ate_rmse_m
    if times_window and len(frames) >= 300:
        per_frame = registered.step_seconds
        row["cost_ratio_270_300_vs_30_60"] = float(np.mean(per_frame[270:300]) / np.mean(per_frame[30:60]))
    return row


def incremental_ceiling(frames, config: RegistrationConfig) -> tuple[np.ndarray, int]:
    """The poses of an incremental registration exact wherever it can register, and how many frames it cannot.

    Each step takes the true motion, except a step into or out of a frame whose registration cloud holds fewer
    than ``MIN_POINTS`` points (a wall closer than the sensor's range fills the view), which takes the
    odometry's, as every guarded variant does there. No incremental variant beats it without relocalising after
    such a frame: the odometry's error over the blind steps stays in the trajectory (only a loop closure, as in
    ``multiway``, removes it).
    """
    blind = np.array([len(frame_cloud(f, config.clouds).points) < MIN_POINTS for f in frames])
    poses = [np.asarray(frames[0].pose_gt, float)]
    for i in range(1, len(frames)):
        a, b = (frames[i - 1].pose_odom, frames[i].pose_odom) if blind[i - 1] or blind[i] else (
            frames[i - 1].pose_gt, frames[i].pose_gt)
        poses.append(poses[-1] @ np.linalg.inv(a) @ b)
    return np.array(poses), int(blind.sum())


def ceiling_row(frames, config: RegistrationConfig) -> dict:
    """``incremental_ceiling``'s trajectory errors as a bench row."""
    poses, blind = incremental_ceiling(frames, config)
    stamps = np.array([f.timestamp for f in frames])
    err = trajectory_errors(Trajectory(stamps, poses), Trajectory(stamps, np.array([f.pose_gt for f in frames])))
    return {"method": "ceiling: true steps, odometry's at blind frames", "seed": 0, "frames": len(frames),
            **{k: v for k, v in err.as_dict().items() if k != "n_poses"}, "failures": blind}


def backend_rows(frames, config: RegistrationConfig) -> list[dict]:
    """The tracking backends side by side on the same frames, each from the odometry prior, nothing fused.

    Each frame's points are taken as ``online`` takes them (``clouds.stride``, ``average_blocks``, ``max_depth`` as
    configured), its cloud is prepared by the backend's own functions (``clouds.voxel_size``) and registered from
    the odometry prior: small_gicp's VGICP against its incremental Gaussian voxel map (the ``online`` tracker's
    model, leaf as ``registration.online.model_leaves[-1]``) and its GICP frame to frame; Open3D's tensor
    point-to-plane ICP and its legacy point-to-plane ICP, frame to frame. No guard, no
    odometry fusion: the rows compare what each backend costs and how well it registers, not a variant.
    """
    voxel = config.clouds.voxel_size
    distance = config.clouds.distance_voxels * voxel
    leaf = config.online.model_leaves[-1] * voxel
    threads = per_point_threads(config.online)

    def preprocess(points):
        """What ``small_gicp.preprocess_points`` does, prepared as ``online`` prepares its clouds: down-sampled by
        ``voxelgrid_sampling`` on one thread (the parallel one keeps other points from run to run), trees and
        covariances on ``online``'s threads."""
        cloud = small_gicp.voxelgrid_sampling(points, voxel)
        tree = small_gicp.KdTree(cloud, num_threads=threads)
        small_gicp.estimate_covariances(cloud, tree, config.online.neighbours, num_threads=threads)
        return cloud, tree
    t_reg = o3d.t.pipelines.registration
    legacy = o3d.pipelines.registration

    def camera_points(frame):
        return registration_points(frame, config.clouds)

    def vgicp_model():
        model = small_gicp.GaussianVoxelMap(leaf)
        model.set_lru(horizon=config.online.model_horizon, clear_cycle=10)

        def step(points, prior, previous):
            cloud, _ = preprocess(points)
            pose = prior if not len(model) else np.asarray(small_gicp.align(
                model, cloud, prior, max_correspondence_distance=config.clouds.distance_voxels * leaf,
                max_iterations=config.online.iterations).T_target_source)
            model.insert(cloud, pose)
            return pose, None
        return step

    def gicp_frame():
        def step(points, prior, previous):
            cloud, tree = preprocess(points)
            if previous is None:
                return prior, (cloud, tree)
            (target, target_tree), last = previous
            init = np.linalg.inv(last) @ prior
            result = small_gicp.align(target, cloud, target_tree, init, registration_type="GICP",
                                      max_correspondence_distance=distance, max_iterations=config.online.iterations)
            return last @ np.asarray(result.T_target_source), (cloud, tree)
        return step

    def tensor_frame():
        def step(points, prior, previous):
            pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(points.astype(np.float32))).voxel_down_sample(voxel)
            pcd.estimate_normals(max_nn=30, radius=2.5 * voxel)
            if previous is None:
                return prior, pcd
            target, last = previous
            result = t_reg.icp(pcd, target, distance, o3d.core.Tensor(np.linalg.inv(last) @ prior),
                               t_reg.TransformationEstimationPointToPlane(),
                               t_reg.ICPConvergenceCriteria(max_iteration=config.icp.iterations))
            return last @ result.transformation.numpy(), pcd
        return step

    def legacy_frame():
        def step(points, prior, previous):
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).voxel_down_sample(voxel)
            pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel, max_nn=30))
            if previous is None:
                return prior, pcd
            target, last = previous
            result = legacy.registration_icp(pcd, target, distance, np.linalg.inv(last) @ prior,
                                             legacy.TransformationEstimationPointToPlane(),
                                             legacy.ICPConvergenceCriteria(max_iteration=config.icp.iterations))
            return last @ np.asarray(result.transformation), pcd
        return step

    backends = {"small_gicp VGICP, frame to model": vgicp_model, "small_gicp GICP, frame to frame": gicp_frame,
                "Open3D tensor point-to-plane ICP, frame to frame": tensor_frame,
                "Open3D legacy point-to-plane ICP, frame to frame": legacy_frame}
    stamps = np.array([f.timestamp for f in frames])
    truth = Trajectory(stamps, np.array([f.pose_gt for f in frames]))
    points = [camera_points(f) for f in frames]   # back-projection is shared: not part of any backend's time
    rows = []
    for name, make in backends.items():
        step, poses, previous = make(), [], None
        start = time.perf_counter()
        for i, frame in enumerate(frames):
            prior = (np.asarray(frame.pose_gt, float) if i == 0 else
                     poses[-1] @ np.linalg.inv(frames[i - 1].pose_odom) @ frame.pose_odom)
            if len(points[i]) < MIN_POINTS:
                poses.append(prior)   # blind: the odometry carries the step, as every variant does
                continue
            pose, state = step(points[i], prior, previous)
            poses.append(pose)
            previous = None if state is None else (state, pose)
        elapsed = time.perf_counter() - start
        err = trajectory_errors(Trajectory(stamps, np.array(poses)), truth)
        rows.append({"method": f"backend: {name}", "seed": 0, "frames": len(frames),
                     **{k: v for k, v in err.as_dict().items() if k != "n_poses"},
                     "frames_per_s": len(frames) / elapsed})
    return rows


def with_reference_ratio(table: pd.DataFrame) -> pd.DataFrame:
    """Each row's time per frame over that of small_gicp's frame-to-model tracker on the same frames (the same
    scene and frames seed)."""
    keys = [key for key in ("scene", "frames_seed") if key in table]
    reference = table.loc[table["method"] == "backend: small_gicp VGICP, frame to model", [*keys, "frames_per_s"]]
    matched = table[keys].merge(reference.rename(columns={"frames_per_s": "reference"}), on=keys, how="left")
    return table.assign(time_vs_small_gicp=matched["reference"].to_numpy() / table["frames_per_s"])


def twin_kind(scene: str) -> str:
    """``twin house_3`` -> ``house``: the kind of twin a row's scene is (BenchBot's environment name)."""
    return scene.removeprefix("twin ").rsplit("_", 1)[0]


def twin_means(twins: pd.DataFrame, seed: int) -> list[pd.DataFrame]:
    """Per kind of twin (minirooms, houses) with more than one draw: each variant's mean over its twins and frame
    draws (the rows of Open3D's generator seeded with ``seed``), as the targets are stated per kind."""
    first = twins[twins["seed"] == seed]
    keys = ["method", "settings"] if "settings" in first else ["method"]
    means = []
    for kind, rows in first.groupby(first["scene"].map(twin_kind), sort=False):
        n_twins = rows["scene"].nunique()
        n_draws = rows["frames_seed"].nunique() if "frames_seed" in rows else 1
        if n_twins * n_draws < 2:
            continue
        draws = f" x {n_draws} frame draws" if n_draws > 1 else ""
        mean = rows.groupby(keys, sort=False, dropna=False).mean(numeric_only=True).reset_index()
        means.append(mean.assign(scene=f"mean of {n_twins} {kind} twins{draws} (seed {seed})").drop(
            columns=["frames_seed"], errors="ignore"))
    return means


#: The columns ``--csv`` writes (the report's tables): the frame count is in the report's command.
REPORT_COLUMNS = ("scene", "frames_seed", "method", "settings", "seed", "ate_rmse_m", "ate_aligned_rmse_m",
                  "ate_streamed_m", "rpe_trans_m", "rpe_rot_deg", "failures", "loop_closures", "loop_checks",
                  "frames_per_s", "cost_ratio_270_300_vs_30_60", "time_vs_small_gicp")


def report_columns(table: pd.DataFrame) -> pd.DataFrame:
    """The bench's table as ``--csv`` writes it: ``REPORT_COLUMNS`` that it has, in that order."""
    return table[[c for c in REPORT_COLUMNS if c in table.columns]]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--methods", nargs="*", default=list(ESTIMATORS))
    parser.add_argument("--twins", nargs="*", default=["miniroom_1"],
                        help="twin scenes to run (one 300-frame trajectory's ATE moves by centimetres with tiny "
                             "numerical differences: compare variants over several)")
    parser.add_argument("--only", choices=("twin", "tum"), help="run only the twins or only the TUM cabinet")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0],
                        help="seeds of Open3D's generator for the variants it decides (" + ", ".join(RANDOM_METHODS)
                             + ", and any that fits planes by RANSAC), each run on the same frames; the others "
                             "run with the first")
    parser.add_argument("--frame-seeds", nargs="+", type=int, default=[0],
                        help="twins: render each twin's frames with each of these seeds (the sensor's noise and the "
                             "odometry's drift are drawn anew, the path is the same) and run every variant on each "
                             "draw; the mean rows then average over all draws")
    parser.add_argument("--set", dest="overrides", nargs="+", default=[], metavar="KEY=VALUE",
                        help="Hydra overrides for every run, e.g. --set registration.clouds.max_depth=5 "
                             "frame_cache.max_gb=40")
    parser.add_argument("--ablate", nargs="+", default=[], metavar="KEY=VALUE;KEY=VALUE",
                        help="also run every method with each of these settings (overrides joined by ';', on top of "
                             "--set and, on the TUM cabinet, of each preset), each row labelled with its settings; "
                             "e.g. --ablate 'registration.clouds.max_depth=3.0'")
    parser.add_argument("--backends", nargs="*", default=["miniroom_1"],
                        help="twins on which the tracking backends also run side by side (about 3 minutes a twin)")
    parser.add_argument("--tum-presets", nargs="+", default=["sparse_keyframes"], metavar="PRESET",
                        help="TUM cabinet: each method under these registration presets (conf/registration/; '' for "
                             "the method's own settings)")
    parser.add_argument("--csv", help="also write the table to this CSV file")
    args = parser.parse_args(argv)
    commit = checkout_commit(Path(__file__).resolve().parents[1])   # the code that runs, before any edit
    openmp_threads(1)   # Open3D's OpenMP loops on one thread, as semmap run's deterministic=true runs them
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("semmap.registration.multiway").setLevel(logging.WARNING)
    rows = []
    if args.only != "tum":
        for twin in args.twins:
            twin_config = compose_config("config", [f"scene={twin}", *args.overrides], PipelineConfig)
            for frame_seed in args.frame_seeds:
                source = open_source(twin_config.scene, PathConfig(max_frames=args.frames), seed=frame_seed,
                                     cache=twin_config.frame_cache)
                log.info("rendering %d frames of the twin %s (frames seed %d)", source.n_frames, twin, frame_seed)
                frames = [source.frame(i) for i in range(source.n_frames)]
                label = {"scene": f"twin {twin}", "frames_seed": frame_seed}
                if all(f.pose_odom is not None for f in frames):
                    rows.append({**label, **ceiling_row(frames, registration_config(twin, "icp", args.overrides))})
                if twin in args.backends:
                    log.info("twin %s: tracking backends", twin)
                    rows += [{**label, **row}
                             for row in backend_rows(frames, registration_config(twin, "online", args.overrides))]
                for method in args.methods:
                    for settings in ("", *args.ablate):
                        config = registration_config(twin, method,
                                                     args.overrides + [s for s in settings.split(";") if s])
                        for seed in seeds_of(config, args.seeds):
                            log.info("twin %s (frames seed %d): %s %s(seed %d)", twin, frame_seed, method,
                                     settings and settings + " ", seed)
                            rows.append({**label, "settings": settings or "as configured",
                                         **evaluate(config, frames, True, seed)})
    if args.only != "twin":
        tum = open_source(SceneSpec(name="tum_fr3_cabinet", kind="tum"))
        tum_frames = [tum.frame(i) for i in range(tum.n_frames)]
        for method in args.methods:
            if method == "dead_reckoning":
                continue  # TUM has no odometry
            for preset in args.tum_presets:
                for settings in ("", *args.ablate):
                    config = registration_config("tum_fr3_cabinet", preset or method,
                                                 [*([f"registration.method={method}"] if preset else []),
                                                  *args.overrides, *[s for s in settings.split(";") if s]])
                    label = "; ".join(part for part in (preset, settings) if part) or "as configured"
                    for seed in seeds_of(config, args.seeds):
                        log.info("TUM fr3/cabinet: %s %s(seed %d)", method, label + " ", seed)
                        rows.append({"scene": "TUM fr3/cabinet", "settings": label,
                                     **evaluate(config, tum_frames, False, seed)})
    table = with_reference_ratio(pd.DataFrame(rows)) if rows else pd.DataFrame(rows)
    twins = table[table["scene"].str.startswith("twin")] if rows else table
    if len(twins):
        table = pd.concat([table, *twin_means(twins, args.seeds[0])], ignore_index=True)
    if len(args.seeds) > 1 and rows:
        spread = seed_spread(table[~table["scene"].str.startswith("mean")])
        sys.stdout.write(f"ATE of the variants with random draws over seeds {' '.join(map(str, args.seeds))} "
                         "(same frames)\n" + markdown(spread, digits=4) + "\n\n")
    sys.stdout.write(f"Registration variants {' '.join(args.overrides)} (targets: online >= 30 frames/s, ATE <= 0.03 m "
                     "each miniroom and <= 0.02 m their mean, <= 0.20 m each house and <= 0.10 m their mean; icp >= 60 "
                     "frames/s; fgr_icp >= 15 frames/s and <= 0.05 m mean; cost ratio <= 1.3 for incremental "
                     "variants)\n"
                     + markdown(table, digits=4) + "\n")
    if args.csv:
        report_columns(table).assign(commit=commit).to_csv(args.csv, index=False)
    return 0


def seeds_of(config: RegistrationConfig, seeds: list[int]) -> list[int]:
    """The seeds a variant runs with: all of them where Open3D's generator decides results (the FGR variants,
    and any variant whose clouds' planes are fitted by RANSAC: ``clouds.snap_planes``,
    ``anchor.level_initial_pose``), the first for the deterministic ones."""
    random = (config.method in RANDOM_METHODS or config.clouds.snap_planes > 0
              or config.anchor.level_initial_pose)
    return list(seeds) if random else list(seeds[:1])


def seed_spread(table: pd.DataFrame) -> pd.DataFrame:
    """Per scene and variant run with several seeds: the ATE's mean, min and max over them, and the failures' mean."""
    keys = ["scene", "frames_seed", "method"] if "frames_seed" in table else ["scene", "method"]
    spread = table.groupby(keys, sort=False, dropna=False).agg(
        seeds=("seed", "size"), ate_mean_m=("ate_rmse_m", "mean"), ate_min_m=("ate_rmse_m", "min"),
        ate_max_m=("ate_rmse_m", "max"), ate_aligned_mean_m=("ate_aligned_rmse_m", "mean"),
        failures_mean=("failures", "mean")).reset_index()
    return spread[spread["seeds"] > 1].reset_index(drop=True)


if __name__ == "__main__":
    raise SystemExit(main())
