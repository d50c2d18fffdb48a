"""The detector registry: each name resolves to its class, has its config group file, and is looked up lazily."""

from __future__ import annotations

import inspect

import pytest
import yaml

from semmap.config import config_dir
from semmap.detection import (DETECTORS, REGISTRY, Detector, DetectorSettings, detector_class, ensemble_members,
                              make_detector)
from semmap.detection.base import PointMapDetector
from semmap.errors import InputError


def test_every_registered_name_resolves_to_a_detector_class_of_the_detection_package():
    for name in DETECTORS:
        cls = detector_class(name)
        assert inspect.isclass(cls) and issubclass(cls, Detector), name
        module, _, cls_name = REGISTRY.path(name).partition(":")
        assert cls.__module__ == module and cls.__name__ == cls_name and module.startswith("semmap.detection.")


def test_every_registered_detector_has_its_conf_file_and_every_conf_file_names_a_registered_detector():
    folder = config_dir() / "detector"
    files = {path.stem: yaml.safe_load(path.read_text()) for path in folder.glob("*.yaml")}
    assert sorted(files) == sorted(DETECTORS)
    for stem, doc in files.items():
        assert doc["name"] == stem, f"{folder / stem}.yaml names {doc['name']!r}"


def test_an_unknown_detector_is_an_input_error_listing_the_known_ones_wherever_it_is_looked_up():
    for lookup in (detector_class, lambda name: make_detector(DetectorSettings(name=name))):
        with pytest.raises(InputError, match=f"known: {', '.join(DETECTORS)}") as err:
            lookup("votenet3000")
        assert err.value.field == "detector.name"
    assert "votenet3000" not in REGISTRY and len(REGISTRY) == len(DETECTORS)


def test_the_ensemble_members_are_the_learned_detectors_of_the_map_points_alone():
    members = ensemble_members()
    assert {"bev", "geometric"} <= set(members) and "ensemble" not in members
    for name in members:
        cls = detector_class(name)
        assert issubclass(cls, PointMapDetector) and cls.bundled_model and not cls.members("", REGISTRY), name
    assert set(detector_class("ensemble").members("", REGISTRY)) <= set(members)


def test_only_a_detector_that_reads_no_configurable_masks_needs_the_renderers():
    assert detector_class("oracle").needs_renderer_masks
    assert not any(detector_class(name).needs_renderer_masks for name in ("lift2d", "geometric", "bev", "ensemble"))


def test_the_detectors_experiment_sweeps_every_registered_detector_that_finds_objects():
    """``+experiment=detectors`` lists its detectors by hand (Hydra's ``glob`` would hide the sweep's size from
    its progress count), so the list is held to the registry here."""
    doc = yaml.safe_load((config_dir() / "experiment" / "detectors.yaml").read_text())
    swept = doc["hydra"]["sweeper"]["params"]["detector"].split(",")
    assert swept == [name for name in DETECTORS if name != "none"]
