"""BenchBot as a frame source: observation dicts to Frames and back, a scripted active policy, an Agent wrapper.

BenchBot hands an agent one observation dict per step (``shared/specs/omq.md`` §6.5). This module is the edge
where its conventions become semmap's, exactly once:

- BenchBot's ``camera`` pose is map <- camera with the camera frame x right, y forward, z up: the official
  example back-projects a depth pixel (u, v, d) to ``((u-cx)d/fx, d, -(v-cy)d/fy)``. semmap's poses are
  camera-to-world in the optical frame (x right, y down, z forward), so ``T_world_optical = T_world_bbcam @
  T_BBCAM_OPTICAL``;
- depth is metres already; NaN, infinite and negative depths become 0 (semmap's invalid pixel);
- with ground-truth localisation the pose is ``Frame.pose_gt``, with dead reckoning (``noisy``) ``pose_odom``.

``observation_from_frame`` is the inverse, used to record fixtures and to test round trips. ``ActivePolicy``
scripts the active tasks' ``move_angle`` / ``move_distance`` actions, and ``make_agent`` wraps all of it in a
``benchbot_api.Agent`` (imported only there, so semmap needs no BenchBot install).
"""

from __future__ import annotations

import json
import logging
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from scipy.spatial.transform import Rotation

from semmap.errors import InputError
from semmap.io.benchbot import DEFAULT_CLASS_LIST, results_to_dict
from semmap.io.files import atomic_write_text
from semmap.types import Frame, Intrinsics, ObjectMap

log = logging.getLogger(__name__)

#: The optical frame (x right, y down, z forward) in BenchBot's camera frame (x right, y forward, z up):
#: rotation columns are the optical axes, (1,0,0), (0,0,-1), (0,1,0); no translation.
T_BBCAM_OPTICAL = np.array([
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
])
T_BBCAM_OPTICAL.setflags(write=False)

#: Which Frame field a localisation mode fills: the task YAML says ``noisy``, the task name ``dead_reckoning``.
POSE_FIELDS = {"ground_truth": "pose_gt", "noisy": "pose_odom", "dead_reckoning": "pose_odom"}

#: ``frame_id`` written by ``observation_from_frame``: the TF frame of carter_omni's camera (spec §6.5).
CAMERA_FRAME_ID = "camera_left"

Action = tuple[str, dict[str, float]]


# ---------------------------------------------------------------------------------------------- poses


def pose_from_benchbot_camera(translation_xyz: Any, rotation_xyzw: Any) -> np.ndarray:
    """BenchBot's ``camera`` pose (map <- camera, x right / y forward / z up) as semmap's ``T_world_optical``.

    The quaternion is normalised; an all-zero or non-finite one is an InputError.
    """
    t = _array(translation_xyz, (3,), "translation_xyz")
    q = _array(rotation_xyzw, (4,), "rotation_xyzw")
    if not np.any(q):
        raise InputError("quaternion is all zeros", field="rotation_xyzw")
    T_world_bbcam = np.eye(4)
    T_world_bbcam[:3, :3] = Rotation.from_quat(q).as_matrix()
    T_world_bbcam[:3, 3] = t
    return T_world_bbcam @ T_BBCAM_OPTICAL


