"""Scene change detection OMQ reproduces the official BenchBot code on every SCD case it scored
(``tests/data/scd_vectors``: real BenchBot scene pairs, miniroom:1 -> 2 and house:1 -> 2)."""

from __future__ import annotations

import pytest

from conftest import SCD_VECTORS, load_vector
from semmap.evaluation.omq import evaluate
from semmap.evaluation.scd import scene_changes
from semmap.io.benchbot import parse_ground_truth, parse_results

NAMES = [p.stem for p in SCD_VECTORS]
TOLERANCE = 1e-6


def load(name: str):
    case = load_vector(name, "scd_vectors")
    return case, parse_results(case["results"]), [parse_ground_truth(g) for g in case["ground_truth"]]


def test_every_scd_vector_is_tested():
    assert len(NAMES) == 5


@pytest.mark.parametrize("name", NAMES)
def test_scd_scores_match_official_to_1e6(name):
    case, res, gts = load(name)
    assert res.is_scene_change and len(gts) == 2
    got = evaluate(res, gts).official()
    assert set(case["expected"]) == set(got)
    for key, expected in case["expected"].items():
        assert got[key] == pytest.approx(expected, abs=TOLERANCE), key


@pytest.mark.parametrize("name", [n for n in NAMES if n.endswith("_perfect")])
def test_a_perfect_map_lists_each_change_once_and_matches_every_one(name):
    """The perfect cases propose exactly the official changes: as many as our change list, all TPs, no FP."""
    _, res, gts = load(name)
    scores = evaluate(res, gts)
    assert len(scene_changes(*gts)) == len(res.object_map) > 0
    assert (scores.tp, scores.fn, scores.fp) == (len(res.object_map), 0, 0)
    assert set(scores.per_object["gt_state"]) == {"added", "removed"}
