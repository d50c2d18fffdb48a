"""Every kind of bad input ends in an InputError that names the file and the field, and destroys nothing.

Three things are checked for each case: (a) the error type (``InputError``; for ``semmap eval``, exit status
2 with one line on stderr), (b) that the message names the file and the field (or line) at fault, and (c)
that nothing earlier is lost: loading a broken sequence folder changes no file in it, and a failing
``semmap eval BAD --json OUT`` leaves an earlier OUT byte-identical.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from conftest import gt_doc, one_hot, results_doc, scd_results_doc
from semmap.cli import main
from semmap.errors import InputError
from semmap.evaluation.omq import evaluate_files, score_map
from semmap.io.benchbot import DEFAULT_CLASS_LIST, load_ground_truth, load_results, parse_ground_truth, parse_results
from semmap.sources.sequence import SequenceWriter, load_sequence
from semmap.types import Frame, Intrinsics

K = Intrinsics(fx=30.0, fy=30.0, cx=15.5, cy=11.5, width=32, height=24)
N_FRAMES = 3


# ---------------------------------------------------------------------------------------------- sequence folders


def write_sequence(root: Path, n: int = N_FRAMES) -> Path:
    """A small hand-made sequence folder: 32x24 frames with masks and odometry, camera moving along x."""
    rng = np.random.default_rng(0)
    writer = SequenceWriter(root, K, {"scene": "hand-made"})
    for i in range(n):
        pose = np.eye(4)
        pose[0, 3] = 0.1 * i
        writer.add(Frame(i, float(i), rng.integers(0, 256, (24, 32, 3), dtype=np.uint8),
                         rng.uniform(0.5, 3.0, (24, 32)).astype(np.float32), K, pose_gt=pose, pose_odom=pose,
                         instance_ids=rng.integers(0, 5, (24, 32)).astype(np.uint16),
                         class_ids=rng.integers(0, 31, (24, 32)).astype(np.uint8)))
    return writer.close()


@pytest.fixture(scope="module")
def good_sequence(tmp_path_factory) -> Path:
    root = write_sequence(tmp_path_factory.mktemp("good") / "seq")
    seq = load_sequence(root)  # the undamaged folder loads, so each case below fails for its damage alone
    assert len(seq) == N_FRAMES and seq.has_masks and seq.odometry is not None
    for frame in seq:
        assert frame.depth.shape == (24, 32)
    return root


def checksums(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root``, by relative path (new or removed files show up too)."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def edit_json(name: str, **changes):
    def damage(d: Path) -> None:
        doc = json.loads((d / name).read_text())
        doc.update(changes)
        (d / name).write_text(json.dumps(doc))
    return damage


def edit_pose_rows(edit):
    """Apply ``edit`` to the list of data rows of poses.txt (comments kept)."""
    def damage(d: Path) -> None:
        lines = (d / "poses.txt").read_text().splitlines()
        comments = [line for line in lines if line.startswith("#")]
        rows = edit([line for line in lines if not line.startswith("#")])
        (d / "poses.txt").write_text("\n".join(comments + rows) + "\n")
    return damage


def scale_rotation_of_row_1(rows: list[str]) -> list[str]:
    """Frame 1's quaternion doubled: q = 2 q_unit is the rotation scaled by 4 (q v q* has |q|^2), not rigid."""
    values = rows[1].split()
    values[4:8] = [repr(2 * float(v)) for v in values[4:8]]
    return [*rows[:1], " ".join(values), *rows[2:]]


def empty_sequence(d: Path) -> None:
    shutil.rmtree(d)
    write_sequence(d, n=0)


def save_png(rel: str, array: np.ndarray):
    return lambda d: Image.fromarray(array).save(d / rel)


