"""Procedural triangle meshes of the RVSU object classes, their supports and room clutter, for synthetic scenes.

BenchBot ground truth describes every object as an axis-aligned cuboid (centroid, full extent, world z up). A
synthetic scene laid out from such a map is drawn by a ray caster from these meshes. Boxes would make
registration and 3D detection trivially easy, so each object is built from parts that make it look like its
class, with proportions and colours drawn at random; yet a detector that finds an object perfectly must
recover exactly its ground-truth cuboid. Every builder therefore follows two rules.

Fitting rule: the mesh is centred at the origin (the centre of the box), axis-aligned, and its vertex bounding
box equals the requested extent box. Each part (box, cylinder, lathed solid, sphere, torus, tube) is fitted
into a sub-box of the extent, and the parts together touch all six faces of the box, for any extent, from a
1.6 cm fork to a 2.3 m bed, flat or oddly proportioned.

Facing convention: ``facing`` k in {0, 1, 2, 3} turns the object's front to +x, +y, -x, -y (k quarter turns
about +z). The front is the side a chair is sat on from, a screen, an oven door or a cabinet door looks out of;
a backrest, headboard, toilet tank or laptop screen is at the rear. The extent is always given in world axes
and is filled as given: for k = 1 or 3 the object's depth runs along world y. Objects without a front of
their own (fruit, utensils, books) take their long axis from the extent and are only turned by ``facing``.

All randomness comes from the generator passed in, so the same seed gives identical arrays. Each part is a
closed surface wound with outward normals and has one albedo per triangle; different parts get different
colours so that colour-based registration has something to use. A mesh stays under ~5,000 triangles.

Modules by kind: ``primitives`` (``Mesh`` and the closed solids objects are built from), ``palettes`` (part
colours), ``furniture`` (furniture classes and supports), ``appliances``, ``objects`` (the remaining classes),
``clutter`` and ``sizes`` (plausible extents per class, for random rooms). This module is the entry: the class
and kind names and the three builders that make a fitted, turned mesh of each.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from semmap.sources.synthetic.shapes import appliances, clutter, furniture, objects
from semmap.sources.synthetic.shapes.primitives import Mesh

CLASSES: tuple[str, ...] = (
    "bottle", "cup", "knife", "bowl", "wine glass", "fork", "spoon", "banana", "apple", "orange", "cake",
    "potted plant", "mouse", "keyboard", "laptop", "cell phone", "book", "clock", "chair", "table", "couch",
    "bed", "toilet", "tv", "microwave", "toaster", "refrigerator", "oven", "sink", "person",
)
SUPPORT_KINDS: tuple[str, ...] = ("counter", "shelf", "cabinet", "nightstand")
CLUTTER_KINDS: tuple[str, ...] = ("door", "rug", "shelf", "box")

_BY_CLASS = furniture.OBJECTS | appliances.OBJECTS | objects.OBJECTS
#: The builders in the order of the names above, which an unknown name's error lists.
_OBJECTS: dict[str, Callable] = {name: _BY_CLASS[name] for name in CLASSES}
_SUPPORTS: dict[str, Callable] = {kind: furniture.SUPPORTS[kind] for kind in SUPPORT_KINDS}
_CLUTTER: dict[str, Callable] = {kind: clutter.CLUTTER[kind] for kind in CLUTTER_KINDS}

#: Quarter turns about +z taking the builders' front (+x) to the facing's direction.
_FACING = tuple(np.array(m, dtype=np.float64) for m in (
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, -1, 0], [1, 0, 0], [0, 0, 1]],
    [[-1, 0, 0], [0, -1, 0], [0, 0, 1]], [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]))


def _lookup(table: dict, name: str, what: str):
    """The builder for ``name``, or a ValueError naming the known ones."""
    if name not in table:
        raise ValueError(f"unknown {what} {name!r}; known: {', '.join(table)}")
    return table[name]


def _build(build: Callable, extent, rng: np.random.Generator, facing: int) -> Mesh:
    """Run a builder on the local extent for ``facing`` and centre and turn its parts into world axes."""
    extent = np.array(extent, dtype=np.float64)
    if extent.shape != (3,) or not np.all(np.isfinite(extent)) or np.any(extent <= 0):
        raise ValueError(f"extent must be three positive sizes (dx, dy, dz), got {extent.tolist()}")
    if facing not in (0, 1, 2, 3):
        raise ValueError(f"facing must be 0, 1, 2 or 3 (front to +x, +y, -x, -y), got {facing!r}")
    local = extent[[1, 0, 2]] if facing % 2 else extent
    mesh = Mesh.merge(build(local, rng))
    return Mesh((mesh.vertices - local / 2) @ _FACING[facing].T, mesh.triangles, mesh.colors)


def _row_group(build: Callable) -> Callable:
    """A group of two or three instances side by side along the longer horizontal side, sizes varying."""
    def group(e, rng):
        along = 0 if e[0] >= e[1] else 1
        count = int(rng.integers(2, 4))
        widths = rng.uniform(0.7, 1.3, count)
        edges = np.concatenate([[0.0], np.cumsum(widths) / widths.sum() * e[along]])
        parts = []
        for i in range(count):
            cell = e.copy()
            cell[along] = edges[i + 1] - edges[i]
            shift = np.zeros(3)
            shift[along] = edges[i]
            parts += [Mesh(m.vertices + shift, m.triangles, m.colors) for m in build(cell, rng)]
        return parts
    return group


def object_mesh(class_name: str, extent, rng: np.random.Generator, facing: int = 0, isgroup: bool = False) -> Mesh:
    """A mesh of one RVSU object that looks like its class and exactly fills the ``extent`` box about the origin.

    ``isgroup`` (BenchBot's flag for several objects labelled as one) gives a stack or row of books for
    "book", and a row of a few instances for any other class.
    """
    build = _lookup(_OBJECTS, class_name, "class")
    if isgroup:
        build = objects.GROUPS[class_name] if class_name in objects.GROUPS else _row_group(build)
    return _build(build, extent, rng, facing)


def support_mesh(kind: str, extent, rng: np.random.Generator, facing: int = 0) -> Mesh:
    """A mesh of furniture that small objects stand on (counter, shelf, cabinet, nightstand), filling ``extent``."""
    return _build(_lookup(_SUPPORTS, kind, "support kind"), extent, rng, facing)


def clutter_mesh(kind: str, extent, rng: np.random.Generator, facing: int = 0) -> Mesh:
    """A mesh of a non-RVSU distractor (door, rug, shelf, box) that a detector must learn to ignore."""
    return _build(_lookup(_CLUTTER, kind, "clutter kind"), extent, rng, facing)

