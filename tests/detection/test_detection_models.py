"""The bundled models' cards: each names its file, its sha256, its provenance and the prior a loader uses."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from semmap.detection import REGISTRY, DetectorConfig, make_detector
from semmap.detection.calibration import bundled_calibration_path
from semmap.detection.models import (BUNDLED, CARD, REPRODUCE_FIELDS, REQUIRED_FIELDS, card_beside, file_sha256,
                                     load_card, model_dir, models_root, write_card)
from semmap.detection.priors import FITTED_PRIORS, fitted_prior, source_prior
from semmap.sources.synthetic.random_scene import LAYOUT_VERSION

_ROOT = Path(__file__).resolve().parents[2]


def _git_blob(spec: str) -> bytes | None:
    """The bytes of git object ``REV:PATH`` in this checkout, or None when there is no git history to read."""
    proc = subprocess.run(["git", "show", spec], cwd=_ROOT, capture_output=True)
    if proc.returncode and subprocess.run(["git", "rev-parse", "--git-dir"], cwd=_ROOT, capture_output=True).returncode:
        return None
    assert proc.returncode == 0, f"git show {spec}: {proc.stderr.decode().strip()}"
    return proc.stdout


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


def _strings(doc) -> list[str]:
    """Every string in a JSON document."""
    if isinstance(doc, dict):
        return [s for key, value in doc.items() for s in (key, *_strings(value))]
    if isinstance(doc, list):
        return [s for value in doc for s in _strings(value)]
    return [doc] if isinstance(doc, str) else []


def test_every_card_names_no_machine_path():
    """Commands, parents and notes name repository paths and git objects only, never an absolute path."""
    for name in BUNDLED:
        for text in _strings(load_card(name)):
            assert not re.search(r"(^|[\s'\"=])(/|~/|[A-Za-z]:[\\/])", text), f"{name}: {text}"


def test_a_card_the_current_code_cannot_reproduce_names_the_commit_whose_code_wrote_its_file():
    """A card trained on a layout version the random rooms no longer give says so in ``reproduce``; the file at
    the path it names, at its commit, is the bundled file. The others' command reproduces them now."""
    for name in BUNDLED:
        card = load_card(name)
        data = card["training_data"] or {}
        stale = data.get("kind") == "random_rooms" and data.get("layout_version") != LAYOUT_VERSION
        assert ("reproduce" in card) == stale, name
        if stale:
            reproduce = card["reproduce"]
            assert set(reproduce) == set(REPRODUCE_FIELDS), name
            assert reproduce["command"] == f"git checkout {card['commit']} && {card['command']}", name
            blob = _git_blob(f"{card['commit']}:{reproduce['writes']}")
            if blob is not None:
                assert hashlib.sha256(blob).hexdigest() == card["sha256"], name


def test_a_cards_parent_is_the_git_object_it_names():
    for name in BUNDLED:
        card = load_card(name)
        if card["parent_source"]:
            blob = _git_blob(card["parent_source"])
            if blob is not None:
                assert hashlib.sha256(blob).hexdigest() == card["parent"], name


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
