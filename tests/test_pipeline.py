"""`semmap run` as a user runs it: one command, a run directory with config, metrics, trajectories, map, object
map, scores, tables and a Rerun recording; sweeps that survive failing jobs and resume."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import open3d as o3d
import pandas as pd
import pytest
import yaml

from semmap.cli import main as semmap_main
from semmap.io.benchbot import load_results
from semmap.io.tum import read_tum_trajectory
from semmap.record import read_recording
from semmap.tables import collect_runs

pytestmark = pytest.mark.slow   # end to end: make test runs it, make test-fast does not

SMALL = ["sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25", "sensor.cx=79.5",
         "sensor.cy=59.5"]
METRICS = {"ate_rmse_m", "ate_aligned_rmse_m", "rpe_trans_m", "rpe_rot_deg", "n_frames", "frames_per_s",
           "registration_failures", "peak_rss_mb"}


def semmap_run(args, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", "run", *args, f"hydra.run.dir={out}",
                           "progress=false"], capture_output=True, text=True, timeout=600)
    return proc, out


def test_run_on_a_twin_writes_config_metrics_trajectories_and_map(tmp_path):
    proc, out = semmap_run(["scene=miniroom_1", "registration=icp", "max_frames=6", *SMALL], tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRICS <= set(metrics) and metrics["n_frames"] == 6
    assert metrics["ate_rmse_m"] < 0.1
    assert metrics["masks"] == "degraded_renderer"   # lift2d says which masks it lifted
    assert "lift2d (degraded_renderer masks): 6 frames" in proc.stderr + proc.stdout
    assert (out / ".hydra" / "config.yaml").exists() and (out / "registration.csv").exists()
    assert len(read_tum_trajectory(out / "trajectory_est.txt")) == 6
    assert len(read_tum_trajectory(out / "trajectory_gt.txt")) == 6
    assert len(o3d.io.read_point_cloud(str(out / "map.ply")).points) > 1000
    steps = pd.read_csv(out / "registration.csv")
    assert len(steps) == 6 and steps["error_m"].iloc[0] == pytest.approx(0.0, abs=1e-9)
    assert (steps["error_m"] ** 2).mean() ** 0.5 == pytest.approx(metrics["ate_rmse_m"], rel=1e-6)


def test_the_registration_log_shows_the_frame_where_drift_entered_and_the_step_that_caused_it():
    from semmap.pipeline import registration_log
    from semmap.registration.base import StepReport
    from semmap.types import Trajectory

    truth = np.repeat(np.eye(4)[None], 5, axis=0)
    truth[:, 0, 3] = np.arange(5) * 0.5   # the camera drives 0.5 m a frame
    estimated = truth.copy()
    estimated[2:, 1, 3] += 0.1            # frame 2's step went 10 cm sideways; the later steps are exact
    reports = [StepReport(i, estimated[i], 1.0, 0.0, True, None, 0.0) for i in range(5)]
    table = registration_log(reports, estimated, Trajectory(np.arange(5.0), truth))
    assert table["error_m"].round(9).tolist() == [0.0, 0.0, 0.1, 0.1, 0.1]
    assert table["step_error_m"].round(9).tolist() == [0.0, 0.0, 0.1, 0.0, 0.0]
    assert "error_m" not in registration_log(reports, estimated, None)


def test_register_streams_an_incremental_variants_poses_and_defers_a_batch_variants_frames():
    """The loop semmap run and the registration bench share: an incremental variant's poses reach ``fuse`` as
    they are registered; a batch variant's frames wait until its final poses are known."""
    from semmap.pipeline import fuse_deferred, register
    from semmap.registration import RegistrationConfig, make_registrar
    from semmap.sources import open_source
    from semmap.sources.spec import SceneSpec
    from semmap.sources.synthetic.paths import PathConfig
    from semmap.sources.synthetic.render import SensorConfig

    source = open_source(SceneSpec(), PathConfig(max_frames=6),
                         SensorConfig(width=160, height=120, fx=131.25, fy=131.25, cx=79.5, cy=59.5), seed=0)
    frames = [source.frame(i) for i in range(source.n_frames)]
    fused = []
    gt = register(make_registrar(RegistrationConfig(method="gt")), frames, lambda f, p, t: fused.append((f, p, t)))
    assert [f.index for f, _, _ in fused] == [f.index for f in frames] and all(t for _, _, t in fused)
    np.testing.assert_allclose(gt.poses, [f.pose_gt for f in frames], atol=1e-12)
    np.testing.assert_allclose(gt.truth().poses, gt.poses, atol=1e-12)
    assert gt.deferred == [] and len(gt.step_seconds) == 6 and gt.seconds >= gt.finish_seconds
    registrar = make_registrar(RegistrationConfig(method="multiway"))
    fused.clear()
    batch = register(registrar, frames, lambda f, p, t: fused.append((f, p, t)))
    assert fused == [] and len(batch.deferred) == 6 and batch.streamed.shape == batch.poses.shape == (6, 4, 4)
    fuse_deferred(registrar, batch, lambda f, p, t: fused.append((f, p, t)))
    assert len(fused) == 6 and batch.deferred == []
    np.testing.assert_allclose(np.array([p for _, p, _ in fused]), batch.poses)


