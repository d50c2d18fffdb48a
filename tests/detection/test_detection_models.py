"""The bundled models' cards: each names its file, its sha256, its provenance and the prior a loader uses."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from semmap.detection import REGISTRY, DetectorConfig, make_detector
from semmap.detection.calibration import bundled_calibration_path
from semmap.detection.models import (BUNDLED, CARD, REQUIRED_FIELDS, card_beside, file_sha256, load_card, model_dir,
                                     models_root, write_card)
from semmap.detection.priors import FITTED_PRIORS, fitted_prior, source_prior


def test_every_bundled_model_has_a_card_with_the_required_fields_and_its_files_hash():
    assert sorted(p.name for p in models_root().iterdir() if p.is_dir()) == sorted(BUNDLED)
    for name in BUNDLED:
        card = load_card(name)
        assert set(REQUIRED_FIELDS) <= set(card), name
        assert card["name"] == name
        path = model_dir(name) / card["file"]
        assert card["sha256"] == file_sha256(path), f"{path} is not the file its card describes"
        assert sorted(p.name for p in model_dir(name).iterdir()) == sorted([CARD, card["file"]])
        assert card["class_prior"] is None or card["class_prior"]["kind"] in FITTED_PRIORS
        assert card["command"].startswith("python experiments/") and "/tmp" not in card["command"]
        assert card["held_out"] is None or card["held_out"]["measured_at"]
        assert (card["parent"] is None) == (card["parent_source"] is None)


def test_the_detectors_load_the_bundled_models_files():
    for name, cls in REGISTRY.items():
        if cls.bundled_model:
            assert cls.bundled_weights_path() == model_dir(cls.bundled_model) / load_card(cls.bundled_model)["file"]
    assert bundled_calibration_path("lift2d") == model_dir("lift2d_calibration") / "lift2d_calibration.json"
    assert bundled_calibration_path("geometric") is None


def test_a_loader_takes_the_prior_of_the_card_beside_its_weights(tmp_path):
    """The bundled weights take their card's prior; other weights the card beside them, or without one the
    bundled model's."""
    bundled = load_card("geometric")["class_prior"]
    assert make_detector(DetectorConfig(name="geometric")).fitted_prior == bundled
    weights = tmp_path / "geometric.npz"
    shutil.copy(model_dir("geometric") / "geometric.npz", weights)
    assert make_detector(DetectorConfig(name="geometric", weights=str(weights))).fitted_prior == bundled
    write_card(weights, "geometric", **{k: None for k in ("parent", "parent_source", "commit", "training_data",
                                                          "seeds", "held_out")},
               command="python experiments/train_geometric.py --out W", class_prior={"kind": "flat"})
    assert card_beside(weights)["sha256"] == file_sha256(weights)
    detector = make_detector(DetectorConfig(name="geometric", weights=str(weights)))
    assert detector.fitted_prior == {"kind": "flat"} == fitted_prior("geometric", weights)
    np.testing.assert_allclose(source_prior(detector.fitted_prior), 1 / 30)
    assert not np.allclose(source_prior(bundled), 1 / 30)


def test_a_card_without_a_required_field_is_refused(tmp_path):
    weights = tmp_path / "w.npz"
    weights.write_bytes(b"x")
    with pytest.raises(ValueError, match="needs"):
        write_card(weights, "geometric", command="python experiments/train_geometric.py")
    assert not (tmp_path / CARD).exists()
    (tmp_path / CARD).write_text(json.dumps({"file": "other.npz"}))
    assert card_beside(weights) is None
