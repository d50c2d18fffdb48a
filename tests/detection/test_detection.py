"""Detectors behind one interface: class restriction and label modes, the oracle's fusion through estimated
poses, lift2d's association without instance ids, its mask degradations and its plug-in point."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from semmap.detection import CLASS_LIST, DetectorConfig, MaskNoiseConfig, make_detector
from semmap.detection.base import OBJECT_CLASSES, finalise, floor_height, rest_on_supports, temper
from semmap.detection.calibration import (Calibration, bundled_calibration, calibration_model, calibration_name,
                                         fit)
from semmap.detection.fusion import instance_mask, labelled_instances
from semmap.detection.lift2d import Segment, erode
from semmap.errors import InputError
from semmap.evaluation.omq import score_map
from semmap.io.benchbot import ClassVocabulary
from semmap.mapping import MappingConfig, WorldMap
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import SensorConfig

SENSOR = SensorConfig(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)


@pytest.fixture(scope="module")
def twin():
    """Twenty noisy frames of twin miniroom:1 on the active path, and its ground truth."""
    source = open_source(SceneSpec(name="miniroom_1", kind="twin", environment="miniroom:1"), PathConfig(),
                         SENSOR, seed=0, max_frames=20)
    return list(source), source.ground_truth


def detect(config: DetectorConfig, frames, pose_of=lambda f: f.pose_gt, world=None):
    detector = make_detector(config)
    for frame in frames:
        if detector.observes(frame):   # as the pipeline asks
            detector.observe(frame, pose_of(frame))
    return detector.detect(WorldMap() if world is None else world)


def omq(twin, object_map):
    _, gt = twin
    return score_map(gt, object_map, ClassVocabulary.from_ground_truths([gt]))


def scores_for(*classes):
    scores = np.zeros((len(classes), len(OBJECT_CLASSES)))
    for i, c in enumerate(classes):
        scores[i, OBJECT_CLASSES.index(c)] = 1.0
    return scores


def test_every_kth_frame_observed_is_the_sequence_thinned_to_those_frames(twin):
    frames, _ = twin
    thinned = detect(DetectorConfig(name="oracle", every=3), frames)
    subset = detect(DetectorConfig(name="oracle"), [f for f in frames if f.index % 3 == 0])
    everything = detect(DetectorConfig(name="oracle"), frames)
    assert len(thinned) and np.array_equal(thinned.centroids, subset.centroids)
    assert np.array_equal(thinned.label_probs, subset.label_probs)
    assert not np.array_equal(thinned.centroids, everything.centroids) or len(thinned) != len(everything)


@pytest.mark.parametrize("every", [0, -2, 1.5])
def test_every_must_be_a_whole_number_of_frames(every):
    with pytest.raises(ValueError, match="detector.every"):
        DetectorConfig(name="lift2d", every=every)


def test_class_restriction_drops_objects_of_unknown_classes():
    boxes = np.zeros((3, 3)), np.ones((3, 3))
    result = finalise(DetectorConfig(classes=["chair", "bed"]), *boxes, scores_for("chair", "cup", "bed"))
    assert len(result) == 2 and result.class_list == CLASS_LIST
    assert [CLASS_LIST[i] for i in result.label_probs.argmax(1)] == ["chair", "bed"]


def test_one_hot_labels_put_the_configured_confidence_on_the_top_class_only():
    scores = np.array([[0.6, 0.3] + [0.0] * 28])
    result = finalise(DetectorConfig(labels="one_hot", one_hot_confidence=0.9), np.zeros((1, 3)), np.ones((1, 3)),
                      scores)
    assert result.label_probs[0, 0] == pytest.approx(0.9) and result.label_probs[0, 1:].sum() == 0


def test_temperature_softens_or_sharpens_but_keeps_the_background_mass():
    probs = np.array([[0.6, 0.2, 0.0], [0.0, 0.0, 0.0]])
    soft, sharp = temper(probs, 4.0), temper(probs, 0.25)
    np.testing.assert_allclose(soft.sum(1), [0.8, 0.0])
    np.testing.assert_allclose(sharp.sum(1), [0.8, 0.0])
    assert soft[0, 0] < 0.6 < sharp[0, 0] and soft[0, 2] == 0.0


def test_an_association_grid_that_does_not_nest_the_fusion_voxels_is_rejected():
    with pytest.raises(ValueError, match="associate_voxel"):
        DetectorConfig(name="lift2d", voxel_size=0.02, associate_voxel=0.05)
    with pytest.raises(ValueError, match="support_gap"):
        DetectorConfig(support_gap=-0.1)


def test_unknown_class_or_detector_is_rejected():
    with pytest.raises(ValueError, match="unknown classes"):
        DetectorConfig(classes=["sofa bed"])
    with pytest.raises(ValueError, match="detector.name"):
        DetectorConfig(name="votenet3000")


def test_oracle_boxes_match_the_ground_truth_they_came_from(twin):
    frames, _ = twin
    scores = omq(twin, detect(DetectorConfig(name="oracle"), frames))
    assert scores.tp >= 8 and scores.fp == 0
    assert scores.avg_label == 1.0 and scores.avg_spatial > 0.5


def test_oracle_carries_the_registration_error_of_its_poses(twin):
    frames, _ = twin
    shift = np.eye(4)
    shift[:3, 3] = [0.15, -0.1, 0.0]
    exact = omq(twin, detect(DetectorConfig(name="oracle"), frames))
    shifted = omq(twin, detect(DetectorConfig(name="oracle"), frames, lambda f: shift @ f.pose_gt))
    assert shifted.avg_spatial < exact.avg_spatial - 0.1


def test_a_cup_seen_over_a_table_edge_is_extended_down_to_rest_on_the_table_top():
    # table top at 0.70, cup fused from 0.74 up (its foot hidden by the edge), chair foot 3 cm above the floor
    lo = np.array([[0.0, 0.0, 0.0], [0.4, 0.4, 0.74], [2.0, 0.0, 0.03]])
    hi = np.array([[1.0, 1.0, 0.70], [0.5, 0.5, 0.80], [2.5, 0.5, 0.90]])
    centroids, extents = rest_on_supports((lo + hi) / 2, hi - lo, floor_z=0.0, max_gap=0.1)
    bottoms, tops = centroids[:, 2] - extents[:, 2] / 2, centroids[:, 2] + extents[:, 2] / 2
    np.testing.assert_allclose(bottoms, [0.0, 0.70, 0.0], atol=1e-12)
    np.testing.assert_allclose(tops, hi[:, 2], atol=1e-12)
    same = rest_on_supports((lo + hi) / 2, hi - lo, floor_z=0.0, max_gap=0.0)
    np.testing.assert_array_equal(same[1], hi - lo)


def test_boxes_out_of_reach_beside_or_inside_a_larger_box_do_not_move():
    lo = np.array([[0.0, 0.0, 0.0],      # a shelf 0-1.5 m
                   [0.2, 0.2, 0.90],     # a book inside it: the shelf's top is above the book
                   [0.0, 0.0, 1.75],     # a clock 25 cm above the shelf's top: out of reach
                   [3.0, 3.0, 0.50]])    # a lamp on nothing it can be seen on
    hi = np.array([[1.0, 1.0, 1.50], [0.3, 0.3, 1.10], [0.2, 0.2, 1.90], [3.2, 3.2, 0.9]])
    centroids, extents = rest_on_supports((lo + hi) / 2, hi - lo, floor_z=0.0, max_gap=0.1)
    np.testing.assert_allclose(centroids - extents / 2, lo, atol=1e-12)


def test_the_floor_is_the_densest_low_layer_of_the_map_and_none_without_one(rng):
    floor = np.column_stack([rng.uniform(0, 4, (20000, 2)), rng.normal(0.3, 0.004, 20000)])
    legs = np.column_stack([rng.uniform(1, 1.1, (3000, 2)), rng.uniform(0.3, 1.0, 3000)])
    noise = np.column_stack([rng.uniform(0, 4, (50, 2)), rng.uniform(0.1, 0.3, 50)])   # stray points below
    assert floor_height(np.vstack([floor, legs, noise])[:, 2]) == pytest.approx(0.3, abs=0.003)
    assert floor_height(legs[:, 2]) is None
    assert floor_height(np.zeros(0)) is None


def test_oracle_boxes_resting_on_their_supports_fit_the_ground_truth_better(twin):
    frames, _ = twin
    world = WorldMap(MappingConfig())
    for frame in frames:
        world.integrate(frame, frame.pose_gt)
    floating = omq(twin, detect(DetectorConfig(name="oracle", support_gap=0.0), frames, world=world))
    resting = omq(twin, detect(DetectorConfig(name="oracle"), frames, world=world))
    assert resting.tp == floating.tp
    assert resting.avg_spatial > floating.avg_spatial + 0.005


def test_lift2d_with_clean_masks_associates_without_instance_ids_close_to_the_oracle(twin):
    frames, _ = twin
    oracle = omq(twin, detect(DetectorConfig(name="oracle"), frames))
    lifted = omq(twin, detect(DetectorConfig(name="lift2d", masks=MaskNoiseConfig(min_pixels=0)), frames))
    assert lifted.tp >= oracle.tp - 1 and lifted.fp <= 3
    assert lifted.omq > 0.7 * oracle.omq


def test_lift2d_label_confusion_lowers_label_quality_and_missed_masks_lose_objects(twin):
    frames, _ = twin
    clean = omq(twin, detect(DetectorConfig(name="lift2d", labels="scores"), frames))
    confused = omq(twin, detect(DetectorConfig(name="lift2d", labels="scores",
                                               masks=MaskNoiseConfig(confusion_rate=0.5)), frames))
    blind = detect(DetectorConfig(name="lift2d", masks=MaskNoiseConfig(miss_rate=1.0)), frames)
    assert confused.avg_label < clean.avg_label - 0.2
    assert len(blind) == 0


def test_lift2d_takes_a_users_segmenter_by_module_and_class(twin, monkeypatch):
    frames, _ = twin

    class HalfImageChair:
        """Says the left half of every image is a chair."""

        def __init__(self, config):
            self.config = config

        def __call__(self, frame):
            mask = np.zeros(frame.depth.shape, bool)
            mask[:, : frame.depth.shape[1] // 2] = True
            return [Segment(mask, scores_for("chair")[0] * 0.7)]

    module = types.ModuleType("my_segmenter")
    module.HalfImageChair = HalfImageChair
    monkeypatch.setitem(sys.modules, "my_segmenter", module)
    result = detect(DetectorConfig(name="lift2d", mask_provider="my_segmenter:HalfImageChair", labels="scores"),
                    frames[:4])
    assert len(result) >= 1
    assert np.allclose(result.label_probs[:, CLASS_LIST.index("chair")], 0.7)


class _InstanceMasks:
    """A user's segmenter: each labelled instance of the frame, as a whole-image boolean mask or as its crop of
    0/1 bytes at an odd offset (so the crop does not start on the lifted pixel grid)."""

    def __init__(self, config, crop):
        self.crop = crop

    def __call__(self, frame):
        segments = []
        for instance in np.unique(frame.instance_ids[frame.class_ids > 0]):
            mask = frame.instance_ids == instance
            rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
            top, left = max(rows[0] - 1 - rows[0] % 2, 0), max(cols[0] - 1 - cols[0] % 2, 0) | 1
            scores = scores_for(OBJECT_CLASSES[int(np.bincount(frame.class_ids[mask]).argmax()) - 1])[0]
            if self.crop:   # as 0/1 bytes, as many segmenters hand them out
                crop = mask[top:rows[-1] + 2, left:cols[-1] + 2].astype(np.uint8)
                segments.append(Segment(crop, scores, (int(top), int(left))))
            else:
                segments.append(Segment(mask, scores))
        return segments


def test_a_segment_cropped_at_an_offset_in_bytes_fuses_exactly_as_its_whole_image_boolean_mask(twin, monkeypatch):
    frames, _ = twin
    module = types.ModuleType("crop_segmenter")
    module.Whole = lambda config: _InstanceMasks(config, crop=False)
    module.Crop = lambda config: _InstanceMasks(config, crop=True)
    monkeypatch.setitem(sys.modules, "crop_segmenter", module)
    whole, crop = (detect(DetectorConfig(name="lift2d", mask_provider=f"crop_segmenter:{name}", labels="scores"),
                          frames[:6]) for name in ("Whole", "Crop"))
    assert len(whole) >= 3
    np.testing.assert_array_equal(crop.centroids, whole.centroids)
    np.testing.assert_array_equal(crop.extents, whole.extents)
    np.testing.assert_array_equal(crop.label_probs, whole.label_probs)


def test_a_segment_reaching_outside_the_image_names_the_mask_provider(twin, monkeypatch):
    frames, _ = twin
    module = types.ModuleType("bad_segmenter")
    module.Bad = lambda config: (lambda frame: [Segment(np.ones((50, 50), bool), scores_for("chair")[0],
                                                        (frame.depth.shape[0] - 10, 0))])
    monkeypatch.setitem(sys.modules, "bad_segmenter", module)
    with pytest.raises(InputError, match="does not lie inside") as err:
        detect(DetectorConfig(name="lift2d", mask_provider="bad_segmenter:Bad"), frames[:1])
    assert "detector.mask_provider" in str(err.value)


def test_mask_erosion_and_dilation_are_scipys_with_nothing_outside_the_mask(rng):
    from scipy import ndimage

    for shape in [(1, 1), (2, 7), (40, 30), (61, 83)]:
        mask = ndimage.binary_opening(rng.random(shape) < 0.7)
        mask[0] = mask[:, -1] = True   # touching the border: outside counts as empty
        for pixels in (1, 2, 3):
            np.testing.assert_array_equal(erode(mask, pixels), ndimage.binary_erosion(mask, iterations=pixels))
            np.testing.assert_array_equal(erode(mask, -pixels), ndimage.binary_dilation(mask, iterations=pixels))
        np.testing.assert_array_equal(erode(mask, 0), mask)


def test_an_instance_takes_its_pixels_most_frequent_class_and_unlabelled_majorities_are_dropped():
    ids = np.array([[7, 7, 7, 3, 3, 0],
                    [7, 9, 9, 3, 3, 0],
                    [5, 5, 9, 9, 12, 12]], np.uint16)
    classes = np.array([[4, 4, 2, 0, 0, 6],
                        [4, 0, 0, 0, 8, 0],
                        [1, 3, 0, 2, 2, 5]], np.uint8)
    # 7: 4 4 2 4 -> 4; 3: 0 0 0 8 -> unlabelled majority; 9: 0 0 0 2 -> unlabelled; 5: 1 3 -> tie, the lower;
    # 12: 2 5 -> tie, the lower; 0 (no instance) is an id like any other here: 6 0 -> tie, 0 -> dropped
    instances, labels = labelled_instances(ids, classes)
    np.testing.assert_array_equal(instances, [5, 7, 12])
    np.testing.assert_array_equal(labels, [1, 4, 2])
    np.testing.assert_array_equal(instance_mask(ids, instances), np.isin(ids, [5, 7, 12]))
    np.testing.assert_array_equal(labelled_instances(ids[:, ::2], classes[:, ::2])[0], [5, 7, 12])   # views
    assert labelled_instances(ids, np.zeros_like(classes))[0].size == 0
    with pytest.raises(ValueError, match="non-negative"):
        labelled_instances(ids.astype(np.int32) - 1, classes)


def test_unloadable_mask_provider_names_the_field():
    with pytest.raises(InputError, match="detector.mask_provider"):
        make_detector(DetectorConfig(name="lift2d", mask_provider="no_such_module:Segmenter"))


def test_calibration_fit_recovers_how_support_predicts_real_objects(rng):
    n = 4000
    support = rng.integers(1, 60, n).astype(float)
    truth = Calibration(bias=-2.0, w_support=1.5, w_top=0.0, temperature=1.0)
    scores = scores_for(*rng.choice(OBJECT_CLASSES, n))
    p_object = truth.apply(scores, support).sum(1)
    real = rng.random(n) < p_object
    targets = np.where(real, scores.argmax(1), -1)
    fitted, nll_raw, nll_fitted = fit(scores, support, targets)
    assert nll_fitted < nll_raw
    grid = np.array([1.0, 3.0, 10.0, 40.0])
    expected = truth.apply(scores_for(*["chair"] * 4), grid).sum(1)
    np.testing.assert_allclose(fitted.apply(scores_for(*["chair"] * 4), grid).sum(1), expected, atol=0.05)


def test_calibrated_rows_never_exceed_one_and_keep_the_ranking_of_classes(rng):
    scores = rng.dirichlet(np.ones(len(OBJECT_CLASSES)), 50)
    probs = Calibration(bias=0.5, w_support=0.3, w_top=1.0, temperature=0.7).apply(scores, rng.integers(1, 9, 50))
    assert np.all(probs.sum(1) <= 1 + 1e-12) and np.all(probs >= 0)
    assert np.array_equal(probs.argmax(1), scores.argmax(1))


def test_tum_yolo_boxes_refuse_frames_that_are_not_the_tum_cabinets(twin):
    """The YOLO boxes come with the TUM cabinet's frames; a twin's frames carry none, so the provider refuses
    them, naming the field."""
    frames, _ = twin
    detector = make_detector(DetectorConfig(name="lift2d", mask_provider="tum_yolo"))
    with pytest.raises(InputError, match="frame 0 carries no 2D boxes") as err:
        detector.check(frames[0])
    assert err.value.field == "detector.mask_provider"
    with pytest.raises(InputError, match="frame 3 carries no 2D boxes"):
        detector.observe(frames[3], frames[3].pose_gt)


def test_tum_yolo_reads_the_boxes_of_the_sequence_the_run_reads_not_the_bundled_ones(tmp_path):
    """A copy of the cabinet whose keyframe 0 has one box of its own: the provider's masks follow the copy."""
    import shutil

    from semmap.detection.lift2d import load_provider
    from semmap.sources.tum import YOLO_FILE, bundled_tum_cabinet_dir, load_tum_sequence

    root = tmp_path / "cabinet"
    shutil.copytree(bundled_tum_cabinet_dir(), root)
    (root / YOLO_FILE.format(index=0)).write_text("101 51 40 30 0.9\n")   # 1-based, as the files give them
    frame = load_tum_sequence(root).frame(0)
    np.testing.assert_array_equal(frame.boxes_2d, [[100, 50, 40, 30, 0.9]])
    segments = load_provider("tum_yolo", DetectorConfig(name="lift2d"))(frame)
    assert len(segments) == 1
    rows, cols = np.nonzero(segments[0].mask)
    assert rows.min() >= 50 and rows.max() < 80 and cols.min() >= 100 and cols.max() < 140
    bundled = load_tum_sequence(bundled_tum_cabinet_dir()).frame(0).boxes_2d
    assert len(bundled) and not np.array_equal(bundled, frame.boxes_2d)


