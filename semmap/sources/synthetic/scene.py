"""Triangle-mesh scenes laid out from a ground-truth object map: the synthetic twins of BenchBot scenes.

Every labelled object of the map becomes a procedural mesh of its class fitted inside its cuboid
(``semmap.sources.synthetic.shapes``). Around them semmap adds what a real room has and the map does not
list, so that detectors meet hard negatives and registration has structure to use:

- a room shell (floor, four walls, optional ceiling) enclosing the objects and the robot's paths, with
  doorways that open into shallow alcoves;
- unlabelled supports under objects that rest on nothing in the map (a toaster at counter height gets a
  counter, a book at shelf height a shelf); objects high up near a wall (a tv or clock) may hang on the wall;
- unlabelled clutter (doors, rugs, shelves, boxes) in free floor space, away from the robot's paths.

Instance ids: GT object ``i`` has instance id ``i + 1``; supports and clutter follow; 0 is the room shell
and empty space. Class ids: ``DEFAULT_CLASS_LIST.index(name) + 1`` for labelled objects, 0 for everything
unlabelled.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from semmap.io.benchbot import DEFAULT_CLASS_LIST, ClassVocabulary
from semmap.sources.synthetic.shapes import CLUTTER_KINDS, clutter_mesh, object_mesh, support_mesh
from semmap.sources.synthetic.shapes.primitives import Mesh
from semmap.types import GroundTruthMap

log = logging.getLogger(__name__)

KIND_OBJECT, KIND_SUPPORT, KIND_CLUTTER = "object", "support", "clutter"
#: Classes that may hang on a wall instead of standing on a support.
WALL_MOUNTABLE = ("tv", "clock")


@dataclass(frozen=True)
class SceneConfig:
    """How a twin scene is dressed around its ground-truth objects."""

    #: Free floor kept between the outermost object or path point and each wall, metres.
    wall_margin: float = 0.8
    #: Wall height, metres.
    wall_height: float = 2.6
    #: Close the room with a ceiling (a ray that leaves the room then returns depth 0).
    ceiling: bool = True
    #: Doorways cut into the walls (each opens into an alcove 1 m deep).
    doorways: int = 2
    #: An object whose bottom is this high above the floor and above any other object rests on nothing.
    floating_height: float = 0.05
    #: Unlabelled clutter items placed in free floor space (per 10 m^2 of floor).
    clutter_per_10m2: float = 1.5
    #: Clutter keeps this far from the robot's paths and from labelled objects, metres.
    clutter_clearance: float = 0.5


@dataclass(frozen=True)
class SceneObject:
    """One mesh of the scene with what the renderer's masks say about it."""

    instance_id: int
    kind: str
    class_name: str | None
    gt_index: int | None
    centroid: np.ndarray
    extent: np.ndarray
    mesh: Mesh

    @property
    def class_id(self) -> int:
        """Mask class id: 1 + index in the default class list, 0 if unlabelled."""
        return 0 if self.class_name is None else DEFAULT_CLASS_LIST.index(self.class_name) + 1


@dataclass(frozen=True)
class Scene:
    """A renderable scene: the room shell, labelled objects, supports and clutter, with its ground truth."""

    name: str
    ground_truth: GroundTruthMap
    shell: Mesh
    objects: tuple[SceneObject, ...]
    room_min: np.ndarray
    room_max: np.ndarray
    seed: int
    config: SceneConfig = field(default_factory=SceneConfig)


