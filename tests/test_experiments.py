"""Every ablation in conf/experiment/ composes into a valid run config, and every job its sweep would launch
does too (a typo in a swept key or option fails here, not an hour into a sweep); the scripts in experiments/
import only the package, and each training script runs end to end in a tiny configuration."""

from __future__ import annotations

import ast
import importlib.util
import itertools
import json
import subprocess

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from semmap.config import config_dir, to_schema
from semmap.detection.base import OBJECT_CLASSES
from semmap.detection.models import REQUIRED_FIELDS, card_beside, file_sha256
from semmap.pipeline import PipelineConfig
from semmap.report import LADDER

EXPERIMENTS = sorted(p.stem for p in (config_dir() / "experiment").glob("*.yaml"))
REQUIRED = {"voxel_sizes", "point_budgets", "registration_variants", "detectors", "all_scenes", "report_pipeline"}


def hydra_config(overrides):
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        return compose(config_name="config", overrides=overrides, return_hydra_config=True)


def run_config(overrides) -> PipelineConfig:
    cfg = hydra_config(overrides)
    with open_dict(cfg):
        del cfg["hydra"]
    return to_schema(cfg, PipelineConfig)


def test_the_required_ablations_and_the_table1_ladder_exist():
    assert REQUIRED | {name for name, _ in LADDER} <= set(EXPERIMENTS)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_job_of_the_experiment_composes(name):
    cfg = hydra_config([f"+experiment={name}"])
    params = dict(cfg.hydra.sweeper.params or {})
    jobs = [dict(zip(params, values)) for values in itertools.product(*(str(v).split(",") for v in params.values()))]
    for job in jobs or [{}]:
        overrides = [f"+experiment={name}", *(f"{k}={v}" for k, v in job.items())]
        run = run_config(overrides)
        for key, value in job.items():
            if "." in key:
                node = run
                for part in key.split("."):
                    node = getattr(node, part)
                assert str(node) == value or float(node) == float(value)
    if params:
        assert cfg.hydra.launcher._target_.endswith("ProcessesLauncher")


def test_the_ladder_adds_one_fix_at_a_time():
    rungs = [run_config([f"+experiment={name}"]) for name, _ in LADDER]
    report, anchored, icp, all_classes, calibrated = rungs
    assert (report.registration.method, report.registration.anchor.kind) == ("fgr_seed", "fixed")
    assert report.detector.classes == ["bed", "table", "couch", "chair", "toilet"]
    assert report.detector.labels == "one_hot" and report.detector.one_hot_confidence == 0.9
    assert anchored.registration.anchor.kind == "initial_pose" and anchored.detector == report.detector
    assert icp.registration.method == "fgr_icp" and icp.detector == anchored.detector
    assert all_classes.detector.classes == [] and all_classes.registration == icp.registration
    assert calibrated.detector.labels == "calibrated" and calibrated.registration == icp.registration


SCRIPTS = config_dir().parent / "experiments"


def _script(name: str):
    """An ``experiments/`` script as a module (experiments/ is not a package)."""
    path = SCRIPTS / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"experiments_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_eval_detectors_gives_the_tum_runs_the_detector_overrides_and_no_scene_ones():
    overrides = ["detector.weights=/tmp/w.pt", "path=explore", "sensor.noise.enabled=false",
                 "detector.class_prior=benchbot", "seed=3"]
    assert _script("eval_detectors").tum_overrides(overrides) == ["detector.weights=/tmp/w.pt",
                                                                   "detector.class_prior=benchbot"]


def test_eval_detectors_runs_on_the_tum_cabinet_the_detectors_that_need_no_renderer_masks():
    assert _script("eval_detectors").tum_detectors(["oracle", "lift2d", "geometric", "bev", "ensemble"]) == [
        "lift2d", "geometric", "bev", "ensemble"]


