"""The ensemble detector: routing by top class, the routing file's checks, and its members on the same points."""

from __future__ import annotations

from pathlib import Path

import json

import numpy as np
import pytest

from semmap.detection import ensemble_members, make_detector, model_files
from semmap.detection import DetectorConfig
from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES
from semmap.detection.ensemble import EnsembleDetector, bundled_weights_path, load_routing, route
from semmap.errors import InputError
from semmap.types import ObjectMap
from test_detection_bev import rendered_room

#: The notes of the bundled models, outside the package.
_NOTES = Path(__file__).resolve().parents[2] / "reports" / "training" / "notes"


def objects(classes: list[str], x0: float) -> ObjectMap:
    """One 0.2 m box per class along x from ``x0``, each with 0.6 on its class and 0.3 on the next."""
    probs = np.zeros((len(classes), len(CLASS_LIST)))
    for i, cls in enumerate(classes):
        k = CLASS_LIST.index(cls)
        probs[i, k], probs[i, (k + 1) % len(OBJECT_CLASSES)] = 0.6, 0.3
    centroids = np.array([[x0 + i, 0.0, 0.5] for i in range(len(classes))]).reshape(-1, 3)
    return ObjectMap(CLASS_LIST, centroids, np.full((len(classes), 3), 0.2), probs)


def routing(**overrides) -> dict[str, str]:
    return {c: overrides.get(c.replace(" ", "_"), "bev") for c in OBJECT_CLASSES}


def test_route_keeps_each_members_objects_whose_top_class_is_routed_to_it():
    maps = {"bev": objects(["chair", "cup", "table"], 0.0), "geometric": objects(["cup", "chair", "bowl"], 10.0)}
    out = route(maps, routing(cup="geometric", bowl="geometric"))
    kept = {(float(c[0]), CLASS_LIST[int(np.argmax(p))]) for c, p in zip(out.centroids, out.label_probs)}
    assert kept == {(0.0, "chair"), (2.0, "table"), (10.0, "cup"), (12.0, "bowl")}
    assert out.class_list == CLASS_LIST and np.allclose(out.label_probs.sum(1), 0.9)
    assert len(route({"bev": ObjectMap.empty(CLASS_LIST)}, routing())) == 0


@pytest.mark.parametrize("doc, what", [
    ({"routing": {c: "bev" for c in OBJECT_CLASSES[1:]}}, OBJECT_CLASSES[0]),
    ({"routing": {c: "bev" for c in OBJECT_CLASSES} | {"chair": "oracle"}}, "oracle"),
    ({"routing": {c: "bev" for c in OBJECT_CLASSES} | {"sofa": "bev"}}, "sofa"),
    ({"members": ["bev"]}, "routing"),
])
def test_a_routing_file_that_misses_a_class_or_names_an_unknown_one_names_the_file_and_field(tmp_path, doc, what):
    path = tmp_path / "routing.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="routing") as err:
        load_routing(path, ensemble_members())
    assert str(path) in str(err.value) and what in str(err.value)
    with pytest.raises(InputError, match="detector.weights"):
        load_routing(tmp_path / "missing.json", ensemble_members())


def test_the_bundled_routing_is_committed_with_its_note_and_uses_bev_and_geometric():
    path = bundled_weights_path()
    assert (path.parent / "card.json").exists() and (_NOTES / "ensemble.md").exists()
    used = set(load_routing("", ensemble_members()).values())
    assert used == {"bev", "geometric"}
    detector = make_detector(DetectorConfig(name="ensemble"))
    assert isinstance(detector, EnsembleDetector) and set(detector.members) == used
    files = {p.name for p in model_files("ensemble")}
    assert {"ensemble.json", "bev.pt", "geometric.npz"} <= files


@pytest.fixture(scope="module")
def room():
    return rendered_room(5003)


def test_an_ensemble_routed_to_one_member_gives_that_members_map(room, tmp_path):
    path = tmp_path / "all_bev.json"
    path.write_text(json.dumps({"routing": routing()}))
    alone = make_detector(DetectorConfig(name="bev")).detect(room)
    ensemble = make_detector(DetectorConfig(name="ensemble", weights=str(path)))
    assert set(ensemble.members) == {"bev"}
    together = ensemble.detect(room)
    assert len(alone) > 0
    assert np.array_equal(together.centroids, alone.centroids)
    assert np.array_equal(together.label_probs, alone.label_probs)


def test_the_bundled_ensemble_reports_each_class_from_its_member_on_the_same_points(room):
    config = DetectorConfig(name="ensemble")
    ensemble = make_detector(config)
    together = ensemble.detect(room)
    points, colors = room.budgeted_points(config.seed)
    alone = {m: d.detect_points(points, colors) for m, d in ensemble.members.items()}
    expected = route(alone, ensemble.routing)
    assert len(together) > 0 and np.array_equal(together.centroids, expected.centroids)
    contributed = {m for m, objects in alone.items()
                   if any(np.all(objects.centroids == c, axis=1).any() for c in together.centroids)}
    assert contributed == {"bev", "geometric"}   # room 5003 has furniture and hand-sized objects
