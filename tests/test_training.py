"""``semmap.training``: the seed splits, the rooms' cache names and the card a retraining writes."""

from __future__ import annotations

import hashlib

import pytest

from semmap.detection.models import REQUIRED_FIELDS, card_beside, file_sha256, load_card, write_card
from semmap.sources.synthetic.random_scene import RandomRoomConfig, class_counts
from semmap.training.cards import Run, card_fields, code_commit, read_parent
from semmap.training.rooms import RoomSet, Splits, layout_text, parse_seeds


def test_seed_ranges_parse_and_overlapping_splits_are_refused():
    assert parse_seeds("1,2,5-7") == [1, 2, 5, 6, 7] and parse_seeds("1000-1002") == [1000, 1001, 1002]
    assert Splits((1, 2), (), (3,)).ranges() == {"train_seeds": [1, 2], "held_seeds": [3, 3]}
    with pytest.raises(ValueError, match="overlap"):
        Splits((1, 2), (3,), (2,))


def test_a_notes_layout_names_only_the_fields_that_differ_from_the_defaults():
    assert layout_text(RandomRoomConfig()).endswith("the default ranges")
    changed = layout_text(RandomRoomConfig(benchbot_class_share=0.25))
    assert changed.endswith("the defaults but benchbot_class_share=0.25")


def test_the_training_scripts_card_has_every_field_and_names_a_git_parent_by_its_hash(tmp_path):
    """What a retraining writes beside its weights: a card of the bundled cards' schema, its parent read from a
    git object (no machine path) and hashed, its class prior the counts of its training layouts."""
    parent = read_parent("HEAD:semmap/data/models/bev/bev.pt")
    assert hashlib.sha256(parent).hexdigest() == load_card("bev")["sha256"]
    init = "HEAD:semmap/data/models/bev/bev.pt"
    splits = Splits((1000, 1001), (1300,), (5000,))
    run = Run("python experiments/train_detector.py", code_commit(), tmp_path)
    weights = tmp_path / "bev.pt"
    weights.write_bytes(b"weights")
    write_card(weights, "bev", **card_fields(run, splits, RoomSet(frame_step=3, min_gt_points=10), 0, {"omq": 0.5},
                                             parent, init))
    card = card_beside(weights)
    assert set(REQUIRED_FIELDS) <= set(card) and card["sha256"] == file_sha256(weights)
    assert card["parent"] == load_card("bev")["sha256"] and card["parent_source"] == init
    assert card["class_prior"]["counts"] == class_counts([1000, 1001])
    assert card["training_data"]["train_seeds"] == [1000, 1001] and card["held_out"]["omq"] == 0.5
