"""Scene change detection rules the five official vectors do not pin down alone: what a change is, how the
states are read and sanitised, the three-factor pairwise quality, the FP cost, and the tables."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import gt_doc, one_hot, results_doc, scd_results_doc
from semmap.boxes import box_overlaps
from semmap.errors import InputError
from semmap.evaluation.omq import evaluate, loss_breakdown, score_changes, score_map
from semmap.evaluation.scd import sanitise_state_probs, scene_changes
from semmap.io.benchbot import STATE_LIST, parse_ground_truth, parse_results
from semmap.types import ObjectMap

CHAIR = {"class": "chair", "ID_name": "chair_1", "centroid": [0, 0, 0.5], "extent": [1, 1, 1], "isgroup": False}
CUP = {"class": "cup", "ID_name": "cup_1", "centroid": [3, 0, 0.05], "extent": [0.1, 0.1, 0.1], "isgroup": False}
TABLE = {"class": "table", "ID_name": "table_1", "centroid": [0, 4, 0.4], "extent": [1.2, 0.8, 0.8],
         "isgroup": False}
ADDED, REMOVED, UNCHANGED = [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]


def scenes(before: list[dict], after: list[dict]):
    return (parse_ground_truth(gt_doc(before, env=("testroom", 1))),
            parse_ground_truth(gt_doc(after, env=("testroom", 2))))


def proposal(obj: dict, states, p: float = 1.0, cls: str | None = None, **box) -> dict:
    return {"label_probs": one_hot(cls or obj["class"], p), "centroid": box.get("centroid", obj["centroid"]),
            "extent": box.get("extent", obj["extent"]), "state_probs": list(states)}


def score(before, after, proposals, state_list=STATE_LIST):
    return score_changes(*scenes(before, after),
                         parse_results(scd_results_doc(proposals, state_list=state_list)).object_map)


def test_unchanged_object_reported_unchanged_is_no_change_and_costs_only_its_added_removed_mass():
    chair = proposal(CHAIR, [0.05, 0.15, 0.8], p=0.9)
    found = [proposal(CUP, REMOVED), proposal(TABLE, ADDED)]
    s = score([CHAIR, CUP], [CHAIR, TABLE], found + [chair])
    changes = scene_changes(*scenes([CHAIR, CUP], [CHAIR, TABLE]))
    assert changes.ids == ("cup_1", "table_1") and changes.state_names == ("removed", "added")
    assert (s.tp, s.fn, s.fp) == (2, 0, 1)
    assert s.fp_cost == pytest.approx(math.sqrt(0.9 * 0.15), abs=1e-12)
    assert s.omq == pytest.approx(2 / (2 + math.sqrt(0.9 * 0.15)), abs=1e-6)
    certain = score([CHAIR, CUP], [CHAIR, TABLE], found + [proposal(CHAIR, UNCHANGED, p=0.9)])
    assert (certain.fp, certain.fp_cost, certain.omq) == (1, 0.0, 1.0)


def test_moved_object_is_one_removed_and_one_added_change():
    moved = CHAIR | {"centroid": [0.001, 0, 0.5]}
    changes = scene_changes(*scenes([CHAIR], [moved]))
    assert (changes.removed.tolist(), changes.added.tolist()) == ([0], [0])
    assert changes.state_names == ("removed", "added")
    s = score([CHAIR], [moved], [proposal(CHAIR, REMOVED), proposal(moved, ADDED)])
    assert (s.tp, s.fn, s.fp, s.omq) == (2, 0, 0, 1.0)
    only_old = score([CHAIR], [moved], [proposal(CHAIR, REMOVED)])
    assert (only_old.tp, only_old.fn) == (1, 1)


@pytest.mark.parametrize("before, after, changed", [
    (CHAIR, CHAIR | {"centroid": [0.0, 0.0, 0.5], "extent": [1.0, 1, 1]}, False),   # 0 == 0.0, as dicts compare
    (CHAIR, CHAIR | {"class_id": 18}, False),          # the official code sets class_id on both before comparing
    (CHAIR, {k: v for k, v in CHAIR.items() if k != "isgroup"}, True),   # a missing isgroup is not isgroup false
    (CHAIR, {k: v for k, v in CHAIR.items() if k != "ID_name"}, True),
    (CHAIR, CHAIR | {"ID_name": "chair_2"}, True),
    (CHAIR, CHAIR | {"class": "Chair"}, True),          # looked up alike, but another string
    (CHAIR, CHAIR | {"note": "repainted"}, True),       # any key counts
    (CHAIR | {"note": {"a": [1, 2]}}, CHAIR | {"note": {"a": [1.0, 2.0]}}, False),
    (CHAIR | {"note": {"a": 1}}, CHAIR | {"note": [["a", 1]]}, True),
])
def test_changes_are_objects_without_an_equal_dict_in_the_other_scene(before, after, changed):
    changes = scene_changes(*scenes([before, CUP], [CUP, after]))
    assert (changes.removed.tolist(), changes.added.tolist()) == (([0], [1]) if changed else ([], []))


def test_a_repeated_object_is_unchanged_while_the_other_scene_has_it_once():
    changes = scene_changes(*scenes([CHAIR, CHAIR, CUP], [CHAIR]))
    assert changes.removed.tolist() == [2] and changes.added.tolist() == []


def test_a_ground_truth_built_in_code_compares_as_the_file_it_would_write():
    before, after = scenes([CHAIR, CUP], [CHAIR | {"ID_name": "chair_9"}, CUP])
    built = [dataclasses.replace(gt, object_details=()) for gt in (before, after)]
    for pair in (built, [built[0], after]):
        changes = scene_changes(*pair)
        assert (changes.removed.tolist(), changes.added.tolist()) == ([0], [0])


def test_state_list_in_another_order_is_read_by_name():
    order = ("unchanged", "removed", "added")
    col = [STATE_LIST.index(name) for name in order]
    canonical = [proposal(CUP, [0.1, 0.6, 0.3]), proposal(TABLE, [0.7, 0.1, 0.2]),
                 proposal(CHAIR, [0.2, 0.3, 0.5], p=0.9)]
    reordered = [o | {"state_probs": [o["state_probs"][j] for j in col]} for o in canonical]
    a = score([CHAIR, CUP], [CHAIR, TABLE], canonical)
    b = score([CHAIR, CUP], [CHAIR, TABLE], reordered, state_list=order)
    assert a.official() == b.official() and a.fp_cost == b.fp_cost and a.fp == 1
    # the mass left over goes to "unchanged", wherever the list puts it (here first, not last); a positional
    # reading, as the official scorer's, would give [0.1, 0, 0.9]
    short = parse_results(scd_results_doc([proposal(CUP, [0.1, 0.0, 0.6])], state_list=order)).object_map
    np.testing.assert_allclose(sanitise_state_probs(short), [[0.6, 0.0, 0.4]])


def test_short_state_probs_give_the_rest_to_unchanged_and_totals_above_one_are_normalised():
    omap = ObjectMap(("chair",), np.zeros((3, 3)), np.ones((3, 3)), np.ones((3, 1)), state_list=STATE_LIST,
                     state_probs=[[0.2, 0.3, 0.1], [1.0, 0.5, 0.5], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(sanitise_state_probs(omap), [[0.2, 0.3, 0.5], [0.5, 0.25, 0.25], [0, 0, 1]])
    # and the scores see the sanitised distributions
    stray = {"class": "bed", "centroid": [-5, -5, 0.5], "extent": [2, 1, 0.5]}
    pairs = [([0.5, 0.0, 0.0], [0.5, 0.0, 0.5]), ([0.0, 2.0, 0.0], REMOVED), ([0.4, 0.4, 1.2], [0.2, 0.2, 0.6])]
    for short, full in pairs:
        a = score([CHAIR], [], [proposal(CHAIR, short, p=0.8), proposal(stray, short, p=0.7)])
        b = score([CHAIR], [], [proposal(CHAIR, full, p=0.8), proposal(stray, full, p=0.7)])
        assert a.official() == b.official() and a.fp_cost == b.fp_cost


def test_pairwise_quality_is_the_cube_root_of_label_iou_and_state_in_float32():
    shifted = {"centroid": [0.2, 0.1, 0.5], "extent": [1.0, 0.9, 1.1]}
    s = score([CHAIR], [], [proposal(CHAIR, [0.2, 0.5, 0.3], p=0.8, **shifted)])
    _, iou = box_overlaps(np.array([CHAIR["centroid"]], float), np.array([CHAIR["extent"]], float),
                          np.array([shifted["centroid"]]), np.array([shifted["extent"]]))
    label, state = float(np.float32(0.8)), float(np.float32(0.5))
    assert s.tp == 1 and s.fp == 0
    assert s.avg_pairwise == pytest.approx(np.cbrt(label * iou[0, 0] * state), abs=1e-6)
    assert s.omq == pytest.approx(s.avg_pairwise, abs=1e-12)
    assert (s.avg_label, s.avg_spatial) == (pytest.approx(0.8, abs=1e-6), pytest.approx(iou[0, 0], abs=1e-6))
    row = s.per_object.iloc[0]
    assert (row["gt_state"], row["pred_state"], row["state"]) == ("removed", "removed", pytest.approx(0.5, abs=1e-7))
    # semantic SLAM scores the same box with two factors
    slam = score_map(scenes([CHAIR], [])[0], parse_results(results_doc([proposal(CHAIR, [], p=0.8, **shifted)],
                                                                        env=("testroom", 1))).object_map)
    assert slam.avg_pairwise == pytest.approx(np.sqrt(label * iou[0, 0]), abs=1e-6)


def test_a_proposal_with_the_wrong_state_matches_nothing():
    s = score([CHAIR], [], [proposal(CHAIR, ADDED, p=0.8)])
    assert (s.tp, s.fn, s.fp, s.omq) == (0, 1, 1, 0.0)
    assert s.fp_cost == pytest.approx(math.sqrt(0.8 * 1.0))


def test_false_positive_costs_sqrt_of_label_confidence_times_added_or_removed():
    stray = proposal({"class": "bed", "centroid": [-5, -5, 0.5], "extent": [2, 1, 0.5]}, [0.25, 0.09, 0.66], p=0.64)
    s = score([CHAIR], [], [proposal(CHAIR, REMOVED), stray])
    assert (s.tp, s.fp) == (1, 1)
    assert s.fp_cost == pytest.approx(0.4, abs=1e-12)            # sqrt(0.64 x max(0.25, 0.09))
    assert s.avg_fp_quality == pytest.approx(0.6, abs=1e-12) and s.omq == pytest.approx(1 / 1.4, abs=1e-6)
    assert s.per_object.loc[s.per_object["status"] == "FP", "fp_cost"].tolist() == [pytest.approx(0.4)]


def test_with_no_changes_a_proposal_costs_its_label_confidence_alone_as_the_official_early_return():
    s = score([CHAIR], [CHAIR], [proposal(CHAIR, [0.1, 0.1, 0.8], p=0.8)])
    assert len(scene_changes(*scenes([CHAIR], [CHAIR]))) == 0
    assert (s.tp, s.fn, s.fp, s.omq) == (0, 0, 1, 0.0)
    assert s.fp_cost == pytest.approx(0.8, abs=1e-12)            # not sqrt(0.8 x 0.1)
    empty = score([CHAIR], [], [])
    assert empty.official() == {"OMQ": 0.0, "avg_pairwise": 0.0, "avg_label": 0.0, "avg_spatial": 0.0,
                                "avg_fp_quality": 1.0}
    assert empty.per_object[["gt_state", "status"]].values.tolist() == [["removed", "FN"]]


def test_group_rule_applies_to_an_added_group():
    books = {"class": "book", "ID_name": "books", "centroid": [0, 0, 0.5], "extent": [1, 0.3, 0.3]}
    halves = [proposal(books, ADDED, p=0.9, centroid=[-0.25, 0, 0.5], extent=[0.5, 0.3, 0.3]),
              proposal(books, ADDED, p=0.8, centroid=[0.25, 0, 0.5], extent=[0.5, 0.3, 0.3])]
    group = score([CHAIR], [CHAIR, books | {"isgroup": True}], halves)
    single = score([CHAIR], [CHAIR, books | {"isgroup": False}], halves)
    assert (group.tp, group.fp, group.fp_cost) == (1, 0, 0.0)
    assert list(group.per_object["status"]) == ["TP", "ignored"]
    assert (single.tp, single.fp) == (1, 1) and single.fp_cost == pytest.approx(math.sqrt(0.8 * 1.0))


def test_change_tables_carry_states_and_decompose_and_attribute_the_omq():
    found = [proposal(CUP, [0.1, 0.6, 0.3], p=0.7, centroid=[3.02, 0, 0.05]),
             proposal(TABLE, [0.5, 0.2, 0.3], p=0.9, extent=[1.0, 0.8, 0.8])]
    stray = proposal({"class": "bed", "centroid": [-5, -5, 0.5], "extent": [2, 1, 0.5]}, [0.3, 0.1, 0.6], p=0.5)
    s = score([CHAIR, CUP], [CHAIR, TABLE], found + [stray])
    po = s.per_object
    assert po.loc[po["kind"] == "gt", ["gt_id", "gt_state", "pred_state"]].values.tolist() == [
        ["cup_1", "removed", "removed"], ["table_1", "added", "added"]]
    assert po.loc[po["kind"] == "gt", "state"].tolist() == [pytest.approx(0.6), pytest.approx(0.5)]
    assert s.environment == "testroom:1:2" and set(po["environment"]) == {"testroom:1:2"}
    pc = s.per_class
    assert pc["sum_pairwise"].sum() == pytest.approx(s.omq * (s.tp + s.fn + s.fp_cost))
    assert pc.set_index("class").loc["cup", "avg_state"] == pytest.approx(0.6)
    row = loss_breakdown(po).iloc[0]
    assert row["omq"] == pytest.approx(s.omq, abs=1e-6) and row["found"] * row["avg_pairwise"] == pytest.approx(s.omq)
    assert row["avg_state"] == pytest.approx((0.6 + 0.5) / 2, abs=1e-6)
    certain = [o | {"state_probs": REMOVED if o is found[0] else ADDED} for o in found]
    true_states = score([CHAIR, CUP], [CHAIR, TABLE], certain + [stray])
    assert true_states.tp == 2
    # a certain state leaves the stray FP's cost alone but lifts each match's quality
    assert row["omq_true_states"] == pytest.approx(true_states.omq, abs=1e-6)
    assert s.omq < row["omq_true_states"]


def test_scd_needs_states_and_both_scenes():
    before, after = scenes([CHAIR], [])
    with pytest.raises(InputError, match="results.state_list"):
        score_changes(before, after, parse_results(results_doc([], env=("testroom", 1))).object_map)
    res = parse_results(scd_results_doc([]))
    with pytest.raises(InputError) as err:
        evaluate(res, [before])
    assert err.value.field == "environment_details" and "both scenes" in err.value.message