def test_eval_detectors_breakdown_averages_each_scene_and_sums_the_counts(tmp_path):
    from conftest import gt_doc, one_hot, results_doc
    from semmap.evaluation.omq import loss_breakdown, score_map
    from semmap.io.benchbot import parse_ground_truth, parse_results
    from semmap.tables import collect_runs

    chair = {"class": "chair", "centroid": [0, 0, 0.5], "extent": [1.0, 1.0, 1.0], "isgroup": False}
    cup = {"class": "cup", "centroid": [3, 0, 0.05], "extent": [0.1, 0.1, 0.1], "isgroup": False}
    found = {"label_probs": one_hot("chair", 0.5), "centroid": [0.2, 0, 0.5], "extent": [1, 1, 1]}
    maps = {"miniroom_1": [found], "miniroom_2": [found | {"label_probs": one_hot("chair", 0.9)}],
            "house_1": []}
    expected = {}
    for scene, proposals in maps.items():
        job = tmp_path / f"scene={scene}"
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "overrides.yaml").write_text(
            f"- scene={scene}\n- detector=bev\n- registration=gt\n")
        (job / "metrics.json").write_text(json.dumps({"status": "ok", "omq": 0.0}))
        s = score_map(parse_ground_truth(gt_doc([chair, cup])), parse_results(results_doc(proposals)).object_map)
        s.per_object.to_csv(job / "per_object.csv", index=False)
        expected[scene] = loss_breakdown(s.per_object).iloc[0]
    table = _script("eval_detectors").breakdown(tmp_path, collect_runs(tmp_path)).set_index("family")
    mini = table.loc["miniroom"]
    assert mini["omq"] == pytest.approx((expected["miniroom_1"]["omq"] + expected["miniroom_2"]["omq"]) / 2)
    assert mini["avg_label"] == pytest.approx(0.7, abs=1e-6) and (mini["tp"], mini["fn"], mini["n_gt"]) == (2, 2, 4)
    assert table.loc["house", "omq"] == 0.0 and table.loc["house", "fn"] == 2


def test_eval_detectors_summary_averages_omq_and_fp_quality_per_family_over_the_ok_jobs(tmp_path):
    from semmap.tables import collect_runs

    jobs = {"miniroom_1": (0.2, 0.5, "ok"), "miniroom_2": (0.4, 0.9, "ok"), "house_1": (0.1, 0.3, "ok"),
            "house_2": (0.9, 0.9, "failed")}
    for scene, (omq, fp_quality, status) in jobs.items():
        job = tmp_path / f"scene={scene}"
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "overrides.yaml").write_text(f"- scene={scene}\n- detector=bev\n- registration=gt\n")
        (job / "metrics.json").write_text(json.dumps({"status": status, "omq": omq, "avg_fp_quality": fp_quality,
                                                      "seconds": {"detection": 0.5}}))
    row = _script("eval_detectors").summarise(collect_runs(tmp_path)).iloc[0]
    assert (row["jobs"], row["ok"], row["n_miniroom"], row["n_house"]) == (4, 3, 2, 1)
    assert row["omq_miniroom"] == pytest.approx(0.3) and row["fp_quality_miniroom"] == pytest.approx(0.7)
    assert row["omq_house"] == pytest.approx(0.1) and row["fp_quality_house"] == pytest.approx(0.3)
    assert row["target_omq"] == 0.45


def test_the_incremental_ceiling_takes_the_true_steps_and_the_odometrys_into_and_out_of_a_blind_frame():
    import dataclasses

    import numpy as np

    from semmap.registration import RegistrationConfig
    from semmap.sources import open_source
    from semmap.sources.spec import SceneSpec
    from semmap.sources.synthetic.paths import PathConfig
    from semmap.sources.synthetic.render import SensorConfig

    source = open_source(SceneSpec(), PathConfig(max_frames=8),
                         SensorConfig(width=160, height=120, fx=131.25, fy=131.25, cx=79.5, cy=59.5), seed=0)
    frames = [source.frame(i) for i in range(source.n_frames)]
    frames[4] = dataclasses.replace(frames[4], depth=np.zeros_like(frames[4].depth))   # a wall too close to see
    poses, blind = _script("bench_registration").incremental_ceiling(frames, RegistrationConfig())
    assert blind == 1
    gt, odom = [f.pose_gt for f in frames], [f.pose_odom for f in frames]
    np.testing.assert_allclose(poses[:4], gt[:4], atol=1e-9)
    expected = gt[3] @ np.linalg.inv(odom[3]) @ odom[5]               # steps 3->4->5 by the odometry
    np.testing.assert_allclose(poses[5], expected, atol=1e-9)
    np.testing.assert_allclose(poses[7], expected @ np.linalg.inv(gt[5]) @ gt[7], atol=1e-9)
    assert np.abs(poses[7] - gt[7]).max() > 1e-5   # the odometry's error over the blind steps stays


