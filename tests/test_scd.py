"""``semmap run task=scd``: two visits mapped into one run directory, their changes written as BenchBot's
``object_map_with_states`` and scored; the second visit named by ``scene_after`` and checked against the first."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import pytest

from semmap.config import compose_config
from semmap.errors import InputError
from semmap.io.benchbot import load_results
from semmap.pipeline import PipelineConfig
from semmap.record import read_recording
from semmap.scd import second_scene

SMALL = ["sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25", "sensor.cx=79.5",
         "sensor.cy=59.5"]


def config(*overrides: str) -> PipelineConfig:
    return compose_config("config", ["task=scd", *overrides], PipelineConfig)


def test_the_next_scene_of_a_twin_is_its_environments_next_variant():
    after = second_scene(config("scene=miniroom_1"))
    assert (after.name, after.environment, after.kind) == ("miniroom_2", "miniroom:2", "twin")


def test_a_named_second_scene_is_read_from_its_scene_config():
    after = second_scene(config("scene=house_1", "scene_after=house_3"))
    assert (after.name, after.environment) == ("house_3", "house:3")


@pytest.mark.parametrize("overrides, message", [
    (["scene=miniroom_5"], "miniroom:5 has no next variant"),
    (["scene=miniroom_1", "scene_after=house_2"], "of one environment"),
    (["scene=miniroom_1", "scene_after=kitchen_9"], "unknown scene 'kitchen_9'"),
    (["scene=random"], "scene.visit=1"),
])
def test_a_second_scene_that_cannot_follow_the_first_is_an_error_naming_scene_after(overrides, message):
    with pytest.raises(InputError, match=message) as err:
        second_scene(config(*overrides))
    assert err.value.field == "scene_after"


def test_a_random_change_pairs_next_scene_is_its_second_visit():
    first = config("scene=random", "scene.layout_seed=7", "scene.visit=1")
    assert second_scene(first) == replace(first.scene, visit=2)


@pytest.mark.slow
def test_scd_run_maps_both_scenes_and_writes_scored_changes_with_states(tmp_path):
    out = tmp_path / "scd"
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", "run", "task=scd", "scene=miniroom_1", "registration=gt",
                           "detector=oracle", "max_frames=30", *SMALL, f"hydra.run.dir={out}", "progress=false"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["task"] == "scd" and metrics["scenes"] == ["miniroom_1", "miniroom_2"]
    assert metrics["scene_1"]["n_frames"] == metrics["scene_2"]["n_frames"] == 30
    assert metrics["gt_changes"] == 9 and 0 < metrics["omq"] <= 1 and metrics["tp"] > 0
    results = load_results(out / "results.json")
    assert results.is_scene_change and results.task_details["name"] == "scd:active:ground_truth"
    assert [e.key for e in results.environments] == ["miniroom:1", "miniroom:2"]
    assert len(results.object_map) == metrics["n_changes"] and results.object_map.state_list == (
        "added", "removed", "unchanged")
    for scene in ("scene_1", "scene_2"):   # each visit is a whole run directory of its own
        assert json.loads((out / scene / "metrics.json").read_text())["status"] == "ok"
    assert (out / "changes.csv").exists() and (out / "per_object.csv").exists()
    entities = read_recording(out / "recording.rrd")
    assert {"world/scene_1/map", "world/scene_2/map", "world/changes/predicted",
            "world/changes/ground_truth"} <= set(entities)


def test_a_visit_whose_folder_holds_a_finished_run_of_its_config_is_not_run_again(tmp_path, monkeypatch):
    from omegaconf import OmegaConf

    import semmap.scd as scd
    from semmap.jobs import config_hash

    first, _ = scd.visit_configs(config("scene=miniroom_1"))
    ran = []
    monkeypatch.setattr(scd, "run", lambda cfg, out, extra: ran.append(extra) or {"status": "ok", **extra})
    done = {"status": "ok", "config_hash": config_hash(OmegaConf.structured(first)), "omq": 0.5}
    (tmp_path / "metrics.json").write_text(json.dumps(done))
    assert scd._scene_run(first, tmp_path) == done and not ran
    other = replace(first, seed=1)   # another config: run
    assert scd._scene_run(other, tmp_path)["config_hash"] != done["config_hash"] and len(ran) == 1
