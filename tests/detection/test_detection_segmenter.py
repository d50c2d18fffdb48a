"""The learned mask provider: its network's shapes, the instance split by depth, its refusal of frames it cannot
read, and lift2d with it on a sequence folder that has no renderer masks (a user's own recording)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from semmap.detection import DetectorConfig, make_detector
from semmap.detection.base import OBJECT_CLASSES
from semmap.detection.segmenter import (IN_CHANNELS, N_OUTPUTS, LearnedMasks, SegmenterModel, SegmenterNet,
                                        prepare, split_instances)
from semmap.errors import InputError
from semmap.mapping import WorldMap
from semmap.sources import open_source
from semmap.sources.sequence import SequenceWriter, load_sequence
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.render import SensorConfig
from semmap.types import Frame, Intrinsics

CHAIR = 1 + OBJECT_CLASSES.index("chair")


def one_class(h: int, w: int, region: tuple[slice, slice], class_id: int, p: float = 0.9) -> np.ndarray:
    """Probabilities (``N_OUTPUTS``, h, w): background everywhere but ``region``, which is ``class_id`` at ``p``
    (the rest of its mass on background)."""
    probs = np.zeros((N_OUTPUTS, h, w), np.float32)
    probs[0] = 1.0
    probs[0][region] = 1 - p
    probs[class_id][region] = p
    return probs


class FixedModel:
    """A stand-in for the network: the same probabilities for every frame, at ``size``."""

    def __init__(self, probs: np.ndarray):
        self.probs = probs
        self.size = (probs.shape[2], probs.shape[1])

    def probabilities(self, rgb, depth):
        _, small, f = prepare(rgb, depth, self.size)
        return self.probs, small, f


def frame_of(depth: np.ndarray, index: int = 0) -> Frame:
    h, w = depth.shape
    return Frame(index, 0.0, np.zeros((h, w, 3), np.uint8), depth.astype(np.float32),
                 Intrinsics(w / 2, w / 2, w / 2 - 0.5, h / 2 - 0.5, w, h))


def test_two_touching_objects_of_one_class_at_different_depths_become_two_instances():
    probs = one_class(30, 40, (slice(5, 25), slice(5, 35)), CHAIR)
    depth = np.full((30, 40), 4.0, np.float32)
    depth[5:25, 5:20], depth[5:25, 20:35] = 1.0, 2.0    # side by side, touching at column 20
    instances = split_instances(probs, depth, min_pixels=10)
    assert len(instances) == 2
    assert sorted(int(mask.sum()) for _, mask, _ in instances) == [20 * 14, 20 * 15]   # the farther loses the seam
    same_depth = split_instances(probs, np.full((30, 40), 1.0, np.float32), min_pixels=10)
    assert len(same_depth) == 1


def test_an_instance_scores_the_mean_class_probabilities_summing_to_at_most_one():
    rng = np.random.default_rng(0)
    probs = rng.dirichlet(np.ones(N_OUTPUTS), (30, 40)).transpose(2, 0, 1).astype(np.float32)
    probs[CHAIR, 5:25, 5:35] += 5.0
    probs /= probs.sum(0, keepdims=True)
    instances = split_instances(probs, np.full((30, 40), 1.5, np.float32), min_pixels=10)
    assert instances
    for box, mask, scores in instances:
        assert scores.shape == (len(OBJECT_CLASSES),) and np.all(scores >= 0) and scores.sum() <= 1 + 1e-6
        np.testing.assert_allclose(scores, probs[1:, box[0], box[1]][:, mask].mean(1), rtol=1e-5)
    chair = max(instances, key=lambda i: i[1].sum())
    assert OBJECT_CLASSES[int(chair[2].argmax())] == "chair"


def test_instances_under_the_minimum_size_are_dropped():
    probs = one_class(30, 40, (slice(5, 8), slice(5, 8)), CHAIR)
    depth = np.full((30, 40), 1.0, np.float32)
    assert split_instances(probs, depth, min_pixels=10) == []
    assert len(split_instances(probs, depth, min_pixels=9)) == 1


def test_the_provider_brings_an_instance_back_to_the_frames_resolution_without_the_wall_behind_it():
    """A 2x frame: the mask covers the object's full-resolution pixels at its offset; a pixel inside the
    object's blocks whose depth is the wall's (the blocky edge of an upsampled mask) is left out."""
    probs = one_class(30, 40, (slice(10, 20), slice(10, 20)), CHAIR)
    depth = np.full((60, 80), 4.0, np.float32)
    depth[20:40, 20:40] = 1.0
    depth[20, 20] = 4.0                                  # read from no block: the wall behind the object's corner
    provider = LearnedMasks(DetectorConfig(name="lift2d", mask_provider="learned"), model=FixedModel(probs))
    segments = provider(frame_of(depth))
    assert len(segments) == 1
    segment = segments[0]
    assert segment.offset == (20, 20) and segment.mask.shape == (20, 20)
    assert segment.mask.sum() == 20 * 20 - 1 and not segment.mask[0, 0]
    assert OBJECT_CLASSES[int(segment.scores.argmax())] == "chair" and segment.scores.sum() <= 1


def test_the_network_gives_per_pixel_logits_over_background_and_the_30_classes():
    net = SegmenterNet((8, 12, 16)).eval()
    with torch.inference_mode():
        for h, w in ((24, 32), (30, 40)):
            assert net(torch.zeros(2, IN_CHANNELS, h, w)).shape == (2, N_OUTPUTS, h, w)


def test_saved_weights_load_back_to_the_same_probabilities(tmp_path):
    torch.manual_seed(0)
    model = SegmenterModel(SegmenterNet((8, 12)).eval(), (40, 30))
    rgb = np.random.default_rng(0).integers(0, 255, (60, 80, 3), dtype=np.uint8)
    depth = np.full((60, 80), 2.0, np.float32)
    model.save(tmp_path / "segmenter.pt")
    loaded = SegmenterModel.load(tmp_path / "segmenter.pt")
    assert loaded.size == (40, 30)
    np.testing.assert_allclose(loaded.probabilities(rgb, depth)[0], model.probabilities(rgb, depth)[0], atol=2e-2)


def test_the_provider_refuses_a_frame_that_is_no_multiple_of_its_resolution_naming_the_field():
    provider = LearnedMasks(DetectorConfig(name="lift2d", mask_provider="learned"),
                            model=FixedModel(one_class(30, 40, (slice(0, 1), slice(0, 1)), CHAIR)))
    provider.check(frame_of(np.ones((60, 80), np.float32)))
    for shape in ((50, 80), (60, 120)):
        with pytest.raises(InputError, match="whole multiple") as err:
            provider(frame_of(np.ones(shape, np.float32)))
        assert err.value.field == "depth"


def test_learned_is_a_mask_provider_the_config_accepts():
    assert DetectorConfig(name="lift2d", mask_provider="learned").mask_provider == "learned"
    assert DetectorConfig(name="lift2d").mask_provider == "degraded_renderer"


def test_lift2d_with_the_learned_provider_runs_on_a_sequence_folder_without_masks(tmp_path):
    """A user's recording: a folder with RGB, depth and poses only. It loads, lift2d checks and observes its
    frames with the bundled segmenter, and detects; the degraded renderer provider refuses it."""
    source = open_source(SceneSpec(name="random_5000", kind="random", layout_seed=5000),
                         sensor=SensorConfig(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5),
                         seed=0, max_frames=4)
    writer = SequenceWriter(tmp_path / "recording", source.frame(0).intrinsics)
    for frame in source:
        writer.add(replace(frame, instance_ids=None, class_ids=None, pose_odom=None))
    folder = load_sequence(writer.close())
    assert not folder.has_masks and not (tmp_path / "recording" / "class").exists()
    frames = list(folder)
    detector = make_detector(DetectorConfig(name="lift2d", mask_provider="learned", min_observations=1))
    detector.check(frames[0])
    segments = detector.provider(frames[0])
    assert all(s.scores.sum() <= 1 + 1e-6 for s in segments)
    for frame in frames:
        detector.observe(frame, frame.pose_gt)
    result = detector.detect(WorldMap())
    assert result.label_probs.shape[1] == len(OBJECT_CLASSES) + 1
    with pytest.raises(InputError, match="degraded_renderer"):
        make_detector(DetectorConfig(name="lift2d")).check(frames[0])