# (case id, damage, file at fault (relative), field (None: the whole file is at fault), words of the reason)
SEQUENCE_CASES = [
    ("rgb_png_is_garbage_bytes", lambda d: (d / "rgb" / "000001.png").write_bytes(b"not a png " * 20),
     "rgb/000001.png", None, "unreadable"),
    ("depth_png_is_truncated",
     lambda d: (d / "depth" / "000002.png").write_bytes((d / "depth" / "000002.png").read_bytes()[:80]),
     "depth/000002.png", None, "truncated"),
    ("depth_png_has_the_wrong_size", save_png("depth/000001.png", np.zeros((12, 16), np.uint16)),
     "depth/000001.png", "size", "16x12, intrinsics.json says 32x24"),
    ("instance_png_has_the_wrong_size", save_png("instance/000001.png", np.zeros((24, 31), np.uint16)),
     "instance/000001.png", "size", "31x24"),
    ("intrinsics_zero_focal_length", edit_json("intrinsics.json", fx=0), "intrinsics.json", "fx", "focal length"),
    ("intrinsics_negative_focal_length", edit_json("intrinsics.json", fy=-30.0), "intrinsics.json", "fy",
     "focal length"),
    ("intrinsics_infinite_width", edit_json("intrinsics.json", width=float("inf")), "intrinsics.json", "width",
     "positive integer"),
    ("intrinsics_nan_depth_scale", edit_json("intrinsics.json", depth_scale=float("nan")), "intrinsics.json",
     "depth_scale", "positive number"),
    ("sequence_json_is_not_an_object", lambda d: (d / "sequence.json").write_text("[3]"), "sequence.json", None,
     "expected an object"),
    ("empty_sequence_has_no_frames", empty_sequence, "poses.txt", "rows", "no frames"),
    ("poses_txt_missing_a_row", edit_pose_rows(lambda rows: rows[:1] + rows[2:]), "poses.txt", "rows",
     "2 rows, but rgb/, depth/, instance/, class/ hold 3 images each"),
    ("poses_txt_extra_row", edit_pose_rows(lambda rows: rows + ["3.0 0.3 0 0 0 0 0 1"]), "poses.txt", "rows",
     "4 rows"),
    ("poses_txt_scaled_rotation", edit_pose_rows(scale_rotation_of_row_1), "poses.txt", "line 4", "norm 2"),
    ("odometry_txt_missing_a_row",
     lambda d: (d / "odometry.txt").write_text("\n".join((d / "odometry.txt").read_text().splitlines()[:-1])),
     "odometry.txt", "rows", "2 rows, poses.txt has 3"),
]


@pytest.mark.parametrize("damage, rel, field, reason", [c[1:] for c in SEQUENCE_CASES],
                         ids=[c[0] for c in SEQUENCE_CASES])
def test_broken_sequence_folder_names_file_and_field_and_is_left_unchanged(tmp_path, good_sequence, damage, rel,
                                                                          field, reason):
    root = tmp_path / "seq"
    shutil.copytree(good_sequence, root)
    damage(root)
    before = checksums(root)
    with pytest.raises(InputError) as err:
        for _ in load_sequence(root):  # images are read lazily: reading every frame reaches them all
            pass
    assert err.value.path == root / rel
    assert err.value.field == field
    assert str(err.value).startswith(f"{root / rel}: {field + ': ' if field else ''}")
    assert reason in err.value.message
    assert checksums(root) == before


# ---------------------------------------------------------------------------------------------- depth values


def _depth(value=None, shape=(24, 32)) -> np.ndarray:
    depth = np.full(shape, 1.5, np.float32)
    if value is not None:
        depth[3, 4] = value
    return depth


@pytest.mark.parametrize("depth, reason", [
    (_depth(np.nan), "finite and non-negative"),
    (_depth(np.inf), "finite and non-negative"),
    (_depth(-np.inf), "finite and non-negative"),
    (_depth(-0.01), "finite and non-negative"),
    (_depth(shape=(32, 24)), "expected shape (24, 32) from the intrinsics, got (32, 24)"),
    (_depth(shape=(24, 32, 1)), "expected shape (24, 32)"),
    (_depth().astype(np.float64), "float32"),
], ids=["nan", "inf", "minus_inf", "negative", "transposed_shape", "extra_axis", "float64"])
def test_frame_with_bad_depth_is_an_input_error_on_depth(depth, reason):
    with pytest.raises(InputError) as err:
        Frame(0, 0.0, np.zeros((24, 32, 3), np.uint8), depth, K, pose_gt=np.eye(4))
    assert err.value.field == "depth" and str(err.value).startswith("depth: ")
    assert reason in err.value.message


