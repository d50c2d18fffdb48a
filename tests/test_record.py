"""semmap.record: a recording written to a file reads back with the fixed entity tree and the right content."""

from __future__ import annotations

import io
import math
from collections import defaultdict

import numpy as np
import pytest
from PIL import Image as PILImage

from semmap.detection.base import CLASS_LIST
from semmap.evaluation.omq import score_map
from semmap.io.benchbot import ClassVocabulary
from semmap.record import (
    STATUS_RADII,
    RecordConfig,
    log_frame,
    log_map,
    read_recording,
    log_objects,
    log_trajectories,
    close_recording,
    open_recording,
)
from semmap.types import Environment, Frame, GroundTruthMap, Intrinsics, ObjectMap, Trajectory

N_FRAMES = 7
CONFIG = RecordConfig(frame_stride=3, image_scale=0.5, max_map_points=50)
K = Intrinsics(fx=50.0, fy=50.0, cx=31.5, cy=23.5, width=64, height=48)


def one_hot(cls: str, p: float) -> np.ndarray:
    probs = np.zeros(len(CLASS_LIST))
    probs[CLASS_LIST.index(cls)] = p
    return probs


def scene() -> tuple[list[Frame], np.ndarray, GroundTruthMap, ObjectMap]:
    """Seven random 64x48 frames walking along x, a chair and a sofa (a synonym of couch), three proposals."""
    rng = np.random.default_rng(0)
    poses = np.repeat(np.eye(4)[None], N_FRAMES, axis=0)
    poses[:, 0, 3] = np.arange(N_FRAMES) * 0.1
    frames = [Frame(index=i, timestamp=0.1 * i, rgb=rng.integers(0, 256, (48, 64, 3), dtype=np.uint8),
                    depth=rng.uniform(0.5, 3.0, (48, 64)).astype(np.float32), intrinsics=K, pose_gt=poses[i])
              for i in range(N_FRAMES)]
    gt = GroundTruthMap(environment=Environment("testroom", 1), class_list=CLASS_LIST, synonyms={"sofa": "couch"},
                        classes=("chair", "sofa"), centroids=[[0, 0, 0.5], [3, 0, 0.5]],
                        extents=[[1, 1, 1], [2, 1, 1]], isgroup=[False, False], ids=("chair_1", "sofa_1"))
    predicted = ObjectMap(CLASS_LIST, centroids=[[0, 0, 0.5], [-4, 0, 0.5], [0, 5, 0.5]],
                          extents=[[1, 1, 1], [1, 1, 1], [2, 2, 2]],
                          label_probs=[one_hot("chair", 0.9), one_hot("couch", 0.8), one_hot("table", 0.7)])
    return frames, poses, gt, predicted


def read_back(path) -> dict[str, list[dict]]:
    return defaultdict(list, read_recording(path))


def column(chunks: dict[str, list[dict]], entity: str, name: str) -> list:
    """One column of an entity, its rows from all chunks concatenated."""
    return [value for chunk in chunks[entity] if name in chunk for value in chunk[name]]


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> dict[str, list[dict]]:
    frames, poses, gt, predicted = scene()
    per_object = score_map(gt, predicted, ClassVocabulary.from_ground_truths([gt])).per_object
    path = tmp_path_factory.mktemp("run") / "recording.rrd"
    rec = open_recording(path, CONFIG, recording_name="test run")
    for frame, pose in zip(frames, poses):
        log_frame(rec, frame, pose, CONFIG)
    timestamps = np.array([f.timestamp for f in frames])
    log_trajectories(rec, Trajectory(timestamps, poses), Trajectory(timestamps, poses))
    map_points = np.random.default_rng(1).uniform(-1, 1, (200, 3))
    log_map(rec, map_points, np.full((200, 3), 0.5), CONFIG)
    log_objects(rec, predicted, gt, per_object)
    assert not path.exists(), "a recording must appear under its name only once it is complete"
    close_recording(rec, path)
    assert not list(path.parent.glob(".*"))
    return read_back(path)


def test_recording_read_back_has_the_fixed_entity_tree(recording):
    expected = {"world", "world/camera", "world/camera/image", "world/camera/image/rgb", "world/camera/image/depth",
                "world/trajectory/estimated", "world/trajectory/ground_truth", "world/map",
                "world/objects/predicted", "world/objects/ground_truth"}
    assert expected <= set(recording)


