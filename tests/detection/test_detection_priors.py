"""The class prior: label shift from the random training rooms to BenchBot's scenes, without a scene's own
counts, and the training counts in the models' cards in step with the layouts."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from semmap.detection import DetectorConfig, make_detector
from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES, finalise
from semmap.detection.models import BUNDLED, load_card
from semmap.detection.priors import SMOOTHING, apply_class_prior, benchbot_prior, shift_prior, source_prior
from semmap.io.benchbot import load_ground_truths
from semmap.sources.synthetic.random_scene import LAYOUT_VERSION, class_counts, parse_room_config

CHAIR, CAKE = OBJECT_CLASSES.index("chair"), OBJECT_CLASSES.index("cake")


def test_shift_prior_is_bayes_rule_and_keeps_each_rows_object_mass():
    probs = np.zeros((2, len(OBJECT_CLASSES)))
    probs[0, [CHAIR, CAKE]] = [0.3, 0.5]          # 0.2 left to background
    source = np.full(len(OBJECT_CLASSES), 1 / len(OBJECT_CLASSES))
    target = source.copy()
    target[CHAIR], target[CAKE] = 4 * source[CHAIR], source[CAKE] / 2
    shifted = shift_prior(probs, target / target.sum(), source)
    ratio = (0.3 * 4) / (0.5 / 2)
    assert shifted[0, CHAIR] / shifted[0, CAKE] == pytest.approx(ratio)
    np.testing.assert_allclose(shifted.sum(1), [0.8, 0.0])
    np.testing.assert_array_equal(shift_prior(probs, source, source), probs)


def test_the_benchbot_prior_leaves_the_excluded_environment_out():
    gts = load_ground_truths()
    own = Counter(gts["miniroom:1"].classes)
    everything, without = benchbot_prior(), benchbot_prior("miniroom:1")
    counts = Counter()
    for key, gt in gts.items():
        if key != "miniroom:1":
            counts.update(gt.classes)
    expected = np.array([counts[c] for c in OBJECT_CLASSES], float) + SMOOTHING
    np.testing.assert_allclose(without, expected / expected.sum())
    assert own["chair"] > 0 and not np.allclose(everything, without)
    assert everything.min() > 0 and without[CAKE] < without[CHAIR]   # smoothed: nothing ruled out


def _training_prior() -> np.ndarray:
    return source_prior(load_card("geometric")["class_prior"])


@pytest.mark.slow
def test_the_cards_training_counts_are_those_of_the_training_layouts():
    """Every card with counted training layouts of the current layout version (geometric's, bev's, the learned
    masks' calibration's) holds the counts its layouts give, drawn again."""
    counted = [load_card(name) for name in BUNDLED if (load_card(name)["class_prior"] or {}).get("kind") == "counts"]
    assert {card["name"] for card in counted} >= {"geometric", "bev"}
    drawn = {}   # cards trained on the same layouts share one draw
    for card in counted:
        prior = card["class_prior"]
        assert prior["layout_version"] == LAYOUT_VERSION, f"{card['name']} was fitted on older layouts"
        data = card["training_data"]
        assert prior["seeds"] == data.get("train_seeds", data.get("fit_seeds"))   # a calibration's: its fit rooms
        key = (tuple(prior["seeds"]), tuple(sorted(prior["layout"].items())))
        if key not in drawn:
            config = parse_room_config([f"{k}={v}" for k, v in prior["layout"].items()])
            drawn[key] = class_counts(range(prior["seeds"][0], prior["seeds"][1] + 1), config)
        assert prior["counts"] == drawn[key], card["name"]
    assert _training_prior().shape == (len(OBJECT_CLASSES),)


def test_finalise_moves_calibrated_probabilities_to_the_benchbot_prior_and_one_hot_follows_it():
    scores = np.zeros((1, len(OBJECT_CLASSES)))
    scores[0, [CHAIR, CAKE]] = [0.35, 0.45]   # cake on top under the training rooms' prior
    boxes = np.zeros((1, 3)), np.ones((1, 3))
    fitted = make_detector(DetectorConfig(name="geometric")).fitted_prior
    plain = finalise(DetectorConfig(name="geometric", labels="scores"), *boxes, scores, prior=fitted)
    shifted = finalise(DetectorConfig(name="geometric", labels="scores", class_prior="benchbot",
                                      class_prior_exclude="miniroom:1"), *boxes, scores, prior=fitted)
    assert CLASS_LIST[plain.label_probs[0].argmax()] == "cake"
    assert CLASS_LIST[shifted.label_probs[0].argmax()] == "chair"   # BenchBot has chairs, no cakes
    assert shifted.label_probs[0].sum() == pytest.approx(0.8)
    card_prior = load_card("geometric")["class_prior"]
    np.testing.assert_allclose(shifted.label_probs[0, :len(OBJECT_CLASSES)],
                               apply_class_prior(scores, "benchbot", card_prior, "miniroom:1")[0])
    one_hot = finalise(DetectorConfig(name="geometric", labels="one_hot", class_prior="benchbot"), *boxes, scores,
                       prior=fitted)
    assert CLASS_LIST[one_hot.label_probs[0].argmax()] == "chair"


def test_each_detector_is_shifted_from_the_prior_it_was_fitted_under():
    """geometric and bev were trained on the counted layouts; lift2d's calibration and votenet on rooms that
    drew every class equally often, so their source prior is flat (each as its card says)."""
    probs = np.full((2, len(OBJECT_CLASSES)), 0.02)
    flat = np.full(len(OBJECT_CLASSES), 1.0 / len(OBJECT_CLASSES))
    for detector in ("lift2d", "votenet", "oracle"):
        fitted = make_detector(DetectorConfig(name=detector)).fitted_prior
        np.testing.assert_allclose(apply_class_prior(probs, "benchbot", fitted),
                                   shift_prior(probs, benchbot_prior(), flat))
    for detector in ("geometric", "bev"):
        fitted = make_detector(DetectorConfig(name=detector)).fitted_prior
        np.testing.assert_allclose(apply_class_prior(probs, "benchbot", fitted),
                                   shift_prior(probs, benchbot_prior(), _training_prior()))
    assert not np.allclose(_training_prior(), flat)


def test_an_unknown_class_prior_is_rejected():
    with pytest.raises(ValueError, match="class_prior"):
        DetectorConfig(class_prior="coco")


def test_a_run_leaves_its_own_scenes_ground_truth_out_of_the_class_prior():
    from semmap.pipeline import detector_config_for

    gt = load_ground_truths()["house:2"]
    config = detector_config_for(DetectorConfig(name="geometric", class_prior="benchbot"), gt)
    assert config.class_prior_exclude == "house:2"
    assert detector_config_for(DetectorConfig(name="geometric"), gt).class_prior_exclude == ""
    assert detector_config_for(DetectorConfig(class_prior="benchbot"), None).class_prior_exclude == ""