def test_zero_depth_marks_invalid_pixels_and_is_not_an_error():
    assert Frame(0, 0.0, np.zeros((24, 32, 3), np.uint8), _depth(0.0), K).depth[3, 4] == 0


# ---------------------------------------------------------------------------------------------- JSON files

CHAIR = {"class": "chair", "centroid": [0.0, 0.0, 0.5], "extent": [1.0, 1.0, 1.0], "ID_name": "chair_1"}
CHAIR_PROPOSAL = {"label_probs": one_hot("chair", 0.9), "centroid": [0.1, 0.0, 0.5], "extent": [1.0, 1.0, 1.0]}


def good_results() -> dict:
    return results_doc([dict(CHAIR_PROPOSAL)], env=("testroom", 1))


def good_gt() -> dict:
    return gt_doc([dict(CHAIR)])


def set_in(doc, keys, value):
    for key in keys[:-1]:
        doc = doc[key]
    doc[keys[-1]] = value


def delete_in(doc, keys):
    for key in keys[:-1]:
        doc = doc[key]
    del doc[keys[-1]]


def _set(*keys, value):
    return lambda d: set_in(d, keys, value)


def _del(*keys):
    return lambda d: delete_in(d, keys)


OBJ = ("results", "objects", 0)
GT_OBJ = ("ground_truth", "objects", 0)

# (case id, which file is bad, damage, field)
JSON_CASES = [
    ("results_missing_task_details", "results", _del("task_details"), "task_details"),
    ("results_missing_results", "results", _del("results"), "results"),
    ("results_missing_objects", "results", _del("results", "objects"), "results.objects"),
    ("results_object_missing_extent", "results", _del(*OBJ, "extent"), "results.objects[0].extent"),
    ("results_object_missing_label_probs", "results", _del(*OBJ, "label_probs"), "results.objects[0].label_probs"),
    ("results_string_centroid", "results", _set(*OBJ, "centroid", value="0, 0, 0.5"), "results.objects[0].centroid"),
    ("results_string_in_centroid", "results", _set(*OBJ, "centroid", value=[0, "0", 0.5]),
     "results.objects[0].centroid"),
    ("results_objects_not_a_list", "results", _set("results", "objects", value={"0": CHAIR_PROPOSAL}),
     "results.objects"),
    ("results_label_probs_a_string", "results", _set(*OBJ, "label_probs", value="chair"),
     "results.objects[0].label_probs"),
    ("results_label_probs_too_short", "results", _set(*OBJ, "label_probs", value=one_hot("chair")[:-1]),
     "results.objects[0].label_probs"),
    ("results_label_probs_too_long", "results", _set(*OBJ, "label_probs", value=one_hot("chair") + [0.0]),
     "results.objects[0].label_probs"),
    ("results_negative_extent", "results", _set(*OBJ, "extent", value=[1.0, -0.5, 1.0]), "results.objects[0].extent"),
    ("results_integer_too_large_for_a_float", "results", _set(*OBJ, "centroid", value=[10 ** 400, 0, 0]),
     "results.objects[0].centroid"),
    ("results_variant_not_an_ascii_integer", "results", _set("environment_details", 0, "variant", value="²"),
     "environment_details[0].variant"),
    ("results_duplicated_environment", "results",
     lambda d: d["environment_details"].append({"name": "testroom", "variant": 1}), "environment_details[1]"),
    ("gt_missing_environment", "gt", _del("environment"), "environment"),
    ("gt_missing_objects", "gt", _del("ground_truth", "objects"), "ground_truth.objects"),
    ("gt_ground_truth_not_an_object", "gt", _set("ground_truth", value="class_list"), "ground_truth"),
    ("gt_object_missing_class", "gt", _del(*GT_OBJ, "class"), "ground_truth.objects[0].class"),
    ("gt_object_missing_centroid", "gt", _del(*GT_OBJ, "centroid"), "ground_truth.objects[0].centroid"),
    ("gt_class_a_number", "gt", _set(*GT_OBJ, "class", value=7), "ground_truth.objects[0].class"),
    ("gt_string_centroid", "gt", _set(*GT_OBJ, "centroid", value="0 0 0.5"), "ground_truth.objects[0].centroid"),
    ("gt_negative_extent", "gt", _set(*GT_OBJ, "extent", value=[-1.0, 1.0, 1.0]), "ground_truth.objects[0].extent"),
    ("gt_isgroup_a_string", "gt", _set(*GT_OBJ, "isgroup", value="yes"), "ground_truth.objects[0].isgroup"),
    ("gt_unknown_class", "gt", _set(*GT_OBJ, "class", value="dog"), "ground_truth.objects[0].class"),
    ("gt_start_pose_zero_quaternion", "gt", _set("environment", "start_pose", value=[0, 0, 0, 0, 1, 2, 0]),
     "environment.start_pose"),
    ("gt_trajectory_pose_wrong_length", "gt", _set("environment", "trajectory_poses", value=[[1, 0, 0, 0, 1, 2]]),
     "environment.trajectory_poses[0]"),
]


