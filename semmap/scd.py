"""``semmap run task=scd``: scene change detection, the RVSU challenge's second task, as one run.

The first scene is mapped, then the second (``scene_after``), each as a whole semantic-SLAM run with the
configured path, sensor, registration and detector, each anchored at its own known start pose, so both maps lie
in one world frame. Their object maps are compared by ``semmap.changes`` with each scene's own frames as the
evidence about the other's objects, and the changes are written as BenchBot's ``object_map_with_states``
results and scored with the SCD variant of OMQ where both ground truths are known.

The run directory holds ``scene_1/`` and ``scene_2/`` (each a complete run directory: map, trajectories,
object map, its own OMQ), then the changes (``results.json``), every candidate with its evidence
(``changes.csv``), the SCD scores and breakdowns, and ``metrics.json`` last. A scene whose run directory already
holds a finished run of the same config is not run again, so a failure in the second scene loses nothing of the
first.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import open3d as o3d
import pandas as pd
from omegaconf import OmegaConf

from semmap import record
from semmap.changes import (ChangeConfig, ChangeMap, ChangeModel, Evidence, box_evidence, detect_changes,
                            unmatched_objects)
from semmap.config import config_dir, group_options, to_schema
from semmap.errors import InputError
from semmap.io.benchbot import load_ground_truths, load_results, write_results
from semmap.io.files import atomic_write_text
from semmap.io.tum import read_tum_trajectory
from semmap.jobs import config_hash, finished
from semmap.evaluation.omq import score_changes
from semmap.evaluation.scd import scene_changes
from semmap.pipeline import PipelineConfig, TaskConfig, open_scene, run, task_details, write_scores
from semmap.sources import FrameSource
from semmap.sources.spec import SceneSpec
from semmap.types import Environment, Frame, ObjectMap

log = logging.getLogger(__name__)

#: The sub-directories the two scenes' runs write into.
SCENE_DIRS = ("scene_1", "scene_2")
#: Every change candidate with its evidence and change probability.
CANDIDATES = "changes.csv"


def second_scene(cfg: PipelineConfig) -> SceneSpec:
    """The scene of the second visit named by ``cfg.scene_after``: ``next`` is a twin's next variant of its
    environment (``miniroom:1`` -> ``miniroom:2``) or a random change pair's second visit; any other value is a
    ``conf/scene`` name. Raises ``InputError`` (field ``scene_after``) for a scene that cannot follow ``cfg.scene``."""
    first = cfg.scene
    if cfg.scene_after == "next":
        if first.kind == "random":
            if first.visit != 1:
                raise InputError(f"scene {first.name}: a random room has a second visit only as a change pair: set "
                                 "scene.visit=1 (its second visit is then scene.visit=2)", field="scene_after")
            return replace(first, visit=2)
        if first.kind != "twin":
            raise InputError(f"scene {first.name} ({first.kind}) has no next scene: name the second one with "
                             "scene_after=<conf/scene name>", field="scene_after")
        name, _, variant = first.environment.partition(":")
        following = f"{name}:{int(variant) + 1}"
        if following not in load_ground_truths():
            raise InputError(f"{first.environment} has no next variant ({following} is not a bundled ground "
                             "truth): name the second scene with scene_after=<conf/scene name>", field="scene_after")
        return replace(first, name=f"{name}_{int(variant) + 1}", environment=following)
    path = config_dir() / "scene" / f"{cfg.scene_after}.yaml"
    if not path.exists():
        raise InputError(f"unknown scene {cfg.scene_after!r}; known: next, {', '.join(group_options('scene'))}",
                         field="scene_after")
    second = to_schema(OmegaConf.load(path), SceneSpec, what="scene_after")
    if first.kind == second.kind == "twin" and first.environment.partition(":")[0] != \
            second.environment.partition(":")[0]:
        raise InputError(f"scene change detection compares two scenes of one environment; {first.name} is "
                         f"{first.environment}, {second.name} is {second.environment}", field="scene_after")
    return second


def _scene_run(cfg: PipelineConfig, out: Path) -> dict[str, Any]:
    """One visit's semantic-SLAM run in ``out``, or the metrics of a finished one of the same config there (the
    config hash a sweep skips jobs by)."""
    digest = config_hash(OmegaConf.structured(cfg))
    done = finished(out, cfg.output.metrics, digest)
    if done is not None:
        log.info("%s holds a finished run of %s; using it", out, cfg.scene.name)
        return done
    return run(cfg, out, extra={"config_hash": digest})


def posed_frames(cfg: PipelineConfig, source: FrameSource, out: Path) -> Iterator[tuple[Frame, np.ndarray]]:
    """Every ``task.changes.evidence_every``-th frame of ``source``, the visit run in ``out``, that registration
    trusted, at its estimated pose."""
    poses = read_tum_trajectory(out / cfg.output.trajectory_est).poses
    log_path = out / cfg.output.registration_log
    trusted = pd.read_csv(log_path)["trusted"].to_numpy(bool) if log_path.exists() else np.ones(len(poses), bool)
    for i in range(0, min(source.n_frames, len(poses)), cfg.task.changes.evidence_every):
        if trusted[i]:
            yield source.frame(i), poses[i]


def visit_configs(cfg: PipelineConfig) -> tuple[PipelineConfig, PipelineConfig]:
    """The semantic-SLAM configs of the two visits of scene change detection run ``cfg`` (the task's own fields
    at their defaults: a visit's run reads none of them, so they do not make it another run)."""
    return tuple(replace(cfg, scene=s, task=TaskConfig(), scene_after=PipelineConfig.scene_after)
                 for s in (cfg.scene, second_scene(cfg)))


def run_visits(cfg: PipelineConfig, out: Path
               ) -> tuple[tuple[PipelineConfig, PipelineConfig], tuple[Path, Path], list[dict[str, Any]]]:
    """Map both visits of ``cfg`` into ``out/scene_1`` and ``out/scene_2`` (a finished one is kept); their configs,
    directories and metrics."""
    configs = visit_configs(cfg)
    dirs = tuple(out / d for d in SCENE_DIRS)
    return configs, dirs, [_scene_run(c, d) for c, d in zip(configs, dirs)]


@dataclass(frozen=True)
class PairEvidence:
    """The two visits' object maps, the indices of the objects each has no counterpart for in the other, and the
    other visit's evidence about them: everything ``detect_changes`` decides from."""

    before: ObjectMap
    after: ObjectMap
    gone: np.ndarray
    new: np.ndarray
    seen_gone: Evidence
    seen_new: Evidence

    def changes(self, config: ChangeConfig, model: ChangeModel | None = None) -> ChangeMap:
        """The change map under ``config`` and ``model`` (None: ``config.model``)."""
        return detect_changes(self.before, self.after, self.seen_gone, self.seen_new, config, model,
                              unmatched=(self.gone, self.new))


def pair_evidence(configs: tuple[PipelineConfig, PipelineConfig], sources: tuple[FrameSource, FrameSource],
                  dirs: tuple[Path, Path]) -> PairEvidence:
    """The object maps of the two visit runs in ``dirs`` and each one's frames' (``sources``) evidence about the
    other's unmatched objects."""
    config = configs[0].task.changes
    before, after = (load_results(d / c.output.results).object_map for c, d in zip(configs, dirs))
    gone, new = unmatched_objects(before, after, config)
    seen_gone = box_evidence(posed_frames(configs[1], sources[1], dirs[1]), before.centroids[gone],
                             before.extents[gone], config)
    seen_new = box_evidence(posed_frames(configs[0], sources[0], dirs[0]), after.centroids[new], after.extents[new],
                            config)
    return PairEvidence(before, after, gone, new, seen_gone, seen_new)


def run_scd(cfg: PipelineConfig, out_dir: str | Path, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run scene change detection into ``out_dir``; returns the metrics also written to ``metrics.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    configs, dirs, scene_metrics = run_visits(cfg, out)
    scenes = tuple(c.scene for c in configs)
    sources = tuple(open_scene(c) for c in configs)
    truths = [source.ground_truth for source in sources]
    environments = [gt.environment if gt is not None else Environment(s.name, 0) for gt, s in zip(truths, scenes)]
    changes = pair_evidence(configs, sources, dirs).changes(cfg.task.changes)
    atomic_write_text(out / CANDIDATES, changes.candidates.to_csv(index=False))
    write_results(out / cfg.output.results, changes.objects, environments, task_details(cfg))
    metrics: dict[str, Any] = {"status": "ok", "task": "scd", "scenes": [s.name for s in scenes],
                               "registration": cfg.registration.method, "detector": cfg.detector.name,
                               "n_changes": len(changes), "n_candidates": len(changes.candidates)}
    for key, m in zip(SCENE_DIRS, scene_metrics):
        metrics[key] = {k: m.get(k) for k in ("scene", "n_frames", "ate_rmse_m", "omq", "n_objects", "frames_per_s")}
    scores = None
    if all(gt is not None for gt in truths):
        scores = score_changes(truths[0], truths[1], changes.objects)
        write_scores(out, cfg.output, scores, environments)
        metrics.update({**{k.lower(): v for k, v in scores.official().items()},
                        "tp": scores.tp, "fp": scores.fp, "fn": scores.fn, "fp_cost": scores.fp_cost,
                        "gt_changes": scores.tp + scores.fn})
    metrics.update({"seconds": round(time.perf_counter() - start, 3), **(extra or {})})
    if cfg.record.enabled:
        _record(cfg, out, configs, dirs, changes, truths, scores)
    atomic_write_text(out / cfg.output.metrics, json.dumps(metrics, indent=2))
    log.info("scd %s -> %s: %d changes reported of %d candidates%s", scenes[0].name, scenes[1].name, len(changes),
             len(changes.candidates), f"; SCD OMQ {metrics['omq']:.4f}" if "omq" in metrics else "")
    return metrics


def _record(cfg: PipelineConfig, out: Path, configs, dirs, changes: ChangeMap, truths, scores) -> None:
    """The SCD recording: both scenes' maps and trajectories, the reported and the true changes."""
    rec = record.open_recording(out / cfg.output.recording, cfg.record,
                                recording_name=f"scd {configs[0].scene.name} -> {configs[1].scene.name}")
    for key, c, d in zip(SCENE_DIRS, configs, dirs):
        cloud = o3d.io.read_point_cloud(str(d / c.output.map))
        record.log_map(rec, np.asarray(cloud.points), np.asarray(cloud.colors), cfg.record, cfg.seed,
                       entity=f"world/{key}/map")
        truth_path = d / c.output.trajectory_gt
        record.log_trajectories(rec, read_tum_trajectory(d / c.output.trajectory_est),
                                read_tum_trajectory(truth_path) if truth_path.exists() else None,
                                entity=f"world/{key}/trajectory")
    truth = scene_changes(*truths) if all(gt is not None for gt in truths) else None
    record.log_changes(rec, changes.objects, truth, None if scores is None else scores.per_object, changes.candidates)
    record.close_recording(rec, out / cfg.output.recording)
