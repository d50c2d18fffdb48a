"""Scene change detection (SCD), the RVSU challenge's second task: what changed between two scenes.

An SCD results file (``object_map_with_states``) lists the objects that changed between scene 1 and scene 2,
each with a class distribution, a box and a distribution over the states ``added``, ``removed`` and
``unchanged``. OMQ scores it against the changes of the ground truth; this module holds the two inputs that
differ from semantic SLAM, as the official code (benchbot-addons/eval_omq) builds them:

- ``scene_changes``: the GT changes are the scene-1 objects that have no identical entry in scene 2
  (``removed``) and the scene-2 objects that have none in scene 1 (``added``). "Identical" is the official
  code's dict equality over each object's whole dict as the file holds it (class, ID, centroid, extent,
  isgroup and any other key), so an object moved by a millimetre is one removal plus one addition;
- ``sanitise_state_probs``: each proposal's state distribution as the labels are sanitised, without class
  look-up: the mass a proposal leaves unassigned goes to ``unchanged``, a total above 1 is normalised.

The scoring itself (IoU, labels, Hungarian assignment, groups, FP costs) is the semantic SLAM code's, in
``semmap.evaluation.omq.score_changes``. Where semmap differs from the official code:

- ``state_list`` is honoured: the columns of ``state_probs`` are read by name. The official scorer ignores the
  names and takes the columns as added, removed, unchanged (and gives the missing mass to the last column),
  so the two agree on files in that order, the order the official format writes;
- the official code sanitises ``state_probs`` only when the task name contains ``scd``; semmap does whenever
  the results format is ``object_map_with_states``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from semmap.errors import InputError
from semmap.io.benchbot import STATE_LIST, object_records
from semmap.types import GroundTruthMap, ObjectMap

#: Column of each state in the sanitised state distributions (the official order, ``STATE_LIST``).
ADDED, REMOVED, UNCHANGED = (STATE_LIST.index(s) for s in ("added", "removed", "unchanged"))


@dataclass(frozen=True)
class SceneChanges:
    """The ground-truth changes between two scenes: the removed objects of ``before``, then the added ones of
    ``after`` (the official order), each by its index in its own scene.

    It offers the fields OMQ scores a ground truth by (``classes``, ``ids``, ``centroids``, ``extents``,
    ``isgroup``), so the semantic SLAM scorer takes it in place of a ``GroundTruthMap``, plus each change's
    ``states`` (column in ``STATE_LIST``).
    """

    before: GroundTruthMap
    after: GroundTruthMap
    removed: np.ndarray
    added: np.ndarray

    def __post_init__(self) -> None:
        for name in ("removed", "added"):
            arr = np.array(getattr(self, name), dtype=int).reshape(-1)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return len(self.removed) + len(self.added)

    @property
    def environment(self) -> str:
        """The scene pair as BenchBot's batches write it: ``name:variant1:variant2`` (e.g. ``miniroom:1:2``)."""
        return f"{self.before.environment.key}:{self.after.environment.variant}"

    @cached_property
    def states(self) -> np.ndarray:
        """Each change's state as its column in ``STATE_LIST`` (``REMOVED`` or ``ADDED``)."""
        out = np.array([REMOVED] * len(self.removed) + [ADDED] * len(self.added), dtype=int)
        out.setflags(write=False)
        return out

    @cached_property
    def state_names(self) -> tuple[str, ...]:
        """Each change's state by name."""
        return tuple(STATE_LIST[s] for s in self.states)

    def _pick(self, name: str) -> Any:
        """The field ``name`` of the removed objects of ``before``, then of the added ones of ``after``."""
        a, b = getattr(self.before, name), getattr(self.after, name)
        if isinstance(a, tuple):
            return tuple(a[i] for i in self.removed) + tuple(b[i] for i in self.added)
        out = np.concatenate([a[self.removed], b[self.added]])
        out.setflags(write=False)
        return out

    @cached_property
    def classes(self) -> tuple[str, ...]:
        """Each change's class name as its ground truth writes it."""
        return self._pick("classes")

    @cached_property
    def ids(self) -> tuple[str, ...]:
        """Each change's ``ID_name``."""
        return self._pick("ids")

    @cached_property
    def centroids(self) -> np.ndarray:
        """Each change's box centre, (G, 3)."""
        return self._pick("centroids").reshape(-1, 3)

    @cached_property
    def extents(self) -> np.ndarray:
        """Each change's full side lengths, (G, 3)."""
        return self._pick("extents").reshape(-1, 3)

    @cached_property
    def isgroup(self) -> np.ndarray:
        """Whether each change is a group object (the group rule applies to changes as to objects)."""
        return self._pick("isgroup")


def _frozen(value: Any) -> Any:
    """A hashable stand-in for a JSON value, equal to another's exactly when the values are equal (``==``).

    Dicts become frozensets of their items (so no list of pairs can equal them), lists become tuples; numbers
    stay numbers, so ``1 == 1.0`` holds as it does for the official dict comparison.
    """
    if isinstance(value, dict):
        return frozenset((k, _frozen(v)) for k, v in value.items())
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    return value


def _object_key(record: dict[str, Any]) -> Any:
    """What the official comparison sees of a GT object: its whole dict. The official code first sets a
    ``class_id`` looked up from ``class`` on every object, which two objects of one class share, so a
    ``class_id`` the file may hold plays no part."""
    return _frozen({k: v for k, v in record.items() if k != "class_id"})


def scene_changes(before: GroundTruthMap, after: GroundTruthMap) -> SceneChanges:
    """The changes between scene 1 (``before``) and scene 2 (``after``), as the official code finds them.

    A scene-1 object is ``removed`` when scene 2 has no object with an equal dict, a scene-2 object ``added``
    when scene 1 has none (membership, as the official ``o not in objects``: a repeated object counts once).
    """
    keys_before = [_object_key(o) for o in object_records(before)]
    keys_after = [_object_key(o) for o in object_records(after)]
    in_before, in_after = set(keys_before), set(keys_after)
    removed = [i for i, k in enumerate(keys_before) if k not in in_after]
    added = [i for i, k in enumerate(keys_after) if k not in in_before]
    return SceneChanges(before, after, np.array(removed, dtype=int), np.array(added, dtype=int))


def sanitise_state_probs(object_map: ObjectMap) -> np.ndarray:
    """Each proposal's state distribution over ``STATE_LIST``, as the official code sanitises it, (P, 3).

    The map's columns are placed by their names in ``state_list``; a row summing to more than 1 is normalised,
    a row summing to less gets the rest as ``unchanged`` (the official "I am not sure" bin), which costs
    nothing: only the added and removed mass counts towards a false positive's cost.
    """
    if not object_map.has_states:
        raise InputError("scene change detection needs each object's state_probs over a state_list",
                         field="results.state_list")
    remap = np.zeros((len(object_map.state_list), len(STATE_LIST)))
    for j, name in enumerate(object_map.state_list):
        if name not in STATE_LIST:
            raise InputError(f"unknown state {name!r}; the states are {', '.join(STATE_LIST)}",
                             field=f"results.state_list[{j}]")
        remap[j, STATE_LIST.index(name)] = 1.0
    probs = object_map.state_probs @ remap
    total = probs.sum(axis=1, keepdims=True)
    over = total[:, 0] > 1
    probs[over] /= total[over]
    probs[~over, UNCHANGED] += 1.0 - total[~over, 0]
    return probs
