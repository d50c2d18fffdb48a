"""Mesh, and the closed solids that the shape builders assemble objects from.

Each primitive (box, six-faced solid, cylinder, lathed solid, ellipsoid or rounded box, torus, tube, flat bar)
is a closed surface wound with outward normals, fitted into a sub-box [lo, hi] of the object's extent, with an
albedo per triangle: one colour for the part, or one per ring gap where a builder takes a list. ``fit`` scales
free-form parts into a box as a whole; ``long_first`` and ``long_x`` feed a builder made for one orientation
the extent it was given, turned.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Mesh:
    """Triangle mesh with a per-triangle albedo colour."""

    vertices: np.ndarray   # (V, 3) float64, metres
    triangles: np.ndarray  # (T, 3) int32 indices into vertices
    colors: np.ndarray     # (T, 3) float32 albedo in [0, 1], one per triangle

    def __post_init__(self) -> None:
        vertices = np.array(self.vertices, dtype=np.float64)
        triangles = np.array(self.triangles, dtype=np.int32)
        colors = np.array(self.colors, dtype=np.float32)
        for name, arr in (("vertices", vertices), ("triangles", triangles), ("colors", colors)):
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise ValueError(f"Mesh.{name} must have shape (N, 3), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if len(colors) != len(triangles):
            raise ValueError(f"Mesh needs one colour per triangle, got {len(colors)} for {len(triangles)}")
        if triangles.size and (triangles.min() < 0 or triangles.max() >= len(vertices)):
            raise ValueError("Mesh.triangles index outside the vertex array")

    def transformed(self, pose: np.ndarray) -> "Mesh":
        """The mesh moved by a 4x4 rigid transform (for placing an object in the world)."""
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (4, 4):
            raise ValueError(f"pose must be a 4x4 matrix, got shape {pose.shape}")
        return Mesh(self.vertices @ pose[:3, :3].T + pose[:3, 3], self.triangles, self.colors)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The axis-aligned bounding box (min xyz, max xyz) of the vertices."""
        if not len(self.vertices):
            raise ValueError("an empty mesh has no bounds")
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @staticmethod
    def merge(meshes: Sequence["Mesh"]) -> "Mesh":
        """One mesh holding all of ``meshes`` (a whole object or scene); no meshes give the empty mesh."""
        meshes = list(meshes)
        if not meshes:
            return Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 3), np.float32))
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        return Mesh(np.concatenate([m.vertices for m in meshes]),
                    np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]),
                    np.concatenate([m.colors for m in meshes]))


def _part(vertices: np.ndarray, triangles: np.ndarray, colors) -> Mesh:
    """A Mesh with ``colors`` given per triangle or as one colour for all of them."""
    colors = np.asarray(colors, dtype=np.float64)
    if colors.ndim == 1:
        colors = np.broadcast_to(colors, (len(triangles), 3))
    return Mesh(vertices, triangles, colors)


#: Column order taking (u, v, along-axis) coordinates to (x, y, z) for a solid about each axis; cyclic, so a
#: surface keeps its outward winding whichever axis it is turned about.
_AXIS_ORDER = {2: (0, 1, 2), 0: (2, 0, 1), 1: (1, 2, 0)}


def _to_box(unit: np.ndarray, lo, hi) -> np.ndarray:
    """Points given in [-1, 1]^3 mapped onto the box [lo, hi]."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return lo + (unit + 1.0) / 2.0 * (hi - lo)


#: Box corner i sits at bit 0 / 1 / 2 of i along the hexahedron's first / second / third edge direction.
_HEXA_TRIANGLES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 5], [0, 5, 4],
                            [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]])


def hexa(corner: Callable[[int, int, int], np.ndarray], color) -> Mesh:
    """A six-faced solid (slanted panel, tapered leg, blade) from its corners; edges must form a right-handed frame."""
    vertices = np.array([corner(i & 1, (i >> 1) & 1, (i >> 2) & 1) for i in range(8)], dtype=np.float64)
    return _part(vertices, _HEXA_TRIANGLES, color)


def box(lo, hi, color) -> Mesh:
    """An axis-aligned box filling [lo, hi]."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return hexa(lambda i, j, k: lo + (hi - lo) * np.array([i, j, k]), color)


