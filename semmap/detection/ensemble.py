"""``ensemble``: map-only detectors combined by class, each class reported by the member that maps it best.

bev and geometric fail on different objects: on the twins bev's matches are worth more on the furniture
(chairs, tables), geometric's on the hand-sized objects (bowls, books, cups, bottles), which fill one or two of
bev's 5 cm cells but are clusters of their own once the planes they stand on are removed. The ensemble runs
every member on the same budgeted map points and keeps each member's objects whose top class is routed to
it. The routing (class -> member) is fitted on random validation rooms by ``experiments/fit_ensemble.py`` and
bundled as the model ``ensemble`` (``semmap/data/models/ensemble/``, with its card); ``detector.weights`` names
another routing file. Members load their bundled weights and apply the ensemble's label settings
(``labels``, ``classes``, ``class_prior``) under their own names, so each is moved from its own training prior.
Which detectors may be members, and their classes, come from the registry (``semmap.detection.registry``,
through ``EnsembleDetector.build``): this module imports no other detector.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES, Detector, DetectorSettings, PointMapDetector
from semmap.errors import InputError
from semmap.types import ObjectMap

def bundled_weights_path() -> Path:
    """Where the bundled routing lives (``semmap/data/models/ensemble/``)."""
    return EnsembleDetector.bundled_weights_path()


def load_routing(path: str | Path, members: Sequence[str]) -> dict[str, str]:
    """The routing (each of the 30 classes -> one of ``members``, the detectors an ensemble may combine) in
    ``path``, or the bundled one (``path`` empty)."""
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
    bad = sorted({str(m) for m in routing.values()} - set(members))
    if missing or unknown or bad:
        raise InputError(f"must map each of the 30 classes to one of {tuple(members)}; missing {missing}, unknown "
                         f"classes {unknown}, unknown members {bad}", field="routing", path=path)
    return {c: str(routing[c]) for c in OBJECT_CLASSES}


def member_candidates(registry: Mapping[str, type[Detector]]) -> tuple[str, ...]:
    """The detectors of ``registry`` an ensemble may combine (``Detector.ensemble_member``), in its order."""
    return tuple(name for name, cls in registry.items() if cls.ensemble_member)


def members_of(routing: dict[str, str], members: Sequence[str]) -> tuple[str, ...]:
    """The ``members`` a routing uses, in their order."""
    return tuple(m for m in members if m in routing.values())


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

    bundled_model = "ensemble"

    def __init__(self, config: DetectorSettings, routing: dict[str, str], members: Mapping[str, PointMapDetector]):
        super().__init__(config)
        self.routing = routing
        self.members = dict(members)

    @classmethod
    def build(cls, config: DetectorSettings, registry: Mapping[str, type[Detector]]) -> EnsembleDetector:
        """The ensemble of ``config``'s routing, each member built from the registry's class under its own name
        (with its bundled weights)."""
        candidates = member_candidates(registry)
        routing = load_routing(config.weights, candidates)
        members = {m: registry[m].build(dataclasses.replace(config, name=m, weights=""), registry)
                   for m in members_of(routing, candidates)}
        return cls(config, routing, members)

    @classmethod
    def members(cls, weights: str, registry: Mapping[str, type[Detector]]) -> tuple[str, ...]:
        """The members the routing at ``weights`` (empty: the bundled one) combines."""
        candidates = member_candidates(registry)
        return members_of(load_routing(weights, candidates), candidates)

    def detect_points(self, points: np.ndarray, colors: np.ndarray) -> ObjectMap:
        return route({m: d.detect_points(points, colors) for m, d in self.members.items()}, self.routing)
