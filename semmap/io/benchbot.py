"""BenchBot's object-map JSON formats: ground truth (``object_map_ground_truth``) and results (``object_map``
for semantic SLAM, ``object_map_with_states`` for scene change detection).

Readers check what the official validator checks (and a little more: finite numbers, non-negative extents)
and raise ``InputError`` naming the file and the field, e.g.
``run/results.json: results.objects[3].label_probs: expected 31 numbers (len(class_list)), got 30``.
Writers produce files the official ``benchbot_eval`` accepts, written atomically. ``ClassVocabulary`` looks
class names up as the official evaluation does (lower-cased, through the ground truth's synonyms).
"""

from __future__ import annotations

import json
import numbers
from collections import Counter
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from semmap.errors import InputError
from semmap.io.files import atomic_write_text
from semmap.types import Environment, GroundTruthMap, ObjectMap

GROUND_TRUTH_FORMAT = "object_map_ground_truth"
RESULTS_FORMAT = "object_map"
#: The scene change detection results format: an ``object_map`` whose objects also carry ``state_probs``.
RESULTS_FORMAT_WITH_STATES = "object_map_with_states"

#: The states a scene change detection proposal can be in, in the official order (formats_object_map's
#: DEFAULT_STATES; the official scorer indexes ``state_probs`` in this order, spec §5).
STATE_LIST: tuple[str, ...] = ("added", "removed", "unchanged")

#: Scene change detection compares two scenes of one environment (BenchBot's ``scene_count: 2``).
SCENE_COUNT = 2

#: formats_object_map's DEFAULT_CLASS_LIST: the 30 RVSU classes, then background (spec §6.3).
DEFAULT_CLASS_LIST: tuple[str, ...] = (
    "bottle", "cup", "knife", "bowl", "wine glass", "fork", "spoon", "banana", "apple", "orange", "cake",
    "potted plant", "mouse", "keyboard", "laptop", "cell phone", "book", "clock", "chair", "table", "couch",
    "bed", "toilet", "tv", "microwave", "toaster", "refrigerator", "oven", "sink", "person", "background",
)

#: The class that takes the probability mass of unknown names.
BACKGROUND = "background"


@dataclass(frozen=True)
class ClassVocabulary:
    """A class list (background last) and the lookup of class names into it through a ground truth's synonyms.

    OMQ evaluates on the list ``from_ground_truths`` merges; the sources and the recorder look names up in
    ``DEFAULT_CLASS_LIST``. It lives with the format, below every stage, so that none imports another's for it.
    """

    classes: tuple[str, ...]
    synonyms: dict[str, str]

    @classmethod
    def from_ground_truths(cls, gts: list[GroundTruthMap]) -> "ClassVocabulary":
        """Merge the GT class lists as the official code does; only the first GT's synonyms are used."""
        names = sorted({c for gt in gts for c in gt.class_list})
        synonyms = dict(gts[0].synonyms) if gts else {}
        bg = [c for c in names if c == BACKGROUND or synonyms.get(c) == BACKGROUND]
        if len(bg) > 1:
            raise InputError(f"more than one class list entry means background: {bg}", field="ground_truth.class_list")
        names = [c for c in names if c not in bg] + (bg or [BACKGROUND])
        return cls(tuple(names), synonyms)

    @cached_property
    def _index(self) -> dict[str, int]:
        return {c: i for i, c in enumerate(self.classes)}

    @property
    def background(self) -> int:
        """Index of the background class (always the last)."""
        return len(self.classes) - 1

    def lookup(self, name: str) -> int | None:
        """Index of ``name`` (lower-cased, through synonym chains), or None if it names no class."""
        index = self._index
        n, seen = name.lower(), set()
        while n not in index and n in self.synonyms and n not in seen:
            seen.add(n)
            n = self.synonyms[n]
        return index.get(n)


#: The task a results file claims when the caller names none (the passive, ground-truth-pose task).
DEFAULT_TASK: dict[str, Any] = {
    "name": "semantic_slam:passive:ground_truth",
    "type": "sim_unreal",
    "localisation": "ground_truth",
    "actions": ["move_next"],
    "observations": ["image_depth", "image_depth_info", "image_rgb", "image_rgb_info", "laser", "poses"],
    "results_format": RESULTS_FORMAT,
}