def test_the_registration_bench_repeats_every_variant_that_ransac_decides_over_the_seeds():
    from semmap.registration import AnchorConfig, CloudsConfig, RegistrationConfig

    seeds_of = _script("bench_registration").seeds_of
    assert seeds_of(RegistrationConfig(method="icp"), [0, 1, 2]) == [0]
    assert seeds_of(RegistrationConfig(method="fgr_icp"), [0, 1, 2]) == [0, 1, 2]
    assert seeds_of(RegistrationConfig(method="icp", clouds=CloudsConfig(snap_planes=1)), [0, 1, 2]) == [0, 1, 2]
    levelled = RegistrationConfig(method="multiway", anchor=AnchorConfig(level_initial_pose=True))
    assert seeds_of(levelled, [4, 5]) == [4, 5]


def test_the_registration_bench_averages_each_kind_of_twin_over_its_frame_draws_and_keeps_the_kinds_apart():
    import pandas as pd

    bench = _script("bench_registration")
    rows = [{"scene": f"twin {twin}", "frames_seed": draw, "method": "online", "settings": "as configured", "seed": 0,
             "ate_rmse_m": ate, "frames_per_s": 10.0}
            for twin, draw, ate in [("miniroom_1", 0, 0.01), ("miniroom_1", 1, 0.03), ("miniroom_2", 0, 0.02),
                                    ("miniroom_2", 1, 0.04), ("house_1", 0, 0.5)]]
    rows.append({**rows[0], "method": "backend: small_gicp VGICP, frame to model", "frames_per_s": 20.0})
    table = bench.with_reference_ratio(pd.DataFrame(rows))
    assert table["time_vs_small_gicp"].iloc[0] == 2.0        # the reference on the same frames ...
    assert table["time_vs_small_gicp"].iloc[1:5].isna().all()  # ... and none on another draw or twin
    means = bench.twin_means(table[table["method"] == "online"], 0)
    assert len(means) == 1   # one house draw is no mean
    mean = means[0].iloc[0]
    assert mean["scene"] == "mean of 2 miniroom twins x 2 frame draws (seed 0)"
    assert mean["ate_rmse_m"] == pytest.approx(0.025)


def test_the_demo_block_keeps_the_runs_summary_the_scores_and_the_first_class_rows():
    run_log = ("[2026][semmap.pipeline][INFO] - miniroom_1 / online / lift2d: 300 frames at 7.2 frames/s; ATE 0.02 m\n"
               "[2026][semmap.pipeline][INFO] - time per stage: source 26.7 s\n[2026][semmap][INFO] - other\n")
    evaluation = "| source | OMQ |\n|:--|--:|\n| r | 0.66 |\n\nPer class\n| class |\n|:--|\n| apple |\n| bed |\n"
    lines = _script("run_demo").kept(run_log, evaluation)
    assert lines[:2] == ["miniroom_1 / online / lift2d: 300 frames at 7.2 frames/s; ATE 0.02 m",
                         "time per stage: source 26.7 s"]
    assert lines[2:] == ["| source | OMQ |", "|:--|--:|", "| r | 0.66 |", "", "Per class", "| class |", "|:--|",
                         "| apple |", "..."]


