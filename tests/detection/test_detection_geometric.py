"""The geometric detector: structure removal, clusters and cuboids, support cuts, labels and the bundled weights."""

from __future__ import annotations


import numpy as np
import pytest

from semmap.detection import DetectorConfig
from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES
from semmap.detection.geometric import (ABOVE, BELOW, CLASSIFIER_LABELS, FEATURE_NAMES, WHOLE, GeometricClassifier,
                                        GeometricDetector, Segmentation, bundled_weights_path, segment,
                                        select_candidates, split_cluster)
from semmap.mapping import MappingConfig, WorldMap
from semmap.types import Frame, Intrinsics

STEP = 0.02


def grid(a: np.ndarray, b: np.ndarray, origin, u, v) -> np.ndarray:
    """Points origin + s u + t v for s in a, t in b (a planar patch)."""
    s, t = np.meshgrid(a, b, indexing="ij")
    return np.asarray(origin) + s.reshape(-1, 1) * np.asarray(u) + t.reshape(-1, 1) * np.asarray(v)


def box_surface(lo, hi, bottom: bool = False) -> np.ndarray:
    """Points on the faces of the box ``lo``..``hi`` at 2 cm spacing (all but the bottom face)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    xs, ys, zs = (np.linspace(lo[i], hi[i], max(int(round((hi[i] - lo[i]) / STEP)) + 1, 2)) for i in range(3))
    faces = [grid(xs - lo[0], ys - lo[1], [lo[0], lo[1], hi[2]], [1, 0, 0], [0, 1, 0])]
    if bottom:
        faces.append(grid(xs - lo[0], ys - lo[1], [lo[0], lo[1], lo[2]], [1, 0, 0], [0, 1, 0]))
    for x in (lo[0], hi[0]):
        faces.append(grid(ys - lo[1], zs - lo[2], [x, lo[1], lo[2]], [0, 1, 0], [0, 0, 1]))
    for y in (lo[1], hi[1]):
        faces.append(grid(xs - lo[0], zs - lo[2], [lo[0], y, lo[2]], [1, 0, 0], [0, 0, 1]))
    return np.unique(np.round(np.vstack(faces), 6), axis=0)


def room_with_box(box_lo=(0.2, 0.1, 0.0), box_hi=(0.8, 0.5, 0.5), seed: int = 0):
    """A 4 x 4 m floor with two 2.5 m walls (x = -2, y = -2) and one box standing on the floor."""
    rng = np.random.default_rng(seed)
    axis = np.arange(0.0, 4.0, STEP)
    height = np.arange(0.0, 2.5, STEP)
    floor = grid(axis, axis, [-2, -2, 0], [1, 0, 0], [0, 1, 0])
    wall_x = grid(axis, height, [-2, -2, 0], [0, 1, 0], [0, 0, 1])
    wall_y = grid(axis, height, [-2, -2, 0], [1, 0, 0], [0, 0, 1])
    box = box_surface(box_lo, box_hi)
    points = np.vstack([floor, wall_x, wall_y, box])
    points = points + rng.normal(0.0, 0.002, points.shape)
    colors = np.full(points.shape, 0.6)
    colors[-len(box):] = [0.7, 0.2, 0.1]
    return points, colors, len(box)


class FakeWorld:
    """What a detector reads from a ``WorldMap``: ``points()``, ``budgeted_points()`` and ``config``."""

    def __init__(self, points: np.ndarray, colors: np.ndarray):
        self._points, self._colors = points, colors
        self.config = MappingConfig()

    def points(self):
        return self._points, self._colors

    def budgeted_points(self, seed=0):
        return self._points, self._colors


@pytest.fixture(scope="module")
def room():
    return room_with_box()


@pytest.fixture(scope="module")
def detector() -> GeometricDetector:
    return GeometricDetector(DetectorConfig(name="geometric"))


def test_floor_and_walls_are_found_as_structure_and_removed(room):
    points, colors, n_box = room
    seg = segment(points, colors, 30, 1.0)
    kinds = sorted(p.kind for p in seg.structure.planes if p.kind != "other")
    assert kinds.count("floor") == 1 and kinds.count("wall") >= 2
    assert abs(seg.structure.floor_z) < 0.01
    removed = ~seg.structure.keep
    # Every floor and wall point goes; almost all of the box stays (only its foot, within the floor band).
    assert removed[:-n_box].all()
    assert removed[-n_box:].mean() < 0.1


def test_a_box_on_the_floor_becomes_one_cuboid_matching_its_extent(room, detector):
    points, colors, _ = room
    seg = segment(points, colors, 30, 1.0)
    assert np.sum(seg.role == WHOLE) == 1
    whole = np.flatnonzero(seg.role == WHOLE)[0]
    np.testing.assert_allclose(seg.extents[whole], [0.6, 0.4, 0.5], atol=0.03)
    np.testing.assert_allclose(seg.centroids[whole], [0.5, 0.3, 0.25], atol=0.03)
    omap = detector.detect(FakeWorld(points, colors))
    assert len(omap) == 1
    np.testing.assert_allclose(omap.extents[0], [0.6, 0.4, 0.5], atol=0.03)
    np.testing.assert_allclose(omap.centroids[0], [0.5, 0.3, 0.25], atol=0.03)


def test_label_probs_rows_are_valid_distributions_over_the_class_list(room, detector):
    omap = detector.detect(FakeWorld(*room[:2]))
    assert omap.class_list == CLASS_LIST
    assert np.all(omap.label_probs >= 0)
    assert np.all(omap.label_probs.sum(1) <= 1 + 1e-9)
    assert np.all(omap.label_probs[:, CLASS_LIST.index("background")] == 0)


def test_class_restriction_to_chair_leaves_only_chair_mass(room):
    omap = GeometricDetector(DetectorConfig(name="geometric", classes=["chair"])).detect(FakeWorld(*room[:2]))
    assert len(omap) == 1
    chair = CLASS_LIST.index("chair")
    others = np.delete(omap.label_probs, chair, axis=1)
    assert np.all(others == 0)
    assert omap.label_probs[0, chair] > 0


def test_bundled_weights_load_and_give_calibrated_31_label_probabilities():
    path = bundled_weights_path()
    assert path.exists() and path.stat().st_size < 1_000_000
    clf = GeometricClassifier.load()
    assert clf.temperature > 0
    x = np.random.default_rng(0).normal(size=(4, len(FEATURE_NAMES))) * clf.std + clf.mean
    probs = clf.probabilities(x)
    assert probs.shape == (4, len(CLASSIFIER_LABELS))
    np.testing.assert_allclose(probs.sum(1), 1.0)
    assert CLASSIFIER_LABELS[:-1] == OBJECT_CLASSES


def test_weights_path_in_the_config_overrides_the_bundled_weights(room, tmp_path):
    """A copy of the weights whose last bias favours "not an object" hugely leaves almost no object mass."""
    with np.load(bundled_weights_path()) as data:
        arrays = dict(data)
    last = int(arrays["n_layers"]) - 1
    arrays[f"b{last}"] = arrays[f"b{last}"].copy()
    arrays[f"b{last}"][-1] += 1000.0
    path = tmp_path / "nothing.npz"
    np.savez(path, **arrays)
    omap = GeometricDetector(DetectorConfig(name="geometric", weights=str(path))).detect(FakeWorld(*room[:2]))
    assert len(omap) == 1 and omap.label_probs.sum() < 1e-6
    bundled = GeometricDetector(DetectorConfig(name="geometric")).detect(FakeWorld(*room[:2]))
    assert bundled.label_probs.sum() > 1e-3


def test_an_empty_world_map_gives_an_empty_object_map(detector):
    omap = detector.detect(WorldMap(MappingConfig()))
    assert len(omap) == 0 and omap.class_list == CLASS_LIST


def test_a_real_world_map_of_a_bare_floor_gives_no_objects(detector):
    """Two frames of a flat floor seen from 1.5 m above, fused into a WorldMap: all floor, nothing else."""
    k = Intrinsics(100.0, 100.0, 63.5, 47.5, 128, 96)
    world = WorldMap(MappingConfig(stride=1))
    for i, dx in enumerate((0.0, 0.3)):
        pose = np.array([[1.0, 0, 0, dx], [0, -1, 0, 0], [0, 0, -1, 1.5], [0, 0, 0, 1]])
        rgb = np.random.default_rng(i).integers(0, 256, (96, 128, 3), dtype=np.uint8)
        world.integrate(Frame(i, float(i), rgb, np.full((96, 128), 1.5, np.float32), k, pose_gt=pose), pose)
    assert len(world.points()[0]) > 5000
    assert len(detector.detect(world)) == 0


def table_with_cup():
    """A 1.0 x 0.6 m table (top 0.72-0.75 m, four legs) with a cup (8 x 8 x 10 cm) standing on its top."""
    parts = [box_surface([0, 0, 0.72], [1.0, 0.6, 0.75], bottom=True)]
    for x in (0.0, 0.94):
        for y in (0.0, 0.54):
            parts.append(box_surface([x, y, 0.0], [x + 0.06, y + 0.06, 0.72]))
    cup = box_surface([0.40, 0.20, 0.75], [0.48, 0.28, 0.85])
    return np.vstack(parts + [cup]), len(cup)


def test_a_cup_on_a_table_is_cut_off_above_the_table_top():
    points, n_cup = table_with_cup()
    split = split_cluster(points, 30)
    assert split is not None
    cut, below, parts = split
    assert 0.74 <= cut <= 0.79
    assert len(parts) == 1
    cup = points[parts[0]]
    assert cup[:, 2].max() == pytest.approx(0.85)
    assert np.all((cup[:, 0] >= 0.39) & (cup[:, 0] <= 0.49))
    assert len(parts[0]) + len(below) == len(points)
    assert len(parts[0]) >= 0.7 * n_cup


def test_a_plain_box_is_not_cut():
    assert split_cluster(box_surface([0, 0, 0], [0.6, 0.4, 0.5]), 30) is None


def test_parts_replace_the_whole_cluster_only_when_a_part_above_is_an_object():
    # Cluster 0 split into a below part (1) and two above parts (2, 3); cluster 4 did not split.
    seg = Segmentation(None, (None,) * 5, np.zeros((5, 3)), np.ones((5, 3)), np.zeros((5, len(FEATURE_NAMES))),
                       np.array([0, 0, 0, 0, 4]), np.array([WHOLE, BELOW, ABOVE, ABOVE, WHOLE]))
    assert select_candidates(seg, np.array([0.9, 0.2, 0.1, 0.7, 0.5])).tolist() == [1, 2, 3, 4]
    assert select_candidates(seg, np.array([0.9, 0.8, 0.1, 0.3, 0.5])).tolist() == [0, 4]