#: The task a scene change detection results file claims when the caller names none.
DEFAULT_SCD_TASK: dict[str, Any] = {
    **DEFAULT_TASK, "name": "scd:passive:ground_truth", "results_format": RESULTS_FORMAT_WITH_STATES,
    "scene_count": SCENE_COUNT,
}


@dataclass(frozen=True)
class ResultsFile:
    """One BenchBot results file: the object map plus the task and environment it claims to be for."""

    object_map: ObjectMap
    task_details: dict[str, Any]
    environment_details: list[dict[str, Any]]
    path: Path | None = field(default=None, compare=False)

    @property
    def environments(self) -> list[Environment]:
        """The environments named in ``environment_details`` (one for semantic SLAM, two for SCD)."""
        return [Environment(str(e["name"]), int(e.get("variant", 1)), e) for e in self.environment_details]

    @property
    def results_format(self) -> str:
        """``task_details.results_format``: ``object_map`` (semantic SLAM) or ``object_map_with_states`` (SCD)."""
        return str(self.task_details["results_format"])

    @property
    def is_scene_change(self) -> bool:
        """Whether this is a scene change detection file, scored on the changes between its two scenes."""
        return self.results_format == RESULTS_FORMAT_WITH_STATES


def bundled_ground_truth_dir() -> Path:
    """The folder of BenchBot's develop ground truths shipped with semmap (miniroom:1-5, house:1-5)."""
    return Path(str(resources.files("semmap") / "data" / "ground_truth"))