def build_scene(gt: GroundTruthMap, seed: int = 0, config: SceneConfig | None = None, name: str | None = None,
                keep_free: np.ndarray | None = None) -> Scene:
    """Dress ``gt`` into a mesh scene. ``keep_free`` (N, 2) are xy points (robot paths) clutter must avoid."""
    config = config or SceneConfig()
    rng = np.random.default_rng(seed)
    keep_free = np.zeros((0, 2)) if keep_free is None else np.asarray(keep_free, float).reshape(-1, 2)
    lo, hi = room_bounds(gt, config.wall_margin)
    objects: list[SceneObject] = []
    for i in range(len(gt)):
        facing = object_facing(gt.classes[i], gt.extents[i], gt.centroids[i, :2], (lo + hi) / 2)
        mesh = object_mesh(gt.classes[i], gt.extents[i], rng, facing=facing, isgroup=bool(gt.isgroup[i]))
        objects.append(SceneObject(i + 1, KIND_OBJECT, _canonical(gt.classes[i], gt), i, gt.centroids[i],
                                   gt.extents[i], mesh.transformed(_translation(gt.centroids[i]))))
    for centroid, extent, kind in _supports(gt, lo, hi, config, rng):
        objects.append(_unlabelled(len(objects) + 1, KIND_SUPPORT, kind, centroid, extent, lo, hi, rng))
    clutter_rng = np.random.default_rng([seed, 1])  # its own stream: a scene with and without clutter agree
    for centroid, extent, kind in _clutter(objects, lo, hi, keep_free, config, clutter_rng):
        objects.append(_unlabelled(len(objects) + 1, KIND_CLUTTER, kind, centroid, extent, lo, hi, clutter_rng))
    shell = room_shell(lo, hi, config, np.random.default_rng([seed, 2]))
    log.debug("scene %s: %d labelled objects, %d supports, %d clutter", name, len(gt),
              sum(o.kind == KIND_SUPPORT for o in objects), sum(o.kind == KIND_CLUTTER for o in objects))
    return Scene(name or gt.environment.key, gt, shell, tuple(objects), lo, hi, seed, config)


def _canonical(name: str, gt: GroundTruthMap) -> str | None:
    """The default-class-list name for a GT class (through the GT's synonyms), None if it has none."""
    index = ClassVocabulary(DEFAULT_CLASS_LIST, gt.synonyms).lookup(name)
    return None if index is None or DEFAULT_CLASS_LIST[index] == "background" else DEFAULT_CLASS_LIST[index]


