"""Random rooms as the learned detectors are trained on them: fused maps, cached, with their layouts' ground truth.

A room is a random layout (``semmap.sources.synthetic.random_scene``, never a twin) rendered along the active
path with the Kinect-like noisy sensor and fused with ground-truth poses into a ``WorldMap``, every
``frame_step``-th frame, as the pipeline would. To save time the camera renders at 320x240 (half the focal
length, ``HALF_SENSOR``) and the map lifts every pixel (``stride=1``): the same pixel rays as the pipeline's
640x480 at stride 2. Each map is cached as ``<cache>/random_<layout_key>_<seed>.npz`` (points, colours as
bytes; ``layout_key`` is ``v<LAYOUT_VERSION>`` for the default layouts, a digest appended for others), so a
rerun only retrains and a change of the random layouts never reads a stale map.

A detector learns only what the map shows: a GT object with fewer than ``RoomSet.min_gt_points`` map points
inside its box was never seen and is left out of the room's targets (it stays in the ground truth OMQ scores).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from semmap.detection.base import OBJECT_CLASSES
from semmap.mapping import MappingConfig, WorldMap
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.random_scene import RandomRoomConfig, layout_key, random_ground_truth
from semmap.sources.synthetic.render import SensorConfig
from semmap.types import GroundTruthMap

log = logging.getLogger(__name__)

#: Half of the default 640x480 camera: with map stride 1 the same rays as 640x480 at stride 2.
HALF_SENSOR = SensorConfig(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)
#: The pipeline's default ``mapping.point_budget``: the maps the detectors are scored on are thinned to it.
POINT_BUDGET = 500_000
#: Where the rooms' maps are cached (relative to the working directory).
DEFAULT_CACHE = Path("outputs/geometric_rooms")


@dataclass(frozen=True)
class RoomSet:
    """Which maps of random rooms: where they are cached, how they are fused, their layouts, what was seen."""

    cache: Path = DEFAULT_CACHE
    #: Fuse every n-th frame of the active path (rooms not cached yet).
    frame_step: int = 3
    layout: RandomRoomConfig = field(default_factory=RandomRoomConfig)
    #: A GT object with fewer map points in its box is no target; None: the set is not used for targets
    #: (``geometric``'s classifier labels clusters by their overlap instead).
    min_gt_points: int | None = 10


@dataclass(frozen=True)
class Splits:
    """Disjoint layout seeds: ``train`` for the network, ``val`` to fit calibrations and thresholds, ``held``
    only to report (a split may be empty: ``geometric`` has no validation rooms)."""

    train: tuple[int, ...]
    val: tuple[int, ...]
    held: tuple[int, ...]

    def __post_init__(self) -> None:
        train, val, held = set(self.train), set(self.val), set(self.held)
        if train & (val | held) or val & held:
            raise ValueError("train, validation and held-out seeds overlap")

    def ranges(self) -> dict[str, list[int]]:
        """``{split}_seeds: [first, last]`` of each split that has seeds (a card's and a note's ranges)."""
        return {f"{name}_seeds": [seeds[0], seeds[-1]] for name, seeds in
                (("train", self.train), ("val", self.val), ("held", self.held)) if seeds}


@dataclass
class Room:
    """A random room's fused map and the GT boxes that were seen (targets), with its whole ground truth."""

    seed: int
    points: np.ndarray
    colors: np.ndarray
    centroids: np.ndarray
    extents: np.ndarray
    class_ids: np.ndarray
    gt: GroundTruthMap


def parse_seeds(text: str) -> list[int]:
    """``1000-1059`` or ``1,2,5-7`` -> a list of seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            seeds.extend(range(int(a), int(b) + 1))
        elif part:
            seeds.append(int(part))
    return seeds


def room_map(seed: int, rooms: RoomSet) -> tuple[np.ndarray, np.ndarray, float]:
    """The fused map points and colours (0..1) of random room ``seed`` (rendered once, then read from the
    cache), and the seconds spent rendering and fusing it now (0 when it came from the cache)."""
    file = rooms.cache / f"random_{layout_key(rooms.layout)}_{seed:05d}.npz"
    if file.exists():
        with np.load(file) as data:
            return data["points"].astype(float), data["colors"].astype(float) / 255.0, 0.0
    start = time.perf_counter()
    source = open_source(SceneSpec(name=f"random_{seed}", kind="random", layout_seed=seed, random_room=rooms.layout),
                         sensor=HALF_SENSOR, seed=seed)
    world = WorldMap(MappingConfig(stride=1))
    for i in range(0, source.n_frames, rooms.frame_step):
        frame = source.frame(i)
        world.integrate(frame, frame.pose_gt)
    points, colors = world.points()
    rooms.cache.mkdir(parents=True, exist_ok=True)
    tmp = file.with_name(f".{file.stem}.tmp.npz")
    np.savez(tmp, points=points.astype(np.float32), colors=np.round(colors * 255).astype(np.uint8))
    tmp.replace(file)
    return points, colors, time.perf_counter() - start


def load_room(seed: int, rooms: RoomSet) -> Room:
    """Room ``seed``'s map (``room_map``) and its ground truth, the unseen objects left out of the targets."""
    points, colors, _ = room_map(seed, rooms)
    gt = random_ground_truth(seed, rooms.layout)
    lo, hi = gt.centroids - gt.extents / 2 - 0.02, gt.centroids + gt.extents / 2 + 0.02
    seen = np.array([np.count_nonzero(np.all((points >= a) & (points <= b), axis=1)) >= (rooms.min_gt_points or 0)
                     for a, b in zip(lo, hi)], bool).reshape(len(gt))
    ids = np.array([OBJECT_CLASSES.index(c) for c in gt.classes], int).reshape(len(gt))
    return Room(seed, points.astype(np.float32), np.round(colors * 255).astype(np.uint8), gt.centroids[seen],
                gt.extents[seen], ids[seen], gt)


def load_rooms(seeds, rooms: RoomSet, desc: str, progress: bool = True) -> list[Room]:
    """``load_room`` of every seed, with a progress bar named ``desc``."""
    return [load_room(seed, rooms) for seed in tqdm(seeds, desc=desc, unit="room", disable=not progress)]


def budgeted(points: np.ndarray, colors: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """What ``WorldMap.budgeted_points`` hands ``detect``: at most ``POINT_BUDGET`` points, drawn by ``seed``;
    ``colors`` as a room stores them (bytes), returned as 0..1."""
    points, colors = points.astype(float), colors.astype(float) / 255.0
    if len(points) <= POINT_BUDGET:
        return points, colors
    keep = np.sort(np.random.default_rng(seed).choice(len(points), POINT_BUDGET, replace=False))
    return points[keep], colors[keep]


def layout_fields(layout: RandomRoomConfig) -> dict:
    """The ``RandomRoomConfig`` fields that differ from the defaults (a card's layout settings)."""
    default = RandomRoomConfig()
    return {k: getattr(layout, k) for k in vars(default) if getattr(layout, k) != getattr(default, k)}


def layout_text(layout: RandomRoomConfig) -> str:
    """The random layouts' settings for a note: their key and the fields that differ from the defaults."""
    changed = [f"{k}={v}" for k, v in layout_fields(layout).items()]
    key = layout_key(layout)
    return f"`{key}`, the default ranges" if not changed else f"`{key}`, the defaults but " + ", ".join(changed)
