"""Scene change detection: which objects were added and removed between two visits of one scene.

The robot maps a scene, the scene changes, the robot maps it again. Each visit gives its own object map (the
semantic-SLAM pipeline, run once per visit, both in one world frame: each visit starts at its own known pose).
An object of the first visit that the second visit's map has no counterpart for is a candidate for
``removed``, one of the second visit without a counterpart in the first a candidate for ``added``. A missing
counterpart alone proves little: the detector may have missed the object on the other visit, or the other
visit may never have looked there. So each candidate is judged by the other visit's own depth frames: rays
from the other visit's cameras through the candidate's box either end on a surface inside the box (the
object, or something, is there), pass through it to a surface beyond (the place was seen empty) or end in
front of it (occluded: no evidence). A candidate is a change in proportion to the evidence that its place was
seen empty, and stays ``unchanged`` where the other visit did not see its place or saw it occupied
(``ChangeModel``, fitted on random change pairs).

``box_evidence`` counts those rays per box, ``match_objects`` pairs the two visits' objects, and
``detect_changes`` turns both into the change map BenchBot's ``object_map_with_states`` format holds.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment, minimize

from semmap.boxes import box_overlaps
from semmap.detection.models import bundled_file
from semmap.io.benchbot import STATE_LIST
from semmap.io.files import read_numbers, write_numbers
from semmap.types import Frame, ObjectMap

log = logging.getLogger(__name__)

#: BenchBot's states of a change, in the order of its ``state_list``.
STATES = STATE_LIST
#: How a reported change's state probability is given (``ChangeConfig.states``).
STATE_MODES = ("calibrated", "certain")
#: Rays closer to the camera than this (metres) are not used: depth sensors see nothing that near.
MIN_RANGE_M = 0.2


@dataclass(frozen=True)
class ChangeConfig:
    """How the two visits' object maps are compared and how a candidate's state probabilities are formed."""

    #: Two objects of the two visits are one object when their boxes overlap by at least this IoU and their
    #: most probable classes agree.
    match_iou: float = 0.1
    #: Frames of the other visit used as evidence: every k-th.
    evidence_every: int = 3
    #: Rays per box and frame: a grid of this many sample points per box side (cubed), through the box's middle.
    samples_per_side: int = 3
    #: The sample points span this share of the box's extent along each axis (the rest is its boundary, where a
    #: box's own edges and its support are).
    sample_span: float = 0.6
    #: A surface within this distance of the box (metres) counts as inside it (depth noise, pose error).
    depth_margin: float = 0.04
    #: A surface this close above the box's bottom (metres) is its support (table, floor), not the object.
    support_margin: float = 0.03
    #: Rays beyond this depth are not used, metres.
    max_depth: float = 5.0
    #: The change model (``ChangeModel``, a JSON file written by ``experiments/calibrate_changes.py``); empty: the
    #: bundled fit.
    model: str = ""
    #: Candidates whose change probability is below this are not reported (each reported one costs a false
    #: positive in proportion to it); chosen on the change model's fit pairs (reports/scd.md, "The threshold").
    min_change_prob: float = 0.4
    #: A reported change's state probability: ``calibrated``, the change model's probability that it is a change
    #: (the rest ``unchanged``); ``certain``, 1 (SCD OMQ rewards confident states more than it charges
    #: confident false positives: reports/scd.md).
    states: str = "calibrated"

    def __post_init__(self) -> None:
        if not 0 <= self.match_iou <= 1:
            raise ValueError(f"task.changes.match_iou must be in [0, 1], got {self.match_iou!r}")
        for name in ("evidence_every", "samples_per_side"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"task.changes.{name} must be >= 1, got {getattr(self, name)!r}")
        if not 0 < self.sample_span <= 1:
            raise ValueError(f"task.changes.sample_span must be in (0, 1], got {self.sample_span!r}")
        for name in ("depth_margin", "support_margin"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"task.changes.{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0 <= self.min_change_prob <= 1:
            raise ValueError(f"task.changes.min_change_prob must be in [0, 1], got {self.min_change_prob!r}")
        if self.states not in STATE_MODES:
            raise ValueError(f"task.changes.states must be one of {STATE_MODES}, got {self.states!r}")


@dataclass(frozen=True)
class Evidence:
    """Per box, the rays of one visit's frames through it: ending on a surface inside the box (``hit``), passing
    through to a surface beyond it (``free``), ending in front of it (``occluded``); and ``views``, the frames
    with at least one unoccluded ray through the box."""

    hit: np.ndarray
    free: np.ndarray
    occluded: np.ndarray
    views: np.ndarray

    @classmethod
    def none(cls, n: int) -> "Evidence":
        """No rays at all through ``n`` boxes."""
        zeros = np.zeros(n, np.int64)
        return cls(zeros, zeros.copy(), zeros.copy(), zeros.copy())

    @property
    def free_fraction(self) -> np.ndarray:
        """Per box, the share of its unoccluded rays that passed through it (NaN: no unoccluded ray)."""
        seen = self.hit + self.free
        return np.divide(self.free, seen, out=np.full(len(seen), np.nan), where=seen > 0)

    def __add__(self, other: "Evidence") -> "Evidence":
        return Evidence(self.hit + other.hit, self.free + other.free, self.occluded + other.occluded,
                        self.views + other.views)


def sample_points(centroids: np.ndarray, extents: np.ndarray, config: ChangeConfig) -> np.ndarray:
    """Sample points inside each box (M, S, 3): a regular grid over ``sample_span`` of its extent."""
    n = config.samples_per_side
    steps = np.linspace(-0.5, 0.5, n) * config.sample_span if n > 1 else np.zeros(1)
    grid = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), -1).reshape(-1, 3)
    return centroids[:, None, :] + grid[None] * extents[:, None, :]


def frame_evidence(frame: Frame, pose: np.ndarray, centroids: np.ndarray, extents: np.ndarray,
                   config: ChangeConfig) -> Evidence:
    """The rays of one frame (camera-to-world ``pose``) through each box's sample points, classified by where
    the frame's depth ends along them."""
    m = len(centroids)
    if m == 0:
        return Evidence.none(0)
    samples = sample_points(centroids, extents, config)           # (M, S, 3)
    s = samples.shape[1]
    points = samples.reshape(-1, 3)
    rotation, origin = pose[:3, :3], pose[:3, 3]
    cam = (points - origin) @ rotation                            # world to camera: R^T (p - t)
    z = cam[:, 2]
    k = frame.intrinsics
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.round(k.fx * cam[:, 0] / z + k.cx)
        v = np.round(k.fy * cam[:, 1] / z + k.cy)
    inside = (z > MIN_RANGE_M) & (z < config.max_depth) & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
    depth = np.zeros(len(points))
    depth[inside] = frame.depth[v[inside].astype(np.int64), u[inside].astype(np.int64)]
    valid = inside & (depth > 0)   # a Frame's depth is finite (checked where it is made)
    # along each ray from the camera centre through its sample: where it enters the box (slab method)
    lo = np.repeat(centroids - extents / 2, s, axis=0)
    hi = np.repeat(centroids + extents / 2, s, axis=0)
    offset = points - origin
    distance = np.linalg.norm(offset, axis=1)
    direction = offset / np.where(distance > 0, distance, 1.0)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo, t_hi = (lo - origin) / direction, (hi - origin) / direction
    t_enter = np.clip(np.nanmax(np.minimum(t_lo, t_hi), axis=1), 0.0, None)
    z_per_t = np.divide(z, distance, out=np.zeros_like(z), where=distance > 0)   # camera depth per metre of ray
    z_enter = t_enter * z_per_t
    # the surface the depth shows along the ray, in the world
    surface = origin + direction * np.divide(depth, z_per_t, out=np.zeros_like(depth), where=z_per_t > 0)[:, None]
    margin = config.depth_margin
    in_box = np.all((surface >= lo - margin) & (surface <= hi + margin), axis=1)
    in_box &= surface[:, 2] >= lo[:, 2] + config.support_margin   # the box's support is not the object
    occluded = valid & (depth < z_enter - margin)
    hit = valid & ~occluded & in_box
    free = valid & ~occluded & ~in_box
    per_box = np.repeat(np.arange(m), s)
    counts = [np.bincount(per_box, weights=flag, minlength=m).astype(np.int64) for flag in (hit, free, occluded)]
    views = ((counts[0] + counts[1]) > 0).astype(np.int64)
    return Evidence(counts[0], counts[1], counts[2], views)