def _translation(t: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = t
    return pose


#: Classes whose front is on a long side of their footprint (a tv's screen, a couch's seat) ...
FRONT_ON_THIN = ("tv", "couch", "person", "keyboard", "laptop", "refrigerator", "oven", "microwave", "sink",
                 "toaster", "clock")
#: ... and those whose front is on a short side (a bed's foot, a toilet's bowl).
FRONT_ON_LONG = ("bed", "toilet")


def object_facing(cls: str, extent: np.ndarray, xy: np.ndarray, centre: np.ndarray) -> int:
    """The facing of a labelled object: its front on the side its class has it, turned towards the room."""
    axis = None
    if extent[0] != extent[1] and cls in FRONT_ON_THIN + FRONT_ON_LONG:
        thin = 0 if extent[0] < extent[1] else 1
        axis = thin if cls in FRONT_ON_THIN else 1 - thin
    if axis is None:
        return _facing_towards(xy, centre)
    towards = centre[axis] - xy[axis] >= 0
    return (0 if towards else 2) if axis == 0 else (1 if towards else 3)


def _facing_towards(xy: np.ndarray, target: np.ndarray) -> int:
    """The facing (0:+x, 1:+y, 2:-x, 3:-y) whose direction points most towards ``target``."""
    d = target - xy
    if abs(d[0]) >= abs(d[1]):
        return 0 if d[0] >= 0 else 2
    return 1 if d[1] >= 0 else 3


def room_bounds(gt: GroundTruthMap, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The xy rectangle enclosing every object footprint, the start pose and the GT trajectory, plus ``margin``."""
    pts = [np.zeros((0, 2))]
    if len(gt):
        pts += [gt.centroids[:, :2] - gt.extents[:, :2] / 2, gt.centroids[:, :2] + gt.extents[:, :2] / 2]
    if gt.start_pose is not None:
        pts.append(gt.start_pose[None, :2, 3])
    if gt.trajectory_poses is not None:
        pts.append(gt.trajectory_poses[:, :2, 3])
    allpts = np.concatenate(pts)
    if not len(allpts):
        allpts = np.zeros((1, 2))
    return allpts.min(axis=0) - margin, allpts.max(axis=0) + margin


def _boxes_overlap(c_a, e_a, c_b, e_b, pad: float = 0.0) -> bool:
    return bool(np.all(np.abs(np.asarray(c_a) - np.asarray(c_b)) < (np.asarray(e_a) + np.asarray(e_b)) / 2 + pad))


def floating_objects(gt: GroundTruthMap, height: float = 0.05) -> np.ndarray:
    """Indices of objects whose bottom is above the floor with no other object's top just below them."""
    bottom = gt.centroids[:, 2] - gt.extents[:, 2] / 2
    top = gt.centroids[:, 2] + gt.extents[:, 2] / 2
    out = []
    for i in np.flatnonzero(bottom > height):
        inside_xy = np.all(np.abs(gt.centroids[:, :2] - gt.centroids[i, :2]) < gt.extents[:, :2] / 2 + 0.02, axis=1)
        below = inside_xy & (np.abs(top - bottom[i]) < 0.06) & (np.arange(len(gt)) != i)
        if not below.any():
            out.append(i)
    return np.array(out, dtype=int)


def _supports(gt: GroundTruthMap, lo: np.ndarray, hi: np.ndarray, config: SceneConfig, rng: np.random.Generator):
    """Unlabelled supports (counter, shelf, cabinet, nightstand) under floating objects, grouped by height."""
    floating = floating_objects(gt, config.floating_height)
    bottom = gt.centroids[:, 2] - gt.extents[:, 2] / 2
    pending = [int(i) for i in floating]
    while pending:
        i = pending.pop(0)
        near_wall = min(np.min(gt.centroids[i, :2] - lo), np.min(hi - gt.centroids[i, :2])) < 0.35
        if gt.classes[i] in WALL_MOUNTABLE and bottom[i] > 1.0 and near_wall:
            continue
        group = [i] + [j for j in pending if abs(bottom[j] - bottom[i]) < 0.02
                       and np.all(np.abs(gt.centroids[j, :2] - gt.centroids[i, :2]) < 0.8)]
        pad = rng.uniform(0.05, 0.25, size=2)
        height = float(bottom[group].min())
        for members in (group, [i]):  # one support for the group, or for i alone if another object is between
            g_lo = np.min(gt.centroids[members, :2] - gt.extents[members, :2] / 2, axis=0)
            g_hi = np.max(gt.centroids[members, :2] + gt.extents[members, :2] / 2, axis=0)
            base = _support_base(g_lo, g_hi, height, gt, members)
            s_lo, s_hi = _carve(g_lo - pad, g_hi + pad, base, height, gt, members)
            centres = gt.centroids[members, :2]
            if np.all((centres >= s_lo) & (centres <= s_hi)):
                break
        pending = [j for j in pending if j not in members]
        rise = height - base
        kind = "shelf" if rise > 1.0 else "counter" if rise > 0.7 else str(rng.choice(["cabinet", "nightstand"]))
        yield np.r_[(s_lo + s_hi) / 2, (base + height) / 2], np.r_[s_hi - s_lo, rise], kind


def _support_base(g_lo, g_hi, height: float, gt: GroundTruthMap, members: list[int]) -> float:
    """Where a support under ``members`` stands: the highest top of another object below them, or the floor."""
    top = gt.centroids[:, 2] + gt.extents[:, 2] / 2
    o_lo, o_hi = gt.centroids[:, :2] - gt.extents[:, :2] / 2, gt.centroids[:, :2] + gt.extents[:, :2] / 2
    under = np.all((o_lo < g_hi) & (o_hi > g_lo), axis=1) & (top <= height + 0.005)
    under[members] = False
    return float(max(top[under].max(), 0.0)) if under.any() else 0.0


def _carve(s_lo: np.ndarray, s_hi: np.ndarray, base: float, height: float, gt: GroundTruthMap, group: list[int]):
    """Cut a support footprint (standing from ``base`` to ``height``) back until it cuts no other object.

    Each cut takes the side that keeps the most area while the group's centres stay on the support.
    """
    centres = gt.centroids[group, :2]
    bottom = gt.centroids[:, 2] - gt.extents[:, 2] / 2
    top = gt.centroids[:, 2] + gt.extents[:, 2] / 2
    for j in range(len(gt)):
        if j in group or bottom[j] >= height - 0.005 or top[j] <= base + 0.005:
            continue
        o_lo, o_hi = gt.centroids[j, :2] - gt.extents[j, :2] / 2, gt.centroids[j, :2] + gt.extents[j, :2] / 2
        if np.any(s_hi <= o_lo + 0.005) or np.any(s_lo >= o_hi - 0.005):
            continue
        options = []
        for a in (0, 1):
            lo_cut, hi_cut = s_lo.copy(), s_hi.copy()
            hi_cut[a] = o_lo[a]
            lo_cut[a] = o_hi[a]
            for c_lo, c_hi in ((s_lo, hi_cut), (lo_cut, s_hi)):
                if np.all(c_hi > c_lo):
                    keeps = bool(np.all((centres >= c_lo) & (centres <= c_hi)))
                    options.append((keeps, float(np.prod(c_hi - c_lo)), c_lo, c_hi))
        if options:
            _, _, s_lo, s_hi = max(options, key=lambda t: (t[0], t[1]))
    return s_lo, s_hi


def _clutter(objects, lo, hi, keep_free, config: SceneConfig, rng: np.random.Generator):
    """Unlabelled clutter in free floor space; rejection-sampled so it blocks no path and cuts no object."""
    area = float(np.prod(hi - lo))
    n = int(round(config.clutter_per_10m2 * area / 10.0))
    placed = [(o.centroid, o.extent) for o in objects]
    sizes = {"door": (0.9, 0.05, 2.0), "rug": (1.6, 1.1, 0.01), "shelf": (0.9, 0.35, 1.6), "box": (0.5, 0.4, 0.4)}
    for _ in range(n):
        kind = str(rng.choice(CLUTTER_KINDS))
        for _attempt in range(30):
            ext = np.array(sizes[kind]) * rng.uniform(0.7, 1.2, size=3)
            if kind in ("door", "shelf"):  # against a wall, thin side towards it
                wall = int(rng.integers(4))
                along = rng.uniform(0, 1)
                if wall in (0, 2):
                    ext = ext[[1, 0, 2]]
                    x = lo[0] + ext[0] / 2 + 0.01 if wall == 0 else hi[0] - ext[0] / 2 - 0.01
                    y = lo[1] + ext[1] / 2 + along * (hi[1] - lo[1] - ext[1])
                else:
                    y = lo[1] + ext[1] / 2 + 0.01 if wall == 1 else hi[1] - ext[1] / 2 - 0.01
                    x = lo[0] + ext[0] / 2 + along * (hi[0] - lo[0] - ext[0])
                xy = np.array([x, y])
            else:
                xy = rng.uniform(lo + ext[:2] / 2 + 0.05, hi - ext[:2] / 2 - 0.05)
            centre = np.r_[xy, ext[2] / 2]
            pad = config.clutter_clearance
            if len(keep_free) and kind != "rug" and np.any(
                    np.all(np.abs(keep_free - xy) < ext[:2] / 2 + pad, axis=1)):
                continue
            if any(_boxes_overlap(centre, ext, c, e, 0.1 if kind != "rug" else 0.0) for c, e in placed):
                continue
            placed.append((centre, ext))
            yield centre, ext, kind
            break


def _unlabelled(instance_id, kind, shape_kind, centroid, extent, lo, hi, rng) -> SceneObject:
    facing = _facing_towards(np.asarray(centroid[:2]), (lo + hi) / 2)
    build = support_mesh if kind == KIND_SUPPORT else clutter_mesh
    mesh = build(shape_kind, extent, rng, facing=facing).transformed(_translation(np.asarray(centroid)))
    return SceneObject(instance_id, kind, None, None, np.asarray(centroid, float), np.asarray(extent, float), mesh)


def _quad_box(lo3, hi3, color) -> Mesh:
    """An axis-aligned box as 12 triangles of one colour (walls, floor, ceiling, alcoves)."""
    (x0, y0, z0), (x1, y1, z1) = lo3, hi3
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    t = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], np.int32)
    return Mesh(v, t, np.tile(np.asarray(color, np.float32), (12, 1)))


