"""Random rooms and furniture layouts over all 30 classes, by seed: training data that never reuses a twin.

A random layout is written as a BenchBot ground-truth map (environment ``random:<seed>``), so everything
downstream (scene dressing, rendering, OMQ) treats it exactly like a twin. Furniture stands on the floor
against the walls or in the room (TVs and small plants also on tops, basin sinks at counter height); small
objects stand on furniture tops or on the floor; objects placed above the floor with nothing below get
supports from the scene dresser, as in the twins. The ranges follow the per-class statistics of BenchBot's
ground truths: BenchBot-like heights, chairs pushed in at tables, half of the class draws from BenchBot's class
frequencies (``benchbot_class_share``), half of the objects sized as a random BenchBot object of their class
(``benchbot_size_share``), and small objects set in dense clusters on tables and counters (``cluster_share``).
Each of these is the step of one layout version; ``cluster_share=0`` gives version 5's layouts seed for seed,
``benchbot_size_share=0`` with it version 4's, and with ``benchbot_class_share=0`` and the old count ranges,
version 3's. What each version added and changed: reports/training.md.
No twin layout is reused. ``layout_key`` names a configuration, so caches of rendered rooms never mix two.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import asdict, dataclass, fields
from functools import lru_cache

import numpy as np

from semmap.io.benchbot import DEFAULT_CLASS_LIST
from semmap.sources.synthetic.shapes.sizes import typical_extent
from semmap.types import Environment, GroundTruthMap

FURNITURE = ("chair", "table", "couch", "bed", "toilet", "refrigerator", "oven", "sink", "tv", "potted plant",
             "person")
SMALL = tuple(c for c in DEFAULT_CLASS_LIST[:-1] if c not in FURNITURE)
#: Classes that sensibly stand on a table or counter top.
TABLETOP = ("bottle", "cup", "knife", "bowl", "wine glass", "fork", "spoon", "banana", "apple", "orange", "cake",
            "mouse", "keyboard", "laptop", "cell phone", "book", "clock", "microwave", "toaster", "tv",
            "potted plant")
#: Furniture classes that may stand on a top instead of the floor (BenchBot's TVs and most of its plants do).
RAISED = ("tv", "potted plant")
#: Bumped whenever the layouts a seed gives change, so caches of rendered rooms are keyed by it.
LAYOUT_VERSION = 6


@dataclass(frozen=True)
class RandomRoomConfig:
    """Ranges the random layouts are drawn from."""

    #: Room side lengths, metres.
    min_side: float = 3.5
    max_side: float = 8.0
    #: Furniture count per room.
    min_furniture: int = 6
    max_furniture: int = 14
    #: Small objects per room (on furniture, at counter height, or on the floor).
    min_small: int = 12
    max_small: int = 28
    #: Share of small objects placed at counter/shelf height with nothing below (the dresser adds supports).
    floating_share: float = 0.3
    #: Share of TVs and potted plants under 0.8 m that stand on a table top or at counter height, not the floor.
    raised_share: float = 0.5
    #: Share of tables that get chairs pushed in at their sides (up to ``max_tucked`` of them), each reaching
    #: ``tuck_depth`` of its own depth under the table's footprint, as BenchBot's dining chairs do.
    tucked_share: float = 0.6
    max_tucked: int = 4
    tuck_depth: tuple[float, float] = (0.1, 0.5)
    #: Share of class draws (furniture and small objects alike) that follow the class frequencies of the bundled
    #: BenchBot ground truths instead of drawing every class equally often (0: the uniform draws of version 3).
    benchbot_class_share: float = 0.5
    #: Share of objects that take the box of a random BenchBot ground-truth object of their class (its extent
    #: jittered by ``benchbot_size_jitter`` per axis, its footprint turned by 90 degrees half of the time, and its
    #: group flag: BenchBot labels 29 of its 38 books as stacks or rows) instead of a draw from the catalogue's
    #: ranges (``shapes.sizes.typical_extent``), which miss many of BenchBot's boxes (reports/training.md counts
    #: them). 0: version 4's draws.
    benchbot_size_share: float = 0.5
    benchbot_size_jitter: float = 0.15
    #: Share of small objects that go into ``clusters`` (two or three, drawn per room) instead of being spread: each
    #: cluster fills a table top (with probability ``cluster_table_share`` where the room has a table) or a
    #: counter-height strip along a wall (``cluster_strip`` length and depth, metres), its members at least
    #: ``cluster_gap`` apart. 0: version 5's placements.
    cluster_share: float = 0.6
    clusters: tuple[int, int] = (2, 3)
    cluster_table_share: float = 0.5
    cluster_strip: tuple[float, float, float, float] = (0.8, 2.0, 0.4, 0.6)
    cluster_gap: float = 0.02

    def __post_init__(self) -> None:
        for name in ("tuck_depth", "clusters", "cluster_strip"):   # Hydra hands lists; keys compare tuples
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not 0.0 <= self.benchbot_class_share <= 1.0:
            raise ValueError(f"random_room.benchbot_class_share must lie in [0, 1], got {self.benchbot_class_share}")
        if not 0.0 <= self.benchbot_size_share <= 1.0 or not 0.0 <= self.benchbot_size_jitter < 1.0:
            raise ValueError("random_room.benchbot_size_share must lie in [0, 1] and benchbot_size_jitter in [0, 1), "
                             f"got {self.benchbot_size_share} and {self.benchbot_size_jitter}")
        if not 0.0 <= self.cluster_share <= 1.0 or not 0.0 <= self.cluster_table_share <= 1.0:
            raise ValueError("random_room.cluster_share and cluster_table_share must lie in [0, 1], got "
                             f"{self.cluster_share} and {self.cluster_table_share}")
        if not 1 <= self.clusters[0] <= self.clusters[1]:
            raise ValueError(f"random_room.clusters must be [min, max] with 1 <= min <= max, got {list(self.clusters)}")
        if self.min_furniture > self.max_furniture or self.min_small > self.max_small:
            raise ValueError("random_room: a min_* count exceeds its max_*")


def parse_room_config(items: list[str]) -> RandomRoomConfig:
    """A ``RandomRoomConfig`` from ``KEY=VALUE`` strings (the training scripts' ``--layout``), values as JSON."""
    known = {f.name for f in fields(RandomRoomConfig)}
    values = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in known:
            raise ValueError(f"--layout {item!r}: expected KEY=VALUE with KEY one of {sorted(known)}")
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(f"--layout {item!r}: the value of {key} is not a number or a JSON list") from None
        values[key] = tuple(parsed) if isinstance(parsed, list) else parsed
    return RandomRoomConfig(**values)


def layout_key(config: RandomRoomConfig | None = None) -> str:
    """``v<LAYOUT_VERSION>`` for the default ranges, with a digest of the fields appended for any other: the
    name of what a seed gives, for cache file names."""
    config = config or RandomRoomConfig()
    if config == RandomRoomConfig():
        return f"v{LAYOUT_VERSION}"
    digest = hashlib.sha1(json.dumps(asdict(config), sort_keys=True).encode()).hexdigest()[:8]
    return f"v{LAYOUT_VERSION}-{digest}"


@lru_cache(maxsize=1)
def benchbot_class_frequencies() -> dict[str, float]:
    """Each class's share of the objects in the bundled BenchBot ground truths (all ten environments)."""
    from semmap.io.benchbot import bundled_class_counts

    counts = bundled_class_counts()
    total = sum(counts.values())
    return {name: counts[name] / total for name in DEFAULT_CLASS_LIST[:-1]}


@lru_cache(maxsize=1)
def benchbot_boxes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per class, the extents of the bundled BenchBot ground-truth objects (all ten environments, synonyms
    resolved) and their group flags."""
    from semmap.io.benchbot import load_ground_truths

    boxes: dict[str, list] = {}
    for _, gt in sorted(load_ground_truths().items()):
        for cls, extent, group in zip(gt.classes, gt.extents, gt.isgroup):
            boxes.setdefault(gt.synonyms.get(cls, cls), []).append((extent, bool(group)))
    return {c: (np.array([e for e, _ in v]), np.array([g for _, g in v])) for c, v in boxes.items()}


def _extent_draw(rng: np.random.Generator, cls: str, config: RandomRoomConfig) -> tuple[np.ndarray, bool]:
    """A box for one object of ``cls`` and whether it is a group: a jittered BenchBot box with probability
    ``benchbot_size_share`` (where BenchBot has the class), else the catalogue's. At share 0 no extra number is
    drawn, so version 4's layouts are unchanged seed for seed."""
    boxes = benchbot_boxes().get(cls) if config.benchbot_size_share > 0 else None
    if boxes is None or rng.random() >= config.benchbot_size_share:
        return typical_extent(cls, rng), False
    i = int(rng.integers(len(boxes[0])))
    jitter = config.benchbot_size_jitter
    extent = boxes[0][i] * rng.uniform(1.0 - jitter, 1.0 + jitter, 3)
    if rng.random() < 0.5:
        extent = extent[[1, 0, 2]]
    return extent, bool(boxes[1][i])


def _class_draw(rng: np.random.Generator, classes: tuple[str, ...], n: int | None, share: float):
    """``n`` classes (one when ``None``) drawn from ``classes``: uniformly, or with ``share`` of the mass on
    BenchBot's frequencies. At share 0 the draw is numpy's unweighted one, so version 3 seeds are unchanged."""
    if share == 0.0:
        return rng.choice(classes) if n is None else rng.choice(classes, n)
    freq = np.array([benchbot_class_frequencies()[c] for c in classes])
    p = (1.0 - share) / len(classes) + share * freq / freq.sum()
    return rng.choice(classes, n, p=p / p.sum())


def _free(box_lo, box_hi, placed, pad) -> bool:
    """Whether the box lies at least ``pad`` apart from every box of ``placed`` ((lo, hi) pairs, or their (n, 2, 3)
    array) along some axis."""
    if not len(placed):
        return True
    lo, hi = np.asarray(placed).transpose(1, 0, 2)
    return bool(np.all((box_hi + pad <= lo).any(1) | (box_lo - pad >= hi).any(1)))


def class_counts(seeds, config: RandomRoomConfig | None = None) -> dict[str, int]:
    """Objects per object class (every one of ``DEFAULT_CLASS_LIST`` but background) in the random layouts of
    ``seeds`` (``config``; None: the defaults): the layouts only, nothing is rendered."""
    counts: Counter[str] = Counter()
    for seed in seeds:
        counts.update(random_ground_truth(seed, config).classes)
    return {name: int(counts[name]) for name in DEFAULT_CLASS_LIST if name != "background"}


def random_ground_truth(seed: int, config: RandomRoomConfig | None = None) -> GroundTruthMap:
    """A random room layout as a ground-truth object map (start pose in free space near the centre)."""
    config = config or RandomRoomConfig()
    rng = np.random.default_rng([seed, 1000])
    size = rng.uniform(config.min_side, config.max_side, 2)
    lo, hi = -size / 2, size / 2
    classes, centroids, extents, groups = [], [], [], []
    placed: list[tuple[np.ndarray, np.ndarray]] = []
    start = np.array([rng.uniform(-0.3, 0.3) * size[0], rng.uniform(-0.3, 0.3) * size[1]])
    keep = (np.r_[start - 0.6, -1.0], np.r_[start + 0.6, 3.0])           # the robot's start stays free

    def add(cls, ext, b_lo, b_hi, group=False):
        placed.append((b_lo, b_hi))
        classes.append(cls)
        centroids.append((b_lo + b_hi) / 2)
        extents.append(ext)
        groups.append(group)

    def place(cls, ext, z0, xy_lo, xy_hi, tries=40, group=False, pad=0.05):
        if np.any(xy_hi - xy_lo < ext[:2]):
            return False
        half, others = ext[:2] / 2, np.array(placed + [keep])    # nothing is placed while the tries run
        for _ in range(tries):
            xy = rng.uniform(xy_lo + half, xy_hi - half)
            b_lo, b_hi = np.append(xy - half, z0), np.append(xy + half, z0 + ext[2])
            if _free(b_lo, b_hi, others, pad):
                add(cls, ext, b_lo, b_hi, group)
                return True
        return False

    def tuck_chairs(table):
        """Chairs pushed in at random sides of ``table`` (its entry in ``placed``): each overlaps the table's
        footprint by a share of its depth, free of everything else placed."""
        t_lo, t_hi = table
        for _ in range(int(rng.integers(1, config.max_tucked + 1))):
            ext, _ = _extent_draw(rng, "chair", config)
            axis, side = int(rng.integers(2)), int(rng.integers(2))   # the table side the chair faces
            depth = ext[axis] * rng.uniform(*config.tuck_depth)
            lo_c = np.empty(3)
            edge = t_hi[axis] if side else t_lo[axis]
            lo_c[axis] = edge - depth if side else edge - ext[axis] + depth
            other = 1 - axis
            if t_hi[other] - t_lo[other] < ext[other]:
                continue
            lo_c[other] = rng.uniform(t_lo[other], t_hi[other] - ext[other])
            lo_c[2] = 0.0
            hi_c = lo_c + ext
            if np.any(lo_c[:2] < lo + 0.05) or np.any(hi_c[:2] > hi - 0.05):
                continue
            if _free(lo_c, hi_c, [b for b in placed if b is not table] + [keep], 0.05):
                add("chair", ext, lo_c, hi_c)

    def along_wall(cls, ext, z0, group=False):
        """Place within 0.6 m of a random wall at height ``z0`` (the dresser adds a support if nothing is below)."""
        wall = int(rng.integers(4))
        band_lo, band_hi = lo.copy(), hi.copy()
        axis = wall % 2
        if wall >= 2:
            band_lo[axis] = hi[axis] - 0.6
        else:
            band_hi[axis] = lo[axis] + 0.6
        return place(cls, ext, z0, band_lo, band_hi, group=group)

    def cluster_area():
        """Where one cluster goes: a table top, or a counter-height strip along a random wall (the dresser puts
        a counter under it); (height, xy_lo, xy_hi)."""
        if tops and rng.random() < config.cluster_table_share:
            c, e = tops[int(rng.integers(len(tops)))]
            return c[2] + e[2] / 2, c[:2] - e[:2] / 2, c[:2] + e[:2] / 2
        length_lo, length_hi, depth_lo, depth_hi = config.cluster_strip
        wall = int(rng.integers(4))
        axis, other = wall % 2, 1 - wall % 2
        length, depth = rng.uniform(length_lo, length_hi), rng.uniform(depth_lo, depth_hi)
        a_lo, a_hi = lo + 0.05, hi - 0.05
        start = rng.uniform(a_lo[other], max(a_hi[other] - length, a_lo[other]))
        a_lo[other], a_hi[other] = start, min(start + length, a_hi[other])
        if wall >= 2:
            a_lo[axis] = a_hi[axis] - depth
        else:
            a_hi[axis] = a_lo[axis] + depth
        return float(rng.uniform(0.72, 0.95)), a_lo, a_hi

    raised = []                                   # furniture-class objects that stand on a top, placed below
    for _ in range(int(rng.integers(config.min_furniture, config.max_furniture + 1))):
        cls = str(_class_draw(rng, FURNITURE, None, config.benchbot_class_share))
        ext, _ = _extent_draw(rng, cls, config)   # BenchBot flags no furniture as a group
        if rng.random() < 0.5:  # swap footprint axes
            ext = ext[[1, 0, 2]]
        if cls in RAISED and ext[2] < 0.8 and rng.random() < config.raised_share:
            raised.append((cls, (ext, False)))
        elif cls == "sink" and ext[2] < 0.5:      # a basin sits in a counter
            along_wall(cls, ext, float(rng.uniform(0.75, 0.92)))
        elif place(cls, ext, 0.0, lo + 0.05, hi - 0.05) and cls == "table" and rng.random() < config.tucked_share:
            tuck_chairs(placed[-1])
    tops = [(c, e) for c, e, k in zip(centroids, extents, classes) if k in ("table", "sink") and e[2] < 1.2]
    n_small = int(rng.integers(config.min_small, config.max_small + 1))
    smalls = [(str(c), None) for c in _class_draw(rng, SMALL, n_small, config.benchbot_class_share)]
    if config.cluster_share > 0:                  # no extra draw at share 0: version 5's layouts stay
        into = rng.random(len(smalls)) < config.cluster_share
        members = [c for (c, _), k in zip(smalls, into) if k]
        smalls = [item for item, k in zip(smalls, into) if not k]
        n_clusters = int(rng.integers(config.clusters[0], config.clusters[1] + 1))
        for chunk in np.array_split(np.array(members, dtype=object), min(n_clusters, max(len(members), 1))):
            z0, a_lo, a_hi = cluster_area()
            for cls in chunk:                     # what does not fit is spread as in version 5
                ext, group = _extent_draw(rng, str(cls), config)
                if not place(str(cls), ext, z0, a_lo, a_hi, group=group, pad=config.cluster_gap):
                    smalls.append((str(cls), (ext, group)))
    for cls, box in raised + smalls:              # box: (extent, group), or None to draw one now
        ext, group = _extent_draw(rng, cls, config) if box is None else box
        r = rng.random()
        if tops and cls in TABLETOP and r < 0.5:
            c, e = tops[int(rng.integers(len(tops)))]
            place(cls, ext, c[2] + e[2] / 2, c[:2] - e[:2] / 2, c[:2] + e[:2] / 2, group=group)
        elif r < 0.5 + config.floating_share or cls in RAISED:
            along_wall(cls, ext, float(rng.choice([0.45, 0.75, 0.9, 1.2, 1.5])), group)
        else:
            place(cls, ext, 0.0, lo + 0.05, hi - 0.05, group=group)
    yaw = rng.uniform(-np.pi, np.pi)
    start_pose = np.eye(4)
    start_pose[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    start_pose[:2, 3] = start
    env = Environment("random", seed, {"name": "random", "variant": seed, "description": "semmap random room",
                                       "object_labels": list(DEFAULT_CLASS_LIST[:-1])})
    n = len(classes)
    return GroundTruthMap(env, DEFAULT_CLASS_LIST, {}, tuple(classes), np.array(centroids).reshape(n, 3),
                          np.array(extents).reshape(n, 3), np.array(groups, bool).reshape(n),
                          tuple(f"random_{seed}_{i}_{c.replace(' ', '_')}" for i, c in enumerate(classes)),
                          start_pose, None)


@dataclass(frozen=True)
class ChangePairConfig:
    """How the two visits of a random change pair differ (``scene.visit`` 1 and 2 of one random room).

    The pair is drawn from the room's layout: a share of its labelled objects is there on the first visit only
    (``removed``), a share on the second only (``added``), a share stands somewhere else on the second (``moved``:
    BenchBot scores it as one removed and one added object). Objects that others stand on never change, so no
    change leaves an object floating.
    """

    #: Shares of the room's labelled objects that are there on the first visit only, on the second only, and
    #: somewhere else on the second (each rounded up or down at random to a whole count).
    removed_share: float = 0.2
    added_share: float = 0.2
    moved_share: float = 0.1
    #: How far a moved object goes, metres (along the floor, or within the top it stands on).
    move_distance: tuple[float, float] = (0.3, 1.2)

    def __post_init__(self) -> None:
        object.__setattr__(self, "move_distance", tuple(self.move_distance))
        shares = (self.removed_share, self.added_share, self.moved_share)
        if min(shares) < 0 or sum(shares) > 1:
            raise ValueError(f"scene.pair: the removed, added and moved shares must be >= 0 and sum to at most 1, "
                             f"got {shares}")
        if not 0 < self.move_distance[0] <= self.move_distance[1]:
            raise ValueError(f"scene.pair.move_distance must be [min, max] with 0 < min <= max, got "
                             f"{list(self.move_distance)}")


def _supports(gt: GroundTruthMap) -> np.ndarray:
    """``below[i]``: the index of the object ``i`` stands on (its bottom on that object's top, its centre over
    that object's footprint), or -1."""
    lo, hi = gt.centroids - gt.extents / 2, gt.centroids + gt.extents / 2
    below = np.full(len(gt), -1)
    for i in range(len(gt)):
        on = (np.abs(hi[:, 2] - lo[i, 2]) < 1e-6) & np.all((gt.centroids[i, :2] >= lo[:, :2])
                                                           & (gt.centroids[i, :2] <= hi[:, :2]), axis=1)
        on[i] = False
        if on.any():
            below[i] = int(np.flatnonzero(on)[0])
    return below


def change_pair(gt: GroundTruthMap, seed: int, config: ChangePairConfig | None = None
                ) -> tuple[GroundTruthMap, GroundTruthMap]:
    """The two visits of a change pair drawn from the random room ``gt`` (``seed`` draws the changes), as ground
    truths of one environment, ``random_pair_<seed>``, variants 1 and 2."""
    config = config or ChangePairConfig()
    rng = np.random.default_rng([seed, 2000])
    n = len(gt)
    below = _supports(gt)
    fixed = np.zeros(n, bool)
    fixed[below[below >= 0]] = True              # something stands on it
    movable = rng.permutation(np.flatnonzero(~fixed))
    counts = np.floor(np.array([config.removed_share, config.added_share, config.moved_share]) * n
                      + rng.random(3)).astype(int)
    removed = movable[:counts[0]]
    added = movable[counts[0]:counts[0] + counts[1]]
    moved = movable[counts[0] + counts[1]:counts[0] + counts[1] + counts[2]]
    centroids = gt.centroids.copy()
    lo, hi = gt.centroids - gt.extents / 2, gt.centroids + gt.extents / 2
    room_lo, room_hi = lo[:, :2].min(0), hi[:, :2].max(0)
    present = np.ones(n, bool)
    present[removed] = False                      # the second visit's boxes others must keep clear of
    moves = []
    for i in moved:
        area_lo, area_hi = (lo[below[i], :2], hi[below[i], :2]) if below[i] >= 0 else (room_lo, room_hi)
        others = [(lo[j], hi[j]) for j in np.flatnonzero(present) if j != i]
        for _ in range(40):
            angle = rng.uniform(-np.pi, np.pi)
            step = rng.uniform(*config.move_distance) * np.array([np.cos(angle), np.sin(angle)])
            xy = gt.centroids[i, :2] + step
            b_lo = np.r_[xy - gt.extents[i, :2] / 2, lo[i, 2]]
            b_hi = np.r_[xy + gt.extents[i, :2] / 2, hi[i, 2]]
            if np.all(b_lo[:2] >= area_lo) and np.all(b_hi[:2] <= area_hi) and _free(b_lo, b_hi, others, 0.05):
                centroids[i, :2] = xy
                lo[i], hi[i] = b_lo, b_hi
                moves.append(i)
                break
    first = np.ones(n, bool)
    first[added] = False
    second = np.ones(n, bool)
    second[removed] = False
    name = f"random_pair_{seed}"

    def visit(variant: int, keep: np.ndarray, boxes: np.ndarray) -> GroundTruthMap:
        env = Environment(name, variant, {**gt.environment.details, "name": name, "variant": variant,
                                          "description": f"semmap random change pair, visit {variant}"})
        ids = tuple(f"{name}_{i}_{gt.classes[i].replace(' ', '_')}" + ("_moved" if variant == 2 and i in moves
                                                                          else "") for i in np.flatnonzero(keep))
        return GroundTruthMap(env, gt.class_list, dict(gt.synonyms), tuple(np.array(gt.classes, object)[keep]),
                              boxes[keep], gt.extents[keep], gt.isgroup[keep], ids, gt.start_pose, None)

    return visit(1, first, gt.centroids), visit(2, second, centroids)