def read_json(path: str | Path) -> Any:
    """Parse a JSON file; a missing file or bad JSON becomes an InputError that names the file and line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read file ({err.__class__.__name__}: {err})", path=path) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"not valid JSON (line {err.lineno}, column {err.colno}: {err.msg})", path=path) from None


# ---------------------------------------------------------------------------------------------- checkers


def _require(mapping: Any, key: str, where: str) -> Any:
    if not isinstance(mapping, dict):
        raise InputError(f"expected an object, got {type(mapping).__name__}", field=where or None)
    if key not in mapping:
        raise InputError("missing required key", field=f"{where}.{key}" if where else key)
    return mapping[key]


def _numbers(value: Any, where: str, length: int | None = None, what: str = "") -> list[float]:
    """``value`` as a list of finite floats (of ``length`` if given); bools are not numbers here."""
    ok = isinstance(value, list) and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value)
    if not ok or (length is not None and len(value) != length):
        want = f"{length} numbers" if length is not None else "a list of numbers"
        got = f"{len(value)} items" if isinstance(value, list) else type(value).__name__
        if isinstance(value, list) and (length is None or len(value) == length):
            bad = next(v for v in value if not isinstance(v, numbers.Real) or isinstance(v, bool))
            got = f"a non-number {bad!r}"
        raise InputError(f"expected {want}{what}, got {got}", field=where)
    try:
        out = [float(v) for v in value]
    except OverflowError:  # a JSON integer too large for a float (1e400 written out in digits)
        raise InputError("numbers must be finite (no NaN or Infinity)", field=where) from None
    if not all(np.isfinite(out)):
        raise InputError("numbers must be finite (no NaN or Infinity)", field=where)
    return out


def _string_list(value: Any, where: str, non_empty: bool = True) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError("expected a list of strings", field=where)
    if non_empty and not value:
        raise InputError("must not be empty", field=where)
    return value


def _box(obj: Any, where: str) -> tuple[list[float], list[float]]:
    centroid = _numbers(_require(obj, "centroid", where), f"{where}.centroid", 3)
    extent = _numbers(_require(obj, "extent", where), f"{where}.extent", 3)
    if any(e < 0 for e in extent):
        raise InputError(f"side lengths must not be negative, got {extent}", field=f"{where}.extent")
    return centroid, extent


def _pose(value: Any, where: str) -> np.ndarray:
    """A BenchBot ``[qw, qx, qy, qz, x, y, z]`` list as a 4x4 pose; errors name ``where``."""
    try:
        return pose_from_benchbot(_numbers(value, where, 7))
    except InputError as err:
        raise InputError(err.message, field=where) from None


# ---------------------------------------------------------------------------------------------- readers


def parse_environment(env: Any, where: str) -> Environment:
    """An ``environment`` dict (GT) or ``environment_details`` entry (results) as an Environment."""
    name = _require(env, "name", where)
    if not isinstance(name, str) or not name:
        raise InputError("expected a non-empty string", field=f"{where}.name")
    variant = env.get("variant", 1)
    # isascii: str.isdigit() also accepts digits such as '²' that int() rejects
    if (isinstance(variant, bool) or not isinstance(variant, (int, str)) or not str(variant).isascii()
            or not str(variant).isdigit()):
        raise InputError(f"expected an integer variant, got {variant!r}", field=f"{where}.variant")
    return Environment(name, int(variant), env)


def parse_ground_truth(data: Any, path: str | Path | None = None) -> GroundTruthMap:
    """Check and convert a parsed ``object_map_ground_truth`` JSON document.

    Differences from the official code, which crashes on these inputs: a ground truth without ``synonyms``
    is read as having none (the official code raises KeyError); without ``class_list`` the 30
    ``environment.object_labels`` are used, as the official code intends.
    """
    try:
        env = parse_environment(_require(data, "environment", ""), "environment")
        fmt = data.get("format", {}).get("name", GROUND_TRUTH_FORMAT) if isinstance(data.get("format"), dict) else None
        if fmt != GROUND_TRUTH_FORMAT:
            raise InputError(f"expected '{GROUND_TRUTH_FORMAT}', got {fmt!r}", field="format.name")
        gt = _require(data, "ground_truth", "")
        if not isinstance(gt, dict):
            raise InputError(f"expected an object, got {type(gt).__name__}", field="ground_truth")
        if "class_list" in gt:
            class_list = _string_list(gt["class_list"], "ground_truth.class_list")
        elif "object_labels" in env.details:
            class_list = _string_list(env.details["object_labels"], "environment.object_labels")
        else:
            raise InputError("missing required key (and no environment.object_labels to fall back on)",
                             field="ground_truth.class_list")
        synonyms = gt.get("synonyms", {})
        if not isinstance(synonyms, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                                     for k, v in synonyms.items()):
            raise InputError("expected an object mapping names to names", field="ground_truth.synonyms")
        objects = _require(gt, "objects", "ground_truth")
        if not isinstance(objects, list):
            raise InputError("expected a list", field="ground_truth.objects")
        classes, centroids, extents, isgroup, ids = [], [], [], [], []
        for i, obj in enumerate(objects):
            where = f"ground_truth.objects[{i}]"
            cls = _require(obj, "class", where)
            if not isinstance(cls, str) or not cls:
                raise InputError(f"expected a class name, got {cls!r}", field=f"{where}.class")
            centroid, extent = _box(obj, where)
            group = obj.get("isgroup", False)
            if not isinstance(group, bool):
                raise InputError(f"expected true or false, got {group!r}", field=f"{where}.isgroup")
            classes.append(cls)
            centroids.append(centroid)
            extents.append(extent)
            isgroup.append(group)
            ids.append(str(obj.get("ID_name", f"object_{i}")))
        start = env.details.get("start_pose")
        start_pose = _pose(start, "environment.start_pose") if start is not None else None
        traj = env.details.get("trajectory_poses")
        trajectory = None
        if traj is not None:
            if not isinstance(traj, list):
                raise InputError("expected a list of poses", field="environment.trajectory_poses")
            trajectory = np.array([_pose(p, f"environment.trajectory_poses[{i}]")
                                   for i, p in enumerate(traj)]).reshape(-1, 4, 4)
        return GroundTruthMap(env, tuple(class_list), dict(synonyms), tuple(classes),
                              np.array(centroids).reshape(-1, 3), np.array(extents).reshape(-1, 3),
                              np.array(isgroup, dtype=bool), tuple(ids), start_pose, trajectory,
                              None if path is None else Path(path), tuple(objects))
    except InputError as err:
        raise err.with_context(path=path) from None


def load_ground_truth(path: str | Path) -> GroundTruthMap:
    """Read a BenchBot ground-truth object map file."""
    return parse_ground_truth(read_json(path), path)


def parse_results(data: Any, path: str | Path | None = None) -> ResultsFile:
    """Check and convert a parsed results JSON document, as the official ``Validator`` does.

    Required: ``task_details.name``, ``task_details.results_format`` (``object_map``, or
    ``object_map_with_states`` for scene change detection), ``environment_details`` (a non-empty list, all of
    one environment name), ``results.class_list`` (non-empty strings) and ``results.objects``, each with
    ``label_probs`` (len(class_list) numbers), ``centroid`` and ``extent`` (3 numbers each). A with-states file
    also needs ``results.state_list`` and per object ``state_probs`` (see ``_parse_states``).

    Stricter than the official validator: numbers must be finite, extents and probabilities non-negative, and
    no environment may be listed twice (the official tool accepts a repeat and scores only the first GT, so a
    repeat is most likely a copy-paste mistake, e.g. a scene change detection file whose second variant was not
    edited). An ``object_map`` file that carries a ``state_list`` is rejected too: the official tool would
    score it as semantic SLAM and drop its states, which is most likely not what was meant.
    """
    try:
        task = _require(data, "task_details", "")
        for key in ("name", "results_format"):
            _require(task, key, "task_details")
        fmt = task["results_format"]
        if fmt not in (RESULTS_FORMAT, RESULTS_FORMAT_WITH_STATES):
            raise InputError(f"expected '{RESULTS_FORMAT}' or '{RESULTS_FORMAT_WITH_STATES}', got {fmt!r}",
                             field="task_details.results_format")
        with_states = fmt == RESULTS_FORMAT_WITH_STATES
        envs = _require(data, "environment_details", "")
        if not isinstance(envs, list) or not envs:
            raise InputError("expected a non-empty list", field="environment_details")
        parsed = [parse_environment(e, f"environment_details[{i}]") for i, e in enumerate(envs)]
        if len({e.name for e in parsed}) > 1:
            raise InputError(f"all entries must name the same environment, got {', '.join(e.key for e in parsed)}",
                             field="environment_details")
        first = {}
        for i, e in enumerate(parsed):
            if e.key in first:
                raise InputError(f"{e.key} is listed twice (also environment_details[{first[e.key]}]); only the "
                                 "first would be scored: list each environment once", field=f"environment_details[{i}]")
            first[e.key] = i
        if with_states and len(parsed) != SCENE_COUNT:
            raise InputError(f"scene change detection ('{fmt}') compares {SCENE_COUNT} scenes: expected "
                             f"{SCENE_COUNT} entries (scene 1, then scene 2), got {len(parsed)}",
                             field="environment_details")
        results = _require(data, "results", "")
        class_list = _string_list(_require(results, "class_list", "results"), "results.class_list")
        objects = _require(results, "objects", "results")
        if not isinstance(objects, list):
            raise InputError("expected a list", field="results.objects")
        if not with_states and isinstance(results, dict) and "state_list" in results:
            raise InputError(f"results.state_list is given, so this looks like scene change detection: set "
                             f"'{RESULTS_FORMAT_WITH_STATES}' (or drop the states)",
                             field="task_details.results_format")
        state_list = _parse_state_list(results) if with_states else None
        centroids, extents, probs, states = [], [], [], []
        for i, obj in enumerate(objects):
            where = f"results.objects[{i}]"
            p = _numbers(_require(obj, "label_probs", where), f"{where}.label_probs", len(class_list),
                         " (len(class_list))")
            if any(v < 0 for v in p):
                raise InputError("probabilities must not be negative", field=f"{where}.label_probs")
            centroid, extent = _box(obj, where)
            if state_list is not None:
                states.append(_state_probs(obj, where, state_list))
            centroids.append(centroid)
            extents.append(extent)
            probs.append(p)
        state_probs = None if state_list is None else np.array(states).reshape(-1, len(state_list))
        object_map = ObjectMap(tuple(class_list), np.array(centroids).reshape(-1, 3),
                               np.array(extents).reshape(-1, 3), np.array(probs).reshape(-1, len(class_list)),
                               state_list=state_list, state_probs=state_probs)
        return ResultsFile(object_map, task, envs, None if path is None else Path(path))
    except InputError as err:
        raise err.with_context(path=path) from None


def _parse_state_list(results: dict[str, Any]) -> tuple[str, ...]:
    """``results.state_list`` of a with-states file: non-empty, each name one of ``STATE_LIST``, none twice.

    The official validator accepts any strings and the official scorer ignores the names (it reads
    ``state_probs`` as added, removed, unchanged whatever the list says); semmap honours the names instead, so
    a name it cannot place is an error rather than a silently misread column.
    """
    names = _string_list(_require(results, "state_list", "results"), "results.state_list")
    for j, name in enumerate(names):
        if name not in STATE_LIST:
            raise InputError(f"unknown state {name!r}; the states are {', '.join(STATE_LIST)}",
                             field=f"results.state_list[{j}]")
        if name in names[:j]:
            raise InputError(f"state {name!r} is listed twice", field=f"results.state_list[{j}]")
    return tuple(names)


def _state_probs(obj: Any, where: str, state_list: tuple[str, ...]) -> list[float]:
    """One object's ``state_probs``: non-negative numbers, one per ``state_list`` entry."""
    field_name = f"{where}.state_probs"
    values = _numbers(_require(obj, "state_probs", where), field_name)
    if len(values) != len(state_list):
        raise InputError(f"{len(values)} values, state_list has {len(state_list)}", field=field_name)
    if any(v < 0 for v in values):
        raise InputError("probabilities must not be negative", field=field_name)
    return values