def test_an_unknown_detector_or_mask_provider_lists_the_known_ones():
    with pytest.raises(InputError, match="known: none, oracle, lift2d, geometric, bev, votenet, ensemble") as err:
        DetectorConfig(name="votenet3000")
    assert err.value.field == "detector.name"
    with pytest.raises(InputError, match="known: degraded_renderer, tum_yolo, learned") as err:
        DetectorConfig(name="lift2d", mask_provider="yolo")
    assert err.value.field == "detector.mask_provider"


def test_bundled_lift2d_calibration_is_committed_and_lift2d_uses_it():
    calibration = bundled_calibration("lift2d")
    assert calibration is not None and calibration.temperature > 0
    assert make_detector(DetectorConfig(name="lift2d")).calibration == calibration
    assert make_detector(DetectorConfig(name="lift2d", labels="one_hot")).calibration is None


def test_each_mask_provider_takes_the_calibration_fitted_on_its_masks_else_the_default_providers():
    assert calibration_name("lift2d") == calibration_name("lift2d", "degraded_renderer") == "lift2d_calibration"
    assert calibration_name("lift2d", "learned") == "lift2d_learned_calibration"
    learned = bundled_calibration("lift2d", "learned")
    assert learned is not None and learned != bundled_calibration("lift2d")
    assert make_detector(DetectorConfig(name="lift2d", mask_provider="learned")).calibration == learned
    assert calibration_model("lift2d", "tum_yolo") == "lift2d_calibration"   # no fit of its own
    assert make_detector(DetectorConfig(name="lift2d", mask_provider="tum_yolo")).calibration == (
        bundled_calibration("lift2d"))


