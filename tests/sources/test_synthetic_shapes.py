"""Procedural meshes fill their ground-truth cuboid exactly, face the way asked, look different per seed."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from semmap.io.benchbot import DEFAULT_CLASS_LIST
from semmap.sources.synthetic.shapes import (CLASSES, CLUTTER_KINDS, SUPPORT_KINDS, clutter_mesh, object_mesh,
                                             support_mesh)
from semmap.sources.synthetic.shapes.primitives import Mesh
from semmap.sources.synthetic.shapes.sizes import typical_extent

#: Extents from a 1.6 cm cube to a 2.3 m bed, flat, thin and long ones included.
ODD_EXTENTS = {
    "tiny": (0.016, 0.016, 0.016),
    "fork": (0.016, 0.18, 0.016),
    "spoon_upright": (0.084, 0.121, 0.262),
    "thin_tv": (1.0, 0.1, 0.6),
    "keyboard": (0.45, 0.15, 0.03),
    "bed": (2.3, 2.0, 0.8),
    "tall": (0.6, 0.7, 2.3),
    "long_flat": (0.1, 2.3, 0.05),
}
SEEDS = (0, 1, 2)
BUILDERS = ([("object", c) for c in CLASSES] + [("support", k) for k in SUPPORT_KINDS]
            + [("clutter", k) for k in CLUTTER_KINDS])


def build(family: str, name: str, extent, seed: int = 0, facing: int = 0, isgroup: bool = False) -> Mesh:
    rng = np.random.default_rng(seed)
    if family == "object":
        return object_mesh(name, extent, rng, facing, isgroup)
    return (support_mesh if family == "support" else clutter_mesh)(name, extent, rng, facing)


def assert_fills(mesh: Mesh, extent) -> None:
    half = np.asarray(extent) / 2
    lo, hi = mesh.bounds()
    np.testing.assert_allclose(lo, -half, rtol=0, atol=1e-9)
    np.testing.assert_allclose(hi, half, rtol=0, atol=1e-9)


def parts(mesh: Mesh) -> tuple[int, np.ndarray]:
    """Number of separate parts (vertex-connected components) and the part of each vertex."""
    t = mesh.triangles
    n = len(mesh.vertices)
    graph = coo_matrix((np.ones(2 * len(t)), (np.r_[t[:, 0], t[:, 1]], np.r_[t[:, 1], t[:, 2]])), shape=(n, n))
    return connected_components(graph, directed=False)


@pytest.mark.parametrize("family, name", BUILDERS, ids=[n for _, n in BUILDERS])
@pytest.mark.parametrize("extent", list(ODD_EXTENTS.values()), ids=list(ODD_EXTENTS))
def test_every_class_and_kind_fills_its_extent_box_exactly(family, name, extent):
    for seed in SEEDS:
        assert_fills(build(family, name, extent, seed, facing=seed % 4), extent)


@pytest.mark.parametrize("name", CLASSES)
def test_groups_fill_their_extent_box_too(name):
    for extent in ((0.337, 0.339, 0.131), (0.26, 0.21, 0.305), (1.2, 0.4, 0.8)):
        for seed in SEEDS:
            assert_fills(object_mesh(name, extent, np.random.default_rng(seed), seed, isgroup=True), extent)


@pytest.mark.parametrize("family, name", BUILDERS, ids=[n for _, n in BUILDERS])
def test_every_facing_fills_the_extent_as_given_not_swapped(family, name):
    extent = (0.9, 0.4, 0.7)
    for facing in range(4):
        assert_fills(build(family, name, extent, facing=facing), extent)


@pytest.mark.parametrize("name", ["chair", "couch", "tv", "oven", "laptop", "toilet"])
def test_facing_is_a_quarter_turn_per_step_about_z(name):
    extent = (0.6, 0.6, 0.8)  # square footprint: every facing draws the same local object
    base = object_mesh(name, extent, np.random.default_rng(3), facing=0).vertices
    for facing in range(1, 4):
        a = facing * np.pi / 2
        turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        turned = object_mesh(name, extent, np.random.default_rng(3), facing=facing).vertices
        np.testing.assert_allclose(turned, base @ turn.T, atol=1e-12)


FRONTS = {0: (0, 1), 1: (1, 1), 2: (0, -1), 3: (1, -1)}


@pytest.mark.parametrize("name, extent", [("chair", (0.5, 0.5, 0.9)), ("couch", (0.9, 2.0, 0.8)),
                                          ("toilet", (0.68, 0.4, 0.8)), ("bed", (2.1, 1.6, 1.0)),
                                          ("laptop", (0.4, 0.35, 0.28))])
def test_backrest_tank_headboard_and_laptop_screen_are_at_the_rear(name, extent):
    for facing, (axis, sign) in FRONTS.items():
        for seed in SEEDS:
            v = object_mesh(name, extent, np.random.default_rng(seed), facing=facing).vertices
            top = v[v[:, 2] > extent[2] / 2 - 0.1 * extent[2]]
            assert sign * top[:, axis].mean() < 0, (facing, seed)


def test_tv_screen_faces_the_front():
    extent = (0.12, 1.2, 0.75)
    for facing, (axis, sign) in FRONTS.items():
        world = (extent[1], extent[0], extent[2]) if facing % 2 else extent
        for seed in SEEDS:
            mesh = object_mesh("tv", world, np.random.default_rng(seed), facing=facing)
            corners = mesh.vertices[mesh.triangles]
            on_front = np.all(np.isclose(sign * corners[:, :, axis], world[axis] / 2), axis=1)
            above_stand = corners[:, :, 2].mean(axis=1) > -0.3 * world[2]
            front = on_front & above_stand
            assert front.sum() >= 2 and np.all(mesh.colors[front].sum(axis=1) < 0.3), (facing, seed)


@pytest.mark.parametrize("family, name", BUILDERS, ids=[n for _, n in BUILDERS])
def test_same_seed_gives_identical_arrays_and_other_seeds_differ(family, name):
    extent = (0.5, 0.6, 0.7)
    a, b = build(family, name, extent, seed=7), build(family, name, extent, seed=7)
    for field in ("vertices", "triangles", "colors"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    others = [build(family, name, extent, seed=s) for s in (8, 9)]
    assert any(m.vertices.shape != a.vertices.shape or not np.array_equal(m.vertices, a.vertices)
               or not np.array_equal(m.colors, a.colors) for m in others)


@pytest.mark.parametrize("family, name", BUILDERS, ids=[n for _, n in BUILDERS])
def test_meshes_are_valid_light_and_several_coloured(family, name):
    for extent in ((0.016, 0.02, 0.016), (0.5, 0.6, 0.7), (2.3, 1.9, 1.0)):
        for seed in SEEDS:
            mesh = build(family, name, extent, seed)
            assert mesh.vertices.dtype == np.float64 and mesh.triangles.dtype == np.int32
            assert mesh.colors.dtype == np.float32 and mesh.colors.shape == mesh.triangles.shape
            assert np.all(np.isfinite(mesh.vertices))
            assert mesh.triangles.min() >= 0 and mesh.triangles.max() < len(mesh.vertices)
            assert 0 < len(mesh.triangles) < 5000
            assert mesh.colors.min() >= 0 and mesh.colors.max() <= 1
            assert len(np.unique(mesh.colors, axis=0)) >= 2


@pytest.mark.parametrize("family, name", BUILDERS, ids=[n for _, n in BUILDERS])
def test_every_part_is_a_closed_surface_with_outward_normals(family, name):
    for seed in SEEDS:
        mesh = build(family, name, (0.5, 0.6, 0.7), seed)
        t, v = mesh.triangles.astype(np.int64), mesh.vertices
        edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        forward = edges[:, 0] * len(v) + edges[:, 1]
        backward = edges[:, 1] * len(v) + edges[:, 0]
        assert len(np.unique(forward)) == len(forward), "an edge is used twice in the same direction"
        assert np.isin(backward, forward).all(), "a part has a hole"
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        assert np.all(np.linalg.norm(np.cross(b - a, c - a), axis=1) > 0), "degenerate triangle"
        count, part = parts(mesh)
        volume = np.bincount(part[t[:, 0]], np.einsum("ij,ij->i", a, np.cross(b, c)) / 6, count)
        assert np.all(volume > 0), "a part is wound inside out"


@pytest.mark.parametrize("extent", [(0.26, 0.21, 0.305), (0.337, 0.339, 0.131), (0.322, 0.268, 0.055)],
                         ids=["row", "stack", "flat_stack"])
def test_book_group_is_several_books_of_different_colours(extent):
    single = parts(object_mesh("book", extent, np.random.default_rng(0)))[0]
    for seed in SEEDS:
        group = object_mesh("book", extent, np.random.default_rng(seed), isgroup=True)
        assert parts(group)[0] >= 2 * single
        assert len(np.unique(group.colors, axis=0)) >= 4


def test_unknown_names_raise_value_error_naming_the_known_ones():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="unknown class 'sofa'.*couch"):
        object_mesh("sofa", (1, 1, 1), rng)
    with pytest.raises(ValueError, match="unknown support kind 'desk'.*nightstand"):
        support_mesh("desk", (1, 1, 1), rng)
    with pytest.raises(ValueError, match="unknown clutter kind 'lamp'.*rug"):
        clutter_mesh("lamp", (1, 1, 1), rng)
    with pytest.raises(ValueError, match="unknown class 'background'"):
        typical_extent("background", rng)


@pytest.mark.parametrize("extent, facing", [((1, 1), 0), ((1, 0, 1), 0), ((1, np.nan, 1), 0), ((1, 1, 1), 4)])
def test_bad_extent_or_facing_raises_value_error(extent, facing):
    with pytest.raises(ValueError):
        object_mesh("chair", extent, np.random.default_rng(0), facing)


def test_classes_are_the_rvsu_classes_without_background():
    assert CLASSES == DEFAULT_CLASS_LIST[:-1] and len(CLASSES) == 30
    assert SUPPORT_KINDS == ("counter", "shelf", "cabinet", "nightstand")
    assert CLUTTER_KINDS == ("door", "rug", "shelf", "box")


def test_typical_extents_are_plausible_and_buildable():
    rng = np.random.default_rng(0)
    for name in CLASSES:
        for _ in range(20):
            extent = typical_extent(name, rng)
            assert extent.shape == (3,) and np.all(extent > 0.005) and np.all(extent < 2.5), (name, extent)
            if name == "chair":
                assert 0.38 <= extent[2] <= 1.3   # stools and seat-height boxes, as in BenchBot's maps
            if name in ("cup", "apple", "orange", "fork", "mouse", "cell phone"):
                assert extent.max() < 0.25
            if name in ("bed", "couch", "refrigerator"):
                assert extent.max() > 1.3
        assert_fills(object_mesh(name, extent, rng), extent)
    a, b = typical_extent("tv", np.random.default_rng(5)), typical_extent("tv", np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)


def test_transformed_applies_the_rigid_transform():
    mesh = object_mesh("cup", (0.1, 0.08, 0.1), np.random.default_rng(0))
    pose = np.eye(4)
    pose[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    pose[:3, 3] = [1.0, 2.0, 0.5]
    moved = mesh.transformed(pose)
    np.testing.assert_allclose(moved.vertices, mesh.vertices @ pose[:3, :3].T + pose[:3, 3])
    lo, hi = moved.bounds()
    np.testing.assert_allclose(lo, [1 - 0.04, 2 - 0.05, 0.45], atol=1e-12)
    np.testing.assert_allclose(hi, [1 + 0.04, 2 + 0.05, 0.55], atol=1e-12)
    np.testing.assert_array_equal(moved.triangles, mesh.triangles)
    np.testing.assert_array_equal(moved.colors, mesh.colors)
    with pytest.raises(ValueError):
        mesh.transformed(np.eye(3))


def test_merge_concatenates_and_offsets_indices():
    a = object_mesh("apple", (0.08, 0.08, 0.08), np.random.default_rng(0))
    b = object_mesh("book", (0.2, 0.15, 0.03), np.random.default_rng(0)).transformed(np.diag([1.0, 1, 1, 1]))
    merged = Mesh.merge([a, b])
    assert len(merged.vertices) == len(a.vertices) + len(b.vertices)
    np.testing.assert_array_equal(merged.triangles[len(a.triangles):], b.triangles + len(a.vertices))
    np.testing.assert_array_equal(merged.colors, np.concatenate([a.colors, b.colors]))
    empty = Mesh.merge([])
    assert empty.vertices.shape == (0, 3) and empty.triangles.shape == (0, 3) and empty.colors.shape == (0, 3)
    assert empty.triangles.dtype == np.int32 and empty.colors.dtype == np.float32
    with pytest.raises(ValueError):
        empty.bounds()


def test_mesh_rejects_mismatched_arrays_and_is_read_only():
    with pytest.raises(ValueError):
        Mesh(np.zeros((3, 3)), [[0, 1, 2]], np.zeros((2, 3)))
    with pytest.raises(ValueError):
        Mesh(np.zeros((3, 3)), [[0, 1, 3]], np.zeros((1, 3)))
    mesh = Mesh(np.zeros((3, 3)), [[0, 1, 2]], np.zeros((1, 3)))
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 1.0