def room_shell(lo: np.ndarray, hi: np.ndarray, config: SceneConfig, rng: np.random.Generator) -> Mesh:
    """Floor, four walls with doorways into alcoves, and optionally a ceiling, around ``lo..hi``."""
    h, th = config.wall_height, 0.1
    wall_c = np.clip(rng.uniform(0.6, 0.9, 3) * rng.uniform(0.9, 1.0), 0, 1)
    floor_c = np.clip(rng.uniform(0.3, 0.6) * np.array([1.0, 0.8, 0.6]) + rng.normal(0, 0.03, 3), 0, 1)
    parts = [_quad_box((lo[0] - th, lo[1] - th, -th), (hi[0] + th, hi[1] + th, 0.0), floor_c)]
    if config.ceiling:
        parts.append(_quad_box((lo[0] - th, lo[1] - th, h), (hi[0] + th, hi[1] + th, h + th), wall_c * 0.95))
    doors = {int(w) for w in rng.choice(4, size=min(config.doorways, 4), replace=False)}
    for wall in range(4):
        axis = 1 if wall in (0, 2) else 0          # walls 0/2 at x = lo/hi run along y; 1/3 at y = lo/hi along x
        a0, a1 = lo[axis], hi[axis]
        gap = None
        if wall in doors and a1 - a0 > 2.0:
            w = rng.uniform(0.8, 1.0)
            start = rng.uniform(a0 + 0.3, a1 - 0.3 - w)
            gap = (start, start + w)
        color = np.clip(wall_c + rng.normal(0, 0.03, 3), 0, 1)
        fixed = {0: (lo[0] - th, lo[0]), 2: (hi[0], hi[0] + th), 1: (lo[1] - th, lo[1]), 3: (hi[1], hi[1] + th)}[wall]
        pieces = [(a0 - th, a1 + th)] if gap is None else [(a0 - th, gap[0]), (gap[1], a1 + th)]
        for p0, p1 in pieces:
            parts.append(_wall_piece(axis, fixed, (p0, p1), 0.0, h, color))
        if gap is not None:  # lintel above the doorway, then the alcove behind it
            g0, g1 = gap
            door_h = 2.05
            parts.append(_wall_piece(axis, fixed, gap, door_h, h, color))
            outward = wall in (0, 1)
            alcove = (fixed[0] - 1.0, fixed[0]) if outward else (fixed[1], fixed[1] + 1.0)
            back = (alcove[0] - th, alcove[0]) if outward else (alcove[1], alcove[1] + th)
            parts.append(_wall_piece(axis, back, (g0 - th, g1 + th), 0.0, door_h, color * 0.9))
            for side in ((g0 - th, g0), (g1, g1 + th)):
                parts.append(_wall_piece(axis, alcove, side, 0.0, door_h, color * 0.9))
            parts.append(_wall_piece(axis, alcove, gap, -th, 0.0, floor_c))
            parts.append(_wall_piece(axis, alcove, gap, door_h, door_h + th, color * 0.9))
    return Mesh.merge(parts)


def _wall_piece(axis: int, fixed: tuple[float, float], span: tuple[float, float], z0: float, z1: float, color):
    """A box whose extent is ``fixed`` across the wall, ``span`` along it (``axis``) and z0..z1 in height."""
    if axis == 1:
        return _quad_box((fixed[0], span[0], z0), (fixed[1], span[1], z1), color)
    return _quad_box((span[0], fixed[0], z0), (span[1], fixed[1], z1), color)
