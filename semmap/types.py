"""Typed values passed between semmap's stages.

One pose convention holds everywhere inside the package: a pose is a 4x4 camera-to-world matrix
(``T_world_camera``) in metres; the camera optical frame is x right, y down, z forward; the world frame is
BenchBot's ``map`` frame, z up. Converters from other conventions live at the edges (``semmap.io``).

Object maps are stored as arrays (one row per object) rather than lists of objects, because every consumer
(OMQ, tables, the Rerun recorder) works on whole maps at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from semmap.errors import InputError

#: Rotation matrices whose ``R^T R`` differs from identity by more than this are not rigid.
RIGID_TOLERANCE = 1e-5


def _as_array(value: Any, shape: tuple[int | None, ...], name: str, dtype=np.float64) -> np.ndarray:
    """Return ``value`` as a read-only array of ``shape`` (None = any length), or raise InputError."""
    arr = np.array(value, dtype=dtype)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise InputError(f"expected shape {shape}, got {arr.shape}", field=name)
    arr.setflags(write=False)
    return arr


def check_rigid(pose: np.ndarray, name: str = "pose") -> None:
    """Raise InputError unless ``pose`` is a finite 4x4 rigid transform (orthonormal, det +1, last row 0001)."""
    if pose.shape[-2:] != (4, 4):
        raise InputError(f"expected 4x4 matrices, got shape {pose.shape}", field=name)
    if not np.all(np.isfinite(pose)):
        raise InputError("pose has non-finite entries", field=name)
    rot = pose[..., :3, :3]
    ortho = np.abs(np.swapaxes(rot, -1, -2) @ rot - np.eye(3)).max(axis=(-2, -1))
    det = np.linalg.det(rot)
    bottom = np.abs(pose[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=-1)
    bad = np.flatnonzero(
        (np.atleast_1d(ortho) > RIGID_TOLERANCE)
        | (np.atleast_1d(det) < 0)
        | (np.atleast_1d(bottom) > RIGID_TOLERANCE)
    )
    if bad.size:
        where = f"[{bad[0]}]" if pose.ndim == 3 else ""
        raise InputError("not a rigid transform (rotation not orthonormal with det +1, or last row not 0 0 0 1)",
                         field=f"{name}{where}")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of one camera, in pixels; ``width``/``height`` are the image size they belong to."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InputError(f"focal length must be a positive number, got {value!r}", field=name)
        for name in ("cx", "cy"):
            if not np.isfinite(getattr(self, name)):
                raise InputError("principal point must be finite", field=name)
        for name in ("width", "height"):
            value = getattr(self, name)
            if not np.isfinite(value) or int(value) != value or value <= 0:  # int(inf), int(nan) raise
                raise InputError(f"image size must be a positive integer, got {value!r}", field=name)

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Frame:
    """One RGB-D observation with what is known about where it was taken.

    ``depth`` is z-depth in metres with 0 marking an invalid pixel. ``pose_gt`` and ``pose_odom`` are
    camera-to-world (``T_world_camera``); either may be missing. ``instance_ids`` and ``class_ids`` exist
    only for synthetic frames (0 = no object). ``boxes_2d`` are a 2D detector's boxes on this image, (N, 5)
    ``x1 y1 width height score`` in 0-based pixels, where the recording comes with them (the TUM cabinet's).
    """

    index: int
    timestamp: float
    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    pose_gt: np.ndarray | None = None
    pose_odom: np.ndarray | None = None
    instance_ids: np.ndarray | None = None
    class_ids: np.ndarray | None = None
    boxes_2d: np.ndarray | None = None

    def __post_init__(self) -> None:
        size = (self.intrinsics.height, self.intrinsics.width)
        if self.rgb.shape != (*size, 3) or self.rgb.dtype != np.uint8:
            raise InputError(f"expected uint8 array of shape {(*size, 3)}, got {self.rgb.dtype} {self.rgb.shape}",
                             field="rgb")
        if self.depth.shape != size:
            raise InputError(f"expected shape {size} from the intrinsics, got {self.depth.shape}", field="depth")
        if self.depth.dtype != np.float32:
            raise InputError(f"expected float32 metres, got {self.depth.dtype}", field="depth")
        if not np.all(np.isfinite(self.depth)) or np.any(self.depth < 0):
            raise InputError("depth must be finite and non-negative (0 marks invalid pixels)", field="depth")
        for name in ("instance_ids", "class_ids"):
            mask = getattr(self, name)
            if mask is not None and mask.shape != size:
                raise InputError(f"expected shape {size}, got {mask.shape}", field=name)
        if self.boxes_2d is not None and (self.boxes_2d.ndim != 2 or self.boxes_2d.shape[1] != 5):
            raise InputError(f"expected shape (N, 5) (x1 y1 width height score), got {self.boxes_2d.shape}",
                             field="boxes_2d")
        for name in ("pose_gt", "pose_odom"):
            pose = getattr(self, name)
            if pose is not None:
                check_rigid(np.asarray(pose), name)


@dataclass(frozen=True)
class Trajectory:
    """A timed sequence of camera-to-world poses: ``poses[i]`` is ``T_world_camera`` at ``timestamps[i]``."""

    timestamps: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "timestamps", _as_array(self.timestamps, (None,), "timestamps"))
        object.__setattr__(self, "poses", _as_array(self.poses, (len(self.timestamps), 4, 4), "poses"))
        if len(self.timestamps):
            check_rigid(self.poses, "poses")
        if np.any(np.diff(self.timestamps) < 0):
            raise InputError("timestamps must not decrease", field="timestamps")

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def positions(self) -> np.ndarray:
        """Camera centres in the world frame, (N, 3)."""
        return self.poses[:, :3, 3]


@dataclass(frozen=True)
class ObjectMap:
    """A proposal map: cuboids with a class distribution each, as BenchBot's ``object_map`` results hold.

    Row ``i`` is one object: ``centroids[i]`` and ``extents[i]`` (full side lengths, metres) describe a box
    in the world frame, axis-aligned unless ``yaws[i]`` is set (OMQ ignores yaw, as the official code does);
    ``label_probs[i]`` is a distribution over ``class_list`` (rows may sum to less than 1: the rest is
    background).

    A scene change detection map (BenchBot's ``object_map_with_states``) also says what happened to each object
    between the two scenes: ``state_probs[i]`` is a distribution over ``state_list`` (names among ``added``,
    ``removed``, ``unchanged``, in the order the results file lists them). A semantic SLAM map has neither.
    """

    class_list: tuple[str, ...]
    centroids: np.ndarray
    extents: np.ndarray
    label_probs: np.ndarray
    yaws: np.ndarray | None = None
    state_list: tuple[str, ...] | None = None
    state_probs: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "class_list", tuple(self.class_list))
        if not self.class_list:
            raise InputError("class_list must not be empty", field="class_list")
        centroids = _as_array(np.reshape(self.centroids, (-1, 3)) if np.size(self.centroids) == 0 else self.centroids,
                              (None, 3), "centroid")
        n = len(centroids)
        object.__setattr__(self, "centroids", centroids)
        object.__setattr__(self, "extents", _as_array(np.reshape(self.extents, (-1, 3)) if n == 0 else self.extents,
                                                      (n, 3), "extent"))
        probs = np.reshape(self.label_probs, (0, len(self.class_list))) if n == 0 else self.label_probs
        object.__setattr__(self, "label_probs", _as_array(probs, (n, len(self.class_list)), "label_probs"))
        yaws = np.zeros(n) if self.yaws is None else self.yaws
        object.__setattr__(self, "yaws", _as_array(yaws, (n,), "yaw"))
        _check_boxes(self.centroids, self.extents)
        if not np.all(np.isfinite(self.label_probs)) or np.any(self.label_probs < 0):
            bad = int(np.flatnonzero(~np.isfinite(self.label_probs).all(1) | (self.label_probs < 0).any(1))[0])
            raise InputError("label probabilities must be finite and non-negative", field=f"objects[{bad}].label_probs")
        if (self.state_list is None) != (self.state_probs is None):
            raise InputError("state_list and state_probs go together: give both or neither",
                             field="state_list" if self.state_list is None else "state_probs")
        if self.state_list is not None:
            object.__setattr__(self, "state_list", tuple(self.state_list))
            if not self.state_list:
                raise InputError("state_list must not be empty", field="state_list")
            states = np.reshape(self.state_probs, (0, len(self.state_list))) if n == 0 else self.state_probs
            object.__setattr__(self, "state_probs", _as_array(states, (n, len(self.state_list)), "state_probs"))
            if not np.all(np.isfinite(self.state_probs)) or np.any(self.state_probs < 0):
                bad = int(np.flatnonzero(~np.isfinite(self.state_probs).all(1) | (self.state_probs < 0).any(1))[0])
                raise InputError("state probabilities must be finite and non-negative",
                                 field=f"objects[{bad}].state_probs")

    def __len__(self) -> int:
        return len(self.centroids)

    @property
    def has_states(self) -> bool:
        """Whether the map says what changed (scene change detection) rather than only what is there."""
        return self.state_list is not None

    @classmethod
    def empty(cls, class_list: tuple[str, ...] | list[str],
              state_list: tuple[str, ...] | list[str] | None = None) -> "ObjectMap":
        """A map with no objects over ``class_list`` (and ``state_list``, for scene change detection)."""
        states = None if state_list is None else np.zeros((0, len(state_list)))
        return cls(tuple(class_list), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, len(class_list))),
                   state_list=None if state_list is None else tuple(state_list), state_probs=states)


@dataclass(frozen=True)
class Environment:
    """Which BenchBot environment a map belongs to; ``details`` keeps the whole source dict for round trips."""

    name: str
    variant: int
    details: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def key(self) -> str:
        """The ``name:variant`` string BenchBot matches ground truths by."""
        return f"{self.name}:{self.variant}"


@dataclass(frozen=True)
class GroundTruthMap:
    """BenchBot's ``object_map_ground_truth``: labelled cuboids of one environment, with its class vocabulary.

    ``synonyms`` maps alternative class names to canonical ones (``sofa`` -> ``couch``); ``isgroup`` marks
    objects that stand for a group (book stacks), which OMQ treats specially. ``path`` is the file it was
    read from, for error messages.

    ``object_details`` keeps each object's dict as the file holds it (empty for a map built in code), the way
    ``Environment.details`` keeps the environment's: scene change detection finds the changed objects by
    comparing these dicts whole, as the official code does, and a parsed field alone cannot tell a missing
    ``isgroup`` or ``ID_name`` from a given one. While kept, they must describe the same objects as the fields.
    """

    environment: Environment
    class_list: tuple[str, ...]
    synonyms: dict[str, str]
    classes: tuple[str, ...]
    centroids: np.ndarray
    extents: np.ndarray
    isgroup: np.ndarray
    ids: tuple[str, ...]
    start_pose: np.ndarray | None = None
    trajectory_poses: np.ndarray | None = None
    path: Path | None = field(default=None, compare=False)
    object_details: tuple[dict[str, Any], ...] = field(default=(), compare=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.classes)
        object.__setattr__(self, "classes", tuple(self.classes))
        object.__setattr__(self, "class_list", tuple(self.class_list))
        object.__setattr__(self, "centroids", _as_array(np.reshape(self.centroids, (n, 3)), (n, 3), "centroid"))
        object.__setattr__(self, "extents", _as_array(np.reshape(self.extents, (n, 3)), (n, 3), "extent"))
        object.__setattr__(self, "isgroup", _as_array(self.isgroup, (n,), "isgroup", dtype=bool))
        if len(self.ids) != n:
            raise InputError(f"expected {n} ids, got {len(self.ids)}", field="ID_name")
        _check_boxes(self.centroids, self.extents)
        object.__setattr__(self, "object_details", tuple(self.object_details))
        if self.object_details:
            self._check_details()

    def _check_details(self) -> None:
        """Raise ValueError unless ``object_details`` describe the objects of the fields (a programming error:
        e.g. ``dataclasses.replace`` of the boxes that kept the old dicts)."""
        if len(self.object_details) != len(self):
            raise ValueError(f"{len(self.object_details)} object_details for {len(self)} objects")
        for i, d in enumerate(self.object_details):
            same = (d.get("class") == self.classes[i] and bool(d.get("isgroup", False)) == self.isgroup[i]
                    and np.array_equal(np.asarray(d.get("centroid"), dtype=float), self.centroids[i])
                    and np.array_equal(np.asarray(d.get("extent"), dtype=float), self.extents[i]))
            if not same:
                raise ValueError(f"object_details[{i}] does not describe object {i}; drop object_details (=()) "
                                 "when changing the objects")

    def __len__(self) -> int:
        return len(self.classes)


def _check_boxes(centroids: np.ndarray, extents: np.ndarray) -> None:
    """Raise InputError naming the first object whose box is not finite or has a negative side."""
    bad_c = ~np.isfinite(centroids).all(axis=1)
    if bad_c.any():
        raise InputError("centroid must be 3 finite numbers", field=f"objects[{int(np.flatnonzero(bad_c)[0])}].centroid")
    bad_e = ~np.isfinite(extents).all(axis=1) | (extents < 0).any(axis=1)
    if bad_e.any():
        raise InputError("extent must be 3 finite, non-negative side lengths (metres)",
                         field=f"objects[{int(np.flatnonzero(bad_e)[0])}].extent")


@dataclass(frozen=True)
class Scores:
    """OMQ of one map (or the mean over several) and where it came from.

    The five headline numbers are exactly the official ones. ``per_object`` has one row per GT object (for
    scene change detection: per GT change, with its state) and per unmatched proposal; ``per_class`` one row
    per GT class (see ``semmap.evaluation.omq``). ``environment`` is ``name:variant``, for scene change
    detection the scene pair ``name:variant1:variant2``.
    """

    omq: float
    avg_pairwise: float
    avg_label: float
    avg_spatial: float
    avg_fp_quality: float
    tp: int
    fp: int
    fn: int
    fp_cost: float
    environment: str = ""
    per_object: pd.DataFrame = field(default_factory=pd.DataFrame, compare=False, repr=False)
    per_class: pd.DataFrame = field(default_factory=pd.DataFrame, compare=False, repr=False)

    #: The keys of the official scores dict, in its order.
    OFFICIAL_KEYS = ("OMQ", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality")

    def official(self) -> dict[str, float]:
        """The scores dict exactly as the official tool names it."""
        return {
            "OMQ": self.omq,
            "avg_pairwise": self.avg_pairwise,
            "avg_label": self.avg_label,
            "avg_spatial": self.avg_spatial,
            "avg_fp_quality": self.avg_fp_quality,
        }

    def summary(self) -> dict[str, Any]:
        """One flat row: environment, the official scores and the counts."""
        return {"environment": self.environment, **self.official(), "TP": self.tp, "FP": self.fp, "FN": self.fn,
                "fp_cost": self.fp_cost}
