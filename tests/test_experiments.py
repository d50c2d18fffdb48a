"""Every ablation in conf/experiment/ composes into a valid run config, and every job its sweep would launch
does too (a typo in a swept key or option fails here, not an hour into a sweep)."""

from __future__ import annotations

import itertools

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from semmap.config import config_dir, to_schema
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
    assert (report.registration.method, report.registration.anchor) == ("fgr_seed", "fixed")
    assert report.detector.classes == ["bed", "table", "couch", "chair", "toilet"]
    assert report.detector.labels == "one_hot" and report.detector.one_hot_confidence == 0.9
    assert anchored.registration.anchor == "initial_pose" and anchored.detector == report.detector
    assert icp.registration.method == "fgr_icp" and icp.detector == anchored.detector
    assert all_classes.detector.classes == [] and all_classes.registration == icp.registration
    assert calibrated.detector.labels == "calibrated" and calibrated.registration == icp.registration