def box_evidence(frames: Iterable[tuple[Frame, np.ndarray]], centroids: np.ndarray, extents: np.ndarray,
                 config: ChangeConfig) -> Evidence:
    """The rays of a visit's posed frames (``(frame, camera-to-world pose)`` pairs) through each box, summed."""
    total = Evidence.none(len(centroids))
    for frame, pose in frames:
        total = total + frame_evidence(frame, pose, centroids, extents, config)
    return total


def top_classes(objects: ObjectMap) -> np.ndarray:
    """Each object's most probable class name ('background' when no class has any mass)."""
    names = np.array(objects.class_list, dtype=object)
    best = objects.label_probs.argmax(1) if len(objects) else np.zeros(0, int)
    mass = objects.label_probs.max(1) if len(objects) else np.zeros(0)
    return np.where(mass > 0, names[best], "background")


def match_objects(before: ObjectMap, after: ObjectMap, config: ChangeConfig) -> list[tuple[int, int]]:
    """Pairs (i, j) of objects of the two visits that are one object: the one-to-one assignment of largest total
    IoU among pairs with the same most probable class and IoU at least ``match_iou``."""
    if not len(before) or not len(after):
        return []
    _, iou = box_overlaps(before.centroids, before.extents, after.centroids, after.extents)
    same = top_classes(before)[:, None] == top_classes(after)[None]
    score = np.where(same & (iou >= config.match_iou) & (iou > 0), iou, 0.0)
    rows, cols = linear_sum_assignment(-score)
    return [(int(i), int(j)) for i, j in zip(rows, cols) if score[i, j] > 0]


