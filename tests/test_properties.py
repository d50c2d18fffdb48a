"""Properties that hold for every input, checked on random ones (hypothesis).

JSON readers: a written results document reads back bit for bit, and no JSON value whatsoever makes a reader
fail with anything but an InputError. OMQ: the score does not depend on the order of the proposals, stays in
[0, 1], is exactly 1 for a perfect map, and a proposal with all its mass on background changes no quality
(only the FP count). A few-thousand-case exhaustive sweep backs the random JSON damage up. The detectors' fast
key-set operations give numpy's sets.
"""

from __future__ import annotations

import copy
import json

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import gt_doc, one_hot, results_doc
from semmap.arrays import sorted_unique, union_sorted
from semmap.errors import InputError
from semmap.evaluation.omq import score_map
from semmap.io.benchbot import (DEFAULT_CLASS_LIST, DEFAULT_TASK, ClassVocabulary, parse_ground_truth, parse_results,
                                results_to_dict)
from semmap.types import Environment, GroundTruthMap, ObjectMap

CLASSES = DEFAULT_CLASS_LIST[:-1]  # the 30 object classes, without background
K = len(DEFAULT_CLASS_LIST)
SCORE_KEYS = ("omq", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality")

# ---------------------------------------------------------------------------------------------- strategies

finite = st.floats(allow_nan=False, allow_infinity=False)
non_negative = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)


def triples(elements):
    return st.lists(elements, min_size=3, max_size=3)


@st.composite
def object_maps(draw) -> ObjectMap:
    """Any valid ObjectMap: any class list (the default one or short lists of any names), any finite numbers."""
    class_list = tuple(draw(st.one_of(st.just(DEFAULT_CLASS_LIST),
                                      st.lists(st.text(max_size=6), min_size=1, max_size=4))))
    n = draw(st.integers(0, 5))
    rows = st.lists(st.tuples(triples(finite), triples(non_negative),
                              st.lists(non_negative, min_size=len(class_list), max_size=len(class_list))),
                    min_size=n, max_size=n)
    objects = draw(rows)
    return ObjectMap(class_list, np.array([o[0] for o in objects]).reshape(n, 3),
                     np.array([o[1] for o in objects]).reshape(n, 3),
                     np.array([o[2] for o in objects]).reshape(n, len(class_list)))


environments = st.builds(Environment, st.text(min_size=1, max_size=10), st.integers(0, 10 ** 6))

#: The keys the readers look for, so that random objects often reach past the first check.
KEYS = ["task_details", "name", "results_format", "environment_details", "variant", "results", "class_list",
        "objects", "label_probs", "centroid", "extent", "environment", "format", "ground_truth", "synonyms",
        "class", "isgroup", "ID_name", "start_pose", "trajectory_poses", "object_labels"]
#: Besides any scalar, the values at the edges: a zero (a quaternion component), an integer too large for a
#: float, a superscript digit (``'²'.isdigit()`` is true, ``int('²')`` fails) and the format names.
json_scalars = (st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=6)
                | st.sampled_from([0, -1, 10 ** 400, "object_map", "object_map_ground_truth", "chair", "1", "²", ""]))
json_values = st.recursive(
    json_scalars,
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=4),
                                                                      children, max_size=6),
    max_leaves=25)


def valid_results_doc() -> dict:
    return results_doc([
        {"label_probs": one_hot("chair", 0.8), "centroid": [0.0, 0.0, 0.5], "extent": [1.0, 1.0, 1.0]},
        {"label_probs": one_hot("book", 0.5), "centroid": [2.0, 0.0, 0.5], "extent": [0.3, 0.2, 0.1]},
    ], env=("testroom", 1))


