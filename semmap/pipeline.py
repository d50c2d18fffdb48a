"""``semmap run``: frames from a source, registered into the world frame, fused into a map, scored.

The pipeline is incremental: each frame is registered and (for incremental registration) fused at once, so
memory stays bounded by the map; batch registration (``multiway``) fuses after its global optimisation.
Every artifact goes into the run directory under the names in ``OutputConfig``.
"""

from __future__ import annotations

import json
import logging
import resource
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from semmap.evaluation.trajectory import trajectory_errors
from semmap.io.files import atomic_write_text
from semmap.io.tum import write_tum_trajectory
from semmap.mapping import MappingConfig, WorldMap
from semmap.registration import RegistrationConfig, make_registrar
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import SensorConfig
from semmap.types import Trajectory

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OutputConfig:
    """File names inside the run directory."""

    metrics: str = "metrics.json"
    trajectory_est: str = "trajectory_est.txt"
    trajectory_gt: str = "trajectory_gt.txt"
    registration_log: str = "registration.csv"
    map: str = "map.ply"
    mesh: str = "mesh.ply"


@dataclass(frozen=True)
class PipelineConfig:
    """Everything ``semmap run`` composes from ``conf/config.yaml``."""

    scene: SceneSpec = field(default_factory=SceneSpec)
    path: PathConfig = field(default_factory=PathConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    #: Seeds rendering noise and odometry drift (synthetic scenes).
    seed: int = 0
    #: Use at most this many frames (0 = all).
    max_frames: int = 0
    #: Show progress bars.
    progress: bool = True


def peak_rss_mb() -> float:
    """The process's peak resident memory so far, MB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run(cfg: PipelineConfig, out_dir: str | Path) -> dict[str, Any]:
    """Run the pipeline into ``out_dir``; returns the metrics also written to ``metrics.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {"source": 0.0, "registration": 0.0, "mapping": 0.0}
    t0 = time.perf_counter()
    source = open_source(cfg.scene, cfg.path, cfg.sensor, cfg.seed, cfg.max_frames or None)
    times["source"] += time.perf_counter() - t0
    registrar = make_registrar(cfg.registration)
    world = WorldMap(cfg.mapping)
    stamps, gt_poses, kept = [], [], []
    start = time.perf_counter()
    for i in tqdm(range(source.n_frames), desc=f"{cfg.scene.name} {cfg.registration.method}", unit="frame",
                  disable=not cfg.progress):
        t = time.perf_counter()
        frame = source.frame(i)
        times["source"] += time.perf_counter() - t
        t = time.perf_counter()
        report = registrar.step(frame)
        times["registration"] += time.perf_counter() - t
        stamps.append(frame.timestamp)
        gt_poses.append(frame.pose_gt)
        if registrar.batch:
            kept.append(frame)
        else:
            t = time.perf_counter()
            world.integrate(frame, report.pose)
            times["mapping"] += time.perf_counter() - t
    t = time.perf_counter()
    poses = registrar.finish()
    times["registration"] += time.perf_counter() - t
    if registrar.batch:
        t = time.perf_counter()
        for frame, pose in zip(kept, poses):
            world.integrate(frame, pose)
        times["mapping"] += time.perf_counter() - t
    elapsed = time.perf_counter() - start

    estimated = Trajectory(np.array(stamps), poses)
    write_tum_trajectory(out / cfg.output.trajectory_est, estimated, header=f"{cfg.registration.method} estimate")
    metrics: dict[str, Any] = {"scene": cfg.scene.name, "registration": cfg.registration.method,
                               "n_frames": source.n_frames}
    if all(p is not None for p in gt_poses) and gt_poses:
        truth = Trajectory(np.array(stamps), np.array(gt_poses))
        write_tum_trajectory(out / cfg.output.trajectory_gt, truth, header="ground truth")
        metrics.update(trajectory_errors(estimated, truth).as_dict())
    pd.DataFrame([{k: v for k, v in asdict(r).items() if k != "pose"} for r in registrar.reports]).to_csv(
        out / cfg.output.registration_log, index=False)
    t = time.perf_counter()
    world.save(out / cfg.output.map, out / cfg.output.mesh if cfg.mapping.tsdf else None)
    times["save"] = time.perf_counter() - t
    metrics.update({
        "frames_per_s": source.n_frames / elapsed if elapsed > 0 else 0.0,
        "registration_failures": registrar.failures,
        "loop_closures": getattr(registrar, "loop_closures", 0),
        "map_voxels": world.n_voxels,
        "map_mb": world.nbytes / 2**20,
        "peak_rss_mb": peak_rss_mb(),
        "seconds": {k: round(v, 3) for k, v in times.items()},
    })
    atomic_write_text(out / cfg.output.metrics, json.dumps(metrics, indent=2))
    log.info("%s / %s: %d frames at %.1f frames/s, %d registration failures; ATE %s m; outputs in %s",
             cfg.scene.name, cfg.registration.method, source.n_frames, metrics["frames_per_s"],
             metrics["registration_failures"], _fmt(metrics.get("ate_rmse_m")), out)
    return metrics


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4f}"
