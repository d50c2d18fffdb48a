"""The OMQ rules that the reference vectors do not pin down alone: groups, sanitising, tables, edge cases."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import gt_doc, one_hot, results_doc
from semmap.boxes import box_overlaps
from semmap.errors import InputError
from semmap.evaluation.omq import loss_breakdown, sanitise_label_probs, score_map
from semmap.io.benchbot import DEFAULT_CLASS_LIST, ClassVocabulary, parse_ground_truth, parse_results
from semmap.types import ObjectMap

BOOKS = {"class": "book", "centroid": [0, 0, 0.5], "extent": [1, 0.3, 0.3]}
CHAIR = {"class": "chair", "centroid": [3, 0, 0.5], "extent": [1.0, 1.0, 1.0], "isgroup": False}


def book_proposals(second_centroid=(0.25, 0, 0.5)) -> dict:
    return results_doc([
        {"label_probs": one_hot("book", 0.9), "centroid": [-0.25, 0, 0.5], "extent": [0.5, 0.3, 0.3]},
        {"label_probs": one_hot("book", 0.8), "centroid": list(second_centroid), "extent": [0.5, 0.3, 0.3]},
        {"label_probs": one_hot("chair", 1.0), "centroid": [3, 0, 0.5], "extent": [1, 1, 1]},
    ], env=("testroom", 1))


def score(gt_objects, results):
    return score_map(parse_ground_truth(gt_doc(gt_objects)), parse_results(results).object_map)


def test_second_proposal_inside_a_book_group_is_ignored_not_a_false_positive():
    group = score([BOOKS | {"isgroup": True}, CHAIR], book_proposals())
    single = score([BOOKS | {"isgroup": False}, CHAIR], book_proposals())
    assert (single.fp, single.fp_cost) == (1, pytest.approx(0.8))
    assert (group.fp, group.fp_cost, group.tp) == (0, 0.0, 2)
    assert group.omq > single.omq
    assert list(group.per_object["status"]) == ["TP", "TP", "ignored"]


def test_group_proposal_mostly_outside_the_group_box_is_still_a_false_positive():
    outside = score([BOOKS | {"isgroup": True}, CHAIR], book_proposals(second_centroid=(0.6, 0, 0.5)))
    assert outside.fp == 1 and outside.fp_cost == pytest.approx(0.8)


def test_unknown_names_and_missing_mass_go_to_background_and_totals_above_one_are_normalised():
    vocab = ClassVocabulary.from_ground_truths([parse_ground_truth(gt_doc([CHAIR]))])
    omap = ObjectMap(("Chair", "sofa", "dog", "stool"), np.zeros((2, 3)), np.ones((2, 3)),
                     np.array([[0.2, 0.3, 0.1, 0.1], [1.0, 0.5, 0.0, 0.5]]))
    vocab = ClassVocabulary(vocab.classes, {"sofa": "couch", "stool": "chair"})
    probs = sanitise_label_probs(omap, vocab)
    chair, couch = vocab.classes.index("chair"), vocab.classes.index("couch")
    assert probs[0, chair] == pytest.approx(0.3) and probs[0, couch] == pytest.approx(0.3)
    assert probs[0, vocab.background] == pytest.approx(0.4)           # dog 0.1 + missing 0.3
    assert probs[1, chair] == pytest.approx(1.5 / 2) and probs[1, vocab.background] == 0
    np.testing.assert_allclose(probs.sum(axis=1), 1.0)


def test_background_is_last_and_classes_alphabetical():
    vocab = ClassVocabulary.from_ground_truths([parse_ground_truth(gt_doc([CHAIR]))])
    assert vocab.classes[-1] == "background"
    assert list(vocab.classes[:-1]) == sorted(vocab.classes[:-1])


def test_iou_of_axis_aligned_boxes_matches_hand_computation():
    c = np.array([[0.0, 0, 0], [10, 10, 10]])
    e = np.array([[2.0, 2, 2], [1, 1, 1]])
    inter, iou = box_overlaps(c, e, np.array([[1.0, 0, 0]]), np.array([[2.0, 2, 2]]))
    assert inter[0, 0] == pytest.approx(4.0) and iou[0, 0] == pytest.approx(4 / 12)
    assert inter[1, 0] == 0 and iou[1, 0] == 0


def test_zero_volume_boxes_have_zero_iou_instead_of_nan():
    _, iou = box_overlaps(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    assert iou[0, 0] == 0


def test_per_class_table_decomposes_the_map_omq():
    s = score([BOOKS | {"isgroup": False}, CHAIR], book_proposals())
    pc = s.per_class
    assert pc["sum_pairwise"].sum() == pytest.approx(s.omq * (s.tp + s.fn + s.fp_cost))
    assert (pc["tp"] + pc["fn"]).sum() + pc["fp_cost"].sum() == pytest.approx(s.tp + s.fn + s.fp_cost)
    assert pc["fp"].sum() == s.fp and pc["n_gt"].sum() == 2


LOSS_GT = [CHAIR, {"class": "table", "centroid": [0, 4, 0.4], "extent": [1.2, 0.8, 0.8], "isgroup": False},
           {"class": "cup", "centroid": [6, 0, 0.05], "extent": [0.1, 0.1, 0.1], "isgroup": False}]


def loss_proposals(boxes=None, labels=None, with_fp=True) -> dict:
    """Chair and table found with shifted boxes and soft labels, the cup missed, a stray false positive."""
    boxes = boxes or [([3.2, 0.1, 0.5], [1.0, 0.9, 1.1]), ([0.1, 4, 0.4], [1.0, 0.8, 0.7])]
    if labels is None:
        labels = [one_hot("chair", 0.6), one_hot("table", 0.5)]
        labels[1][DEFAULT_CLASS_LIST.index("couch")] = 0.3
    objects = [{"label_probs": p, "centroid": c, "extent": e} for (c, e), p in zip(boxes, labels)]
    if with_fp:
        objects.append({"label_probs": one_hot("bed", 0.7), "centroid": [-5, -5, 0.5], "extent": [2, 1, 0.5]})
    return results_doc(objects, env=("testroom", 1))


def test_loss_breakdown_factors_omq_and_each_what_if_is_the_rescored_edited_map():
    s = score(LOSS_GT, loss_proposals())
    row = loss_breakdown(s.per_object).iloc[0]
    assert (row["tp"], row["fn"], row["fp"], row["n_gt"]) == (2, 1, 1, 3)
    assert row["omq"] == pytest.approx(s.omq, abs=1e-6)
    assert row["found"] * row["avg_pairwise"] == pytest.approx(s.omq, abs=1e-6)
    assert row["recall"] == pytest.approx(2 / 3) and row["found"] == pytest.approx(2 / (3 + 0.7))
    assert row["avg_label"] == pytest.approx(s.avg_label, abs=1e-6)
    assert row["avg_spatial"] == pytest.approx(s.avg_spatial, abs=1e-6)
    # Each what-if equals the OMQ of the map with that one thing made perfect (the assignment cannot change).
    true_labels = score(LOSS_GT, loss_proposals(labels=[one_hot("chair"), one_hot("table")]))
    true_boxes = score(LOSS_GT, loss_proposals(boxes=[(o["centroid"], o["extent"]) for o in LOSS_GT[:2]]))
    no_fp = score(LOSS_GT, loss_proposals(with_fp=False))
    assert row["omq_true_labels"] == pytest.approx(true_labels.omq, abs=1e-6)
    assert row["omq_true_boxes"] == pytest.approx(true_boxes.omq, abs=1e-6)
    assert row["omq_no_fp"] == pytest.approx(no_fp.omq, abs=1e-6)
    assert s.omq < min(row["omq_true_labels"], row["omq_true_boxes"], row["omq_no_fp"])


def test_loss_breakdown_has_a_row_per_environment_and_zeros_for_an_empty_map():
    found = score(LOSS_GT, loss_proposals()).per_object
    empty = score([CHAIR], results_doc([], env=("miniroom", 1))).per_object
    empty["environment"] = "other:1"
    out = loss_breakdown(pd.concat([found, empty], ignore_index=True)).set_index("environment")
    assert len(out) == 2 and out.loc["other:1", ["omq", "found", "avg_pairwise"]].tolist() == [0.0, 0.0, 0.0]
    assert loss_breakdown(found.iloc[:0]).empty


def test_per_object_table_has_a_row_per_gt_and_per_unmatched_proposal():
    s = score([BOOKS | {"isgroup": False}, CHAIR], book_proposals())
    po = s.per_object
    assert len(po[po["kind"] == "gt"]) == 2
    assert (po["status"] == "FP").sum() == s.fp and (po["status"] == "TP").sum() == s.tp
    fp_row = po[po["status"] == "FP"].iloc[0]
    assert fp_row["pred_class"] == "book" and fp_row["gt_class"] == "book" and fp_row["fp_cost"] == pytest.approx(0.8)


def test_empty_maps_give_official_edge_values():
    empty = score([CHAIR], results_doc([], env=("testroom", 1)))
    assert empty.official() == {"OMQ": 0.0, "avg_pairwise": 0.0, "avg_label": 0.0, "avg_spatial": 0.0,
                                "avg_fp_quality": 1.0}
    assert empty.per_object["status"].tolist() == ["FN"]


def test_yaw_is_ignored_as_the_official_code_does():
    gt = parse_ground_truth(gt_doc([CHAIR]))
    probs = np.array([one_hot("chair")])
    a = score_map(gt, ObjectMap(tuple(gt.class_list), [[3, 0, 0.5]], [[1, 1, 1]], probs))
    b = score_map(gt, ObjectMap(tuple(gt.class_list), [[3, 0, 0.5]], [[1, 1, 1]], probs, yaws=[0.7]))
    assert a.official() == b.official() == {k: 1.0 for k in a.official()}


def test_ground_truth_object_of_unknown_class_is_an_error_naming_the_object(tmp_path):
    doc = gt_doc([CHAIR, {"class": "spaceship", "centroid": [0, 0, 0], "extent": [1, 1, 1]}])
    gt = parse_ground_truth(doc, tmp_path / "gt.json")
    with pytest.raises(InputError) as err:
        score_map(gt, parse_results(book_proposals()).object_map)
    assert err.value.field == "ground_truth.objects[1].class" and "gt.json" in str(err.value)