def valid_gt_doc() -> dict:
    doc = gt_doc([
        {"class": "chair", "centroid": [0.0, 0.0, 0.5], "extent": [1.0, 1.0, 1.0], "ID_name": "c", "isgroup": False},
        {"class": "book", "centroid": [2.0, 0.0, 0.5], "extent": [0.3, 0.2, 0.1], "ID_name": "b", "isgroup": True},
    ], synonyms={"sofa": "couch"})
    doc["environment"] |= {"start_pose": [1, 0, 0, 0, 1, 2, 0], "trajectory_poses": [[1, 0, 0, 0, 1, 2, 0]],
                           "object_labels": list(CLASSES)}
    return doc


def dotted(path: tuple) -> str:
    """A node path as the readers name fields: ``("results", "objects", 0, "extent")`` -> results.objects[0].extent."""
    out = ""
    for key in path:
        out += f"[{key}]" if isinstance(key, int) else f".{key}" if out else key
    return out


def node_paths(doc, prefix=()):
    """Every path (tuple of keys and indices) to a node below the root of a JSON document."""
    children = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in children:
        yield (*prefix, key)
        yield from node_paths(value, (*prefix, key))


@st.composite
def ground_truths(draw, groups: bool = True) -> GroundTruthMap:
    """1-8 objects of the 30 classes in random boxes (a few metres across), some maybe groups."""
    n = draw(st.integers(1, 8))
    objects = draw(st.lists(st.tuples(st.sampled_from(CLASSES), triples(st.floats(-5, 5)), triples(st.floats(0.05, 2)),
                                      st.booleans() if groups else st.just(False)), min_size=n, max_size=n))
    return GroundTruthMap(Environment("testroom", 1), DEFAULT_CLASS_LIST, {}, tuple(o[0] for o in objects),
                          np.array([o[1] for o in objects]), np.array([o[2] for o in objects]),
                          np.array([o[3] for o in objects]), tuple(f"object_{i}" for i in range(n)))


@st.composite
def proposals_for(draw, gt: GroundTruthMap, max_size: int = 8) -> ObjectMap:
    """Detections near the GT boxes (shifted by up to 60 % of the box and rescaled, so that most overlap and
    some do not) with sparse class distributions over the default class list: up to 3 classes, half of them
    the true one, totals up to 3 (normalised by OMQ) or 0 (all background). Some are instead small boxes
    well inside a GT box, sure of its class: parts of a group, which the isgroup rule may spare."""
    n = draw(st.integers(0, max_size))
    centroids, extents, probs = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, K))
    for i in range(n):
        g = draw(st.integers(0, len(gt) - 1))
        true_class = DEFAULT_CLASS_LIST.index(gt.classes[g])
        if draw(st.integers(0, 3)) == 0:  # a part of GT object g
            centroids[i] = gt.centroids[g] + np.array(draw(triples(st.floats(-0.2, 0.2)))) * gt.extents[g]
            extents[i] = gt.extents[g] * np.array(draw(triples(st.floats(0.2, 0.5))))
            probs[i, true_class] = draw(st.floats(0.5, 1))
            continue
        centroids[i] = gt.centroids[g] + np.array(draw(triples(st.floats(-0.6, 0.6)))) * gt.extents[g]
        extents[i] = gt.extents[g] * np.array(draw(triples(st.floats(0.3, 2))))
        mass = draw(st.dictionaries(st.just(true_class) | st.integers(0, K - 1), st.floats(0, 1), max_size=3))
        for cls, p in mass.items():
            probs[i, cls] = p
    return ObjectMap(DEFAULT_CLASS_LIST, centroids, extents, probs)


def subset(object_map: ObjectMap, order) -> ObjectMap:
    order = np.asarray(order, dtype=int)
    return ObjectMap(object_map.class_list, object_map.centroids[order], object_map.extents[order],
                     object_map.label_probs[order])


def scores_of(gt: GroundTruthMap, proposals: ObjectMap):
    return score_map(gt, proposals, ClassVocabulary.from_ground_truths([gt]))


# ---------------------------------------------------------------------------------------------- JSON readers