def _rings_surface(rings: Sequence[np.ndarray], colors) -> Mesh:
    """A closed surface through a chain of loops (n, 3) that starts and ends at a single pole point (3,).

    Loops run counter-clockwise about the direction of travel, which makes the normals point outward.
    ``colors`` is one colour or one per gap between consecutive rings.
    """
    n = max(len(r) for r in rings if r.ndim == 2)
    vertices, index, offset = [], [], 0
    for ring in rings:
        if ring.ndim == 1:
            vertices.append(ring[None])
            index.append(np.full(n, offset))
            offset += 1
        else:
            vertices.append(ring)
            index.append(offset + np.arange(n))
            offset += n
    triangles, tri_colors = [], []
    per_gap = np.asarray(colors, dtype=np.float64)
    per_gap = np.broadcast_to(per_gap, (len(rings) - 1, 3)) if per_gap.ndim == 1 else per_gap
    for k in range(len(rings) - 1):
        a, b = index[k], index[k + 1]
        a1, b1 = np.roll(a, -1), np.roll(b, -1)
        if rings[k].ndim == 2:
            triangles.append(np.stack([a, a1, b], axis=1))
        if rings[k + 1].ndim == 2:
            triangles.append(np.stack([a1, b1, b], axis=1))
        tri_colors.append(np.broadcast_to(per_gap[k], (n * (rings[k].ndim + rings[k + 1].ndim - 2), 3)))
    return _part(np.concatenate(vertices), np.concatenate(triangles), np.concatenate(tri_colors))


def lathe(profile, lo, hi, colors, axis: int = 2, segments: int = 16) -> Mesh:
    """A solid of revolution (bottle, glass, bowl, pot) about ``axis`` through the centre of [lo, hi].

    ``profile`` lists (r, h) in [0, 1]^2 counter-clockwise around the solid's cross-section, starting and ending
    on the axis (r = 0); r = 1 reaches the sides of the sub-box (elliptical if it is not square) and h runs from
    its bottom (0) to its top (1) along ``axis``. ``colors``: one, or one per profile segment.
    """
    theta = 2.0 * np.pi * np.arange(segments) / segments
    circle = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    order = _AXIS_ORDER[axis]
    rings = []
    for r, h in profile:
        local = np.array([[0.0, 0.0, 2.0 * h - 1.0]]) if r == 0 else np.column_stack(
            [r * circle, np.full(segments, 2.0 * h - 1.0)])
        world = _to_box(local[:, order], lo, hi)
        rings.append(world[0] if r == 0 else world)
    return _rings_surface(rings, colors)


def cylinder(lo, hi, color, axis: int = 2, segments: int = 12, bottom: float = 1.0, top: float = 1.0) -> Mesh:
    """A cylinder, frustum or cone along ``axis`` in [lo, hi]; ``bottom``/``top`` are relative end radii."""
    profile = [(0.0, 0.0)] + [(r, h) for r, h in ((bottom, 0.0), (top, 1.0)) if r > 0] + [(0.0, 1.0)]
    return lathe(profile, lo, hi, color, axis, segments)


def blob(lo, hi, color, roundness: float = 1.0, flat: float | None = None, rings: int = 8,
         segments: int = 12) -> Mesh:
    """An ellipsoid (roundness 1) or rounded box (roundness ~0.2-0.4) filling [lo, hi].

    ``flat`` sets the vertical roundness separately (a squarer top and bottom), defaulting to ``roundness``.
    """
    flat = roundness if flat is None else flat

    def signed_pow(t, e):
        return np.sign(t) * np.abs(t) ** e

    theta = 2.0 * np.pi * np.arange(segments) / segments
    loops: list[np.ndarray] = [_to_box(np.array([0.0, 0.0, -1.0]), lo, hi)]
    for phi in np.linspace(0.0, np.pi, rings + 1)[1:-1]:
        s, c = signed_pow(np.sin(phi), flat), signed_pow(np.cos(phi), flat)
        unit = np.column_stack([s * signed_pow(np.cos(theta), roundness), s * signed_pow(np.sin(theta), roundness),
                                np.full(segments, -c)])
        loops.append(_to_box(unit, lo, hi))
    loops.append(_to_box(np.array([0.0, 0.0, 1.0]), lo, hi))
    return _rings_surface(loops, color)