@pytest.fixture
def earlier_scores(tmp_path) -> Path:
    """OUT holding the result of an earlier, successful ``semmap eval --json OUT``."""
    (tmp_path / "earlier_results.json").write_text(json.dumps(good_results()))
    (tmp_path / "earlier_gt.json").write_text(json.dumps(good_gt()))
    out = tmp_path / "scores.json"
    assert main(["eval", str(tmp_path / "earlier_results.json"), "--gt", str(tmp_path / "earlier_gt.json"),
                 "--json", str(out)]) == 0
    assert json.loads(out.read_text())["scores"]["OMQ"] > 0.5
    return out


@pytest.mark.parametrize("bad, damage, field", [c[1:] for c in JSON_CASES], ids=[c[0] for c in JSON_CASES])
def test_bad_json_names_file_and_field_and_eval_keeps_the_earlier_scores(tmp_path, capsys, earlier_scores, bad,
                                                                        damage, field):
    docs = {"results": good_results(), "gt": good_gt()}
    damage(docs[bad])
    paths = {kind: tmp_path / f"{kind}.json" for kind in docs}
    for kind, doc in docs.items():
        paths[kind].write_text(json.dumps(doc))

    # the Python API: reading (or, for a GT class no vocabulary knows, scoring) raises the InputError
    with pytest.raises(InputError) as err:
        evaluate_files([load_results(paths["results"])], paths["gt"])
    assert err.value.path == paths[bad] and err.value.field == field
    assert str(err.value).startswith(f"{paths[bad]}: {field}: ")

    # the command line: exit status 2, one line naming the file and the field, the earlier OUT untouched
    earlier = earlier_scores.read_bytes()
    capsys.readouterr()
    status = main(["eval", str(paths["results"]), "--gt", str(paths["gt"]), "--json", str(earlier_scores)])
    stderr = capsys.readouterr().err
    assert status == 2
    assert stderr.endswith("\n") and stderr.count("\n") == 1 and "Traceback" not in stderr
    assert stderr.startswith(f"semmap eval: error: {paths[bad]}: {field}: ")
    assert earlier_scores.read_bytes() == earlier
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["earlier_results.json", "earlier_gt.json", "scores.json", "results.json", "gt.json"])  # no temp files


# Scene change detection: the results file names two scenes of one environment, each needing its ground truth.
SCD_OBJ = ("results", "objects", 0)

# (case id, damage to the results file, field, words of the reason)
SCD_CASES = [
    ("state_probs_shorter_than_state_list", _set(*SCD_OBJ, "state_probs", value=[0.1, 0.9]),
     "results.objects[0].state_probs", "2 values, state_list has 3"),
    ("state_probs_missing", _del(*SCD_OBJ, "state_probs"), "results.objects[0].state_probs", "missing required key"),
    ("state_list_missing", _del("results", "state_list"), "results.state_list", "missing required key"),
    ("state_list_unknown_state", _set("results", "state_list", value=["added", "removed", "constant"]),
     "results.state_list[2]", "unknown state 'constant'; the states are added, removed, unchanged"),
    ("one_scene_only", lambda d: d["environment_details"].pop(), "environment_details",
     "compares 2 scenes: expected 2 entries (scene 1, then scene 2), got 1"),
    ("scenes_of_two_environments", _set("environment_details", 1, value={"name": "house", "variant": 2}),
     "environment_details", "all entries must name the same environment, got testroom:1, house:2"),
    ("second_scene_without_ground_truth", _set("environment_details", 1, "variant", value=3),
     "environment_details[1].name",
     "scene change detection needs the ground truths of both scenes: no ground truth for environment 'testroom:3'"),
]


