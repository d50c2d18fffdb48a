"""BenchBot JSON readers and writers: the bundled ground truths load, files round-trip, bad input is named."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import gt_doc, one_hot, results_doc, scd_results_doc
from semmap.errors import InputError
from semmap.io.benchbot import (
    bundled_ground_truth_dir, load_ground_truth, load_ground_truths, load_results, parse_ground_truth,
    parse_results, pose_from_benchbot, write_ground_truth, write_results,
)
from semmap.types import check_rigid

GOOD_OBJECT = {"label_probs": one_hot("chair"), "centroid": [1, 2, 0.5], "extent": [0.5, 0.5, 1.0]}


def test_bundled_ground_truths_are_the_ten_develop_maps_with_their_licence():
    gts = load_ground_truths()
    assert sorted(gts) == [f"{n}:{v}" for n in ("house", "miniroom") for v in range(1, 6)]
    assert all(16 <= len(gts[f"miniroom:{v}"]) <= 19 for v in range(1, 6))
    assert all(55 <= len(gts[f"house:{v}"]) <= 57 for v in range(1, 6))
    assert sum(gts["house:1"].isgroup) == 4
    assert "Queensland University of Technology" in (bundled_ground_truth_dir() / "LICENSE.txt").read_text()


def test_start_pose_becomes_a_rigid_camera_to_world_matrix():
    gt = load_ground_truths()["miniroom:1"]
    check_rigid(gt.start_pose)
    assert gt.start_pose[:3, 3] == pytest.approx([1.2, 1.5, 0.3])
    assert gt.trajectory_poses.shape[1:] == (4, 4)
    # qw=qz magnitude 0.7 each: a -90 degree turn about z once normalised
    assert pose_from_benchbot([0.7, 0, 0, -0.7, 0, 0, 0])[:3, :3] @ [1, 0, 0] == pytest.approx([0, -1, 0])


def test_results_round_trip_through_the_writer(tmp_path):
    doc = results_doc([GOOD_OBJECT, GOOD_OBJECT | {"centroid": [0, 0, 0]}])
    res = parse_results(doc)
    path = write_results(tmp_path / "out" / "results.json", res.object_map, res.environments[0], res.task_details)
    again = load_results(path)
    np.testing.assert_array_equal(again.object_map.centroids, res.object_map.centroids)
    np.testing.assert_array_equal(again.object_map.label_probs, res.object_map.label_probs)
    assert again.environments[0].key == "miniroom:1"
    assert list(tmp_path.joinpath("out").iterdir()) == [path]            # no temporary file left behind


def test_ground_truth_round_trips_through_the_writer(tmp_path):
    gt = load_ground_truths()["house:2"]
    again = load_ground_truth(write_ground_truth(tmp_path / "gt.json", gt))
    assert again.classes == gt.classes and again.ids == gt.ids
    np.testing.assert_array_equal(again.extents, gt.extents)
    np.testing.assert_array_equal(again.isgroup, gt.isgroup)


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.pop("task_details"), "task_details"),
    (lambda d: d["task_details"].pop("results_format"), "task_details.results_format"),
    (lambda d: d["task_details"].update(results_format="object_map_v2"), "task_details.results_format"),
    (lambda d: d["results"].update(state_list=["added", "removed", "unchanged"]), "task_details.results_format"),
    (lambda d: d.update(environment_details=[]), "environment_details"),
    (lambda d: d["environment_details"].append({"name": "house", "variant": 1}), "environment_details"),
    (lambda d: d["environment_details"][0].update(variant="one"), "environment_details[0].variant"),
    (lambda d: d["results"].pop("class_list"), "results.class_list"),
    (lambda d: d["results"].update(class_list=[]), "results.class_list"),
    (lambda d: d["results"].update(class_list=["chair", 3]), "results.class_list"),
    (lambda d: d["results"].pop("objects"), "results.objects"),
    (lambda d: d["results"]["objects"][1].pop("extent"), "results.objects[1].extent"),
    (lambda d: d["results"]["objects"][1].update(centroid=[0, 0]), "results.objects[1].centroid"),
    (lambda d: d["results"]["objects"][1].update(centroid=[0, "x", 0]), "results.objects[1].centroid"),
    (lambda d: d["results"]["objects"][1].update(centroid=[0, True, 0]), "results.objects[1].centroid"),
    (lambda d: d["results"]["objects"][1].update(extent=[1, -1, 1]), "results.objects[1].extent"),
    (lambda d: d["results"]["objects"][1].update(extent=[1, float("nan"), 1]), "results.objects[1].extent"),
    (lambda d: d["results"]["objects"][1].update(label_probs=[0.5] * 30), "results.objects[1].label_probs"),
    (lambda d: d["results"]["objects"][1].update(label_probs="chair"), "results.objects[1].label_probs"),
    (lambda d: d["results"]["objects"][1].update(label_probs=[-0.5] + [0.0] * 30), "results.objects[1].label_probs"),
])
def test_bad_results_name_the_file_and_field(tmp_path, mutate, field):
    doc = results_doc([GOOD_OBJECT, dict(GOOD_OBJECT)])
    mutate(doc)
    path = tmp_path / "results.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as err:
        load_results(path)
    assert err.value.field == field
    assert str(err.value).startswith(f"{path}: {field}: ")


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.pop("environment"), "environment"),
    (lambda d: d["environment"].pop("name"), "environment.name"),
    (lambda d: d["format"].update(name="object_map"), "format.name"),
    (lambda d: d["ground_truth"].pop("objects"), "ground_truth.objects"),
    (lambda d: d["ground_truth"]["objects"][0].pop("class"), "ground_truth.objects[0].class"),
    (lambda d: d["ground_truth"]["objects"][0].update(extent=[1, 1]), "ground_truth.objects[0].extent"),
    (lambda d: d["ground_truth"]["objects"][0].update(isgroup="yes"), "ground_truth.objects[0].isgroup"),
    (lambda d: d["ground_truth"].update(synonyms=["sofa"]), "ground_truth.synonyms"),
    (lambda d: d["environment"].update(start_pose=[1, 0, 0]), "environment.start_pose"),
])
def test_bad_ground_truth_names_the_file_and_field(tmp_path, mutate, field):
    doc = gt_doc([{"class": "chair", "centroid": [0, 0, 0], "extent": [1, 1, 1]}])
    mutate(doc)
    path = tmp_path / "gt.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as err:
        load_ground_truth(path)
    assert err.value.field == field and str(path) in str(err.value)


def test_unparseable_json_names_the_file_and_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"results":\n  [1, 2,,]}')
    with pytest.raises(InputError, match=r"broken.json: not valid JSON \(line 2"):
        load_results(path)


def test_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot read file"):
        load_results(tmp_path / "nope.json")


def test_ground_truth_folder_skips_other_json_and_first_file_wins(tmp_path):
    (tmp_path / "a.json").write_text(json.dumps(gt_doc([{"class": "chair", "centroid": [0, 0, 0], "extent": [1, 1, 1]}])))
    (tmp_path / "b.json").write_text(json.dumps(gt_doc([])))
    (tmp_path / "notes.json").write_text(json.dumps({"hello": 1}))
    gts = load_ground_truths(tmp_path)
    assert list(gts) == ["testroom:1"] and len(gts["testroom:1"]) == 1


def test_ground_truth_class_list_falls_back_to_object_labels():
    doc = gt_doc([{"class": "chair", "centroid": [0, 0, 0], "extent": [1, 1, 1]}])
    doc["environment"]["object_labels"] = doc["ground_truth"].pop("class_list")[:-1]
    assert parse_ground_truth(doc).class_list[-1] == "person"


# ---------------------------------------------------------------------------------------------- scene change detection

STATE_OBJECT = GOOD_OBJECT | {"state_probs": [0.7, 0.2, 0.1]}


def test_results_with_states_keep_each_objects_state_probs_over_the_files_state_list():
    doc = scd_results_doc([STATE_OBJECT, STATE_OBJECT | {"state_probs": [0.0, 0.5, 0.5]}],
                          envs=(("miniroom", 1), ("miniroom", 2)))
    res = parse_results(doc)
    assert res.is_scene_change and res.results_format == "object_map_with_states"
    assert res.object_map.state_list == ("added", "removed", "unchanged")
    np.testing.assert_array_equal(res.object_map.state_probs, [[0.7, 0.2, 0.1], [0.0, 0.5, 0.5]])
    assert [e.key for e in res.environments] == ["miniroom:1", "miniroom:2"]
    plain = parse_results(results_doc([GOOD_OBJECT]))
    assert not plain.is_scene_change and not plain.object_map.has_states and plain.object_map.state_probs is None


def test_results_with_states_round_trip_through_the_writer_as_object_map_with_states(tmp_path):
    doc = scd_results_doc([STATE_OBJECT], envs=(("house", 1), ("house", 2)), state_list=("unchanged", "added",
                                                                                         "removed"))
    res = parse_results(doc)
    path = write_results(tmp_path / "scd.json", res.object_map, res.environments)
    again = load_results(path)
    assert again.is_scene_change and [e.key for e in again.environments] == ["house:1", "house:2"]
    assert again.object_map.state_list == ("unchanged", "added", "removed")
    np.testing.assert_array_equal(again.object_map.state_probs, res.object_map.state_probs)


def test_an_empty_map_with_states_parses():
    res = parse_results(scd_results_doc([]))
    assert len(res.object_map) == 0 and res.object_map.state_probs.shape == (0, 3)


@pytest.mark.parametrize("mutate, field, reason", [
    (lambda d: d["results"]["objects"][1].update(state_probs=[0.5, 0.5]), "results.objects[1].state_probs",
     "2 values, state_list has 3"),
    (lambda d: d["results"]["objects"][1].pop("state_probs"), "results.objects[1].state_probs", "missing"),
    (lambda d: d["results"]["objects"][1].update(state_probs=[0.5, -0.1, 0.5]), "results.objects[1].state_probs",
     "negative"),
    (lambda d: d["results"]["objects"][1].update(state_probs="added"), "results.objects[1].state_probs",
     "list of numbers"),
    (lambda d: d["results"].pop("state_list"), "results.state_list", "missing"),
    (lambda d: d["results"].update(state_list=[]), "results.state_list", "empty"),
    (lambda d: d["results"].update(state_list=["added", "removed", "constant"]), "results.state_list[2]",
     "unknown state 'constant'; the states are added, removed, unchanged"),
    (lambda d: d["results"].update(state_list=["added", "added", "removed"]), "results.state_list[1]", "twice"),
    (lambda d: d["environment_details"].pop(), "environment_details", "expected 2 entries"),
    (lambda d: d["environment_details"].__setitem__(1, {"name": "house", "variant": 2}), "environment_details",
     "same environment, got testroom:1, house:2"),
])
def test_bad_results_with_states_name_the_file_and_field(tmp_path, mutate, field, reason):
    doc = scd_results_doc([STATE_OBJECT, dict(STATE_OBJECT)])
    mutate(doc)
    path = tmp_path / "scd.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as err:
        load_results(path)
    assert err.value.field == field and reason in err.value.message
    assert str(err.value).startswith(f"{path}: {field}: ")


def test_ground_truth_keeps_each_objects_dict_as_read():
    doc = gt_doc([{"class": "chair", "centroid": [0, 0, 0], "extent": [1, 1, 1], "colour": "red"}])
    gt = parse_ground_truth(doc)
    assert gt.object_details == tuple(doc["ground_truth"]["objects"])
    assert not gt.isgroup[0] and gt.ids == ("object_0",)     # the parsed fields fill in what the dict leaves out


def test_object_details_that_no_longer_describe_the_objects_are_refused():
    import dataclasses

    gt = parse_ground_truth(gt_doc([{"class": "chair", "centroid": [0, 0, 0], "extent": [1, 1, 1]}]))
    with pytest.raises(ValueError, match="does not describe object 0"):
        dataclasses.replace(gt, centroids=np.ones((1, 3)))
    moved = dataclasses.replace(gt, centroids=np.ones((1, 3)), object_details=())
    assert moved.centroids[0].tolist() == [1, 1, 1]