def torus(lo, hi, color, axis: int = 2, tube: float = 0.25, segments: int = 16, sides: int = 8) -> Mesh:
    """A ring (cup handle, toilet seat, clock rim) about ``axis`` filling [lo, hi]; ``tube`` is relative to the ring."""
    u = 2.0 * np.pi * np.arange(segments) / segments
    v = 2.0 * np.pi * np.arange(sides) / sides
    uu, vv = np.meshgrid(u, v, indexing="ij")
    radius = 1.0 + tube * np.cos(vv)
    local = np.stack([radius * np.cos(uu) / (1 + tube), radius * np.sin(uu) / (1 + tube), np.sin(vv)], axis=-1)
    vertices = _to_box(local.reshape(-1, 3)[:, _AXIS_ORDER[axis]], lo, hi)
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    a = i * sides + j
    b = ((i + 1) % segments) * sides + j
    c = i * sides + (j + 1) % sides
    d = ((i + 1) % segments) * sides + (j + 1) % sides
    triangles = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    return _part(vertices, triangles, color)


def tube(points, radii, colors, segments: int = 10) -> Mesh:
    """A rounded tube (limb, banana, stalk) swept along ``points`` with ``radii``, capped at both ends.

    ``colors``: one, or one per gap (start cap, each segment, end cap: ``len(points) + 1``).
    """
    points, radii = np.asarray(points, dtype=np.float64), np.asarray(radii, dtype=np.float64)
    tangents = np.gradient(points, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(tangents[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(tangents[0], ref)
    theta = 2.0 * np.pi * np.arange(segments) / segments
    rings: list[np.ndarray] = [points[0] - tangents[0] * radii[0] * 0.6]
    for p, t, r in zip(points, tangents, radii):
        normal = normal - normal @ t * t
        normal /= np.linalg.norm(normal)
        binormal = np.cross(t, normal)
        rings.append(p + r * (np.outer(np.cos(theta), normal) + np.outer(np.sin(theta), binormal)))
    rings.append(points[-1] + tangents[-1] * radii[-1] * 0.6)
    return _rings_surface(rings, colors)


def slab(p0, p1, side, width: float, thickness: float, color, tip_width: float | None = None) -> Mesh:
    """A flat bar from ``p0`` to ``p1`` (leaf, lever), ``width`` across ``side``, tapering to ``tip_width``."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    length = p1 - p0
    side = np.asarray(side, dtype=np.float64) - (np.asarray(side) @ length) / (length @ length) * length
    side /= np.linalg.norm(side)
    up = np.cross(length, side)
    up /= np.linalg.norm(up)
    tip = width if tip_width is None else tip_width
    return hexa(lambda i, j, k: p0 + i * length + (j - 0.5) * (tip if i else width) * side
                + (k - 0.5) * thickness * up, color)


def fit(meshes: Sequence[Mesh], lo, hi) -> Mesh:
    """Parts whose outline is free-form (foliage, a figure, a banana) scaled as a whole to fill [lo, hi]."""
    mesh = Mesh.merge(meshes)
    vmin, vmax = mesh.bounds()
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return Mesh(lo + (mesh.vertices - vmin) * (hi - lo) / (vmax - vmin), mesh.triangles, mesh.colors)


def cbox(cx: float, cy: float, hx: float, hy: float, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """The sub-box centred on (cx, cy) with half sizes (hx, hy) from height z0 to z1."""
    return np.array([cx - hx, cy - hy, z0]), np.array([cx + hx, cy + hy, z1])


def _reoriented(e: np.ndarray, order, build: Callable, rng: np.random.Generator) -> list[Mesh]:
    """What ``build`` makes with its axis i laid along local axis ``order[i]``, still wound outward."""
    order = np.asarray(order)
    mesh = Mesh.merge(build(e[order], rng))
    vertices = np.empty_like(mesh.vertices)
    vertices[:, order] = mesh.vertices
    odd = np.linalg.det(np.eye(3)[order]) < 0
    return [Mesh(vertices, mesh.triangles[:, ::-1] if odd else mesh.triangles, mesh.colors)]


def long_first(build: Callable) -> Callable:
    """A builder made for (length, width, thickness) along x, y, z, fed the extent's sides longest first."""
    return lambda e, rng: _reoriented(e, np.argsort(-e, kind="stable"), build, rng)


def long_x(build: Callable) -> Callable:
    """A builder made for its long horizontal side along x, turned when the extent is longer along y."""
    return lambda e, rng: _reoriented(e, (0, 1, 2) if e[0] >= e[1] else (1, 0, 2), build, rng)
