"""`semmap eval` as a user runs it: tables on stdout, the official scores JSON, one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import load_vector, one_hot, results_doc
from semmap.cli import main

EXAMPLE = Path(__file__).parents[1] / "semmap" / "data" / "examples" / "miniroom_1_perturbed_results.json"
OFFICIAL_OMQ = load_vector("23_realgt_miniroom_1_perturbed")["expected"]["OMQ"]


def test_eval_prints_the_breakdown_of_the_bundled_example(capsys):
    assert main(["eval", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "OMQ" in out.splitlines()[0] and "avg_fp_quality" in out.splitlines()[0]
    assert f"{OFFICIAL_OMQ:.4f}" in out and "miniroom:1" in out


def test_eval_json_has_the_official_scores_layout(tmp_path):
    out = tmp_path / "scores.json"
    assert main(["eval", str(EXAMPLE), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"task_details", "environment_details", "scores"}
    assert set(doc["scores"]) == {"OMQ", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality"}
    assert doc["scores"]["OMQ"] == pytest.approx(OFFICIAL_OMQ, abs=1e-6)
    assert doc["environment_details"] == [[{"name": "miniroom", "variant": 1}]]


def test_eval_of_two_environments_prints_each_and_their_mean(tmp_path, capsys):
    other = tmp_path / "house1.json"
    other.write_text(json.dumps(results_doc([], env=("house", 1))))
    out_json = tmp_path / "s.json"
    assert main(["eval", str(EXAMPLE), str(other), "--json", str(out_json), "--per-class", "--per-object"]) == 0
    out = capsys.readouterr().out
    assert "house:1" in out and "mean" in out and "Per class" in out and "Per object" in out
    assert json.loads(out_json.read_text())["scores"]["OMQ"] == pytest.approx(OFFICIAL_OMQ / 2, abs=1e-6)


def test_eval_against_a_ground_truth_file_or_folder(tmp_path, capsys):
    gt = Path(__file__).parents[1] / "semmap" / "data" / "ground_truth" / "miniroom_1.json"
    shutil.copy(gt, tmp_path / "mine.json")
    for where in (gt, tmp_path):
        assert main(["eval", str(EXAMPLE), "--gt", str(where)]) == 0
        assert f"{OFFICIAL_OMQ:.4f}" in capsys.readouterr().out


@pytest.mark.parametrize("doc, field", [
    (results_doc([{"label_probs": one_hot("chair"), "centroid": [0, 0], "extent": [1, 1, 1]}]),
     "results.objects[0].centroid"),
    (results_doc([{"label_probs": [1.0], "centroid": [0, 0, 0], "extent": [1, 1, 1]}]), "results.objects[0].label_probs"),
    (results_doc([{"label_probs": one_hot("chair"), "centroid": [0, "a", 0], "extent": [1, 1, 1]}]),
     "results.objects[0].centroid"),
    (results_doc([], env=("office", 1)), "environment_details[0].name"),
    ({"results": {}}, "task_details"),
])
def test_bad_input_exits_2_with_one_line_naming_file_and_field(tmp_path, doc, field):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    out_json = tmp_path / "scores.json"
    out_json.write_text("earlier result")
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", "eval", str(path), "--json", str(out_json)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert str(path) in lines[0] and field in lines[0]
    assert out_json.read_text() == "earlier result"


SCD_CASE = "61_scd_miniroom_1_miniroom_2_noisy"


def test_eval_of_a_scene_change_file_finds_both_scenes_ground_truths_and_prints_the_same_tables(tmp_path, capsys):
    case = load_vector(SCD_CASE, "scd_vectors")
    path = tmp_path / "scd.json"
    path.write_text(json.dumps(case["results"]))
    out_json = tmp_path / "scores.json"
    assert main(["eval", str(path), "--json", str(out_json), "--per-object", "--per-class"]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0]
    assert "OMQ" in header and "avg_fp_quality" in header
    assert "miniroom:1:2" in out and f"{case['expected']['OMQ']:.4f}" in out
    per_object, per_class = out.split("Per object")[1].split("Per class")
    assert "gt_state" in per_object.splitlines()[1] and "pred_state" in per_object.splitlines()[1]
    assert "avg_state" in per_class.splitlines()[1]
    doc = json.loads(out_json.read_text())
    assert set(doc["scores"]) == set(case["expected"])
    for key, expected in case["expected"].items():
        assert doc["scores"][key] == pytest.approx(expected, abs=1e-6), key
    assert doc["environment_details"] == [case["results"]["environment_details"]]


def test_eval_of_a_scene_change_file_without_its_second_scenes_ground_truth_says_which(tmp_path, capsys):
    case = load_vector(SCD_CASE, "scd_vectors")
    path = tmp_path / "scd.json"
    path.write_text(json.dumps(case["results"]))
    gt = Path(__file__).parents[1] / "semmap" / "data" / "ground_truth" / "miniroom_1.json"
    assert main(["eval", str(path), "--gt", str(gt)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"semmap eval: error: {path}: environment_details[1].name: ")
    assert "'miniroom:2'" in err and err.count("\n") == 1


def test_console_script_is_installed():
    exe = Path(sys.executable).parent / "semmap"
    proc = subprocess.run([str(exe) if exe.exists() else "semmap", "eval", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "--per-object" in proc.stdout