@dataclass(frozen=True)
class ChangeModel:
    """A candidate's change probability from its evidence, by logistic regression (Platt scaling):
    ``p = sigmoid(bias + w_free log(1 + free) + w_hit log(1 + hit) + w_confidence confidence)``.

    ``free`` and ``hit`` are the other visit's rays that passed through the candidate's box and that ended on a
    surface inside it, ``confidence`` the detector's largest class probability for it. A place seen empty many
    times over pushes the probability up, any surface inside the box pushes it down (furniture boxes are mostly
    air, so a few hits outweigh many passes), and a place never seen keeps the bias: no evidence, no change. The
    rest of the mass is ``unchanged``. Fitted by ``fit_change_model`` on random change pairs
    (``experiments/calibrate_changes.py``); the committed fit is the default (``load_change_model``).
    """

    bias: float = 0.0
    w_free: float = 0.0
    w_hit: float = 0.0
    w_confidence: float = 0.0

    def change_probability(self, confidence: np.ndarray, evidence: Evidence) -> np.ndarray:
        """Per candidate, the probability that it is a change."""
        logit = (self.bias + self.w_free * np.log1p(evidence.free) + self.w_hit * np.log1p(evidence.hit)
                 + self.w_confidence * np.asarray(confidence, float))
        return 1.0 / (1.0 + np.exp(-logit))

    def save(self, path: str | Path, **provenance) -> None:
        """Write the four numbers (and how they were fitted) as JSON."""
        write_numbers(path, asdict(self), **provenance)

    @classmethod
    def load(cls, path: str | Path) -> "ChangeModel":
        """Read a model written by ``save``; InputError naming the file and field when it is not one."""
        return cls(**read_numbers(path, tuple(f.name for f in fields(cls)), "a change model"))


#: The bundled change model (``semmap/data/models/<name>/``).
CHANGE_MODEL = "change_model"


def change_model_path(path: str = "") -> Path:
    """The change model file ``task.changes.model`` names: ``path``, or the bundled fit for an empty one."""
    return Path(path) if path else bundled_file(CHANGE_MODEL)


def load_change_model(path: str = "") -> ChangeModel:
    """The change model in ``path`` (``task.changes.model``), or the bundled fit for an empty path."""
    return ChangeModel.load(change_model_path(path))


def fit_change_model(candidates: pd.DataFrame, targets: np.ndarray, l2: float = 1e-3) -> tuple[ChangeModel, float]:
    """The change model of largest likelihood (with a small L2 penalty on the weights) for candidates (rows of
    ``ChangeMap.candidates``) whose truth is ``targets`` (1: a true change); returns it and its mean negative
    log-likelihood per candidate."""
    x = np.column_stack([np.ones(len(candidates)), np.log1p(candidates["free"]), np.log1p(candidates["hit"]),
                         candidates["confidence"]]).astype(float)
    y = np.asarray(targets, float)

    def objective(w: np.ndarray) -> tuple[float, np.ndarray]:
        z = x @ w
        nll = np.logaddexp(0.0, z) - y * z
        grad = x.T @ (1.0 / (1.0 + np.exp(-z)) - y)
        return float(nll.sum() + l2 * len(y) * w[1:] @ w[1:]), grad + 2 * l2 * len(y) * np.r_[0.0, w[1:]]

    result = minimize(objective, np.zeros(4), jac=True, method="L-BFGS-B")
    model = ChangeModel(*map(float, result.x))
    z = x @ result.x
    return model, float(np.mean(np.logaddexp(0.0, z) - y * z))


