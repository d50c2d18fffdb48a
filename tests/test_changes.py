"""Scene change detection's reasoning: rays through a box tell a place seen empty from one seen occupied or not
seen at all; objects of the two visits pair up by overlap and class; a candidate becomes a change only with its
place seen empty; and the random change pairs it is fitted on differ as specified."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from semmap.changes import (STATES, ChangeConfig, ChangeModel, Evidence, box_evidence, detect_changes,
                            fit_change_model, frame_evidence, label_candidates, load_change_model, match_objects)
from semmap.io.benchbot import DEFAULT_CLASS_LIST
from semmap.sources.synthetic.random_scene import ChangePairConfig, _supports, change_pair, random_ground_truth
from semmap.types import Frame, Intrinsics, ObjectMap

K = Intrinsics(fx=100.0, fy=100.0, cx=31.5, cy=23.5, width=64, height=48)
CONFIG = ChangeConfig()
# a camera 2 m in front of the origin looking along world +x (optical z), world z up
LOOK_X = np.array([[0.0, 0.0, 1.0, -2.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
BOX = (np.array([[0.0, 0.0, 0.0]]), np.array([[0.4, 0.4, 0.4]]))


def frame_with_depth(depth: float) -> Frame:
    """A frame whose every pixel sees a surface ``depth`` metres away along the optical axis."""
    return Frame(0, 0.0, np.zeros((K.height, K.width, 3), np.uint8), np.full((K.height, K.width), depth, np.float32), K)


def objects(centroids, extents, classes, confidence=0.9) -> ObjectMap:
    probs = np.zeros((len(classes), len(DEFAULT_CLASS_LIST)))
    probs[np.arange(len(classes)), [DEFAULT_CLASS_LIST.index(c) for c in classes]] = confidence
    return ObjectMap(DEFAULT_CLASS_LIST, np.asarray(centroids, float), np.asarray(extents, float), probs)


def test_a_wall_behind_the_box_shows_its_place_empty():
    evidence = frame_evidence(frame_with_depth(3.0), LOOK_X, *BOX, CONFIG)
    assert evidence.free[0] == CONFIG.samples_per_side ** 3 and evidence.hit[0] == 0 and evidence.views[0] == 1


def test_a_surface_inside_the_box_shows_it_occupied():
    evidence = frame_evidence(frame_with_depth(1.9), LOOK_X, *BOX, CONFIG)   # the box spans depth 1.8-2.2
    assert evidence.hit[0] == CONFIG.samples_per_side ** 3 and evidence.free[0] == 0


def test_a_surface_in_front_of_the_box_is_no_evidence():
    evidence = frame_evidence(frame_with_depth(1.0), LOOK_X, *BOX, CONFIG)
    assert evidence.occluded[0] == CONFIG.samples_per_side ** 3 and evidence.views[0] == 0
    assert np.isnan(evidence.free_fraction[0])


def test_a_box_behind_the_camera_or_without_depth_gets_no_rays():
    behind = frame_evidence(frame_with_depth(3.0), LOOK_X, np.array([[-3.0, 0.0, 0.0]]), BOX[1], CONFIG)
    blind = frame_evidence(frame_with_depth(0.0), LOOK_X, *BOX, CONFIG)
    for evidence in (behind, blind):
        assert evidence.hit[0] == evidence.free[0] == evidence.occluded[0] == 0


def test_the_top_an_object_stands_on_is_not_the_object():
    # looking straight down from 1 m above a table top (z = 0) at a cup's box on it (z 0 to 0.1)
    down = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 1.0], [0.0, 0.0, 0.0, 1.0]])
    cup = (np.array([[0.0, 0.0, 0.05]]), np.array([[0.08, 0.08, 0.1]]))
    gone = frame_evidence(frame_with_depth(1.0), down, *cup, CONFIG)     # the rays end on the bare table top
    there = frame_evidence(frame_with_depth(0.9), down, *cup, CONFIG)    # they end on the cup's top
    assert gone.free[0] > 0 and gone.hit[0] == 0
    assert there.hit[0] > 0 and there.free[0] == 0


def test_evidence_sums_over_frames():
    frames = [(frame_with_depth(3.0), LOOK_X), (frame_with_depth(1.9), LOOK_X), (frame_with_depth(1.0), LOOK_X)]
    total = box_evidence(frames, *BOX, CONFIG)
    n = CONFIG.samples_per_side ** 3
    assert (total.free[0], total.hit[0], total.occluded[0], total.views[0]) == (n, n, n, 2)
    assert total.free_fraction[0] == pytest.approx(0.5)


def test_objects_pair_by_overlap_and_agreeing_class():
    before = objects([[0, 0, 0.5], [2, 0, 0.5], [4, 0, 0.5]], [[1, 1, 1]] * 3, ["chair", "table", "cup"])
    after = objects([[0.1, 0, 0.5], [2, 0, 0.5], [9, 0, 0.5]], [[1, 1, 1]] * 3, ["chair", "couch", "cup"])
    assert match_objects(before, after, CONFIG) == [(0, 0)]


def test_a_candidate_is_a_change_only_where_its_place_was_seen_empty():
    before = objects([[0, 0, 0.5], [3, 0, 0.5], [6, 0, 0.5]], [[0.5] * 3] * 3, ["chair", "bowl", "cup"])
    after = ObjectMap.empty(DEFAULT_CLASS_LIST)
    seen = Evidence(hit=np.array([0, 27 * 5, 0]), free=np.array([27 * 5, 0, 0]), occluded=np.array([0, 0, 0]),
                    views=np.array([5, 5, 0]))
    model = ChangeModel(bias=-4.0, w_free=1.5, w_hit=-3.0, w_confidence=1.0)
    changes = detect_changes(before, after, seen, Evidence.none(0), CONFIG, model)
    removed = STATES.index("removed")
    assert len(changes) == 1 and np.allclose(changes.objects.centroids, [[0, 0, 0.5]])
    assert changes.objects.state_list == STATES and changes.objects.state_probs[0, removed] > 0.9
    assert changes.objects.state_probs.sum(1) == pytest.approx(1.0)
    table = changes.candidates.set_index("class")
    assert table.loc["bowl", "change_prob"] < 0.01 and table.loc["cup", "change_prob"] < 0.1   # occupied, unseen
    assert list(table["reported"]) == [True, False, False]


def evidence_rows(free, hit, confidence=0.9):
    return {"free": np.asarray(free), "hit": np.asarray(hit), "confidence": np.full(len(free), confidence)}


def test_the_fitted_change_model_learns_that_passes_mean_change_and_hits_mean_none():
    rng = np.random.default_rng(0)
    free, hit = rng.integers(0, 300, 400), rng.integers(0, 300, 400)
    target = (free > 3 * hit) & (free > 20)
    model, loss = fit_change_model(pd.DataFrame(evidence_rows(free, hit)), target)
    assert model.w_free > 0 > model.w_hit and loss < 0.3


def test_the_bundled_change_model_believes_a_place_seen_empty_over_one_seen_occupied_or_unseen():
    model = load_change_model()
    empty = Evidence(np.array([0]), np.array([200]), np.array([0]), np.array([10]))
    occupied = Evidence(np.array([150]), np.array([150]), np.array([0]), np.array([10]))
    unseen = Evidence.none(1)
    p = [model.change_probability(np.array([0.9]), e)[0] for e in (empty, occupied, unseen)]
    assert p[0] > 0.5 > p[1] and p[0] > 0.5 > p[2]


def test_a_candidate_is_a_true_change_where_a_change_of_its_state_overlaps_it():
    table = pd.DataFrame({"candidate_state": ["removed", "added", "removed"], "cx": [0, 0, 5], "cy": 0, "cz": 0,
                          "ex": 1, "ey": 1, "ez": 1})
    truth = np.array([[0.2, 0, 0]]), np.array([[1, 1, 1]]), ["removed"]
    assert list(label_candidates(table, *truth)) == [True, False, False]


def test_a_change_pair_removes_adds_and_moves_objects_without_leaving_any_floating():
    room = random_ground_truth(4)
    config = ChangePairConfig(removed_share=0.2, added_share=0.2, moved_share=0.2)
    first, second = change_pair(room, 4, config)
    assert first.environment.name == second.environment.name and (first.environment.variant,
                                                                  second.environment.variant) == (1, 2)
    ones = {(i, tuple(c)) for i, c in zip(first.ids, first.centroids)}
    twos = {(i, tuple(c)) for i, c in zip(second.ids, second.centroids)}
    assert ones - twos and twos - ones and ones & twos
    moved = [i for i in second.ids if i.endswith("_moved")]
    assert moved and all(i.removesuffix("_moved") in first.ids for i in moved)
    stood_on = _supports(room)
    for visit in (first, second):   # every object that stood on something still stands on something
        on_top = _supports(visit)
        for i, name in enumerate(visit.ids):
            if stood_on[int(name.split("_")[3])] >= 0:   # ids are random_pair_<seed>_<index in the room>_<class>
                assert on_top[i] >= 0, name
    assert change_pair(room, 4, config)[1].ids == second.ids   # seeded