@settings(max_examples=100, deadline=None)
@given(object_maps(), environments)
def test_results_written_by_results_to_dict_read_back_bit_for_bit(object_map, environment):
    doc = json.loads(json.dumps(results_to_dict(object_map, environment)))  # through the file's text, too
    back = parse_results(doc, "results.json")
    assert back.object_map.class_list == object_map.class_list
    for name in ("centroids", "extents", "label_probs"):
        got, want = getattr(back.object_map, name), getattr(object_map, name)
        assert got.shape == want.shape and got.tobytes() == want.tobytes()  # bit for bit: -0.0 stays -0.0
    assert back.environments == [environment] and back.task_details == DEFAULT_TASK


def _parses_or_raises_input_error(parse, doc) -> None:
    try:
        parse(doc, "doc.json")
    except InputError as err:
        assert str(err).startswith("doc.json: ")


@settings(max_examples=300, deadline=None)
@given(json_values)
def test_any_json_value_is_read_as_results_or_rejected_with_an_input_error(doc):
    _parses_or_raises_input_error(parse_results, doc)


@settings(max_examples=300, deadline=None)
@given(json_values)
def test_any_json_value_is_read_as_ground_truth_or_rejected_with_an_input_error(doc):
    _parses_or_raises_input_error(parse_ground_truth, doc)


DELETE = object()

#: Values at the edges of what the readers accept, put in every node of a valid document in turn.
EDGE_VALUES = [None, True, 0, -1, 1.5, 10 ** 400, float("nan"), float("inf"), "", "x", "²", [], [0], {}, {"x": 1}]


def damaged(kind: str, path: tuple, value):
    """A valid document of ``kind`` with the node at ``path`` replaced by ``value`` (or removed: DELETE)."""
    doc = valid_results_doc() if kind == "results" else valid_gt_doc()
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    if value is DELETE:
        del parent[path[-1]]
    else:
        parent[path[-1]] = copy.deepcopy(value)
    return doc


def reads_or_names_the_damaged_field(kind: str, path: tuple, value) -> None:
    parse = parse_results if kind == "results" else parse_ground_truth
    try:
        parse(damaged(kind, path, value), "doc.json")
    except InputError as err:
        assert err.field and str(err).startswith(f"doc.json: {err.field}: ")  # a field is always named
        # ... and it is the damaged node, a node inside it or one above it; the one error found elsewhere:
        # a changed class_list makes the label_probs the wrong length
        where = dotted(path)
        assert (err.field.startswith(where) or where.startswith(err.field)
                or (where.startswith("results.class_list") and err.field.endswith(".label_probs"))), (where, err)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(["results", "gt"]), st.data())
def test_a_valid_document_with_one_node_replaced_or_removed_reads_or_names_the_field(kind, data):
    """Random garbage rarely gets past the first key; damaging one node of a valid document reaches every check."""
    doc = valid_results_doc() if kind == "results" else valid_gt_doc()
    path = data.draw(st.sampled_from(list(node_paths(doc))))
    value = data.draw(st.one_of(st.just(DELETE), json_values))
    reads_or_names_the_damaged_field(kind, path, value)


def test_every_node_given_each_edge_value_or_removed_reads_or_names_the_field():
    """The same property, exhaustively: every node of both documents, every edge value (a few thousand parses)."""
    count = 0
    for kind, doc in (("results", valid_results_doc()), ("gt", valid_gt_doc())):
        for path in node_paths(doc):
            for value in [DELETE, *EDGE_VALUES]:
                reads_or_names_the_damaged_field(kind, path, value)
                count += 1
    assert count > 2000