def label_candidates(candidates: pd.DataFrame, truth_centroids: np.ndarray, truth_extents: np.ndarray,
                     truth_states: list[str] | tuple[str, ...], min_iou: float = 0.1) -> np.ndarray:
    """Per candidate, whether it is a true change: a true change of its state whose box overlaps its box by at
    least ``min_iou``."""
    if not len(candidates) or not len(truth_centroids):
        return np.zeros(len(candidates), bool)
    boxes = candidates[["cx", "cy", "cz"]].to_numpy(), candidates[["ex", "ey", "ez"]].to_numpy()
    _, iou = box_overlaps(*boxes, np.asarray(truth_centroids), np.asarray(truth_extents))
    same = candidates["candidate_state"].to_numpy()[:, None] == np.asarray(truth_states)[None]
    return ((iou >= min_iou) & same).any(1)


@dataclass(frozen=True)
class ChangeMap:
    """The changes between two visits: cuboids with class probabilities and a distribution over ``STATES`` each
    (``objects``, as BenchBot's ``object_map_with_states`` holds them); ``candidates`` has one row per candidate
    considered (reported or not) with its evidence, for tables and for fitting the change model."""

    objects: ObjectMap
    candidates: pd.DataFrame = field(repr=False)

    def __len__(self) -> int:
        return len(self.objects)


def _rows(objects: ObjectMap, index: np.ndarray, state: str, confidence: np.ndarray, evidence: Evidence,
          probability: np.ndarray) -> pd.DataFrame:
    classes = top_classes(objects)
    centroids, extents = objects.centroids[index], objects.extents[index]
    return pd.DataFrame({
        "visit": "before" if state == "removed" else "after", "object": index, "candidate_state": state,
        "class": classes[index], "confidence": confidence, "hit": evidence.hit, "free": evidence.free,
        "occluded": evidence.occluded, "views": evidence.views, "free_fraction": evidence.free_fraction,
        "change_prob": probability, "cx": centroids[:, 0], "cy": centroids[:, 1], "cz": centroids[:, 2],
        "ex": extents[:, 0], "ey": extents[:, 1], "ez": extents[:, 2]})


def detect_changes(before: ObjectMap, after: ObjectMap, before_seen_after: Evidence, after_seen_before: Evidence,
                   config: ChangeConfig, model: ChangeModel | None = None,
                   unmatched: tuple[np.ndarray, np.ndarray] | None = None) -> ChangeMap:
    """The change map of two visits' object maps over one class list.

    ``before_seen_after`` is the evidence of the second visit's frames about the first visit's unmatched objects
    (``unmatched[0]``, in order), ``after_seen_before`` that of the first visit's frames about the second's
    (``unmatched[1]``); ``unmatched`` defaults to what ``match_objects`` leaves.
    """
    if before.class_list != after.class_list:
        raise ValueError("the two visits' object maps must share one class list")
    model = model or load_change_model(config.model)
    gone, new = unmatched if unmatched is not None else unmatched_objects(before, after, config)
    tables, reported = [], []   # per visit: its candidates' rows, and its objects that are reported changes
    for objects, index, state, evidence in ((before, gone, "removed", before_seen_after),
                                            (after, new, "added", after_seen_before)):
        confidence = objects.label_probs[index].max(1) if len(index) else np.zeros(0)
        table = _rows(objects, index, state, confidence, evidence, model.change_probability(confidence, evidence))
        table["reported"] = table["change_prob"] >= config.min_change_prob
        tables.append(table)
        reported.append(index[table["reported"].to_numpy()])
    candidates = pd.concat(tables, ignore_index=True)
    chosen = candidates[candidates["reported"]]
    state_probs = np.zeros((len(chosen), len(STATES)))
    column = [STATES.index(state) for state in chosen["candidate_state"]]
    state_probs[np.arange(len(chosen)), column] = 1.0 if config.states == "certain" else chosen["change_prob"]
    state_probs[:, STATES.index("unchanged")] = 1.0 - state_probs.sum(1)
    objects = ObjectMap(before.class_list, *(np.concatenate([getattr(before, name)[reported[0]],
                                                             getattr(after, name)[reported[1]]])
                                             for name in ("centroids", "extents", "label_probs", "yaws")),
                        STATES, state_probs)
    log.info("changes: %d removed and %d added reported of %d and %d candidates", len(reported[0]), len(reported[1]),
             len(gone), len(new))
    return ChangeMap(objects, candidates)


def unmatched_objects(before: ObjectMap, after: ObjectMap, config: ChangeConfig) -> tuple[np.ndarray, np.ndarray]:
    """The indices of each visit's objects that ``match_objects`` pairs with none of the other's."""
    pairs = match_objects(before, after, config)
    gone = np.setdiff1d(np.arange(len(before)), [i for i, _ in pairs]).astype(np.int64)
    new = np.setdiff1d(np.arange(len(after)), [j for _, j in pairs]).astype(np.int64)
    return gone, new