def load_results(path: str | Path) -> ResultsFile:
    """Read a BenchBot results file (``object_map`` or ``object_map_with_states``)."""
    return parse_results(read_json(path), path)


def load_ground_truths(path: str | Path | None = None) -> dict[str, GroundTruthMap]:
    """Ground truths by ``name:variant``, from one file or every ``*.json`` in a folder (sorted by name).

    As the official evaluator does, the first file for an environment wins. ``None`` means the bundled
    develop ground truths. Files in a folder that are not ground-truth maps are skipped.
    """
    path = bundled_ground_truth_dir() if path is None else Path(path)
    if not path.exists():
        raise InputError("no such file or folder", path=path)
    files = sorted(path.glob("*.json")) if path.is_dir() else [path]
    found: dict[str, GroundTruthMap] = {}
    for file in files:
        data = read_json(file)
        if path.is_dir() and not (isinstance(data, dict) and isinstance(data.get("format"), dict)
                                  and data["format"].get("name") == GROUND_TRUTH_FORMAT):
            continue
        gt = parse_ground_truth(data, file)
        found.setdefault(gt.environment.key, gt)
    if not found:
        raise InputError(f"no '{GROUND_TRUTH_FORMAT}' files found", path=path)
    return found


def bundled_class_counts(exclude: str = "") -> Counter[str]:
    """Objects per class (synonyms resolved) in the bundled develop ground truths, without the environment
    ``exclude`` (``name:variant``; empty: all of them)."""
    counts: Counter[str] = Counter()
    for key, gt in load_ground_truths().items():
        if key != exclude:
            counts.update(gt.synonyms.get(c, c) for c in gt.classes)
    return counts