def test_a_second_runs_line_names_its_registration_its_wall_time_and_its_stage_times_or_its_failure():
    demo = _script("run_demo")

    def run(stderr: str, returncode: int = 0) -> subprocess.CompletedProcess:
        return subprocess.CompletedProcess([], returncode, "", stderr)

    run_log = "[2026][semmap.pipeline][INFO] - time per stage: source 2.1 s, registration 30.0 s\n"
    assert demo.second_run("icp", 41.6, run(run_log)) == (
        "second run, semmap run registration=icp on the cached frames: "
        "42 s wall; time per stage: source 2.1 s, registration 30.0 s")
    assert demo.second_run("gt", 5.0, run("no summary")).endswith("5 s wall; time per stage: not logged")
    assert demo.second_run("fgr", 3.2, run(run_log, 1)).endswith("on the cached frames: failed with exit status 1 "
                                                                 "after 3 s")


def test_the_scripts_import_the_package_and_no_other_script_and_edit_no_import_path():
    scripts = sorted(SCRIPTS.glob("*.py"))
    names = {p.stem for p in scripts}
    assert {"train_detector", "train_votenet", "train_geometric", "fit_ensemble", "calibrate_detector"} <= names
    for path in scripts:
        tree = ast.parse(path.read_text(), str(path))
        imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                    for alias in node.names}
        imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                     if isinstance(node, ast.ImportFrom) and node.module}
        assert not imported & names, f"{path.name} imports {sorted(imported & names)}"
        assert "sys.path" not in path.read_text(), path.name


# --- the training scripts, end to end in a tiny configuration (a few rooms, an epoch) -------------------------

#: Two training rooms, one validation and one held-out room: rendered once for every script below.
TINY = ["--train-seeds", "1000-1001", "--val-seeds", "1300", "--held-seeds", "5000", "--no-progress"]


@pytest.fixture(scope="module")
def rooms(tmp_path_factory):
    """The room cache the tiny runs share."""
    return tmp_path_factory.mktemp("rooms")


def _card(weights, name: str, script: str) -> dict:
    """The card beside ``weights``: valid JSON of the bundled cards' schema, naming the file and the command."""
    card = card_beside(weights)
    assert set(REQUIRED_FIELDS) <= set(card) and card["name"] == name
    assert card["file"] == weights.name and card["sha256"] == file_sha256(weights)
    assert card["command"].startswith(f"python experiments/{script}.py ")
    assert card["training_data"]["kind"] == "random_rooms"
    return card


@pytest.mark.slow
def test_train_detector_writes_weights_a_card_and_a_note_and_recalibrates_them(tmp_path, rooms):
    from semmap.detection.bev import BevModel

    out, notes = tmp_path / "bev" / "bev.pt", tmp_path / "notes"
    common = [*TINY, "--cache", str(rooms), "--out", str(out), "--run-dir", str(notes)]
    assert _script("train_detector").main([*common, "--epochs", "1"]) == 0
    card = _card(out, "bev", "train_detector")
    assert card["held_out"]["omq"] >= 0 and card["validation"]["threshold"] > 0
    assert card["training_data"]["train_seeds"] == [1000, 1001] and card["class_prior"]["kind"] == "counts"
    assert BevModel.load(out).threshold == card["validation"]["threshold"]
    assert (notes / "bev.md").read_text().startswith("# `bev.pt`")
    assert _script("train_detector").main([*common, "--recalibrate"]) == 0
    card = _card(out, "bev", "train_detector")
    assert "--recalibrate" in card["recalibrated"]["command"] and "## Recalibrated by" in (notes / "bev.md").read_text()


@pytest.mark.slow
def test_train_votenet_writes_weights_and_a_card(tmp_path, rooms):
    from semmap.detection.votenet import VoteNetModel

    out = tmp_path / "votenet.pt"
    assert _script("train_votenet").main([*TINY, "--cache", str(rooms), "--out", str(out), "--run-dir",
                                          str(tmp_path), "--epochs", "1", "--twins", ""]) == 0
    card = _card(out, "votenet", "train_votenet")
    assert card["held_out"]["omq"] >= 0 and VoteNetModel.load(out).threshold == card["validation"]["threshold"]
    assert (tmp_path / "votenet.md").exists()


