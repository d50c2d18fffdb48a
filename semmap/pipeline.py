"""``semmap run``: frames from a source, registered into the world frame, fused into a map, detected, scored.

The pipeline is incremental: each frame is registered, fused and shown to the detector at once, so memory
stays bounded by the map; batch registration (``multiway``) fuses after its global optimisation. Every
artifact goes into the run directory under the names in ``OutputConfig``; ``metrics.json`` is written last,
so its presence marks a finished run.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import logging
import os
import resource
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import AbstractContextManager, contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import open3d as o3d
import pandas as pd
from tqdm import tqdm

from semmap import record
from semmap.changes import ChangeConfig
from semmap.config import register_schema
from semmap.detection import DetectorConfig, make_detector
from semmap.evaluation.omq import score_map
from semmap.evaluation.trajectory import trajectory_errors
from semmap.faults import FaultConfig, inject
from semmap.io.benchbot import ClassVocabulary, write_results
from semmap.io.files import atomic_write_text
from semmap.io.tum import write_tum_trajectory
from semmap.mapping import MappingConfig, WorldMap
from semmap.record import RecordConfig
from semmap.registration import RegistrationConfig, make_registrar
from semmap.registration.base import Registrar, pose_difference
from semmap.sources import FrameSource, check_scene_kind, open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.cache import FrameCacheConfig
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import SensorConfig
from semmap.types import Environment, Frame, GroundTruthMap, ObjectMap, Scores, Trajectory

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OutputConfig:
    """File names inside the run directory."""

    #: The run's summary: config, timings, ATE, OMQ and its breakdown.
    metrics: str = "metrics.json"
    #: The estimated and the ground-truth trajectories (TUM format, camera-to-world).
    trajectory_est: str = "trajectory_est.txt"
    trajectory_gt: str = "trajectory_gt.txt"
    #: One row per frame: fitness, inlier RMSE, accepted or the fallback taken, time.
    registration_log: str = "registration.csv"
    #: The fused map's points and, for ``mapping=tsdf``, its mesh.
    map: str = "map.ply"
    mesh: str = "mesh.ply"
    #: The object map in BenchBot's results format.
    results: str = "results.json"
    #: OMQ scores, and the per-object and per-class breakdowns.
    scores: str = "scores.json"
    per_object: str = "per_object.csv"
    per_class: str = "per_class.csv"
    #: The Rerun recording.
    recording: str = "recording.rrd"


#: The tasks ``semmap run`` runs: BenchBot's semantic SLAM (one scene) and scene change detection (two visits).
TASKS = ("semantic_slam", "scd")


@dataclass(frozen=True)
class TaskConfig:
    """Which RVSU task the run is: ``semantic_slam`` maps one scene; ``scd`` maps ``scene`` and then
    ``scene_after`` and reports the objects added and removed between them (``semmap.scd``)."""

    #: One of ``TASKS``.
    name: str = "semantic_slam"
    #: ``scd``: how the two visits' object maps are compared (``semmap.changes``).
    changes: ChangeConfig = field(default_factory=ChangeConfig)

    def __post_init__(self) -> None:
        if self.name not in TASKS:
            raise ValueError(f"task.name must be one of {TASKS}, got {self.name!r}")


@dataclass(frozen=True)
class PipelineConfig:
    """Everything ``semmap run`` composes from ``conf/config.yaml``."""

    scene: SceneSpec = field(default_factory=SceneSpec)
    path: PathConfig = field(default_factory=PathConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    #: Rendered frames kept on disk (synthetic scenes), keyed by scene, path, sensor, seed and renderer code.
    frame_cache: FrameCacheConfig = field(default_factory=FrameCacheConfig)
    #: Faults injected on purpose (reliability studies); all off by default.
    fault: FaultConfig = field(default_factory=FaultConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    #: ``task=scd``: the scene of the second visit, a ``conf/scene`` name (``miniroom_2``), or ``next``: a twin's
    #: next variant of its environment, a random change pair's second visit (``scene.visit=1`` -> 2).
    scene_after: str = "next"
    #: Seeds rendering noise and odometry drift (synthetic scenes).
    seed: int = 0
    #: Use at most this many frames (0 = all).
    max_frames: int = 0
    #: Show progress bars.
    progress: bool = True
    #: Skip a job whose run directory holds a finished run of the same config (read by ``semmap.app``).
    resume: bool = True
    #: Run Open3D's OpenMP loops (ICP, FGR, normals) on one thread, so the same config and seed give
    #: byte-identical results whatever the machine's thread count; parallel reductions sum in a varying
    #: order and differ in the last bits, which registration can amplify. ``false`` uses every thread.
    deterministic: bool = True

    def __post_init__(self) -> None:
        check_scene_kind(self.scene)   # SceneSpec cannot: the registry of kinds imports the module defining it


#: ``conf/config.yaml`` starts from this schema, so every field above can be overridden on the command line.
register_schema("pipeline_schema", PipelineConfig)


def openmp_threads(n: int) -> None:
    """Run Open3D's later parallel loops on ``n`` threads.

    Open3D sizes each loop by ``omp_get_max_threads()`` only where ``OMP_NUM_THREADS`` is set, and by the cores
    otherwise, so both are set: this thread's OpenMP count (Open3D links the system libgomp) and the variable.
    """
    os.environ["OMP_NUM_THREADS"] = str(n)
    name = ctypes.util.find_library("gomp") or "libgomp.so.1"
    try:
        ctypes.CDLL(name).omp_set_num_threads(n)
    except OSError as err:
        log.warning("cannot set OpenMP threads (%s); results may differ in the last bits between runs", err)


def peak_rss_mb() -> float:
    """The process's peak resident memory so far, MB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def open_scene(cfg: PipelineConfig) -> FrameSource:
    """The frames ``semmap run`` reads for ``cfg``: its scene, path, sensor, seed and frame budget, through the
    frame cache, with the configured faults injected."""
    return inject(open_source(cfg.scene, cfg.path, cfg.sensor, cfg.seed, cfg.max_frames or None, cfg.frame_cache),
                  cfg.fault)


