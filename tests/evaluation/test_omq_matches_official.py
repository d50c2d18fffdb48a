"""OMQ reproduces the official BenchBot code on every reference case it scored (spec: shared/specs/omq.md)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import VECTORS, load_vector
from semmap.errors import InputError
from semmap.evaluation.omq import combine, evaluate, sanitise_label_probs
from semmap.io.benchbot import ClassVocabulary, parse_ground_truth, parse_results

SCORED = [p.stem for p in VECTORS if not load_vector(p.stem)["expected"].get("error")]
TOLERANCE = 1e-6


def score_vector(case: dict):
    gts = case["ground_truth"] if isinstance(case["ground_truth"], list) else [case["ground_truth"]]
    res = case["results"] if isinstance(case["results"], list) else [case["results"]]
    scores = [evaluate(parse_results(r), [parse_ground_truth(g)]) for r, g in zip(res, gts)]
    return scores, combine(scores)


def test_every_reference_vector_is_tested():
    assert len(SCORED) >= 18 and len(VECTORS) == len(SCORED) + 3


@pytest.mark.parametrize("name", SCORED)
def test_scores_match_official_to_1e6(name):
    case = load_vector(name)
    _, final = score_vector(case)
    got = final.official()
    for key, expected in case["expected"].items():
        assert got[key] == pytest.approx(expected, abs=TOLERANCE), key


@pytest.mark.parametrize("name", [n for n in SCORED if "diagnostics" in load_vector(n)])
def test_counts_assignment_and_sanitised_labels_match_official_diagnostics(name):
    case = load_vector(name)
    diag = case["diagnostics"]
    gt, res = parse_ground_truth(case["ground_truth"]), parse_results(case["results"])
    vocab = ClassVocabulary.from_ground_truths([gt])
    assert list(vocab.classes) == diag["evaluation_class_list"]
    np.testing.assert_allclose(sanitise_label_probs(res.object_map, vocab),
                               np.array(diag["sanitised_label_probs"]).reshape(len(res.object_map), len(vocab.classes)),
                               atol=1e-12)
    scores = evaluate(res, [gt])
    totals = diag["map_totals"]
    assert (scores.tp, scores.fp, scores.fn) == (totals["TP"], totals["FP"], totals["FN"])
    assert scores.fp_cost == pytest.approx(totals["fp_cost"], abs=1e-12)
    tp_pairs = {(a["gt"], a["proposal"]) for a in diag.get("assignment", []) if a["pairwise"] > 0}
    table = scores.per_object[scores.per_object["status"] == "TP"]
    assert set(zip(table["gt_index"].astype(int), table["proposal"].astype(int))) == tp_pairs


def test_combine_is_the_mean_of_environment_scores_not_pooled_counts():
    case = load_vector("30_combine_two_environments")
    per_env, final = score_vector(case)
    for env_scores, expected in zip(per_env, case["per_environment_scores"]):
        for key, value in expected.items():
            assert env_scores.official()[key] == pytest.approx(value, abs=TOLERANCE)
    pooled = sum(s.tp for s in per_env) / (sum(s.tp + s.fn for s in per_env) + sum(s.fp_cost for s in per_env))
    assert final.omq != pytest.approx(pooled)


def test_label_probs_length_mismatch_is_rejected_naming_file_and_field(tmp_path):
    case = load_vector("92_error_label_probs_length_mismatch")
    with pytest.raises(InputError) as err:
        parse_results(case["results"], tmp_path / "r.json")
    assert err.value.field == "results.objects[0].label_probs"
    assert "r.json" in str(err.value) and "len(class_list)" in str(err.value)


def test_chained_synonym_is_resolved_to_its_final_class():
    case = load_vector("90_error_chained_synonym")
    gt = parse_ground_truth(case["ground_truth"])
    chained = evaluate(parse_results(case["results"]), [gt])
    direct = case["results"] | {"results": case["results"]["results"] | {"class_list": ["table", "background"]}}
    assert case["results"]["results"]["class_list"][0] == "diningtable"
    assert chained.official() == evaluate(parse_results(direct), [gt]).official()
    assert chained.tp == 1


def test_ground_truth_without_synonyms_scores_as_if_it_had_none():
    case = load_vector("91_error_gt_without_synonyms")
    assert "synonyms" not in case["ground_truth"]["ground_truth"]
    missing = evaluate(parse_results(case["results"]), [parse_ground_truth(case["ground_truth"])])
    explicit = case["ground_truth"] | {"ground_truth": case["ground_truth"]["ground_truth"] | {"synonyms": {}}}
    assert missing.official() == evaluate(parse_results(case["results"]), [parse_ground_truth(explicit)]).official()
    assert missing.omq == 1.0
