"""``ensemble``: map-only detectors combined by class, each class reported by the member that maps it best.

bev and geometric fail on different objects: on the twins bev's matches are worth more on the furniture
(chairs, tables), geometric's on the hand-sized objects (bowls, books, cups, bottles), which fill one or two of
bev's 5 cm cells but are clusters of their own once the planes they stand on are removed. The ensemble runs
every member on the same budgeted map points and keeps each member's objects whose top class is routed to
it. The routing (class -> member) is fitted on random validation rooms by ``experiments/fit_ensemble.py`` and
bundled as ``semmap/data/weights/ensemble.json`` (its note ``ensemble.md``); ``detector.weights`` names
another routing file. Members load their bundled weights and apply the ensemble's label settings
(``labels``, ``classes``, ``class_prior``) under their own names, so each is moved from its own training prior.
"""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path

import numpy as np

from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES, DetectorConfig, PointMapDetector
from semmap.errors import InputError
from semmap.types import ObjectMap

WEIGHTS_FILE = "ensemble.json"
#: The detectors an ensemble may combine: those of the map's points alone.
MEMBERS = ("geometric", "bev", "votenet")


def bundled_weights_path() -> Path:
    """Where the bundled routing lives (``semmap/data/weights/ensemble.json``)."""
    return Path(str(resources.files("semmap") / "data" / "weights" / WEIGHTS_FILE))


def load_routing(path: str | Path = "") -> dict[str, str]:
    """The routing (each of the 30 classes -> a member in ``MEMBERS``) in ``path``, or the bundled one."""
    path = Path(path) if path else bundled_weights_path()
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(f"cannot read the ensemble routing: {err}", field="detector.weights", path=path) from err
    routing = doc.get("routing") if isinstance(doc, dict) else None
    if not isinstance(routing, dict):
        raise InputError("no 'routing' object (class -> member)", field="routing", path=path)
    missing = sorted(set(OBJECT_CLASSES) - set(routing))
    unknown = sorted(set(routing) - set(OBJECT_CLASSES))
    bad = sorted({str(m) for m in routing.values()} - set(MEMBERS))
    if missing or unknown or bad:
        raise InputError(f"must map each of the 30 classes to one of {MEMBERS}; missing {missing}, unknown "
                         f"classes {unknown}, unknown members {bad}", field="routing", path=path)
    return {c: str(routing[c]) for c in OBJECT_CLASSES}


def members_of(routing: dict[str, str]) -> tuple[str, ...]:
    """The members a routing uses, in ``MEMBERS`` order."""
    return tuple(m for m in MEMBERS if m in routing.values())


def route(maps: dict[str, ObjectMap], routing: dict[str, str]) -> ObjectMap:
    """One map of every member's objects whose top class (over the 30, background aside) is routed to it."""
    keep = []
    for member, objects in maps.items():
        if not len(objects):
            continue
        top = np.asarray(OBJECT_CLASSES)[objects.label_probs[:, :len(OBJECT_CLASSES)].argmax(1)]
        chosen = np.array([routing[c] == member for c in top], bool)
        keep.append((objects.centroids[chosen], objects.extents[chosen], objects.label_probs[chosen]))
    if not keep:
        return ObjectMap.empty(CLASS_LIST)
    return ObjectMap(CLASS_LIST, *(np.concatenate(part) for part in zip(*keep)))


class EnsembleDetector(PointMapDetector):
    """Every member on the same map points; each class from the member it is routed to."""

    def __init__(self, config: DetectorConfig):
        from semmap.detection import make_detector

        super().__init__(config)
        self.routing = load_routing(config.weights)
        self.members = {m: make_detector(dataclasses.replace(config, name=m, weights=""))
                        for m in members_of(self.routing)}

    def detect_points(self, points: np.ndarray, colors: np.ndarray) -> ObjectMap:
        return route({m: d.detect_points(points, colors) for m, d in self.members.items()}, self.routing)