@pytest.mark.slow
def test_train_geometric_writes_the_classifier_and_a_card(tmp_path, rooms):
    from semmap.detection.geometric import GeometricClassifier

    out = tmp_path / "geometric.npz"
    assert _script("train_geometric").main(["--train-seeds", "1000-1001", "--held-seeds", "5000", "--no-progress",
                                            "--cache", str(rooms), "--out", str(out), "--run-dir", str(tmp_path),
                                            "--epochs", "2"]) == 0
    card = _card(out, "geometric", "train_geometric")
    assert "val_seeds" not in card["training_data"] and "min_gt_points" not in card["training_data"]
    assert card["validation"]["temperature"] > 0 and 0 <= card["held_out"]["accuracy"] <= 1
    with np.load(out) as arrays:
        assert float(GeometricClassifier(dict(arrays)).temperature) == pytest.approx(card["validation"]["temperature"])
    assert (tmp_path / "geometric.md").exists()


@pytest.mark.slow
def test_fit_ensemble_writes_a_routing_and_a_card_naming_its_members_weights(tmp_path, rooms):
    out = tmp_path / "ensemble.json"
    assert _script("fit_ensemble").main([*TINY, "--cache", str(rooms), "--out", str(out), "--run-dir",
                                         str(tmp_path)]) == 0
    card = _card(out, "ensemble", "fit_ensemble")
    routing = json.loads(out.read_text())
    assert set(routing["routing"].values()) <= {"bev", "geometric"} and routing["validation_seeds"] == [1300]
    assert set(card["members"]) == {"bev", "geometric"} and card["class_prior"] is None
    assert (tmp_path / "ensemble.md").exists()


@pytest.mark.slow
def test_train_segmenter_writes_weights_and_a_card_with_held_out_iou_and_its_time_per_frame(tmp_path):
    from semmap.detection.segmenter import SegmenterModel

    out = tmp_path / "segmenter" / "segmenter.pt"
    assert _script("train_segmenter").main(["--train-seeds", "1000", "--val-seeds", "1300", "--held-seeds", "5000",
                                            "--frame-step", "60", "--epochs", "1", "--widths", "8,16",
                                            "--bench-frames", "2", "--cache", str(tmp_path / "frames"),
                                            "--out", str(out), "--run-dir", str(tmp_path), "--no-progress"]) == 0
    card = _card(out, "segmenter", "train_segmenter")
    assert card["training_data"]["train_seeds"] == [1000, 1000] and card["training_data"]["frame_step"] == 60
    held = card["held_out"]
    assert 0 <= held["miou"] <= 1 and set(held["per_class_iou"]) <= set(OBJECT_CLASSES) and held["frames"] == 5
    assert card["inference"]["frame"] == "640x480" and card["inference"]["ms_median"] > 0
    assert SegmenterModel.load(out).size == (160, 120) and (tmp_path / "segmenter.md").exists()
    assert len(list((tmp_path / "frames").glob("*.npz"))) == 3   # cached: a rerun only retrains


@pytest.mark.slow
def test_calibrate_detector_writes_the_calibration_and_a_card(tmp_path):
    from semmap.detection.calibration import calibration_model

    name = calibration_model("lift2d")
    out = tmp_path / name / f"{name}.json"
    assert _script("calibrate_detector").main(["--fit-seeds", "5000", "--eval-seeds", "6000", "--frames", "12",
                                               "--out", str(out), "--run-dir", str(tmp_path)]) == 0
    card = _card(out, name, "calibrate_detector")
    assert set(card["held_out"]["labels"]) == {"one-hot 0.9 (the report's)", "one-hot 1.0", "raw scores",
                                               "calibrated"}
    assert json.loads(out.read_text())["provenance"]["frames"] == 12 and (tmp_path / f"{name}.md").exists()