def pose_to_benchbot_camera(T_world_optical: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of ``pose_from_benchbot_camera``: ``(translation_xyz, rotation_xyzw)``, with w >= 0."""
    T_world_bbcam = np.asarray(T_world_optical, dtype=np.float64) @ T_BBCAM_OPTICAL.T  # rotation only: inverse = T
    return T_world_bbcam[:3, 3].copy(), Rotation.from_matrix(T_world_bbcam[:3, :3]).as_quat(canonical=True)


# ---------------------------------------------------------------------------------------------- observations


def frame_from_observation(obs: dict, index: int, timestamp: float | None = None,
                           localisation: str = "ground_truth") -> Frame:
    """One BenchBot observation dict as a Frame (intrinsics from ``image_depth_info``, pose from ``camera``).

    BenchBot observations carry no time, so ``timestamp`` defaults to the step ``index``. Missing keys and
    wrong shapes raise InputError naming the path, e.g. ``observations.poses.camera.rotation_xyzw``.
    """
    pose_field = _pose_field(localisation)
    depth = _array(_get(obs, "observations", "image_depth"), (None, None), "observations.image_depth",
                   dtype=np.float32, finite=False)
    depth[~(np.isfinite(depth) & (depth > 0))] = 0.0
    intrinsics = _intrinsics(_get(obs, "observations", "image_depth_info"), "observations.image_depth_info")
    size = (intrinsics.height, intrinsics.width)
    if depth.shape != size:
        raise InputError(f"expected shape {size} (image_depth_info height, width), got {depth.shape}",
                         field="observations.image_depth")
    rgb = np.array(_get(obs, "observations", "image_rgb"))
    if rgb.shape != (*size, 3) or rgb.dtype != np.uint8:
        raise InputError(f"expected uint8 RGB of shape {(*size, 3)}, got {rgb.dtype} {rgb.shape}",
                         field="observations.image_rgb")
    where = "observations.poses.camera"
    camera = _get(_get(obs, "observations", "poses"), "observations.poses", "camera")
    translation, rotation = _get(camera, where, "translation_xyz"), _get(camera, where, "rotation_xyzw")
    try:
        pose = pose_from_benchbot_camera(translation, rotation)
    except InputError as err:
        raise err.with_context(prefix=where) from None
    return Frame(index=index, timestamp=float(index if timestamp is None else timestamp), rgb=rgb, depth=depth,
                 intrinsics=intrinsics, **{pose_field: pose})


def observation_from_frame(frame: Frame, pose_key: str = "camera", localisation: str = "ground_truth") -> dict:
    """The BenchBot observation dict that ``frame`` stands for (the inverse of ``frame_from_observation``).

    The pose written is ``pose_gt`` for ground-truth localisation, ``pose_odom`` for dead reckoning. The
    laser scan is empty (semmap frames have none) and ``scene_number`` is 0.
    """
    pose_field = _pose_field(localisation)
    pose = getattr(frame, pose_field)
    if pose is None:
        raise InputError(f"frame {frame.index} has no pose for {localisation!r} localisation", field=pose_field)
    t, q = pose_to_benchbot_camera(pose)
    K = frame.intrinsics.matrix
    info = {"frame_id": CAMERA_FRAME_ID, "height": frame.intrinsics.height, "width": frame.intrinsics.width,
            "matrix_intrinsics": K, "matrix_projection": np.hstack([K, np.zeros((3, 1))])}
    return {
        "image_depth": frame.depth.copy(),
        "image_depth_info": {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in info.items()},
        "image_rgb": frame.rgb.copy(),
        "image_rgb_info": info,
        "laser": {"scans": np.zeros((0, 2)), "range_min": 0.0, "range_max": 0.0},
        "poses": {pose_key: {"parent_frame": "map", "translation_xyz": t, "rotation_xyzw": q,
                             "rotation_rpy": Rotation.from_quat(q).as_euler("xyz")}},
        "scene_number": 0,
    }


def _pose_field(localisation: str) -> str:
    """The Frame field a localisation mode fills, or an InputError."""
    if localisation not in POSE_FIELDS:
        raise InputError(f"expected one of {sorted(POSE_FIELDS)}, got {localisation!r}", field="localisation")
    return POSE_FIELDS[localisation]


def _get(mapping: Any, where: str, key: str) -> Any:
    """``mapping[key]``, or an InputError naming ``where.key``."""
    if not isinstance(mapping, dict):
        raise InputError(f"expected a dict, got {type(mapping).__name__}", field=where)
    if key not in mapping:
        raise InputError("missing required key", field=f"{where}.{key}")
    return mapping[key]


def _array(value: Any, shape: tuple[int | None, ...], where: str, dtype=np.float64, finite: bool = True) -> np.ndarray:
    """``value`` as a new array of ``shape`` (None = any length), finite if asked, or an InputError naming ``where``."""
    try:
        arr = np.array(value, dtype=dtype)
    except (TypeError, ValueError):
        raise InputError(f"expected an array of numbers, got {type(value).__name__}", field=where) from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise InputError(f"expected shape {shape}, got {arr.shape}", field=where)
    if finite and not np.all(np.isfinite(arr)):
        raise InputError("numbers must be finite", field=where)
    return arr


def _intrinsics(info: Any, where: str) -> Intrinsics:
    """Intrinsics from an ``image_*_info`` dict; accepts the API README's misspelling ``matrix_instrinsics``."""
    key = "matrix_intrinsics"
    if isinstance(info, dict) and key not in info and "matrix_instrinsics" in info:
        key = "matrix_instrinsics"
    K = _array(_get(info, where, key), (3, 3), f"{where}.{key}")
    sizes = {}
    for name in ("height", "width"):
        value = _get(info, where, name)
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
            raise InputError(f"expected a positive integer, got {value!r}", field=f"{where}.{name}")
        sizes[name] = int(value)
    try:
        return Intrinsics(fx=float(K[0, 0]), fy=float(K[1, 1]), cx=float(K[0, 2]), cy=float(K[1, 2]), **sizes)
    except InputError as err:
        raise err.with_context(prefix=f"{where}.{key}") from None


# ---------------------------------------------------------------------------------------------- policy


def distance_ahead(observations: dict, half_angle_deg: float = 15.0, window: float = 1 / 3) -> float:
    """The nearest free-space distance straight ahead, metres (inf when nothing is seen).

    From the laser when it has scans: the nearest valid range (within ``range_min``..``range_max``) at most
    ``half_angle_deg`` off the forward axis. Otherwise from the depth image: the nearest valid depth in the
    central ``window`` fraction of rows and columns. The window leaves out the bottom rows, which see the floor
    just ahead; a camera pitched down still sees some floor in it, so the depth estimate errs on the short side.
    """
    laser = observations.get("laser")
    scans = np.empty((0, 2)) if laser is None else _array(_get(laser, "observations.laser", "scans"),
                                                            (None, None), "observations.laser.scans", finite=False)
    if len(scans):
        if scans.shape[1] != 2:
            raise InputError(f"expected (N, 2) [range, angle], got {scans.shape}", field="observations.laser.scans")
        ranges, angles = scans[:, 0], scans[:, 1]
        valid = (np.abs(angles) <= np.deg2rad(half_angle_deg)) & (ranges >= laser.get("range_min", 0.0)) \
            & (ranges <= laser.get("range_max", np.inf))
        return float(ranges[valid].min()) if valid.any() else float("inf")
    depth = _array(_get(observations, "observations", "image_depth"), (None, None), "observations.image_depth",
                   dtype=np.float32, finite=False)
    h, w = depth.shape
    rows = slice(int(h * (1 - window) / 2), int(np.ceil(h * (1 + window) / 2)))
    cols = slice(int(w * (1 - window) / 2), int(np.ceil(w * (1 + window) / 2)))
    centre = depth[rows, cols]
    valid = centre[np.isfinite(centre) & (centre > 0)]
    return float(valid.min()) if valid.size else float("inf")


@dataclass
class ActivePolicy:
    """The scripted explorer of the active tasks: look around once, then alternate moving and turning.

    First a full turn on the spot in ``turn_deg`` steps (36 of 10 degrees), so that every direction is seen
    from the start pose. Then forward moves of ``forward_m`` alternate with turns of ``turn_deg``; a move is
    replaced by a turn while ``distance_ahead`` is below ``clearance_m``. Deterministic given the
    observations; exhausted after ``max_steps`` actions in all.
    """

    turn_deg: float = 10.0
    forward_m: float = 0.5
    clearance_m: float = 1.0
    max_steps: int = 200
    steps: int = field(default=0, init=False)
    _moved_last: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        if not np.isfinite(self.turn_deg) or self.turn_deg == 0 or abs(self.turn_deg) > 360:
            raise InputError(f"expected a non-zero angle of at most 360 degrees, got {self.turn_deg!r}",
                             field="turn_deg")
        for name in ("forward_m", "clearance_m"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise InputError(f"expected a positive distance, got {getattr(self, name)!r}", field=name)
        if self.max_steps < 0:
            raise InputError(f"expected a non-negative count, got {self.max_steps!r}", field="max_steps")

    @property
    def spin_steps(self) -> int:
        """Turns in the opening full circle."""
        return round(360 / abs(self.turn_deg))

    @property
    def done(self) -> bool:
        """True once ``max_steps`` actions have been given."""
        return self.steps >= self.max_steps

    def next_action(self, observations: dict) -> Action:
        """The next ``(action, args)`` for BenchBot; the observations matter only when a move is due."""
        if self.done:
            raise RuntimeError(f"the policy is exhausted after max_steps={self.max_steps} actions")
        move = False
        if self.steps >= self.spin_steps and not self._moved_last:
            ahead = distance_ahead(observations)
            move = ahead >= self.clearance_m
            if not move:
                log.debug("step %d: %.2f m free ahead, below the %.2f m clearance: turning", self.steps, ahead,
                          self.clearance_m)
        self.steps += 1
        self._moved_last = move
        return ("move_distance", {"distance": self.forward_m}) if move else ("move_angle", {"angle": self.turn_deg})


# ---------------------------------------------------------------------------------------------- agent


def make_agent(on_frame: Callable[[Frame], None], policy: ActivePolicy | None = None,
               results_path: str | Path | None = None, build_object_map: Callable[[], ObjectMap] | None = None,
               localisation: str = "ground_truth"):
    """A ``benchbot_api.Agent`` that feeds every observation to ``on_frame`` as a Frame.

    ``policy`` None is the passive mode (``move_next`` along BenchBot's trajectory); an ``ActivePolicy``
    drives the active tasks. The agent is done when an action does not succeed (collision, trajectory
    finished) or the policy is exhausted. ``save_result`` writes ``build_object_map()`` (no objects when
    None) into BenchBot's results file and, if ``results_path`` is given, a copy there.
    """
    try:
        from benchbot_api import ActionResult, Agent
    except ImportError as err:
        raise ImportError("make_agent needs the BenchBot API, which is not installed: pip install benchbot_api") \
            from err
    _pose_field(localisation)  # a bad mode fails here, not at the first observation

    class SemmapAgent(Agent):
        """semmap's BenchBot agent: observations to Frames, actions from the policy, results from the map."""

        def __init__(self) -> None:
            super().__init__()
            self.policy = policy
            self.frames_seen = 0

        def is_done(self, action_result) -> bool:
            return action_result != ActionResult.SUCCESS or (self.policy is not None and self.policy.done)

        def pick_action(self, observations: dict, action_list: list[str]) -> Action:
            on_frame(frame_from_observation(observations, self.frames_seen, localisation=localisation))
            self.frames_seen += 1
            if self.policy is None:
                if "move_next" not in action_list:
                    raise RuntimeError(f"no policy given (passive mode) but 'move_next' is not allowed (allowed: "
                                       f"{action_list}); pass policy=ActivePolicy() for an active task")
                return "move_next", {}
            offered = []
            while not self.policy.done:
                action = self.policy.next_action(observations)
                if action[0] in action_list:
                    return action
                offered.append(action[0])
            raise RuntimeError(f"the policy ran out of steps without an allowed action (offered "
                               f"{sorted(set(offered))}, allowed {action_list})")

        def save_result(self, filename: str, empty_results: dict, results_format_fns: dict) -> None:
            class_list = empty_results.get("results", {}).get("class_list") or list(DEFAULT_CLASS_LIST)
            object_map = ObjectMap.empty(class_list) if build_object_map is None else build_object_map()
            results = results_to_dict(object_map, {})["results"]
            empty_results["results"] = {**empty_results.get("results", {}), **results}
            text = json.dumps(empty_results, indent=1)
            for path in [filename] + ([] if results_path is None else [results_path]):
                atomic_write_text(path, text)
            log.info("wrote %d objects after %d frames to %s%s", len(object_map), self.frames_seen, filename,
                     "" if results_path is None else f" and {results_path}")

    return SemmapAgent()