# ---------------------------------------------------------------------------------------------- writers


EnvironmentLike = Environment | dict[str, Any]


def results_to_dict(object_map: ObjectMap, environment: EnvironmentLike | list[EnvironmentLike],
                    task_details: dict[str, Any] | None = None) -> dict[str, Any]:
    """A results document for ``object_map`` as the official tools expect it.

    A map with states (scene change detection) is written as ``object_map_with_states``; ``environment`` is
    then the list of both scenes' environments, scene 1 first. The default task matches the map's format.
    """
    envs = environment if isinstance(environment, list) else [environment]
    details = [dict(e.details or {"name": e.name, "variant": e.variant}) if isinstance(e, Environment) else dict(e)
               for e in envs]
    objects = [{"label_probs": p.tolist(), "centroid": c.tolist(), "extent": e.tolist()}
               for p, c, e in zip(object_map.label_probs, object_map.centroids, object_map.extents)]
    results: dict[str, Any] = {"class_list": list(object_map.class_list), "objects": objects}
    if object_map.has_states:
        results["state_list"] = list(object_map.state_list)
        for obj, states in zip(objects, object_map.state_probs):
            obj["state_probs"] = states.tolist()
    default = DEFAULT_SCD_TASK if object_map.has_states else DEFAULT_TASK
    return {"task_details": dict(task_details or default), "environment_details": details, "results": results}