# ---------------------------------------------------------------------------------------------- OMQ


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_omq_does_not_depend_on_the_order_of_the_proposals(data):
    gt = data.draw(ground_truths())
    proposals = data.draw(proposals_for(gt))
    order = data.draw(st.permutations(range(len(proposals))))
    a, b = scores_of(gt, proposals), scores_of(gt, subset(proposals, order))
    assert (a.tp, a.fp, a.fn) == (b.tp, b.fp, b.fn)
    # float32 sums over the GT rows in GT order, as the official code adds them: bit for bit the same
    for key in ("avg_pairwise", "avg_label", "avg_spatial"):
        assert getattr(a, key) == getattr(b, key), key
    # the FP costs are an exactly rounded sum (math.fsum), so they too are bit for bit the same (a plain
    # float64 sum in assignment order differed in the last bit: 2.449179296007451 against 2.4491792960074505)
    for key in ("fp_cost", "omq", "avg_fp_quality"):
        assert getattr(a, key) == getattr(b, key), key


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_omq_and_the_averages_stay_in_0_1(data):
    gt = data.draw(ground_truths())
    s = scores_of(gt, data.draw(proposals_for(gt)))
    for key in SCORE_KEYS:
        assert 0.0 <= getattr(s, key) <= 1.0, key
    assert s.tp + s.fn == len(gt)


@settings(max_examples=60, deadline=None)
@given(ground_truths(groups=True))
def test_a_perfect_map_scores_exactly_1(gt):
    """Proposals = the GT boxes with one-hot true classes. Groups may be in it: the isgroup rule only spares
    unmatched proposals (spec 3.5), and a perfect map leaves none."""
    probs = np.zeros((len(gt), K))
    probs[np.arange(len(gt)), [DEFAULT_CLASS_LIST.index(c) for c in gt.classes]] = 1.0
    s = scores_of(gt, ObjectMap(DEFAULT_CLASS_LIST, gt.centroids, gt.extents, probs))
    assert (s.tp, s.fp, s.fn, s.fp_cost) == (len(gt), 0, 0, 0.0)
    assert all(getattr(s, key) == 1.0 for key in SCORE_KEYS), s.official()


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_a_proposal_with_all_mass_on_background_changes_no_quality_only_the_fp_count(data):
    """Its label quality is 0 against every GT object, so it never matches: it is an FP that costs 0 (its
    largest non-background probability). OMQ, the three averages and the FP cost stay; the FP count grows by
    1, so avg_fp_quality = (FP - cost) / FP moves towards 1: it is unchanged only when it was 1 already."""
    gt = data.draw(ground_truths())  # groups too: a proposal with no quality anywhere is never spared as one
    proposals = data.draw(proposals_for(gt))
    box = data.draw(st.sampled_from([(gt.centroids[0], gt.extents[0]),  # right on a GT object
                                     (np.array(data.draw(triples(st.floats(-5, 5)))),
                                      np.array(data.draw(triples(st.floats(0.05, 2)))))]))
    at = data.draw(st.integers(0, len(proposals)))
    background_only = ObjectMap(DEFAULT_CLASS_LIST, np.insert(proposals.centroids, at, box[0], axis=0),
                                np.insert(proposals.extents, at, box[1], axis=0),
                                np.insert(proposals.label_probs, at, np.zeros(K), axis=0))
    a, b = scores_of(gt, proposals), scores_of(gt, background_only)
    assert (b.tp, b.fn, b.fp) == (a.tp, a.fn, a.fp + 1)
    for key in ("avg_pairwise", "avg_label", "avg_spatial"):
        assert getattr(a, key) == getattr(b, key), key
    assert abs(a.omq - b.omq) <= 1e-12 and abs(a.fp_cost - b.fp_cost) <= 1e-12
    assert abs(b.avg_fp_quality - (b.fp - a.fp_cost) / b.fp) <= 1e-12
    if a.fp == 0 or a.fp_cost == 0:
        assert b.avg_fp_quality == a.avg_fp_quality == 1.0


# ---------------------------------------------------------------------------------------------- key sets


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 2 ** 63 - 1), max_size=60), st.lists(st.integers(0, 2 ** 63 - 1), max_size=60),
       st.integers(1, 8))
def test_the_fast_key_set_operations_give_numpys_results(a, b, spread):
    a = np.array(a, np.int64) // spread * spread   # repeated values too
    b = np.array(b, np.int64) // spread * spread
    np.testing.assert_array_equal(sorted_unique(a), np.unique(a))
    np.testing.assert_array_equal(union_sorted(np.unique(a), np.unique(b)), np.union1d(a, b))