def test_one_box_per_object_with_half_extents_and_the_omq_status_in_labels_and_radii(recording):
    [pred_half] = column(recording, "world/objects/predicted", "Boxes3D:half_sizes")
    [pred_centers] = column(recording, "world/objects/predicted", "Boxes3D:centers")
    [gt_half] = column(recording, "world/objects/ground_truth", "Boxes3D:half_sizes")
    assert (len(pred_half), len(pred_centers), len(gt_half)) == (3, 3, 2)
    np.testing.assert_allclose(gt_half, [[0.5, 0.5, 0.5], [1, 0.5, 0.5]])
    [pred_labels] = column(recording, "world/objects/predicted", "Boxes3D:labels")
    [gt_labels] = column(recording, "world/objects/ground_truth", "Boxes3D:labels")
    assert pred_labels == ["chair 0.90 TP", "couch 0.80 FP", "table 0.70 FP"]
    assert gt_labels == ["chair TP", "couch FN"]  # "sofa" resolved through the GT's synonyms
    [gt_classes] = column(recording, "world/objects/ground_truth", "Boxes3D:class_ids")
    assert gt_classes == [CLASS_LIST.index("chair"), CLASS_LIST.index("couch")]
    [pred_radii] = column(recording, "world/objects/predicted", "Boxes3D:radii")
    np.testing.assert_allclose(pred_radii, [STATUS_RADII["TP"], STATUS_RADII["FP"], STATUS_RADII["FP"]])


def test_camera_and_images_are_logged_every_stride_th_frame_at_the_scaled_size(recording):
    for entity in ("world/camera", "world/camera/image/rgb", "world/camera/image/depth"):
        assert sorted(column(recording, entity, "frame")) == [0, 3, 6], entity
    assert len(column(recording, "world/camera", "frame")) == math.ceil(N_FRAMES / CONFIG.frame_stride)
    assert column(recording, "world/camera/image/rgb", "EncodedImage:media_type") == [["image/jpeg"]] * 3
    blob = column(recording, "world/camera/image/rgb", "EncodedImage:blob")[0][0]
    assert PILImage.open(io.BytesIO(bytes(blob))).size == (32, 24)
    resolutions = column(recording, "world/camera/image", "Pinhole:resolution")
    assert all(r == [[32.0, 24.0]] for r in resolutions)


def test_map_is_a_static_subset_of_max_map_points(recording):
    [positions] = column(recording, "world/map", "Points3D:positions")
    assert len(positions) == CONFIG.max_map_points
    assert "frame" not in recording["world/map"][0]


def test_disabled_config_writes_no_file_and_logging_is_a_no_op(tmp_path):
    frames, poses, gt, predicted = scene()
    config = RecordConfig(enabled=False)
    rec = open_recording(tmp_path / "recording.rrd", config)
    log_frame(rec, frames[0], poses[0], config)
    log_objects(rec, predicted, gt, None)
    assert not (tmp_path / "recording.rrd").exists()


def test_unknown_class_names_keep_their_raw_text_with_the_background_id_and_no_status_without_a_table(tmp_path):
    gt = GroundTruthMap(environment=Environment("testroom", 1), class_list=("stool", "chair"), synonyms={},
                        classes=("stool",), centroids=[[0, 0, 0.5]], extents=[[1, 1, 1]], isgroup=[False],
                        ids=("stool_1",))
    predicted = ObjectMap(("Chair", "gizmo", "background"), centroids=[[0, 0, 0.5], [1, 0, 0.5]],
                          extents=[[1, 1, 1], [1, 1, 1]], label_probs=[[0.6, 0.1, 0.3], [0.1, 0.2, 0.7]])
    path = tmp_path / "recording.rrd"
    rec = open_recording(path, CONFIG)
    log_objects(rec, predicted, gt, None)
    close_recording(rec, path)
    chunks = read_back(path)
    background = CLASS_LIST.index("background")
    assert column(chunks, "world/objects/ground_truth", "Boxes3D:labels") == [["stool"]]
    assert column(chunks, "world/objects/ground_truth", "Boxes3D:class_ids") == [[background]]
    # background is never the predicted class, even where it has the most mass; names are resolved lower-cased
    assert column(chunks, "world/objects/predicted", "Boxes3D:labels") == [["chair 0.60", "gizmo 0.20"]]
    assert column(chunks, "world/objects/predicted", "Boxes3D:class_ids") == [[CLASS_LIST.index("chair"), background]]