def test_replaying_a_runs_trajectory_reproduces_its_map_and_a_short_file_names_the_missing_frame(tmp_path):
    args = ["scene=miniroom_1", "detector=oracle", "record.enabled=false", *SMALL]
    proc, icp = semmap_run(["registration=icp", "max_frames=8", *args], tmp_path / "icp")
    assert proc.returncode == 0, proc.stderr
    trajectory = icp / "trajectory_est.txt"
    proc, replay = semmap_run(["registration=replay", f"registration.replay.trajectory={trajectory}", "max_frames=8",
                               *args], tmp_path / "replay")
    assert proc.returncode == 0, proc.stderr
    ran, replayed = (json.loads((d / "metrics.json").read_text()) for d in (icp, replay))
    assert replayed["ate_rmse_m"] == pytest.approx(ran["ate_rmse_m"], abs=1e-9)
    assert replayed["omq"] == pytest.approx(ran["omq"], abs=1e-9)
    proc, _ = semmap_run(["registration=replay", f"registration.replay.trajectory={trajectory}", "max_frames=9", *args],
                         tmp_path / "short")
    assert proc.returncode == 2
    assert f"{trajectory}: timestamp: no pose" in proc.stderr and "frame 8" in proc.stderr


def test_run_writes_a_results_file_that_semmap_eval_scores_as_the_run_did(tmp_path, capsys):
    proc, out = semmap_run(["registration=gt", "detector=oracle", "max_frames=8", *SMALL], tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert {"omq", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality", "tp", "fp", "fn"} <= set(metrics)
    results = load_results(out / "results.json")
    assert len(results.object_map) == metrics["n_objects"] > 0
    assert results.environments[0].key == "miniroom:1"
    assert semmap_main(["eval", str(out / "results.json"), "--json", str(tmp_path / "rescored.json")]) == 0
    rescored = json.loads((tmp_path / "rescored.json").read_text())["scores"]
    assert rescored["OMQ"] == pytest.approx(metrics["omq"], abs=1e-9)
    assert json.loads((out / "scores.json").read_text())["scores"]["OMQ"] == pytest.approx(metrics["omq"])
    per_object = pd.read_csv(out / "per_object.csv")
    assert (per_object["status"] == "TP").sum() == metrics["tp"]
    assert (per_object["status"] == "FN").sum() == metrics["fn"]
    assert pd.read_csv(out / "per_class.csv")["tp"].sum() == metrics["tp"]


def test_run_recording_holds_the_fixed_entity_tree_with_one_box_per_object(tmp_path):
    proc, out = semmap_run(["registration=gt", "detector=oracle", "max_frames=6", "record.frame_stride=2", *SMALL],
                           tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["masks"] == "renderer"
    chunks = read_recording(out / "recording.rrd")
    for entity in ("world/camera", "world/camera/image/rgb", "world/camera/image/depth", "world/map",
                   "world/trajectory/estimated", "world/trajectory/ground_truth", "world/objects/predicted",
                   "world/objects/ground_truth"):
        assert entity in chunks, entity

    def boxes(entity):
        return sum(len(row) for chunk in chunks[entity] for row in chunk.get("Boxes3D:half_sizes", []) if row)

    assert boxes("world/objects/predicted") == metrics["n_objects"]
    assert boxes("world/objects/ground_truth") == metrics["tp"] + metrics["fn"] == 18
    frames = {f for chunk in chunks["world/camera/image/rgb"] for f in chunk.get("frame", [])}
    assert len(frames) == 3


def test_run_on_the_real_tum_cabinet(tmp_path):
    proc, out = semmap_run(["scene=tum_fr3_cabinet", "registration=gt", "max_frames=3", "mapping=tsdf",
                            "detector=none"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["n_frames"] == 3 and metrics["ate_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert "masks" not in metrics   # no detector, no masks
    assert len(o3d.io.read_triangle_mesh(str(out / "mesh.ply")).vertices) > 100


def test_unknown_registration_variant_fails_naming_the_options(tmp_path):
    proc, _ = semmap_run(["registration=magic"], tmp_path)
    assert proc.returncode != 0
    assert "registration" in proc.stderr and "fgr_icp" in proc.stderr


def test_lift2d_on_frames_without_masks_fails_naming_the_field_before_registering(tmp_path):
    proc, out = semmap_run(["scene=tum_fr3_cabinet", "registration=sparse_keyframes", "max_frames=3", "detector=lift2d",
                            "detector.mask_provider=degraded_renderer"], tmp_path)
    assert proc.returncode == 2
    assert "detector.mask_provider" in proc.stderr and "Traceback" not in proc.stderr
    assert json.loads((out / "failure.json").read_text())["status"] == "failed"
    assert not (out / "metrics.json").exists()
    assert not (out / "trajectory_est.txt").exists()   # it failed on the first frame, not after the registration


def test_a_recording_without_masks_runs_with_the_default_detector_on_the_learned_segmenter(tmp_path):
    """A sequence folder as a user's camera would give it (no instance/ or class/ masks): scene=sequence runs
    the default detector, lift2d, with the bundled 2D segmenter."""
    import shutil

    folder = tmp_path / "recording"
    render = subprocess.run([sys.executable, "-m", "semmap.cli", "scene", "render", "scene=miniroom_1",
                             "path.max_frames=3", *SMALL, f"out={folder}", "--no-progress"], capture_output=True,
                            text=True, timeout=600)
    assert render.returncode == 0, render.stderr
    shutil.rmtree(folder / "instance")
    shutil.rmtree(folder / "class")
    (folder / "instances.json").unlink()
    proc, out = semmap_run(["scene=sequence", f"scene.root={folder}", "registration=gt", "record.enabled=false"],
                           tmp_path)
    assert proc.returncode == 0, proc.stderr
    detector = yaml.safe_load((out / ".hydra" / "config.yaml").read_text())["detector"]
    assert detector["name"] == "lift2d" and detector["mask_provider"] == "learned"
    assert json.loads((out / "metrics.json").read_text())["masks"] == "learned" and (out / "results.json").exists()


def test_lift2d_on_the_tum_cabinet_reads_its_yolo_boxes_by_default(tmp_path):
    proc, out = semmap_run(["scene=tum_fr3_cabinet", "registration=gt", "max_frames=4", "detector=lift2d",
                            "detector.min_observations=1", "record.enabled=false"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert yaml.safe_load((out / ".hydra" / "config.yaml").read_text())["detector"]["mask_provider"] == "tum_yolo"
    assert len(load_results(out / "results.json").object_map) > 0


def test_a_failing_detection_keeps_the_trajectories_and_the_map(tmp_path, monkeypatch):
    import semmap.pipeline as pipeline
    from semmap.config import compose_config
    from semmap.detection.base import Detector

    class Broken(Detector):
        def detect(self, world):
            raise RuntimeError("detector broke")

    monkeypatch.setattr(pipeline, "make_detector", lambda config: Broken(config))
    cfg = compose_config("config", ["scene=miniroom_1", "registration=gt", "max_frames=3", "record.enabled=false",
                                    "progress=false", *SMALL], pipeline.PipelineConfig)
    with pytest.raises(RuntimeError, match="detector broke"):
        pipeline.run(cfg, tmp_path)
    assert len(read_tum_trajectory(tmp_path / "trajectory_est.txt")) == 3
    assert len(read_tum_trajectory(tmp_path / "trajectory_gt.txt")) == 3
    assert (tmp_path / "registration.csv").exists()
    assert len(o3d.io.read_point_cloud(str(tmp_path / "map.ply")).points) > 100
    assert not (tmp_path / "metrics.json").exists()


def test_sweep_marks_a_failing_job_finishes_the_others_and_a_rerun_skips_what_finished(tmp_path):
    sweep = tmp_path / "sweep"
    args = [sys.executable, "-m", "semmap.cli", "run", "-m", "hydra/launcher=processes", "hydra.launcher.n_jobs=2",
            "scene=tum_fr3_cabinet", "registration=gt", "max_frames=2", "detector=none,lift2d", "record.enabled=false",
            "detector.mask_provider=degraded_renderer", f"hydra.sweep.dir={sweep}", "progress=false"]   # lift2d fails
    first = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    assert "sweep finished: 2 of 2 jobs done (1 ok, 1 failed)" in first.stdout + first.stderr
    table = collect_runs(sweep).set_index("detector")
    assert table.loc["none", "status"] == "ok" and table.loc["lift2d", "status"] == "failed"
    assert "mask_provider" in table.loc["lift2d", "error"]
    done = sweep / table.loc["none", "job"] / "metrics.json"
    stamp = done.stat().st_mtime_ns
    second = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr
    assert done.stat().st_mtime_ns == stamp
    assert "skipping it" in (done.parent / "app.log").read_text()
    assert collect_runs(sweep).set_index("detector").loc["lift2d", "status"] == "failed"
    # A smaller sweep into the same folder counts its own job, not the earlier sweeps' folders.
    third = subprocess.run([a for a in args if not a.startswith("detector=")] + ["detector=none"],
                           capture_output=True, text=True, timeout=600)
    assert third.returncode == 0, third.stderr
    assert "sweep finished: 1 of 1 jobs done (1 ok, 0 failed)" in third.stdout + third.stderr


def _job_config(overrides):
    from hydra import compose, initialize_config_dir

    from semmap.config import config_dir

    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_where_and_how_frames_are_rendered_and_cached_leaves_a_jobs_config_hash_unchanged():
    from semmap.app import config_hash

    base = config_hash(_job_config([]))
    assert base == config_hash(_job_config(["frame_cache.render_workers=0", "frame_cache.dir=elsewhere",
                                            "frame_cache.enabled=false", "progress=false"]))
    assert base != config_hash(_job_config(["seed=1"]))


def test_a_finished_run_counts_as_done_only_while_its_detector_weights_are_unchanged(tmp_path):
    """The resume check's config hash covers the contents of the weights a learned detector loads, so a
    retrained network reruns the jobs that used the old one; the path alone does not change it."""
    import shutil

    from semmap.app import config_hash
    from semmap.detection import model_files
    from semmap.detection.bev import BevModel, bundled_weights_path

    weights = tmp_path / "bev.pt"
    shutil.copy(bundled_weights_path(), weights)
    before = config_hash(_job_config(["detector=bev", f"detector.weights={weights}"]))
    assert before == config_hash(_job_config(["detector=bev", f"detector.weights={weights}"]))
    model = BevModel.load(weights)
    model.threshold = 0.5
    model.save(weights)
    assert config_hash(_job_config(["detector=bev", f"detector.weights={weights}"])) != before
    shutil.copy(bundled_weights_path(), weights)
    assert config_hash(_job_config(["detector=bev", f"detector.weights={weights}"])) == before
    assert model_files("bev") == [bundled_weights_path()] and model_files("oracle") == []
    assert [p.name for p in model_files("lift2d")] == ["lift2d_calibration.json"]
    assert [p.name for p in model_files("lift2d", mask_provider="learned")] == ["segmenter.pt",
                                                                               "lift2d_learned_calibration.json"]
    assert model_files("lift2d", str(weights), mask_provider="learned")[0] == weights
    segmenter = tmp_path / "segmenter.pt"            # the learned mask provider's network counts as well
    shutil.copy(model_files("lift2d", mask_provider="learned")[0], segmenter)
    learned = ["detector=lift2d", "detector.mask_provider=learned", f"detector.weights={segmenter}"]
    before = config_hash(_job_config(learned))
    segmenter.write_bytes(segmenter.read_bytes() + b"retrained")
    assert config_hash(_job_config(learned)) != before
    assert [p.name for p in model_files("geometric", class_prior="benchbot")] == ["geometric.npz", "card.json"]