def scd_files(root: Path) -> tuple[Path, Path]:
    """A good SCD results file (the chair removed, proposed as removed) and a folder with both scenes' GTs."""
    (root / "gt").mkdir()
    (root / "gt" / "testroom_1.json").write_text(json.dumps(gt_doc([dict(CHAIR)], env=("testroom", 1))))
    (root / "gt" / "testroom_2.json").write_text(json.dumps(gt_doc([], env=("testroom", 2))))
    path = root / "scd.json"
    path.write_text(json.dumps(scd_results_doc([CHAIR_PROPOSAL | {"state_probs": [0.0, 0.9, 0.1]}])))
    return path, root / "gt"


def test_good_scd_files_score(tmp_path):
    path, gt = scd_files(tmp_path)
    (scores,), _ = evaluate_files([load_results(path)], gt)
    assert (scores.tp, scores.fn, scores.fp, scores.environment) == (1, 0, 0, "testroom:1:2")


@pytest.mark.parametrize("damage, field, reason", [c[1:] for c in SCD_CASES], ids=[c[0] for c in SCD_CASES])
def test_bad_scd_results_name_file_and_field_and_eval_keeps_the_earlier_scores(tmp_path, capsys, earlier_scores,
                                                                              damage, field, reason):
    path, gt = scd_files(tmp_path)
    doc = json.loads(path.read_text())
    damage(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as err:
        evaluate_files([load_results(path)], gt)
    assert err.value.path == path and err.value.field == field and reason in err.value.message
    assert str(err.value).startswith(f"{path}: {field}: ")

    earlier = earlier_scores.read_bytes()
    capsys.readouterr()
    status = main(["eval", str(path), "--gt", str(gt), "--json", str(earlier_scores)])
    stderr = capsys.readouterr().err
    assert status == 2 and stderr.count("\n") == 1 and "Traceback" not in stderr
    assert stderr.startswith(f"semmap eval: error: {path}: {field}: ")
    assert earlier_scores.read_bytes() == earlier


def test_semantic_slam_and_scd_files_are_not_scored_together(tmp_path):
    scd, gt = scd_files(tmp_path)
    slam = tmp_path / "slam.json"
    slam.write_text(json.dumps(good_results()))
    with pytest.raises(InputError) as err:
        evaluate_files([load_results(slam), load_results(scd)], gt)
    assert err.value.path == scd and err.value.field == "task_details.results_format"
    assert f"{slam} is 'object_map'" in err.value.message


def test_unknown_results_class_names_are_background_not_an_error():
    """The official rule (spec 2.4): a results class the GT does not know is background: no label, no FP cost."""
    gt = parse_ground_truth(good_gt())
    unknown = results_doc([CHAIR_PROPOSAL | {"label_probs": [0.0] * 31 + [1.0]}], env=("testroom", 1),
                          class_list=[*DEFAULT_CLASS_LIST, "dog"])
    nothing = results_doc([CHAIR_PROPOSAL | {"label_probs": [0.0] * 31}], env=("testroom", 1))
    s_unknown = score_map(gt, parse_results(unknown).object_map)
    s_nothing = score_map(gt, parse_results(nothing).object_map)
    assert (s_unknown.tp, s_unknown.fp, s_unknown.fn, s_unknown.fp_cost) == (0, 1, 1, 0.0)
    assert s_unknown.official() == s_nothing.official()


def test_unknown_gt_class_is_rejected_when_scored_not_when_read(tmp_path):
    """A GT file is read without a vocabulary; its classes are checked against it when it is scored."""
    doc = good_gt()
    doc["ground_truth"]["objects"].append(CHAIR | {"class": "Sofa"})  # neither in class_list nor a synonym
    path = tmp_path / "gt.json"
    path.write_text(json.dumps(doc))
    gt = load_ground_truth(path)
    with pytest.raises(InputError, match=r"gt\.json: ground_truth\.objects\[1\]\.class: class 'Sofa'"):
        score_map(gt, parse_results(good_results()).object_map)
    doc["ground_truth"]["synonyms"] = {"sofa": "couch"}  # looked up lower-cased, through the synonyms
    path.write_text(json.dumps(doc))
    assert score_map(load_ground_truth(path), parse_results(good_results()).object_map).fn == 1


def test_two_variants_of_one_environment_are_not_a_duplicate():
    """Scene change detection lists two variants of one environment: that is not the duplicate rejected above."""
    doc = good_results()
    doc["environment_details"].append({"name": "testroom", "variant": 2})
    assert [e.key for e in parse_results(doc).environments] == ["testroom:1", "testroom:2"]


# ---------------------------------------------------------------------------------------------- Hydra overrides


def test_override_naming_an_unknown_variant_lists_the_options():
    from semmap.config import compose_config, group_options
    from semmap.pipeline import PipelineConfig

    with pytest.raises(InputError) as err:
        compose_config("config", ["registration=magic"], PipelineConfig)
    options = group_options("registration")
    assert {"icp", "gt", "multiway"} <= set(options)
    assert err.value.field == "override registration=magic"
    assert str(err.value) == f"override registration=magic: unknown option 'magic'; options: {', '.join(options)}"


@pytest.mark.parametrize("override, moved", [
    ("registration.voxel_size=0.05", "registration.clouds.voxel_size"),
    ("registration.icp_distance_voxels=2", "registration.clouds.distance_voxels"),
    ("registration.prior=constant_velocity", "registration.prior.kind"),
    ("registration.anchor=fixed", "registration.anchor.kind"),
    ("registration.trajectory=run/trajectory_est.txt", "registration.replay.trajectory"),
])
def test_a_registration_key_of_before_its_parts_names_the_key_and_where_it_is_now(override, moved):
    from semmap.config import compose_config
    from semmap.pipeline import PipelineConfig

    key = override.partition("=")[0]
    with pytest.raises(InputError) as err:
        compose_config("config", [override], PipelineConfig)
    assert err.value.field == "overrides"
    assert key in str(err.value) and str(err.value).endswith(f"; it is {moved} now")


def test_an_unknown_registration_key_names_its_part_and_an_unknown_method_lists_the_known_ones():
    from semmap.config import compose_config
    from semmap.pipeline import PipelineConfig
    from semmap.registration import METHODS

    with pytest.raises(InputError) as err:
        compose_config("config", ["registration.clouds.voxel=0.05"], PipelineConfig)
    assert str(err.value) == ("overrides: Could not override 'registration.clouds.voxel': Key 'voxel' not in "
                              "'CloudsConfig'")
    with pytest.raises(InputError) as err:
        compose_config("config", ["registration.method=magic"], PipelineConfig)
    assert str(err.value) == f"registration.method: unknown method 'magic'; known: {', '.join(METHODS)}"
    with pytest.raises(InputError, match=r"^config: registration.clouds.snap_planes must be >= 0"):
        compose_config("config", ["registration.clouds.snap_planes=-1"], PipelineConfig)


def test_semmap_run_with_a_moved_registration_key_says_where_it_is_now_before_hydra_runs():
    import subprocess
    import sys

    from semmap.config import moved_key
    from semmap.pipeline import PipelineConfig

    assert moved_key("registration.prior", PipelineConfig) == "registration.prior.kind"
    assert moved_key("registration.prior.kind", PipelineConfig) is None   # the new key
    assert moved_key("registration.online.model_horizon", PipelineConfig) is None
    assert moved_key("mapping.voxel_size", PipelineConfig) is None
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", "run", "-m", "registration.voxel_size=0.02,0.05",
                           "registration.icp.method=colored", "progress=false"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "semmap run: error: registration.voxel_size is registration.clouds.voxel_size now"