def test_bad_calibration_file_names_the_file_and_field(tmp_path):
    path = tmp_path / "cal.json"
    path.write_text('{"bias": 1.0, "w_support": "x", "w_top": 0, "temperature": 1}')
    with pytest.raises(InputError, match="cal.json"):
        Calibration.load(path)


def test_lift2d_on_the_real_tum_cabinet_boxes_it_from_its_yolo_detections():
    from semmap.boxes import box_overlaps
    from semmap.sources.tum import bundled_tum_cabinet_dir, load_cabinet_cuboid, load_tum_sequence

    sequence = load_tum_sequence(bundled_tum_cabinet_dir())
    detector = make_detector(DetectorConfig(name="lift2d", mask_provider="tum_yolo", labels="scores"))
    for i in range(0, len(sequence), 2):
        frame = sequence.frame(i)
        detector.observe(frame, frame.pose_gt)
    result = detector.detect(WorldMap())
    centroid, extent, _ = load_cabinet_cuboid()
    _, iou = box_overlaps(centroid[None], extent[None], result.centroids, result.extents)
    assert len(result) >= 1 and iou.max() > 0.15  # loose: with every frame the best IoU is well above it
    classes = result.label_probs[:, :len(OBJECT_CLASSES)]
    assert np.allclose(classes.max(1), classes.min(1)) and np.all(classes.sum(1) < 1)  # "an object, class unknown"