def run(cfg: PipelineConfig, out_dir: str | Path, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run the pipeline into ``out_dir``; returns the metrics also written to ``metrics.json``.

    ``extra`` entries (the app's config hash) are added to the metrics.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    o3d.utility.random.seed(cfg.seed)  # FGR's tuple test and RANSAC draw from Open3D's global generator
    if cfg.deterministic:
        openmp_threads(1)
    times = dict.fromkeys(("source", "registration", "mapping", "detection", "recording"), 0.0)
    clock = _stopwatch(times)
    with clock("source"):
        source = open_scene(cfg)
    registrar = make_registrar(cfg.registration)
    world = WorldMap(cfg.mapping)
    detector = make_detector(detector_config_for(cfg.detector, source.ground_truth))
    rec = record.open_recording(out / cfg.output.recording, cfg.record,
                                recording_name=f"{cfg.scene.name} {cfg.registration.method} {cfg.detector.name}"
                                ) if cfg.record.enabled else None

    def fuse(frame, pose, trusted=True) -> None:
        if trusted:   # a guessed pose (registration lost, no odometry) would corrupt the map
            with clock("mapping"):
                world.integrate(frame, pose)
            if detector.observes(frame):
                with clock("detection"):
                    detector.observe(frame, pose)
        if rec is not None:
            with clock("recording"):
                record.log_frame(rec, frame, pose, cfg.record)

    def frames() -> Iterator[Frame]:
        for i in tqdm(range(source.n_frames), desc=f"{cfg.scene.name} {cfg.registration.method}", unit="frame",
                      disable=not cfg.progress):
            with clock("source"):
                frame = source.frame(i)
            if i == 0:
                detector.check(frame)   # before any registration: a detector that cannot read the frames fails now
            yield frame

    start = time.perf_counter()
    registered = register(registrar, frames(), fuse)
    times["registration"] += registered.seconds
    poses = registered.poses
    # the trajectories first: a later stage's failure must not lose a registration that took minutes
    estimated = registered.estimated()
    write_tum_trajectory(out / cfg.output.trajectory_est, estimated, header=f"{cfg.registration.method} estimate")
    metrics: dict[str, Any] = {"status": "ok", "scene": cfg.scene.name, "registration": cfg.registration.method,
                               "detector": cfg.detector.name, "n_frames": source.n_frames}
    if detector.masks is not None:
        metrics["masks"] = detector.masks
    truth = registered.truth()
    if truth is not None:
        write_tum_trajectory(out / cfg.output.trajectory_gt, truth, header="ground truth")
        metrics.update(trajectory_errors(estimated, truth).as_dict())
    atomic_write_text(out / cfg.output.registration_log,
                      registration_log(registrar.reports, poses, truth).to_csv(index=False))
    fuse_deferred(registrar, registered, fuse)
    elapsed = time.perf_counter() - start
    with clock("save"):   # the map before detection, for the same reason
        world.save(out / cfg.output.map, out / cfg.output.mesh if cfg.mapping.tsdf else None)

    with clock("detection"):
        objects = detector.detect(world)
    gt = source.ground_truth
    environment = gt.environment if gt is not None else Environment(cfg.scene.name, 0)
    write_results(out / cfg.output.results, objects, environment, task_details(cfg))
    scores = None
    if gt is not None:
        with clock("evaluation"):
            scores = score_map(gt, objects, ClassVocabulary.from_ground_truths([gt]))
        write_scores(out, cfg.output, scores, environment)
        metrics.update({**{k.lower(): v for k, v in scores.official().items()},
                        "tp": scores.tp, "fp": scores.fp, "fn": scores.fn, "fp_cost": scores.fp_cost})
    metrics["n_objects"] = len(objects)
    if rec is not None:
        with clock("recording"):
            _log_results(rec, cfg, world, estimated, truth, objects, gt, scores)
            record.close_recording(rec, out / cfg.output.recording)
    metrics.update({
        "frames_per_s": source.n_frames / elapsed if elapsed > 0 else 0.0,
        "registration_failures": registrar.failures,
        "registration_jumps": registrar.jumps,
        "frames_not_fused": registrar.untrusted,
        "loop_closures": getattr(registrar, "loop_closures", 0),
        "map_voxels": world.n_voxels,
        "map_mb": world.nbytes / 2**20,
        "peak_rss_mb": peak_rss_mb(),
        "seconds": {k: round(v, 3) for k, v in times.items()},
        **(extra or {}),
    })
    atomic_write_text(out / cfg.output.metrics, json.dumps(metrics, indent=2))
    _log_summary(cfg, metrics, out)
    return metrics


@dataclass(frozen=True)
class Registration:
    """A frame stream registered in order (``register``): the final poses, the poses each step streamed, the
    step times, and a batch variant's frames kept for fusing after its global optimisation."""

    stamps: np.ndarray
    #: The final poses (N, 4, 4): ``Registrar.finish``'s, which a batch variant revises.
    poses: np.ndarray
    #: The poses as each step returned them, before ``finish``: what a batch variant's optimisation changed.
    streamed: np.ndarray
    #: The frames' ground-truth poses (N, 4, 4), or None where a frame has none.
    true_poses: np.ndarray | None
    #: Seconds of each ``Registrar.step``, and of ``Registrar.finish``.
    step_seconds: np.ndarray
    finish_seconds: float
    #: A batch variant's frames, fused after ``finish`` (``fuse_deferred``); empty for an incremental one.
    deferred: list[Frame]

    @property
    def seconds(self) -> float:
        """The registration's own time: every step and ``finish``."""
        return float(self.step_seconds.sum()) + self.finish_seconds

    def estimated(self) -> Trajectory:
        return Trajectory(self.stamps, self.poses)

    def truth(self) -> Trajectory | None:
        return None if self.true_poses is None else Trajectory(self.stamps, self.true_poses)


def register(registrar: Registrar, frames: Iterable[Frame],
             fuse: Callable[[Frame, np.ndarray, bool], None] | None = None) -> Registration:
    """Register ``frames`` in order, as ``semmap run`` does; each step's pose is handed to ``fuse(frame, pose,
    trusted)`` at once, unless the variant is a batch one, whose frames wait in ``Registration.deferred``.

    The loop is the pipeline's and the registration bench's alike, so the bench measures what ``semmap run``
    runs; ``fuse`` (the map and the detector in the pipeline) is not part of the step times.
    """
    stamps, truth, seconds, deferred = [], [], [], []
    for frame in frames:
        start = time.perf_counter()
        report = registrar.step(frame)
        seconds.append(time.perf_counter() - start)
        stamps.append(frame.timestamp)
        truth.append(frame.pose_gt)
        if registrar.batch:
            deferred.append(frame)
        elif fuse is not None:
            fuse(frame, report.pose, report.trusted)
    streamed = np.array(registrar.poses).reshape(-1, 4, 4)
    start = time.perf_counter()
    poses = registrar.finish()
    finish_seconds = time.perf_counter() - start
    known = bool(truth) and all(p is not None for p in truth)
    return Registration(np.array(stamps), poses, streamed, np.array(truth) if known else None, np.array(seconds),
                        finish_seconds, deferred)


def fuse_deferred(registrar: Registrar, registered: Registration,
                  fuse: Callable[[Frame, np.ndarray, bool], None]) -> None:
    """Fuse a batch variant's frames at their final poses (those ``Registrar.fit_to_fuse`` trusts); the
    frames are released as they go."""
    for frame, pose, fit in zip(registered.deferred, registered.poses, registrar.fit_to_fuse()):
        fuse(frame, pose, fit)
    registered.deferred.clear()


def registration_log(reports, poses: np.ndarray, truth: Trajectory | None) -> pd.DataFrame:
    """One row per frame: the step's report and, with ground truth, the final pose's error and the step's own.

    ``error_m``/``error_deg`` (the final pose against ground truth, anchored as the ATE is) show where drift
    entered the trajectory; ``step_error_m``/``step_error_deg`` (this frame's motion against the true motion
    since the previous frame) show which steps put it there.
    """
    table = pd.DataFrame([{k: v for k, v in asdict(r).items() if k != "pose"} for r in reports])
    if truth is not None:   # one report and one final pose per frame
        table[["error_m", "error_deg"]] = [pose_difference(t, p) for t, p in zip(truth.poses, poses)]
        steps = [(0.0, 0.0)] + [pose_difference(np.linalg.inv(truth.poses[i - 1]) @ truth.poses[i],
                                                np.linalg.inv(poses[i - 1]) @ poses[i]) for i in range(1, len(poses))]
        table[["step_error_m", "step_error_deg"]] = steps
    return table


def _stopwatch(times: dict[str, float]) -> Callable[[str], AbstractContextManager[None]]:
    """``with clock("stage"):`` adds the block's wall time to ``times["stage"]``."""

    @contextmanager
    def clock(stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            times[stage] = times.get(stage, 0.0) + time.perf_counter() - start

    return clock


def task_details(cfg: PipelineConfig) -> dict[str, Any]:
    """The BenchBot task this run corresponds to: semantic SLAM or scene change detection, active or passive,
    with or without GT poses."""
    mode = "passive" if cfg.path.kind == "passive" else "active"
    poses = "ground_truth" if cfg.registration.method == "gt" else "dead_reckoning"
    if cfg.task.name == "scd":
        return {"name": f"scd:{mode}:{poses}", "results_format": "object_map_with_states", "scene_count": 2}
    return {"name": f"semantic_slam:{mode}:{poses}", "results_format": "object_map"}


def detector_config_for(config: DetectorConfig, ground_truth: GroundTruthMap | None) -> DetectorConfig:
    """The detector's config for a scene: a class prior from BenchBot's ground truths leaves out the scene's own
    (unless ``class_prior_exclude`` names another), so the map is never scored with its own class counts."""
    if config.class_prior == "none" or ground_truth is None or config.class_prior_exclude:
        return config
    return replace(config, class_prior_exclude=ground_truth.environment.key)


def write_scores(out: Path, names: OutputConfig, scores: Scores, environment: Environment | list[Environment]) -> None:
    """``scores.json`` as ``semmap eval --json`` writes it, and the per-object and per-class CSVs; scene change
    detection names both scenes' environments."""
    environments = environment if isinstance(environment, list) else [environment]
    doc = {"environment_details": [e.details or {"name": e.name, "variant": e.variant} for e in environments],
           "scores": scores.official(),
           "counts": {"TP": scores.tp, "FP": scores.fp, "FN": scores.fn, "fp_cost": scores.fp_cost}}
    atomic_write_text(out / names.scores, json.dumps(doc, indent=2))
    atomic_write_text(out / names.per_object, scores.per_object.to_csv(index=False))
    atomic_write_text(out / names.per_class, scores.per_class.to_csv(index=False))


def _log_results(rec, cfg: PipelineConfig, world: WorldMap, estimated: Trajectory, truth: Trajectory | None,
                 objects: ObjectMap, gt, scores: Scores | None) -> None:
    record.log_trajectories(rec, estimated, truth)
    points, colors = world.points()
    record.log_map(rec, points, colors, cfg.record, seed=cfg.seed)
    record.log_objects(rec, objects, gt, None if scores is None else scores.per_object)


def _log_summary(cfg: PipelineConfig, metrics: dict[str, Any], out: Path) -> None:
    stages = ", ".join(f"{k} {v:.1f} s" for k, v in metrics["seconds"].items())
    masks = f" ({metrics['masks']} masks)" if "masks" in metrics else ""
    log.info("%s / %s / %s%s: %d frames at %.1f frames/s; %d registration failures (%d jumps, %d frames not fused); "
             "ATE %s m; OMQ %s (%s objects)", cfg.scene.name, cfg.registration.method, cfg.detector.name, masks,
             metrics["n_frames"], metrics["frames_per_s"], metrics["registration_failures"],
             metrics["registration_jumps"], metrics["frames_not_fused"], _fmt(metrics.get("ate_rmse_m")),
             _fmt(metrics.get("omq")), metrics["n_objects"])
    log.info("time per stage: %s", stages)
    log.info("outputs in %s", out)


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4f}"