def write_results(path: str | Path, object_map: ObjectMap, environment: EnvironmentLike | list[EnvironmentLike],
                  task_details: dict[str, Any] | None = None) -> Path:
    """Write ``object_map`` as a BenchBot results file (atomically); returns the path."""
    return atomic_write_text(path, json.dumps(results_to_dict(object_map, environment, task_details), indent=1))


def ground_truth_to_dict(gt: GroundTruthMap) -> dict[str, Any]:
    """A ground-truth document for ``gt``; the environment's original keys are kept."""
    env = dict(gt.environment.details) or {"name": gt.environment.name, "variant": gt.environment.variant}
    if gt.start_pose is not None:
        env["start_pose"] = pose_to_benchbot(gt.start_pose)
    if gt.trajectory_poses is not None:
        env["trajectory_poses"] = [pose_to_benchbot(p) for p in gt.trajectory_poses]
    return {
        "environment": env,
        "format": {"name": GROUND_TRUTH_FORMAT},
        "ground_truth": {
            "class_list": list(gt.class_list),
            "synonyms": dict(gt.synonyms),
            "objects": [
                {"class": c, "ID_name": i, "centroid": ce.tolist(), "extent": ex.tolist(), "isgroup": bool(g)}
                for c, i, ce, ex, g in zip(gt.classes, gt.ids, gt.centroids, gt.extents, gt.isgroup)
            ],
        },
    }


def object_records(gt: GroundTruthMap) -> tuple[dict[str, Any], ...]:
    """Each GT object as the file's dict: the dicts read from it, or for a map built in code the ones
    ``write_ground_truth`` would write (scene change detection compares these whole)."""
    if gt.object_details or not len(gt):
        return gt.object_details
    return tuple(ground_truth_to_dict(gt)["ground_truth"]["objects"])


def write_ground_truth(path: str | Path, gt: GroundTruthMap) -> Path:
    """Write ``gt`` as a BenchBot ground-truth file (atomically); returns the path."""
    return atomic_write_text(path, json.dumps(ground_truth_to_dict(gt), indent=1))


# ---------------------------------------------------------------------------------------------- poses


def pose_from_benchbot(pose: list[float] | np.ndarray) -> np.ndarray:
    """A BenchBot ``[qw, qx, qy, qz, x, y, z]`` pose (as in GT ``start_pose``) as a 4x4 world-from-body matrix.

    The quaternion is normalised first: the shipped files round it (miniroom:1 has ``0.7, 0, 0, -0.7``).
    """
    qw, qx, qy, qz, x, y, z = (float(v) for v in pose)
    if qw == qx == qy == qz == 0:
        raise InputError("quaternion is all zeros", field="pose")
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([qx, qy, qz, qw]).as_matrix()  # scipy normalises, xyzw order
    out[:3, 3] = (x, y, z)
    return out


def pose_to_benchbot(pose: np.ndarray) -> list[float]:
    """A 4x4 pose as BenchBot's ``[qw, qx, qy, qz, x, y, z]`` (qw >= 0)."""
    qx, qy, qz, qw = Rotation.from_matrix(np.asarray(pose)[:3, :3]).as_quat()
    sign = -1.0 if qw < 0 else 1.0
    return [sign * qw, sign * qx, sign * qy, sign * qz, *map(float, np.asarray(pose)[:3, 3])]
