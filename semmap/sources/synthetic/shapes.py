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
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

CLASSES: tuple[str, ...] = (
    "bottle", "cup", "knife", "bowl", "wine glass", "fork", "spoon", "banana", "apple", "orange", "cake",
    "potted plant", "mouse", "keyboard", "laptop", "cell phone", "book", "clock", "chair", "table", "couch",
    "bed", "toilet", "tv", "microwave", "toaster", "refrigerator", "oven", "sink", "person",
)
SUPPORT_KINDS: tuple[str, ...] = ("counter", "shelf", "cabinet", "nightstand")
CLUTTER_KINDS: tuple[str, ...] = ("door", "rug", "shelf", "box")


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


# --- colours ---------------------------------------------------------------------------------------------------

#: Class-typical base albedos; every draw is jittered so that no two parts share a colour exactly.
_PALETTES: dict[str, tuple[tuple[float, float, float], ...]] = {
    "wood": ((0.72, 0.55, 0.36), (0.45, 0.29, 0.17), (0.58, 0.33, 0.20), (0.82, 0.70, 0.50), (0.28, 0.19, 0.12),
             (0.62, 0.47, 0.30)),
    "fabric": ((0.50, 0.50, 0.52), (0.17, 0.23, 0.40), (0.78, 0.72, 0.60), (0.58, 0.16, 0.16), (0.26, 0.42, 0.31),
               (0.80, 0.62, 0.22), (0.22, 0.22, 0.24), (0.45, 0.33, 0.50)),
    "metal": ((0.70, 0.72, 0.74), (0.28, 0.28, 0.30), (0.83, 0.84, 0.86), (0.55, 0.56, 0.58)),
    "dark": ((0.06, 0.06, 0.07), (0.12, 0.12, 0.13), (0.05, 0.06, 0.09)),
    "screen": ((0.02, 0.03, 0.05), (0.04, 0.06, 0.10), (0.03, 0.03, 0.03)),
    "white": ((0.93, 0.93, 0.91), (0.88, 0.89, 0.90), (0.96, 0.95, 0.92)),
    "appliance": ((0.92, 0.92, 0.92), (0.75, 0.76, 0.78), (0.15, 0.15, 0.16), (0.85, 0.82, 0.75)),
    "plastic": ((0.90, 0.90, 0.90), (0.10, 0.10, 0.10), (0.55, 0.55, 0.57), (0.75, 0.15, 0.15), (0.15, 0.30, 0.65),
                (0.20, 0.55, 0.30)),
    "ceramic": ((0.93, 0.93, 0.90), (0.30, 0.45, 0.65), (0.75, 0.30, 0.25), (0.85, 0.78, 0.55), (0.35, 0.55, 0.45),
                (0.20, 0.20, 0.22)),
    "glass": ((0.78, 0.86, 0.88), (0.70, 0.80, 0.78), (0.85, 0.88, 0.90)),
    "bottle": ((0.15, 0.45, 0.20), (0.45, 0.25, 0.10), (0.80, 0.85, 0.88), (0.10, 0.20, 0.50), (0.90, 0.90, 0.90)),
    "label": ((0.95, 0.92, 0.80), (0.80, 0.15, 0.12), (0.10, 0.20, 0.55), (0.95, 0.80, 0.20), (0.20, 0.20, 0.20)),
    "cover": ((0.70, 0.10, 0.10), (0.10, 0.25, 0.55), (0.15, 0.45, 0.20), (0.90, 0.75, 0.20), (0.10, 0.10, 0.10),
              (0.85, 0.85, 0.80), (0.50, 0.20, 0.50), (0.90, 0.45, 0.15), (0.30, 0.60, 0.70)),
    "paper": ((0.95, 0.93, 0.85), (0.92, 0.90, 0.82)),
    "foliage": ((0.18, 0.42, 0.16), (0.25, 0.52, 0.20), (0.12, 0.32, 0.14), (0.35, 0.55, 0.25)),
    "pot": ((0.72, 0.36, 0.22), (0.90, 0.90, 0.88), (0.20, 0.20, 0.22), (0.55, 0.50, 0.45), (0.30, 0.45, 0.60)),
    "soil": ((0.25, 0.17, 0.10), (0.18, 0.12, 0.08)),
    "bark": ((0.35, 0.25, 0.15), (0.45, 0.35, 0.22)),
    "skin": ((0.96, 0.80, 0.69), (0.87, 0.67, 0.52), (0.68, 0.48, 0.34), (0.45, 0.30, 0.20), (0.30, 0.20, 0.14)),
    "hair": ((0.10, 0.07, 0.05), (0.35, 0.22, 0.10), (0.75, 0.60, 0.35), (0.50, 0.50, 0.50), (0.05, 0.05, 0.05)),
    "clothes": ((0.15, 0.20, 0.45), (0.70, 0.10, 0.10), (0.90, 0.90, 0.90), (0.20, 0.20, 0.20), (0.30, 0.50, 0.30),
                (0.85, 0.70, 0.30), (0.50, 0.35, 0.60), (0.40, 0.45, 0.50)),
    "trousers": ((0.12, 0.15, 0.30), (0.20, 0.20, 0.22), (0.45, 0.38, 0.28), (0.30, 0.30, 0.32)),
    "cardboard": ((0.66, 0.50, 0.33), (0.72, 0.56, 0.38), (0.58, 0.44, 0.29)),
    "tape": ((0.82, 0.72, 0.52), (0.90, 0.88, 0.80), (0.45, 0.32, 0.20)),
    "bedding": ((0.95, 0.95, 0.95), (0.75, 0.82, 0.90), (0.85, 0.75, 0.65), (0.60, 0.65, 0.55), (0.90, 0.85, 0.70)),
    "rug": ((0.60, 0.15, 0.15), (0.15, 0.20, 0.40), (0.85, 0.75, 0.55), (0.30, 0.45, 0.35), (0.90, 0.90, 0.85),
            (0.35, 0.25, 0.20), (0.75, 0.50, 0.20)),
    "paint": ((0.92, 0.92, 0.90), (0.80, 0.78, 0.72), (0.65, 0.70, 0.72)),
    "stone": ((0.90, 0.90, 0.88), (0.20, 0.20, 0.20), (0.55, 0.52, 0.50), (0.75, 0.68, 0.55)),
    "icing": ((0.96, 0.92, 0.85), (0.98, 0.80, 0.85), (0.45, 0.25, 0.15)),
    "sponge": ((0.85, 0.68, 0.40), (0.40, 0.22, 0.12), (0.92, 0.80, 0.55)),
    "fruit": ((0.75, 0.08, 0.08), (0.55, 0.75, 0.20), (0.90, 0.75, 0.20)),
    "berry": ((0.70, 0.05, 0.10), (0.25, 0.10, 0.35), (0.95, 0.95, 0.95)),
}


def _rgb(rng: np.random.Generator, palette: str, jitter: float = 0.05) -> np.ndarray:
    """A colour from a named palette, jittered per part."""
    choices = _PALETTES[palette]
    return _jit(rng, np.array(choices[rng.integers(len(choices))]), jitter)


def _jit(rng: np.random.Generator, color: np.ndarray, jitter: float = 0.04) -> np.ndarray:
    """``color`` nudged a little, for a part that matches another but is not the same surface."""
    return np.clip(np.asarray(color) + rng.uniform(-jitter, jitter, 3), 0.0, 1.0)


# --- primitives: each one is a closed outward-wound surface fitted into a sub-box [lo, hi] -------------------------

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


def _hexa(corner: Callable[[int, int, int], np.ndarray], color) -> Mesh:
    """A six-faced solid (slanted panel, tapered leg, blade) from its corners; edges must form a right-handed frame."""
    vertices = np.array([corner(i & 1, (i >> 1) & 1, (i >> 2) & 1) for i in range(8)], dtype=np.float64)
    return _part(vertices, _HEXA_TRIANGLES, color)


def _box(lo, hi, color) -> Mesh:
    """An axis-aligned box filling [lo, hi]."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return _hexa(lambda i, j, k: lo + (hi - lo) * np.array([i, j, k]), color)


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


def _lathe(profile, lo, hi, colors, axis: int = 2, segments: int = 16) -> Mesh:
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


def _cylinder(lo, hi, color, axis: int = 2, segments: int = 12, bottom: float = 1.0, top: float = 1.0) -> Mesh:
    """A cylinder, frustum or cone along ``axis`` in [lo, hi]; ``bottom``/``top`` are relative end radii."""
    profile = [(0.0, 0.0)] + [(r, h) for r, h in ((bottom, 0.0), (top, 1.0)) if r > 0] + [(0.0, 1.0)]
    return _lathe(profile, lo, hi, color, axis, segments)


def _blob(lo, hi, color, roundness: float = 1.0, flat: float | None = None, rings: int = 8,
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


def _torus(lo, hi, color, axis: int = 2, tube: float = 0.25, segments: int = 16, sides: int = 8) -> Mesh:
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


def _tube(points, radii, colors, segments: int = 10) -> Mesh:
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


def _slab(p0, p1, side, width: float, thickness: float, color, tip_width: float | None = None) -> Mesh:
    """A flat bar from ``p0`` to ``p1`` (leaf, lever), ``width`` across ``side``, tapering to ``tip_width``."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    length = p1 - p0
    side = np.asarray(side, dtype=np.float64) - (np.asarray(side) @ length) / (length @ length) * length
    side /= np.linalg.norm(side)
    up = np.cross(length, side)
    up /= np.linalg.norm(up)
    tip = width if tip_width is None else tip_width
    return _hexa(lambda i, j, k: p0 + i * length + (j - 0.5) * (tip if i else width) * side
                 + (k - 0.5) * thickness * up, color)


def _fit(meshes: Sequence[Mesh], lo, hi) -> Mesh:
    """Parts whose outline is free-form (foliage, a figure, a banana) scaled as a whole to fill [lo, hi]."""
    mesh = Mesh.merge(meshes)
    vmin, vmax = mesh.bounds()
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return Mesh(lo + (mesh.vertices - vmin) * (hi - lo) / (vmax - vmin), mesh.triangles, mesh.colors)


def _cbox(cx: float, cy: float, hx: float, hy: float, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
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


def _long_first(build: Callable) -> Callable:
    """A builder made for (length, width, thickness) along x, y, z, fed the extent's sides longest first."""
    return lambda e, rng: _reoriented(e, np.argsort(-e, kind="stable"), build, rng)


def _long_x(build: Callable) -> Callable:
    """A builder made for its long horizontal side along x, turned when the extent is longer along y."""
    return lambda e, rng: _reoriented(e, (0, 1, 2) if e[0] >= e[1] else (1, 0, 2), build, rng)


# --- furniture -------------------------------------------------------------------------------------------------
# Builders take the local extent e = (depth X, width Y, height Z) with the front at +x and return parts
# in the box [0, e]; the caller centres and turns them.

def _legs(x0: float, x1: float, y0: float, y1: float, size: float, z0: float, z1: float, color,
          rng: np.random.Generator, round_legs: bool | None = None) -> list[Mesh]:
    """Four legs at the corners of the rectangle [x0, x1] x [y0, y1], square or round, maybe tapered."""
    round_legs = rng.random() < 0.4 if round_legs is None else round_legs
    taper = rng.uniform(0.6, 1.0)
    legs = []
    for x in (x0, x1 - size):
        for y in (y0, y1 - size):
            lo, hi = np.array([x, y, z0]), np.array([x + size, y + size, z1])
            legs.append(_cylinder(lo, hi, color, segments=8, bottom=taper) if round_legs else _box(lo, hi, color))
    return legs


def _chair(e, rng):
    """Four legs, a seat and a backrest (a solid panel, or posts with a rail and slats) at the rear."""
    X, Y, Z = e
    frame = _rgb(rng, "wood" if rng.random() < 0.65 else "metal")
    seat_color = _rgb(rng, "fabric") if rng.random() < 0.6 else _jit(rng, frame, 0.1)
    seat_top = Z * rng.uniform(0.42, 0.56)
    seat_t = seat_top * rng.uniform(0.06, 0.14)
    leg = min(X, Y) * rng.uniform(0.05, 0.1)
    parts = [_box([0, 0, seat_top - seat_t], [X, Y, seat_top], seat_color)]
    if rng.random() < 0.5:
        back_t = min(X * 0.12, 0.05) * rng.uniform(0.6, 1.0)
        slant = min(X * 0.1, 0.06) * rng.uniform(0.0, 1.0)
        margin = Y * rng.uniform(0.0, 0.08)
        back_color = seat_color if rng.random() < 0.5 else _jit(rng, frame)
        parts.append(_hexa(lambda i, j, k: np.array([slant * (1 - k) + back_t * i, margin + (Y - 2 * margin) * j,
                                                     seat_top + (Z - seat_top) * k]), back_color))
        parts += _legs(0, X, 0, Y, leg, 0, seat_top - seat_t, frame, rng)
    else:
        round_legs = rng.random() < 0.4
        parts += _legs(0, X, 0, Y, leg, 0, seat_top - seat_t, frame, rng, round_legs)[2:]  # the front pair
        for y in (0, Y - leg):
            parts.append(_box([0, y, 0], [leg, y + leg, Z], frame))
        rail = (Z - seat_top) * rng.uniform(0.15, 0.35)
        parts.append(_box([0, leg, Z - rail], [leg * 0.8, Y - leg, Z], _jit(rng, frame)))
        slats = int(rng.integers(0, 5))
        for s in range(slats):
            w = (Y - 2 * leg) / (2 * slats + 1)
            y0 = leg + w * (2 * s + 1)
            parts.append(_box([leg * 0.1, y0, seat_top], [leg * 0.7, y0 + w, Z - rail], _jit(rng, frame)))
    if rng.random() < 0.5:
        z = (seat_top - seat_t) * rng.uniform(0.15, 0.35)
        for y in (0, Y - leg):
            parts.append(_box([leg, y + leg * 0.2, z], [X - leg, y + leg * 0.8, z + leg * 0.6], frame))
    return parts


def _table(e, rng):
    """A top on four legs (with or without an apron) or on a pedestal; the top is round now and then."""
    X, Y, Z = e
    top_color = _rgb(rng, "wood" if rng.random() < 0.7 else "stone")
    leg_color = _jit(rng, top_color, 0.12) if rng.random() < 0.5 else _rgb(rng, "metal")
    top_t = Z * rng.uniform(0.03, 0.08)
    round_top = abs(X - Y) < 0.15 * max(X, Y) and rng.random() < 0.35
    lo, hi = np.array([0, 0, Z - top_t]), np.array([X, Y, Z])
    parts = [_cylinder(lo, hi, top_color, segments=32) if round_top else _box(lo, hi, top_color)]
    if rng.random() < (0.6 if round_top else 0.2):
        radius = min(X, Y) * rng.uniform(0.04, 0.08)
        foot_h = Z * rng.uniform(0.02, 0.05)
        parts.append(_cylinder(*_cbox(X / 2, Y / 2, radius, radius, foot_h * 0.5, Z - top_t), leg_color))
        spread = rng.uniform(0.25, 0.4)
        parts.append(_cylinder(*_cbox(X / 2, Y / 2, X * spread, Y * spread, 0, foot_h), _jit(rng, leg_color),
                               segments=24, top=0.7))
        return parts
    leg = min(X, Y) * rng.uniform(0.04, 0.08)
    inset = min(X, Y) * (0.16 if round_top else rng.uniform(0.0, 0.06))
    parts += _legs(inset, X - inset, inset, Y - inset, leg, 0, Z - top_t, leg_color, rng)
    if rng.random() < 0.6:
        apron = Z * rng.uniform(0.06, 0.12)
        z0, z1 = Z - top_t - apron, Z - top_t
        a0, a1 = inset + leg * 0.2, leg * 0.6
        parts += [_box([inset + leg, a0, z0], [X - inset - leg, a0 + a1, z1], leg_color),
                  _box([inset + leg, Y - a0 - a1, z0], [X - inset - leg, Y - a0, z1], leg_color),
                  _box([a0, inset + leg, z0], [a0 + a1, Y - inset - leg, z1], leg_color),
                  _box([X - a0 - a1, inset + leg, z0], [X - a0, Y - inset - leg, z1], leg_color)]
    return parts


def _couch(e, rng):
    """Base on short legs, a backrest at the rear, two armrests, seat and back cushions, maybe throw pillows."""
    X, Y, Z = e
    fabric = _rgb(rng, "fabric")
    cushion = _jit(rng, fabric, 0.08) if rng.random() < 0.6 else _rgb(rng, "fabric")
    leg_h = Z * rng.uniform(0.04, 0.12)
    seat_h = Z * rng.uniform(0.45, 0.55)
    cushion_t = (seat_h - leg_h) * rng.uniform(0.25, 0.4)
    base_top = seat_h - cushion_t
    back_d = X * rng.uniform(0.15, 0.25)
    arm_w = min(Y * 0.15, 0.25) * rng.uniform(0.5, 1.0) if rng.random() < 0.85 else 0.0
    arm_h = base_top + (Z - base_top) * rng.uniform(0.3, 0.6)
    leg = min(X, Y) * 0.05
    parts = _legs(0, X, 0, Y, leg, 0, leg_h, _rgb(rng, "dark" if rng.random() < 0.5 else "wood"), rng)
    parts += [_box([0, 0, leg_h], [X, Y, base_top], _jit(rng, fabric)),
              _box([0, 0, base_top], [back_d, Y, Z], fabric)]
    if arm_w:
        parts += [_box([back_d, 0, base_top], [X, arm_w, arm_h], _jit(rng, fabric)),
                  _box([back_d, Y - arm_w, base_top], [X, Y, arm_h], _jit(rng, fabric))]
    inner = Y - 2 * arm_w
    count = max(1, int(round(inner / rng.uniform(0.55, 0.75))))
    gap = inner * 0.01
    back_top = seat_h + (Z - seat_h) * rng.uniform(0.7, 0.95)
    back_c = (X - back_d) * rng.uniform(0.15, 0.25)
    for c in range(count):
        y0, y1 = arm_w + inner * c / count + gap, arm_w + inner * (c + 1) / count - gap
        parts.append(_blob([back_d, y0, base_top], [X * rng.uniform(0.97, 1.0), y1, seat_h], _jit(rng, cushion),
                           roundness=0.3, flat=0.4))
        parts.append(_blob([back_d, y0, seat_h], [back_d + back_c, y1, back_top], _jit(rng, cushion),
                           roundness=0.3, flat=0.5))
    for p in range(int(rng.integers(0, 3))):
        size = min(inner, X - back_d) * rng.uniform(0.2, 0.3)
        y0 = arm_w + gap if p == 0 else Y - arm_w - gap - size
        parts.append(_blob([back_d + back_c, y0, seat_h], [back_d + back_c + size * 0.4, y0 + size,
                                                          min(seat_h + size, Z)], _rgb(rng, "fabric"), 0.5))
    return parts


def _bed(e, rng):
    """Headboard at the rear, frame on legs, mattress, maybe a duvet and a footboard, one or two pillows."""
    X, Y, Z = e
    wood = _rgb(rng, "wood" if rng.random() < 0.6 else "fabric")
    head_t = min(0.1, X * 0.05) * rng.uniform(0.6, 1.0)
    leg_h = Z * rng.uniform(0.05, 0.15)
    frame_top = Z * rng.uniform(0.3, 0.4)
    mattress_top = frame_top + (Z - frame_top) * rng.uniform(0.35, 0.55)
    foot_t = head_t * rng.uniform(0.6, 1.0) if rng.random() < 0.4 else 0.0
    parts = [_box([0, 0, 0], [head_t, Y, Z], wood),
             _box([head_t, 0, leg_h], [X - foot_t, Y, frame_top], _jit(rng, wood))]
    leg = min(X, Y) * 0.04
    if foot_t:
        parts.append(_box([X - foot_t, 0, 0], [X, Y, frame_top + (mattress_top - frame_top) * rng.uniform(1.0, 1.6)],
                          _jit(rng, wood)))
    else:
        parts += [_box([X - leg, y, 0], [X, y + leg, leg_h], _jit(rng, wood)) for y in (0, Y - leg)]
    inset = min(X, Y) * rng.uniform(0.0, 0.02)
    parts.append(_blob([head_t + inset, inset, frame_top], [X - foot_t - inset, Y - inset, mattress_top],
                       _rgb(rng, "bedding"), roundness=0.15, flat=0.3))
    if rng.random() < 0.7:
        quilt_lo = [head_t + (X - head_t) * rng.uniform(0.25, 0.35), inset * 0.5,
                    frame_top + (mattress_top - frame_top) * 0.4]
        quilt_top = mattress_top + (Z - mattress_top) * rng.uniform(0.05, 0.15)
        quilt_hi = [X - foot_t - inset * 0.5, Y - inset * 0.5, quilt_top]
        parts.append(_blob(quilt_lo, quilt_hi, _rgb(rng, "bedding"), roundness=0.15, flat=0.25))
    pillows = 1 if Y < 1.2 else 2
    pillow_h = min(0.16, (Z - mattress_top) * 0.9) * rng.uniform(0.6, 1.0)
    pillow_d = (X - head_t) * rng.uniform(0.12, 0.18)
    color = _rgb(rng, "bedding")
    for p in range(pillows):
        y0, y1 = Y * (0.08 + 0.86 * p / pillows), Y * (0.08 + 0.86 * (p + 1) / pillows) - Y * 0.02
        parts.append(_blob([head_t + 0.01 * X, y0, mattress_top - pillow_h * 0.2],
                           [head_t + 0.01 * X + pillow_d, y1, mattress_top + pillow_h * 0.8], _jit(rng, color),
                           roundness=0.45, flat=0.6))
    return parts


def _toilet(e, rng):
    """Pedestal bowl with a seat ring and lid, a tank at the rear with a flush lever (no tank if the box is low)."""
    X, Y, Z = e
    white = _rgb(rng, "white", 0.03)
    seat = _jit(rng, white, 0.05) if rng.random() < 0.7 else _rgb(rng, "wood" if rng.random() < 0.5 else "dark")
    has_tank = Z > 0.5
    tank_d = X * rng.uniform(0.25, 0.33)
    seat_top = Z * rng.uniform(0.5, 0.58) if has_tank else Z
    seat_t = seat_top * rng.uniform(0.05, 0.08)
    parts = []
    if has_tank:
        lid_t = (Z - seat_top) * rng.uniform(0.08, 0.15)
        tank_z0 = seat_top * rng.uniform(0.75, 1.0)
        parts += [_box([0, 0.03 * Y, tank_z0], [tank_d * 0.95, 0.97 * Y, Z - lid_t], _jit(rng, white)),
                  _box([0, 0, Z - lid_t], [tank_d, Y, Z], _jit(rng, white)),
                  _box([tank_d * 0.95, 0.75 * Y, Z - lid_t * 3], [tank_d * 0.95 + X * 0.03, 0.9 * Y, Z - lid_t * 2],
                       _rgb(rng, "metal"))]
        bowl_y = (0.08 * Y, 0.92 * Y)
    else:
        parts.append(_box([0, 0.25 * Y, Z * 0.2], [X * 0.2, 0.75 * Y, Z * 0.9], _jit(rng, white)))
        bowl_y = (0.0, Y)
    x0 = tank_d * 0.3 if has_tank else X * 0.15
    foot = rng.uniform(0.45, 0.6)
    parts.append(_lathe([(0, 0), (foot, 0), (foot * 0.9, 0.3), (0.85, 0.7), (1.0, 0.95), (1.0, 1.0), (0.8, 1.0),
                         (0.55, 0.6), (0, 0.55)], [x0, bowl_y[0], 0], [X, bowl_y[1], seat_top - seat_t],
                        [white] * 6 + [_rgb(rng, "white", 0.08)] * 2))
    ring_lo, ring_hi = [x0 + (X - x0) * 0.02, bowl_y[0], seat_top - seat_t], [X, bowl_y[1], seat_top]
    parts.append(_torus(ring_lo, ring_hi, seat, tube=0.3))
    if has_tank and rng.random() < 0.5:
        lid_len = min(X - x0, Z - seat_top) * 0.9
        parts.append(_blob([tank_d, bowl_y[0] + 0.02 * Y, seat_top], [tank_d + seat_t, bowl_y[1] - 0.02 * Y,
                                                                     seat_top + lid_len], _jit(rng, seat), 0.5))
    elif has_tank:
        parts.append(_blob([x0 + (X - x0) * 0.04, bowl_y[0] + 0.01 * Y, seat_top - seat_t * 0.5],
                           [X, bowl_y[1] - 0.01 * Y, seat_top + seat_t * 0.5], _jit(rng, seat), 0.9, flat=0.4))
    return parts


def _tap(x0: float, x1: float, yc: float, z0: float, z1: float, reach: float, color) -> list[Mesh]:
    """A column tap standing in [x0, x1] on z0 with a spout reaching forward to ``reach`` at the top z1."""
    r = (x1 - x0) / 2
    return [_cylinder([x0, yc - r, z0], [x1, yc + r, z1 - r], color, segments=8),
            _cylinder([x0, yc - r * 0.7, z1 - 1.4 * r], [reach, yc + r * 0.7, z1], color, axis=0, segments=8),
            _blob([x0 - r * 0.3, yc - 3 * r, z0 + (z1 - z0) * 0.25], [x1 + r * 0.3, yc - r, z0 + (z1 - z0) * 0.45],
                  color, 0.6),
            _blob([x0 - r * 0.3, yc + r, z0 + (z1 - z0) * 0.25], [x1 + r * 0.3, yc + 3 * r, z0 + (z1 - z0) * 0.45],
                  color, 0.6)]


def _sink(e, rng):
    """A basin block with a recessed bowl and a tap at the rear, on a pedestal or vanity cabinet if the box is tall."""
    X, Y, Z = e
    ceramic = _rgb(rng, "white", 0.03)
    metal = _rgb(rng, "metal")
    tap_h = min(0.3, Z * rng.uniform(0.2, 0.35))
    top = Z - tap_h
    tall = Z > 0.5
    block_h = min(top, rng.uniform(0.12, 0.2)) if tall else top
    z_block = top - block_h
    rim = min(X, Y) * rng.uniform(0.1, 0.16)
    rear = max(rim, min(X * 0.3, Y * 0.3, rim * 1.8))
    recess = block_h * rng.uniform(0.5, 0.8)
    floor = top - recess
    parts = [_box([0, 0, z_block], [X, Y, floor], ceramic),
             _box([0, 0, floor], [rear, Y, top], _jit(rng, ceramic, 0.02)),
             _box([X - rim, 0, floor], [X, Y, top], _jit(rng, ceramic, 0.02)),
             _box([rear, 0, floor], [X - rim, rim, top], _jit(rng, ceramic, 0.02)),
             _box([rear, Y - rim, floor], [X - rim, Y, top], _jit(rng, ceramic, 0.02)),
             _lathe([(0, 0), (0.7, 0), (1.0, 1.0), (0.96, 1.0), (0.66, 0.12), (0, 0.12)],
                    [rear, rim, floor], [X - rim, Y - rim, top * 0.999 + floor * 0.001],
                    [ceramic, ceramic, ceramic, _rgb(rng, "white", 0.06), _rgb(rng, "white", 0.06)], segments=20),
             _cylinder(*_cbox((rear + X - rim) / 2, Y / 2, rim * 0.15, rim * 0.15, floor, floor + recess * 0.13),
                       _rgb(rng, "dark"), segments=8)]
    radius = min(rear * 0.25, Y * 0.04, tap_h * 0.25)
    xc = rear * 0.5
    parts += _tap(xc - radius, xc + radius, Y / 2, top, Z, rear + (X - rear - rim) * 0.3, metal)
    if tall and rng.random() < 0.5:
        radius = min(X, Y) * rng.uniform(0.12, 0.2)
        parts.append(_cylinder(*_cbox(X * 0.45, Y / 2, radius, radius, 0, z_block), _jit(rng, ceramic, 0.02),
                               segments=16, bottom=rng.uniform(1.0, 1.5) / 1.5, top=1.0))
    elif tall:
        parts += _cabinet_front(np.array([X * 0.97, Y, z_block]), rng, _rgb(rng, "wood"), plinth=True)
    return parts


def _cabinet_front(e, rng, color, plinth: bool, drawers_on_top: bool = False) -> list[Mesh]:
    """Carcass with a row of doors (and a row of drawers on top) and their handles on the front face."""
    X, Y, Z = e
    handle_d = min(0.03, X * 0.06)
    door_t = min(0.02, X * 0.05)
    front = X - handle_d - door_t
    base = Z * rng.uniform(0.03, 0.1) if plinth else 0.0
    parts = [_box([0, 0, base], [front, Y, Z], color)]
    if plinth:
        parts.append(_box([0, 0, 0], [front * 0.95, Y, base], _rgb(rng, "dark")))
    gap = min(0.004, Y * 0.01, Z * 0.01)
    handle = _rgb(rng, "metal")
    columns = int(np.clip(round(Y / rng.uniform(0.4, 0.6)), 1, 8))
    drawer_h = min(0.18, (Z - base) * 0.25) if drawers_on_top else 0.0
    for c in range(columns):
        y0, y1 = Y * c / columns + gap, Y * (c + 1) / columns - gap
        door_color = _jit(rng, color, 0.03)
        z0, z1 = base + gap, Z - drawer_h - gap
        parts.append(_box([front, y0, z0], [X - handle_d, y1, z1], door_color))
        hw = min(0.02, (y1 - y0) * 0.1, drawer_h * 0.3) if drawers_on_top else min(0.02, (y1 - y0) * 0.1)
        hy = y1 - 3 * hw if c % 2 == 0 else y0 + 2 * hw  # doors open in pairs: handles near the shared edge
        zc = z1 - (z1 - z0) * 0.2
        parts.append(_box([X - handle_d, hy, zc - min(0.15, (z1 - z0) * 0.3)], [X, hy + hw, zc], handle))
        if drawers_on_top:
            parts.append(_box([front, y0, Z - drawer_h + gap], [X - handle_d, y1, Z - gap], _jit(rng, color, 0.03)))
            half, yc, zc = min(0.06, (y1 - y0) * 0.2), (y0 + y1) / 2, Z - drawer_h / 2
            parts.append(_box([X - handle_d, yc - half, zc - hw / 2], [X, yc + half, zc + hw / 2], handle))
    return parts


def _tv(e, rng):
    """A thin dark screen in a bezel facing front, on a central or two-foot stand or on a wall bracket."""
    X, Y, Z = e
    bezel = _rgb(rng, "dark" if rng.random() < 0.7 else "metal")
    screen = _rgb(rng, "screen", 0.02)
    on_wall = rng.random() < 0.4
    panel_d = X * (rng.uniform(0.4, 0.7) if on_wall else rng.uniform(0.25, 0.5))
    proud = panel_d * 0.08
    border = min(Y, Z) * rng.uniform(0.01, 0.04)
    z_panel = 0.0 if on_wall else Z * rng.uniform(0.08, 0.18)
    parts = [_box([X - panel_d, 0, z_panel], [X - proud, Y, Z], bezel),
             _box([X - panel_d * 0.5, border, z_panel + border], [X, Y - border, Z - border], screen)]
    stand = _rgb(rng, "metal" if rng.random() < 0.5 else "dark")
    if on_wall:
        parts.append(_box([0, Y * 0.3, Z * 0.3], [X - panel_d, Y * 0.7, Z * 0.7], stand))
        return parts
    foot_t = z_panel * rng.uniform(0.1, 0.25)
    xc = X - panel_d * 0.6
    if rng.random() < 0.5:
        neck = min(Y * 0.05, panel_d * 0.4)
        half = Y * rng.uniform(0.12, 0.25)
        parts += [_box([xc - neck, Y / 2 - neck * 2, foot_t], [xc + neck, Y / 2 + neck * 2, z_panel + border],
                       stand),
                  _box([0, Y / 2 - half, 0], [X, Y / 2 + half, foot_t], _jit(rng, stand))]
    else:
        foot_w = Y * 0.03
        for y in (Y * 0.12, Y * 0.88 - foot_w):
            parts.append(_hexa(lambda i, j, k, y=y: np.array([i * X * (1 - k) + (xc + (i - 0.5) * panel_d * 0.3) * k,
                                                                y + foot_w * j, z_panel * 1.02 * k]), stand))
    return parts


def _refrigerator(e, rng):
    """A tall body with one, two stacked or two side-by-side doors, vertical handles and a bottom grille."""
    X, Y, Z = e
    body = _rgb(rng, "appliance", 0.02)
    handle = _rgb(rng, "metal" if rng.random() < 0.6 else "dark")
    handle_d = min(0.05, X * 0.06)
    door_t = min(0.06, X * 0.07)
    front = X - handle_d - door_t
    grille = Z * rng.uniform(0.03, 0.06)
    gap = min(0.006, Z * 0.004, Y * 0.01)
    parts = [_box([0, 0, 0], [front, Y, Z], _jit(rng, body, 0.03)),
             _box([front, gap, 0], [X - handle_d, Y - gap, grille - gap], _rgb(rng, "dark"))]
    layout = rng.integers(3)
    if layout == 0:
        freezer_on_top = rng.random() < 0.5
        split = grille + (Z - grille) * (rng.uniform(0.55, 0.7) if freezer_on_top else rng.uniform(0.25, 0.35))
        doors = [(0, Y, grille, split), (0, Y, split, Z)]
    elif layout == 1:
        doors = [(0, Y * 0.45, grille, Z), (Y * 0.45, Y, grille, Z)]
    else:
        doors = [(0, Y, grille, Z)]
    hand_high = rng.random() < 0.5
    for k, (y0, y1, z0, z1) in enumerate(doors):
        parts.append(_box([front, y0 + gap, z0 + gap], [X - handle_d, y1 - gap, z1 - gap], _jit(rng, body, 0.02)))
        hw = min(0.03, (y1 - y0) * 0.06)
        near_high = (k == 0) if layout == 1 else hand_high
        hy = y1 - 3 * hw if near_high else y0 + 2 * hw
        length = (z1 - z0) * rng.uniform(0.3, 0.5)
        if layout == 0:  # stacked doors: handles near the split between them
            z_lo = z1 - gap - length * 1.3 if k == 0 else z0 + gap + length * 0.3
        else:
            z_lo = z0 + (z1 - z0) * 0.35
        parts.append(_cylinder([X - handle_d, hy, z_lo], [X, hy + hw, z_lo + length], handle, segments=8))
    return parts


def _oven(e, rng):
    """A box with a dark-windowed door, a bar handle, a control strip with knobs, burners or a backsplash on top."""
    X, Y, Z = e
    body = _rgb(rng, "appliance", 0.02)
    dark = _rgb(rng, "dark")
    metal = _rgb(rng, "metal")
    handle_d = min(0.04, X * 0.06)
    door_t = min(0.04, X * 0.06)
    front = X - handle_d - door_t
    top_h = min(0.02, Z * 0.03)
    burners = rng.random() < 0.5
    body_top = Z - top_h if burners else Z
    parts = []
    if burners:
        r = min(X, Y) * rng.uniform(0.08, 0.12)
        for bx in (0.3, 0.7):
            for by in (0.27, 0.73):
                parts.append(_cylinder(*_cbox(front * bx, Y * by, r, r, body_top - top_h, Z), dark, segments=16))
    else:
        splash = min(0.12, Z * 0.12)
        body_top = Z - splash
        parts.append(_box([0, 0, body_top], [min(0.05, front * 0.1), Y, Z], _jit(rng, body, 0.05)))
    panel_h = (body_top - 0.0) * rng.uniform(0.1, 0.16)
    drawer_h = body_top * rng.uniform(0.08, 0.15) if rng.random() < 0.5 else 0.0
    gap = min(0.004, Z * 0.005)
    parts += [_box([0, 0, 0], [front, Y, body_top], body),
              _box([front, 0, body_top - panel_h], [X - handle_d, Y, body_top], _jit(rng, body, 0.08)),
              _box([front, gap, drawer_h + gap], [X - handle_d, Y - gap, body_top - panel_h - gap],
                   _jit(rng, body, 0.03))]
    if drawer_h:
        parts.append(_box([front, gap, gap], [X - handle_d, Y - gap, drawer_h - gap], _jit(rng, body, 0.03)))
    door_h = body_top - panel_h - drawer_h
    parts.append(_box([front + door_t * 0.5, Y * 0.15, drawer_h + door_h * 0.15],
                      [X - handle_d * 0.7, Y * 0.85, drawer_h + door_h * 0.7], _rgb(rng, "screen")))
    hr = min(handle_d, door_h * 0.05)
    zh = drawer_h + door_h * 0.85
    parts.append(_cylinder([X - handle_d, Y * 0.1, zh - hr / 2], [X, Y * 0.9, zh + hr / 2], metal, axis=1,
                           segments=8))
    knobs = int(rng.integers(2, 7))
    kr = min(panel_h * 0.3, Y / (4 * knobs))
    for k in range(knobs):
        yc = Y * (k + 1) / (knobs + 1)
        zc = body_top - panel_h / 2
        parts.append(_cylinder([front, yc - kr, zc - kr], [X, yc + kr, zc + kr], dark, axis=0, segments=8))
    return parts


def _microwave(e, rng):
    """A box on small feet with a dark-windowed door, a handle and a button panel on one side."""
    X, Y, Z = e
    body = _rgb(rng, "appliance", 0.02)
    handle_d = min(0.025, X * 0.06)
    door_t = min(0.02, X * 0.05)
    front = X - handle_d - door_t
    foot = Z * rng.uniform(0.02, 0.05)
    panel_left = rng.random() < 0.5
    split = Y * rng.uniform(0.68, 0.78)
    door_y, panel_y = ((Y - split, Y), (0, Y - split)) if panel_left else ((0, split), (split, Y))
    gap = min(0.003, Y * 0.01)
    parts = [_box([0, 0, foot], [front, Y, Z], _jit(rng, body, 0.03)),
             _box([front, door_y[0] + gap, foot + gap], [X - handle_d, door_y[1] - gap, Z - gap], body),
             _box([front, panel_y[0] + gap, foot + gap], [X - handle_d, panel_y[1] - gap, Z - gap],
                  _rgb(rng, "dark" if rng.random() < 0.5 else "metal"))]
    fs = min(X, Y) * 0.06
    parts += [_box([x, y, 0], [x + fs, y + fs, foot], _rgb(rng, "dark")) for x in (0, front - fs) for y in (0, Y - fs)]
    w = (door_y[1] - door_y[0])
    parts.append(_box([front + door_t * 0.5, door_y[0] + w * 0.1, foot + (Z - foot) * 0.15],
                      [X - handle_d * 0.7, door_y[1] - w * 0.1 - (w * 0.1 if not panel_left else 0),
                       Z - (Z - foot) * 0.15], _rgb(rng, "screen")))
    hy = door_y[1] - w * 0.06 if not panel_left else door_y[0] + w * 0.02
    parts.append(_box([X - handle_d, hy, foot + (Z - foot) * 0.25], [X, hy + w * 0.04, Z - (Z - foot) * 0.25],
                      _rgb(rng, "metal")))
    pw = panel_y[1] - panel_y[0]
    button = _rgb(rng, "plastic")
    for row in range(4):
        for col in range(2):
            y0 = panel_y[0] + pw * (0.15 + 0.4 * col)
            z0 = foot + (Z - foot) * (0.15 + 0.15 * row)
            parts.append(_box([X - handle_d, y0, z0], [X - handle_d * 0.5, y0 + pw * 0.3, z0 + (Z - foot) * 0.1],
                              button))
    return parts


def _toaster(e, rng):
    """A rounded body on feet with dark bread slots on top and a lever at one end."""
    X, Y, Z = e
    body = _rgb(rng, "metal" if rng.random() < 0.5 else "plastic")
    lever_d = X * rng.uniform(0.05, 0.08)
    feet = Z * rng.uniform(0.02, 0.04)
    slot_up = Z * 0.01
    parts = [_blob([lever_d, 0, feet], [X, Y, Z - slot_up], body, roundness=0.25, flat=0.3, rings=10, segments=20),
             _box([0, Y * 0.42, Z * 0.45], [lever_d * 1.5, Y * 0.58, Z * 0.55], _rgb(rng, "dark"))]
    fs = min(X, Y) * 0.08
    parts += [_box([x, y, 0], [x + fs, y + fs, feet * 1.5], _rgb(rng, "dark"))
              for x in (lever_d + X * 0.1, X * 0.9 - fs) for y in (Y * 0.1, Y * 0.9 - fs)]
    slot = _rgb(rng, "dark")
    for s in range(2):
        yc = Y * (s + 0.5) / 2
        for x0, x1 in ([(0.25, 0.88)] if X < 0.3 or rng.random() < 0.5 else [(0.2, 0.52), (0.58, 0.9)]):
            parts.append(_box([lever_d + (X - lever_d) * x0, yc - Y * 0.05, Z * 0.6],
                              [lever_d + (X - lever_d) * x1, yc + Y * 0.05, Z], slot))
    return parts


def _laptop(e, rng):
    """Open: a base with keyboard and touchpad and a tilted screen at the rear; closed when the box is flat."""
    X, Y, Z = e
    shell = _rgb(rng, "metal" if rng.random() < 0.6 else "dark")
    if Z < 0.3 * min(X, Y):
        logo_t = Z * 0.05
        return [_box([0, 0, 0], [X, Y, Z * 0.5], shell),
                _box([0, Y * 0.005, Z * 0.5], [X * 0.99, Y * 0.995, Z - logo_t], _jit(rng, shell, 0.08)),
                _cylinder(*_cbox(X * 0.45, Y / 2, min(X, Y) * 0.05, min(X, Y) * 0.05, Z - logo_t * 2, Z),
                          _rgb(rng, "white"), segments=12)]
    hinge = X * rng.uniform(0.1, 0.35)
    base_t = Z * rng.uniform(0.05, 0.08)
    lid_t = min(0.01, base_t * 0.6, hinge * 0.5 + 0.002)
    depth = X - hinge
    keys = _rgb(rng, "dark")
    parts = [_box([hinge, 0, 0], [X, Y, base_t], shell),
             _box([hinge + depth * 0.08, Y * 0.06, base_t], [hinge + depth * 0.55, Y * 0.94, base_t * 1.08], keys),
             _box([hinge + depth * 0.62, Y * 0.35, base_t], [hinge + depth * 0.9, Y * 0.65, base_t * 1.04],
                  _jit(rng, shell, 0.1)),
             _hexa(lambda i, j, k: np.array([hinge * (1 - k) + lid_t * i, Y * j, Z * k]), _jit(rng, shell, 0.03))]
    direction = np.array([-hinge, Z])
    length = np.linalg.norm(direction)
    normal = np.array([Z, hinge]) / length
    s = min(lid_t * 0.4, 0.002)

    def screen_corner(i, j, k):
        along = 0.05 + 0.9 * k
        x, z = np.array([hinge + lid_t, 0.0]) + along * np.array([-hinge, Z]) + i * s * normal
        return np.array([x, Y * (0.04 + 0.92 * j), z])

    parts.append(_hexa(screen_corner, _rgb(rng, "screen")))
    return parts


def _keyboard(e, rng):
    """A flat slab with a grid of key bumps, rows along the long side and a space bar in the front row."""
    X, Y, Z = e
    slab = _rgb(rng, "plastic")
    keys = _jit(rng, slab, 0.15)
    slab_top = Z * rng.uniform(0.4, 0.6)
    margin = Y * 0.06
    rows = int(np.clip((Y - 2 * margin) // 0.019, 2, 6))
    cols = int(np.clip((X - 2 * margin) // 0.019, 3, 22))
    px, py = (X - 2 * margin) / cols, (Y - 2 * margin) / rows
    parts = [_box([0, 0, 0], [X, Y, slab_top], slab)]
    for r in range(rows):
        y0 = margin + r * py
        spans = [(c, c + 1) for c in range(cols)]
        if r == rows - 1 and cols >= 8:
            a, b = int(cols * 0.3), int(cols * 0.75)
            spans = [(c, c + 1) for c in range(a)] + [(a, b)] + [(c, c + 1) for c in range(b, cols)]
        for c0, c1 in spans:
            parts.append(_box([margin + c0 * px + px * 0.08, y0 + py * 0.08, slab_top],
                              [margin + c1 * px - px * 0.08, y0 + py * 0.92, Z], keys))
    return parts


def _mouse(e, rng):
    """A domed body with a dark scroll wheel near the front."""
    X, Y, Z = e
    body = _rgb(rng, "plastic")
    parts = [_lathe([(0, 0), (1, 0), (1, 0.15), (0.85, 0.6), (0.5, 0.92), (0, 1)], [0, 0, 0], [X, Y, Z], body,
                    segments=16)]
    parts.append(_cylinder([X * 0.7, Y * 0.45, Z * 0.55], [X * 0.82, Y * 0.55, Z * 0.97], _jit(rng, body, 0.3)
                           if rng.random() < 0.3 else _rgb(rng, "dark"), axis=1, segments=8))
    return parts


def _cell_phone(e, rng):
    """A thin rounded slab (length, width, thickness) with a dark screen on its top face."""
    L, W, T = e
    body = _rgb(rng, "metal" if rng.random() < 0.5 else "plastic")
    screen_up = T * 0.12
    return [_blob([0, 0, 0], [L, W, T - screen_up], body, roundness=0.2, flat=0.4),
            _box([L * 0.04, W * 0.06, T * 0.5], [L * 0.96, W * 0.94, T], _rgb(rng, "screen", 0.02))]


def _book_parts(lo, hi, thick_axis: int, spine_axis: int, cover, rng: np.random.Generator) -> list[Mesh]:
    """One book in [lo, hi]: two cover boards, a spine on the high side of ``spine_axis``, inset cream pages."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
    size = hi - lo
    board = min(0.003, size[thick_axis] * 0.12)
    spine = min(0.004, size[spine_axis] * 0.05)
    inset = size * 0.03
    parts = []
    for side in (0, 1):
        b_lo, b_hi = lo.copy(), hi.copy()
        if side:
            b_lo[thick_axis] = hi[thick_axis] - board
        else:
            b_hi[thick_axis] = lo[thick_axis] + board
        parts.append(_box(b_lo, b_hi, cover))
    s_lo = lo.copy()
    s_lo[spine_axis] = hi[spine_axis] - spine
    parts.append(_box(s_lo, hi, _jit(rng, cover, 0.1)))
    p_lo, p_hi = lo + inset, hi - inset
    p_lo[thick_axis], p_hi[thick_axis] = lo[thick_axis] + board, hi[thick_axis] - board
    p_hi[spine_axis] = hi[spine_axis] - spine
    parts.append(_box(p_lo, p_hi, _rgb(rng, "paper", 0.03)))
    return parts


def _book(e, rng):
    """A single book, its thickness along the extent's smallest side, its spine facing the middle one's high end."""
    thick = int(np.argmin(e))
    rest = [a for a in range(3) if a != thick]
    spine = rest[int(np.argmin(e[rest]))]
    return _book_parts([0, 0, 0], e, thick, spine, _rgb(rng, "cover"), rng)


def _book_group(e, rng):
    """Several books of different colours and sizes: a stack if the box is flat, else a row standing upright."""
    X, Y, Z = e
    parts = []
    if Z < min(X, Y):
        count = int(np.clip(round(Z / rng.uniform(0.025, 0.05)), 2, 10))
        heights = rng.uniform(0.6, 1.4, count)
        edges = np.concatenate([[0.0], np.cumsum(heights) / heights.sum() * Z])
        full = rng.integers(count)
        for b in range(count):
            fx, fy = (1.0, 1.0) if b == full else rng.uniform(0.7, 1.0, 2)
            x0, y0 = rng.uniform(0, 1 - fx) * X, rng.uniform(0, 1 - fy) * Y
            spine = int(rng.integers(2))
            parts += _book_parts([x0, y0, edges[b]], [x0 + fx * X, y0 + fy * Y, edges[b + 1]], 2, spine,
                                 _rgb(rng, "cover"), rng)
        return parts
    along = 0 if X >= Y else 1
    length, depth = e[along], e[1 - along]
    count = int(np.clip(round(length / rng.uniform(0.02, 0.045)), 2, 16))
    widths = rng.uniform(0.6, 1.4, count)
    edges = np.concatenate([[0.0], np.cumsum(widths) / widths.sum() * length])
    tallest, deepest = rng.integers(count), rng.integers(count)
    for b in range(count):
        lo, hi = np.zeros(3), np.zeros(3)
        lo[along], hi[along] = edges[b], edges[b + 1]
        d = depth if b == deepest else depth * rng.uniform(0.75, 1.0)
        lo[1 - along], hi[1 - along] = depth - d, depth
        hi[2] = Z if b == tallest else Z * rng.uniform(0.7, 1.0)
        parts += _book_parts(lo, hi, along, 1 - along, _rgb(rng, "cover"), rng)
    return parts


def _clock(e, rng):
    """A wall clock (rim, face, hands) when one side is thin, else a desk clock: a rounded box with a round face."""
    thin = int(np.argmin(e))
    rest = np.delete(e, thin)
    frame = _rgb(rng, "wood" if rng.random() < 0.4 else "plastic")
    face = _rgb(rng, "white", 0.04)
    hands = _rgb(rng, "dark")
    lo, hi = np.zeros(3), np.array(e, dtype=np.float64)
    if e[thin] < 0.5 * rest.min():
        t = e[thin]
        face_lo, face_hi = lo + e * 0.1, hi - e * 0.1
        face_lo[thin], face_hi[thin] = t * 0.2, t * 0.6
        parts = [_torus(lo, hi, frame, axis=thin, tube=0.12, segments=24),
                 _cylinder(face_lo, face_hi, face, axis=thin, segments=24)]
        for axis, reach in zip((a for a in range(3) if a != thin), rng.permutation([0.85, 0.72])):
            hand_lo, hand_hi = e * 0.48, e * 0.52
            hand_lo[thin], hand_hi[thin] = t * 0.6, t * 0.7
            hand_hi[axis] = e[axis] * reach
            parts.append(_box(hand_lo, hand_hi, hands))
        return parts
    X, Y, Z = e
    depth = X * rng.uniform(0.05, 0.1)
    r = min(Y, Z) * rng.uniform(0.3, 0.42)
    return [_blob([0, 0, 0], [X - depth, Y, Z], frame, roundness=0.3, flat=0.3),
            _cylinder([X - depth * 1.5, Y / 2 - r, Z / 2 - r], [X - depth * 0.5, Y / 2 + r, Z / 2 + r], face,
                      axis=0, segments=20),
            _box([X - depth * 0.5, Y / 2 - r * 0.05, Z / 2 - r * 0.05], [X, Y / 2 + r * 0.05, Z / 2 + r * 0.8], hands)]


# --- small objects ---------------------------------------------------------------------------------------------

def _bottle(e, rng):
    """A body with a label band, shoulders, a neck and a cap; upright unless the box is long and low."""
    X, Y, Z = e
    axis = 2 if Z >= 0.55 * max(X, Y) else (0 if X >= Y else 1)
    glass = _rgb(rng, "bottle")
    neck = rng.uniform(0.25, 0.45)
    shoulder = rng.uniform(0.5, 0.7)
    neck_top = rng.uniform(0.85, 0.93)
    label = [glass, glass, glass, _rgb(rng, "label"), glass, glass, glass, glass]
    l0, l1 = shoulder * rng.uniform(0.15, 0.3), shoulder * rng.uniform(0.7, 0.9)
    profile = [(0, 0), (0.95, 0), (1, 0.02), (1, l0), (1, l1), (1, shoulder), (neck, shoulder + (neck_top - shoulder)
                                                                               * 0.4), (neck, neck_top), (0, neck_top)]
    cap_lo, cap_hi = np.zeros(3), np.array(e, dtype=np.float64)
    for a in range(3):
        if a == axis:
            cap_lo[a] = e[a] * (neck_top - 0.03)
        else:
            cap_lo[a], cap_hi[a] = e[a] * (0.5 - neck * 0.6), e[a] * (0.5 + neck * 0.6)
    return [_lathe(profile, [0, 0, 0], e, label, axis=axis, segments=16),
            _cylinder(cap_lo, cap_hi, _rgb(rng, "plastic"), axis=axis, segments=12)]


def _cup(e, rng):
    """An open-topped cup, tapered and handleless when round, a mug with a ring handle when the box is longer."""
    X, Y, Z = e
    ceramic = _rgb(rng, "ceramic")
    inner = _jit(rng, ceramic, 0.08)
    floor = _rgb(rng, "soil") if rng.random() < 0.3 else inner
    handle = X > 1.12 * Y
    foot = 1.0 if handle else rng.uniform(0.7, 0.9)
    wall = 0.1
    profile = [(0, 0), (foot, 0), (1, 1), (1 - wall, 1), (foot - wall, 0.1), (0, 0.1)]
    body_x = max(Y, X * 0.75) if handle else X
    parts = [_lathe(profile, [0, 0, 0], [body_x, Y, Z], [ceramic, ceramic, ceramic, inner, floor], segments=20)]
    if handle:
        parts.append(_torus([body_x - (X - body_x) * 0.6, Y / 2 - Y * 0.06, Z * 0.2], [X, Y / 2 + Y * 0.06, Z * 0.85],
                            _jit(rng, ceramic, 0.05), axis=1, tube=0.3, segments=16, sides=8))
    return parts


def _wine_glass(e, rng):
    """A foot, a thin stem and an open bowl, in two tints of glass."""
    glass = _rgb(rng, "glass", 0.03)
    stem_color = _jit(rng, glass, 0.06)
    foot = rng.uniform(0.6, 0.85)
    stem = rng.uniform(0.06, 0.1)
    st = rng.uniform(0.3, 0.5)
    bowl = [(0.35, st + 0.06), (0.85, st + 0.25 * (1 - st)), (1.0, st + 0.55 * (1 - st)), (0.92, 1.0)]
    wall = 0.05
    inner = [(r - wall, h) for r, h in reversed(bowl)]
    inner[-1] = (0.3, st + 0.09)
    profile = [(0, 0), (foot, 0), (foot * 0.95, 0.02), (stem, 0.06), (stem, st)] + bowl + inner + [(0, st + 0.08)]
    colors = [stem_color] * 4 + [glass] * (len(profile) - 5)
    return [_lathe(profile, [0, 0, 0], e, colors, segments=20)]


def _bowl(e, rng):
    """An open hemispherical bowl on a foot ring, glazed in another colour inside."""
    outer_color = _rgb(rng, "ceramic")
    inner_color = _jit(rng, outer_color, 0.1) if rng.random() < 0.5 else _rgb(rng, "ceramic")
    foot = rng.uniform(0.35, 0.55)
    foot_h = rng.uniform(0.04, 0.08)
    wall = rng.uniform(0.05, 0.08)
    start = np.arcsin(foot)
    outer = [(float(np.sin(a)), foot_h + (1 - foot_h) * float((np.cos(start) - np.cos(a)) / np.cos(start)))
             for a in np.linspace(start, np.pi / 2, 6)]
    inner = [(r - wall, min(h + wall * 0.5, 1.0)) for r, h in reversed(outer)]
    profile = [(0, 0), (foot, 0)] + outer + inner + [(0, inner[-1][1])]
    colors = [outer_color] * (len(outer) + 1) + [inner_color] * (len(inner) + 1)
    return [_lathe(profile, [0, 0, 0], e, colors, segments=20)]


def _knife(e, rng):
    """A handle with a bolster and a blade tapering to its tip (length, width, thickness)."""
    L, W, T = e
    handle_l = L * rng.uniform(0.35, 0.45)
    blade_t = T * 0.25
    handle = _rgb(rng, "wood" if rng.random() < 0.4 else "dark")
    steel = _rgb(rng, "metal")
    return [_blob([0, W * 0.35, 0], [handle_l, W, T], handle, roundness=0.5, flat=0.6),
            _box([handle_l * 0.95, W * 0.3, T * 0.15], [handle_l * 1.05, W, T * 0.85], _jit(rng, steel)),
            _hexa(lambda i, j, k: np.array([handle_l + (L - handle_l) * i, W * (0.85 * i + (1 - 0.85 * i) * j),
                                            T / 2 + (k - 0.5) * blade_t]), steel)]


def _bent_handle(L: float, W: float, T: float, end: float, width: float, color) -> Mesh:
    """A utensil handle from the top of the box at a = 0 down to its bottom at a = ``end``, ``width`` relative."""
    t = T * 0.3
    return _hexa(lambda i, j, k: np.array([end * i, W * (0.5 + (j - 0.5) * width * (1 - 0.3 * i)),
                                           (T - t) * (1 - i) + t * k]), color)


def _fork(e, rng):
    """A bent handle, a neck widening to the head and three or four tines (length, width, thickness)."""
    L, W, T = e
    metal = _rgb(rng, "metal")
    handle_color = metal if rng.random() < 0.6 else _rgb(rng, "plastic")
    handle_l, tine_l = L * rng.uniform(0.55, 0.62), L * rng.uniform(0.2, 0.28)
    t = T * 0.3
    parts = [_bent_handle(L, W, T, handle_l, 0.35, _jit(rng, handle_color)),
             _hexa(lambda i, j, k: np.array([handle_l + (L - tine_l - handle_l) * i,
                                             W * (0.5 + (j - 0.5) * (0.25 + 0.75 * i)), t * k]), _jit(rng, metal))]
    tines = int(rng.integers(3, 5))
    width = W / (tines * 1.6 - 0.6)
    for n in range(tines):
        y0 = n * width * 1.6
        parts.append(_box([L - tine_l, y0, 0], [L, y0 + width, t], metal))
    return parts


def _spoon(e, rng):
    """A bent handle and an oval head (length, width, thickness)."""
    L, W, T = e
    metal = _rgb(rng, "metal")
    handle_color = metal if rng.random() < 0.6 else _rgb(rng, "plastic")
    handle_l = L * rng.uniform(0.6, 0.7)
    return [_bent_handle(L, W, T, handle_l, 0.3, _jit(rng, handle_color)),
            _blob([handle_l * 0.95, 0, 0], [L, W, T * 0.45], _jit(rng, metal), roundness=0.9, flat=0.8)]


def _banana(e, rng):
    """A curved tapering tube, yellow with a dark tip and a stalk at the other end (length, bend, thickness)."""
    L, B, D = e
    k = 9
    s = np.linspace(0.0, 1.0, k)
    sag = max(B - D, 0.0) / max(L, 1e-9)
    points = np.column_stack([s, sag * (2 * s - 1) ** 2, np.zeros(k)])
    radii = D / L / 2 * np.clip(np.sin(np.pi * (0.08 + 0.84 * s)) ** 0.5, 0.3, 1.0)
    radii[-2:] = radii.max() * 0.3
    yellow = _jit(rng, np.array([0.6, 0.75, 0.2] if rng.random() < 0.15 else [0.9, 0.8, 0.2]), 0.06)
    colors = [_rgb(rng, "soil")] * 2 + [yellow] * (k - 3) + [_rgb(rng, "bark")] * 2
    return [_fit([_tube(points, radii, colors, segments=10)], [0, 0, 0], e)]


def _apple(e, rng):
    """A dimpled body with a stalk standing in the top dimple, maybe a leaf."""
    body = _rgb(rng, "fruit")
    stalk = _rgb(rng, "bark")
    profile = [(0, 0.06), (0.5, 0), (0.85, 0.12), (1, 0.45), (0.9, 0.78), (0.55, 0.92), (0.2, 0.86), (0, 0.82)]
    parts = [_lathe(profile, [0, 0, 0], e, body, segments=16),
             _cylinder([e[0] * 0.47, e[1] * 0.47, e[2] * 0.78], [e[0] * 0.53, e[1] * 0.53, e[2]], stalk, segments=6)]
    if rng.random() < 0.4:
        parts.append(_blob([e[0] * 0.53, e[1] * 0.45, e[2] * 0.9], [e[0] * 0.75, e[1] * 0.55, e[2] * 0.96],
                           _rgb(rng, "foliage"), rings=4, segments=8))
    return parts


def _orange(e, rng):
    """A sphere with a small green calyx on top."""
    body = np.array([0.95, 0.55, 0.1]) + rng.uniform(-0.05, 0.05, 3)
    return [_blob([0, 0, 0], [e[0], e[1], e[2] * 0.98], np.clip(body, 0, 1), rings=10, segments=16),
            _cylinder(*_cbox(e[0] / 2, e[1] / 2, e[0] * 0.08, e[1] * 0.08, e[2] * 0.95, e[2]), _rgb(rng, "foliage"),
                      segments=8)]


def _cake(e, rng):
    """Sponge and cream layers, round or square, maybe on a plate, with candles or berries on top."""
    X, Y, Z = e
    square = max(X, Y) > 1.3 * min(X, Y) or rng.random() < 0.2
    plate = rng.random() < 0.5
    deco = rng.random() < 0.6
    deco_h = Z * rng.uniform(0.1, 0.25) if deco else 0.0
    plate_h = Z * 0.05 if plate else 0.0
    radius = rng.uniform(0.8, 0.92) if plate else 1.0
    sponge, cream = _rgb(rng, "sponge"), _rgb(rng, "icing")

    def layer(z0, z1, r, color):
        lo, hi = _cbox(X / 2, Y / 2, X / 2 * r, Y / 2 * r, z0, z1)
        return _box(lo, hi, color) if square else _cylinder(lo, hi, color, segments=24)

    parts = [layer(0, plate_h, 1.0, _rgb(rng, "white"))] if plate else []
    layers = int(rng.integers(2, 4))
    top = Z - deco_h
    edges = np.linspace(plate_h, top, 2 * layers)
    for i in range(2 * layers - 1):
        parts.append(layer(edges[i], edges[i + 1], radius * 0.99 if i % 2 == 0 else radius,
                           _jit(rng, sponge if i % 2 == 0 else cream)))
    if deco:
        candles = rng.random() < 0.5
        color = _rgb(rng, "plastic") if candles else _rgb(rng, "berry")
        n = int(rng.integers(3, 8))
        size = min(X, Y) * (0.03 if candles else 0.06)
        for i in range(n):
            a = 2 * np.pi * i / n
            cx, cy = X / 2 + X / 2 * radius * 0.6 * np.cos(a), Y / 2 + Y / 2 * radius * 0.6 * np.sin(a)
            box = _cbox(cx, cy, size, size, top - deco_h * 0.05, Z)
            parts.append(_cylinder(*box, color, segments=6) if candles else _blob(*box, color, rings=4, segments=6))
    return parts


def _potted_plant(e, rng):
    """A pot with soil and foliage: a bush of leafy blobs, a small tree on a trunk, or a fan of long leaves."""
    X, Y, Z = e
    pot_r = min(X, Y) / 2 * rng.uniform(0.45, 0.8)
    pot_h = Z * (rng.uniform(0.15, 0.25) if Z > 1.0 else rng.uniform(0.25, 0.4))
    pot = _rgb(rng, "pot")
    parts = [_lathe([(0, 0), (0.72, 0), (0.95, 0.85), (1, 0.87), (1, 1), (0.88, 1), (0.88, 0.94), (0, 0.94)],
                    *_cbox(X / 2, Y / 2, pot_r, pot_r, 0, pot_h),
                    [pot, pot, pot, pot, pot, pot, _rgb(rng, "soil")], segments=16)]
    leaf = _rgb(rng, "foliage")
    style = rng.integers(3) if Z > 1.0 else rng.choice([0, 2])
    foliage = []
    if style == 2:
        for _ in range(int(rng.integers(3, 6))):  # leaves in opposite pairs keep the fan centred on the pot
            a, lean = rng.uniform(0, np.pi), rng.uniform(0.2, 0.8)
            for side in (1, -1):
                tip = np.array([side * np.cos(a) * lean, side * np.sin(a) * lean, 1.0])
                foliage.append(_slab([0, 0, 0], tip, [-np.sin(a), np.cos(a), 0], 0.1, 0.01, _jit(rng, leaf, 0.06),
                                     tip_width=0.01))
        canopy_z = pot_h * 0.85
    else:
        for _ in range(int(rng.integers(6, 12))):
            c = rng.uniform(-1, 1, 3)
            r = rng.uniform(0.3, 0.55)
            foliage.append(_blob(c - r, c + r, _jit(rng, leaf, 0.08), rings=6, segments=10))
        canopy_z = pot_h * 0.8 if style == 0 else Z * rng.uniform(0.45, 0.6)
    parts.append(_fit(foliage, [0, 0, canopy_z], [X, Y, Z]))
    if style == 1:
        trunk = min(X, Y) * 0.03
        parts.append(_cylinder(*_cbox(X / 2, Y / 2, trunk, trunk, pot_h * 0.9, canopy_z + (Z - canopy_z) * 0.3),
                               _rgb(rng, "bark"), segments=8))
    return parts


def _person(e, rng):
    """Legs, torso, arms, neck, head and hair: standing if the box is at least 1.45 m tall, else sitting."""
    X, Y, Z = e
    skin, hair = _rgb(rng, "skin", 0.03), _rgb(rng, "hair", 0.03)
    shirt, trousers, shoes = _rgb(rng, "clothes"), _rgb(rng, "trousers"), _rgb(rng, "dark")
    long_sleeves = rng.random() < 0.5
    standing = Z >= 1.45
    height = 1.75 if standing else 1.3
    hip_z, shoulder_z = (0.92, 1.42) if standing else (0.5, 0.95)
    width = Y / Z * height
    depth = X / Z * height
    spread = float(np.clip(width / 2 - 0.27, 0.0, 0.6))
    parts = []
    for side in (-1, 1):
        hip = np.array([0.0, side * 0.1, hip_z])
        if standing:
            stride = float(np.clip(depth - 0.3, 0.0, 0.8)) * side / 2
            ankle = np.array([stride, side * 0.11, 0.09])
            knee = (hip + ankle) / 2 + np.array([0.02, 0, 0])
        else:
            reach = float(np.clip(depth - 0.25, 0.25, 0.7))
            knee = np.array([reach, side * 0.11, hip_z])
            ankle = np.array([reach, side * 0.11, 0.09])
        parts.append(_tube([hip, knee, ankle], [0.075, 0.06, 0.05], trousers, segments=10))
        parts.append(_blob(ankle + [-0.06, -0.05, -0.09], ankle + [0.19, 0.05, -0.01], shoes, 0.5, rings=4,
                           segments=8))
        shoulder = np.array([0.0, side * 0.21, shoulder_z])
        if standing:
            hand = np.array([rng.uniform(-0.12, 0.15), side * (0.25 + spread), hip_z - rng.uniform(0.0, 0.1)])
        else:
            hand = np.array([knee[0] * 0.7, side * (0.18 + spread), hip_z + 0.08])
        elbow = (shoulder + hand) / 2 + np.array([-0.05 if standing else 0.0, side * 0.02, 0.0 if standing else 0.1])
        sleeve = shirt if long_sleeves else skin
        parts.append(_tube([shoulder, (shoulder + elbow) / 2, elbow, hand], [0.05, 0.045, 0.04, 0.035],
                           [shirt, shirt, shirt, sleeve, sleeve], segments=8))
        parts.append(_blob(hand - 0.045, hand + 0.045, skin, rings=4, segments=8))
    parts.append(_blob([-0.12, -0.2, hip_z - 0.05], [0.12, 0.2, shoulder_z + 0.06], shirt, 0.5, rings=6,
                       segments=12))
    neck_top = shoulder_z + 0.12
    parts.append(_cylinder([-0.05, -0.05, shoulder_z], [0.05, 0.05, neck_top], skin, segments=8))
    head_top = height - 0.015
    parts.append(_blob([-0.1, -0.08, neck_top - 0.03], [0.1, 0.08, head_top], skin, rings=8, segments=12))
    parts.append(_blob([-0.11, -0.085, head_top - 0.14], [0.07, 0.085, height], hair, 0.8, rings=6, segments=12))
    return [_fit(parts, [0, 0, 0], e)]


# --- supports and clutter --------------------------------------------------------------------------------------

def _counter(e, rng):
    """A kitchen counter: a cabinet run with doors (maybe drawers), a recessed kick board and an overhanging top."""
    X, Y, Z = e
    top_t = Z * rng.uniform(0.03, 0.06)
    overhang = X * rng.uniform(0.03, 0.06)
    kick = Z * rng.uniform(0.06, 0.12)
    color = _rgb(rng, "wood" if rng.random() < 0.5 else "paint")
    body = _cabinet_front(np.array([X - overhang, Y, Z - top_t - kick]), rng, color, plinth=False,
                          drawers_on_top=rng.random() < 0.6)
    lifted = [Mesh(m.vertices + [0, 0, kick], m.triangles, m.colors) for m in body]
    return lifted + [_box([0, 0, 0], [(X - overhang) * 0.93, Y, kick], _rgb(rng, "dark")),
                     _box([0, 0, Z - top_t], [X, Y, Z], _rgb(rng, "stone"))]


def _cabinet(e, rng):
    """A box carcass with doors and handles, on a plinth or short legs, with a top slab."""
    X, Y, Z = e
    color = _rgb(rng, "wood" if rng.random() < 0.6 else "paint")
    top_t = Z * rng.uniform(0.02, 0.04)
    on_legs = rng.random() < 0.4
    leg_h = Z * rng.uniform(0.05, 0.12) if on_legs else 0.0
    body = _cabinet_front(np.array([X, Y, Z - top_t - leg_h]), rng, color, plinth=not on_legs,
                          drawers_on_top=rng.random() < 0.3)
    parts = [Mesh(m.vertices + [0, 0, leg_h], m.triangles, m.colors) for m in body]
    parts.append(_box([0, 0, Z - top_t], [X * 0.96, Y, Z], _jit(rng, color, 0.06)))
    if on_legs:
        parts += _legs(0, X * 0.9, 0, Y, min(X, Y) * 0.06, 0, leg_h, _rgb(rng, "dark"), rng)
    return parts


def _nightstand(e, rng):
    """A small cabinet on legs or a plinth with one to three drawers (knobs) above an optional door."""
    X, Y, Z = e
    color = _rgb(rng, "wood" if rng.random() < 0.7 else "paint")
    knob_d = min(0.03, X * 0.07)
    front_t = min(0.02, X * 0.05)
    front = X - knob_d - front_t
    top_t = Z * rng.uniform(0.03, 0.06)
    on_legs = rng.random() < 0.6
    base = Z * rng.uniform(0.08, 0.2) if on_legs else Z * 0.04
    parts = [_box([0, 0, base], [front, Y, Z - top_t], color),
             _box([0, 0, Z - top_t], [X - knob_d, Y, Z], _jit(rng, color, 0.06))]
    if on_legs:
        parts += _legs(0, front, 0, Y, min(X, Y) * 0.07, 0, base, _jit(rng, color, 0.1), rng)
    else:
        parts.append(_box([0, 0, 0], [front * 0.95, Y, base], _rgb(rng, "dark")))
    drawers = int(rng.integers(1, 4))
    with_door = drawers < 3 and rng.random() < 0.5
    height = Z - top_t - base
    drawer_h = height * (0.3 if with_door else 1.0 / drawers)
    gap = min(0.003, height * 0.01)
    knob = _rgb(rng, "metal" if rng.random() < 0.5 else "wood")
    fronts = [(Z - top_t - (d + 1) * drawer_h, Z - top_t - d * drawer_h) for d in range(drawers if not with_door
                                                                                         else 1)]
    if with_door:
        fronts.append((base, Z - top_t - drawer_h))
    kr = min(Y * 0.04, drawer_h * 0.15)
    for z0, z1 in fronts:
        parts.append(_box([front, gap, z0 + gap], [X - knob_d, Y - gap, z1 - gap], _jit(rng, color, 0.04)))
        zc = (z0 + z1) / 2 if z1 - z0 <= drawer_h * 1.01 else z1 - drawer_h * 0.5
        parts.append(_cylinder([X - knob_d, Y / 2 - kr, zc - kr], [X, Y / 2 + kr, zc + kr], knob, axis=0,
                               segments=8))
    return parts


def _shelf(e, rng):
    """Open shelving: side panels (or corner posts), evenly spaced boards, maybe a back panel and a kick board."""
    X, Y, Z = e
    color = _rgb(rng, "wood" if rng.random() < 0.7 else "paint")
    board_t = min(0.025, Z * 0.03) * rng.uniform(0.7, 1.0)
    levels = int(np.clip(round(Z / rng.uniform(0.28, 0.42)), 1, 8))
    posts = rng.random() < 0.3
    parts = []
    if posts:
        post = min(X, Y) * 0.06
        parts += _legs(0, X, 0, Y, post, 0, Z, _rgb(rng, "metal"), rng, round_legs=True)
        side = 0.0
        back = 0.0
        bottom = Z * 0.05
    else:
        side = min(0.025, Y * 0.06) * rng.uniform(0.7, 1.0)
        parts += [_box([0, 0, 0], [X, side, Z], color), _box([0, Y - side, 0], [X, Y, Z], _jit(rng, color, 0.03))]
        back = min(0.01, X * 0.05) if rng.random() < 0.6 else 0.0
        bottom = Z * rng.uniform(0.0, 0.08)
        if back:
            parts.append(_box([0, side, bottom], [back, Y - side, Z], _jit(rng, color, 0.15)))
        if bottom:
            parts.append(_box([X * 0.05, side, 0], [X * 0.95, Y - side, bottom], _rgb(rng, "dark")))
    for z in np.linspace(bottom, Z - board_t, levels + 1):
        parts.append(_box([back, side, z], [X, Y - side, z + board_t], _jit(rng, color, 0.03)))
    return parts


def _door(e, rng):
    """A door in its frame: jambs and header, a leaf (maybe with raised panels) and a lever handle on both faces."""
    X, Y, Z = e
    paint = _rgb(rng, "paint")
    leaf_color = _rgb(rng, "wood") if rng.random() < 0.5 else _jit(rng, paint, 0.1)
    frame = min(0.08, Y * 0.08, Z * 0.05) * rng.uniform(0.6, 1.0)
    leaf_t = X * rng.uniform(0.35, 0.6)
    x0, x1 = (X - leaf_t) / 2, (X + leaf_t) / 2
    gap = min(0.004, Y * 0.005, Z * 0.005)
    parts = [_box([0, 0, 0], [X, frame, Z], paint), _box([0, Y - frame, 0], [X, Y, Z], paint),
             _box([0, frame, Z - frame], [X, Y - frame, Z], _jit(rng, paint, 0.03)),
             _box([x0, frame + gap, gap], [x1, Y - frame - gap, Z - frame - gap], leaf_color)]
    proud = (X - leaf_t) / 2 * 0.25
    inner_w, inner_h = Y - 2 * frame, Z - frame
    if rng.random() < 0.6:
        rows = int(rng.integers(1, 4))
        for r in range(rows):
            for c in range(2):
                y0 = frame + inner_w * (0.1 + 0.43 * c)
                z0 = inner_h * (0.08 + 0.88 * r / rows)
                lo, hi = [x0 - proud, y0, z0], [x0, y0 + inner_w * 0.37, z0 + inner_h * 0.88 / rows * 0.85]
                parts.append(_box(lo, hi, _jit(rng, leaf_color, 0.05)))
                parts.append(_box([x1, lo[1], lo[2]], [x1 + proud, hi[1], hi[2]], _jit(rng, leaf_color, 0.05)))
    metal = _rgb(rng, "metal")
    zh = min(1.0, Z * 0.47)
    yh = Y - frame - inner_w * 0.1
    reach = (X - leaf_t) / 2 * 0.9
    r = min(0.03, inner_w * 0.04, Z * 0.02)
    lever = _jit(rng, metal)
    for rose, grip in (((x0 - reach * 0.5, x0), (x0 - reach, x0 - reach * 0.45)),
                       ((x1, x1 + reach * 0.5), (x1 + reach * 0.45, x1 + reach))):
        parts.append(_cylinder([rose[0], yh - r, zh - r], [rose[1], yh + r, zh + r], metal, axis=0, segments=8))
        parts.append(_box([grip[0], yh - inner_w * 0.15, zh - r * 0.4], [grip[1], yh + r * 0.4, zh + r * 0.4], lever))
    return parts


def _rug(e, rng):
    """A very thin slab tiled with coloured patches: a border round a field of stripes or checks."""
    X, Y, Z = e
    colors = [_rgb(rng, "rug") for _ in range(3)]
    parts = []
    border = min(X, Y) * rng.uniform(0.06, 0.14) if rng.random() < 0.7 else 0.0
    if border:
        parts += [_box([0, 0, 0], [X, border, Z], colors[0]), _box([0, Y - border, 0], [X, Y, Z], colors[0]),
                  _box([0, border, 0], [border, Y - border, Z], colors[0]),
                  _box([X - border, border, 0], [X, Y - border, Z], colors[0])]
    x0, y0, x1, y1 = border, border, X - border, Y - border
    if rng.random() < 0.5:
        nx, ny = int(rng.integers(2, 6)), int(rng.integers(2, 6))
        xs, ys = np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1)
        for i in range(nx):
            for j in range(ny):
                parts.append(_box([xs[i], ys[j], 0], [xs[i + 1], ys[j + 1], Z], _jit(rng, colors[1 + (i + j) % 2])))
    else:
        count = int(rng.integers(3, 9))
        along_x = rng.random() < 0.5
        widths = rng.uniform(0.5, 1.5, count)
        cuts = np.concatenate([[0.0], np.cumsum(widths) / widths.sum()])
        for s in range(count):
            if along_x:
                lo, hi = [x0 + (x1 - x0) * cuts[s], y0, 0], [x0 + (x1 - x0) * cuts[s + 1], y1, Z]
            else:
                lo, hi = [x0, y0 + (y1 - y0) * cuts[s], 0], [x1, y0 + (y1 - y0) * cuts[s + 1], Z]
            parts.append(_box(lo, hi, _jit(rng, colors[s % 3])))
    return parts


def _cardboard_box(e, rng):
    """A cardboard box with a tape strip over the top and down two ends, maybe a shipping label."""
    X, Y, Z = e
    tape_t = min(0.0015, Z * 0.02, X * 0.02)
    tape_w = min(0.05, Y * 0.2) * rng.uniform(0.6, 1.0)
    tape = _rgb(rng, "tape", 0.03)
    yc = Y / 2
    parts = [_box([tape_t, 0, 0], [X - tape_t, Y, Z - tape_t], _rgb(rng, "cardboard", 0.03)),
             _box([0, yc - tape_w / 2, Z - tape_t], [X, yc + tape_w / 2, Z], tape),
             _box([0, yc - tape_w / 2, Z * 0.75], [tape_t, yc + tape_w / 2, Z - tape_t], tape),
             _box([X - tape_t, yc - tape_w / 2, Z * 0.75], [X, yc + tape_w / 2, Z - tape_t], tape)]
    if rng.random() < 0.5:
        parts.append(_box([X * 0.15, yc + tape_w, Z - tape_t], [X * 0.45, min(yc + tape_w + Y * 0.25, Y * 0.95), Z],
                          _rgb(rng, "white")))
    return parts


# --- public builders -------------------------------------------------------------------------------------------

_OBJECTS: dict[str, Callable] = {
    "bottle": _bottle, "cup": _long_x(_cup), "knife": _long_first(_knife), "bowl": _bowl,
    "wine glass": _wine_glass, "fork": _long_first(_fork), "spoon": _long_first(_spoon),
    "banana": _long_first(_banana), "apple": _apple, "orange": _orange, "cake": _cake,
    "potted plant": _potted_plant, "mouse": _long_x(_mouse), "keyboard": _long_x(_keyboard), "laptop": _laptop,
    "cell phone": _long_first(_cell_phone), "book": _book, "clock": _clock, "chair": _chair, "table": _table,
    "couch": _couch, "bed": _bed, "toilet": _toilet, "tv": _tv, "microwave": _microwave, "toaster": _long_x(_toaster),
    "refrigerator": _refrigerator, "oven": _oven, "sink": _sink, "person": _person,
}
_SUPPORTS: dict[str, Callable] = {"counter": _counter, "shelf": _shelf, "cabinet": _cabinet,
                                  "nightstand": _nightstand}
_CLUTTER: dict[str, Callable] = {"door": _door, "rug": _rug, "shelf": _shelf, "box": _cardboard_box}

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
        build = _book_group if class_name == "book" else _row_group(build)
    return _build(build, extent, rng, facing)


def support_mesh(kind: str, extent, rng: np.random.Generator, facing: int = 0) -> Mesh:
    """A mesh of furniture that small objects stand on (counter, shelf, cabinet, nightstand), filling ``extent``."""
    return _build(_lookup(_SUPPORTS, kind, "support kind"), extent, rng, facing)


def clutter_mesh(kind: str, extent, rng: np.random.Generator, facing: int = 0) -> Mesh:
    """A mesh of a non-RVSU distractor (door, rug, shelf, box) that a detector must learn to ignore."""
    return _build(_lookup(_CLUTTER, kind, "clutter kind"), extent, rng, facing)


#: Plausible (min, max) full extents (depth, width, height) per class, front at +x, from BenchBot's maps and
#: catalogue furniture; some classes have two variants (open / closed laptop, standing / sitting person, chair /
#: stool, dining / coffee table, whole toilet / bowl only). Widened on 2026-12-14 towards the per-class sizes in
#: BenchBot's ground truths (chairs and toilets lower, tables 0.3-0.92 m, TVs and bottles smaller), they still
#: hold only 170 of its 340 single objects' boxes (footprint turned either way), so version 5 of the random
#: layouts takes half of its boxes from BenchBot's own (``random_scene.benchbot_size_share``).
_TYPICAL: dict[str, tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]] = {
    "bottle": (((0.06, 0.06, 0.13), (0.11, 0.11, 0.4)),),
    "cup": (((0.07, 0.07, 0.08), (0.1, 0.1, 0.12)), ((0.1, 0.07, 0.08), (0.13, 0.1, 0.12))),
    "knife": (((0.18, 0.02, 0.012), (0.32, 0.045, 0.025)),),
    "bowl": (((0.12, 0.12, 0.05), (0.3, 0.3, 0.12)),),
    "wine glass": (((0.07, 0.07, 0.15), (0.1, 0.1, 0.24)),),
    "fork": (((0.16, 0.02, 0.012), (0.21, 0.03, 0.02)),),
    "spoon": (((0.14, 0.03, 0.012), (0.2, 0.045, 0.025)),),
    "banana": (((0.16, 0.035, 0.06), (0.24, 0.045, 0.11)),),
    "apple": (((0.065, 0.065, 0.065), (0.09, 0.09, 0.09)),),
    "orange": (((0.065, 0.065, 0.065), (0.095, 0.095, 0.095)),),
    "cake": (((0.15, 0.15, 0.08), (0.32, 0.32, 0.2)),),
    "potted plant": (((0.25, 0.25, 0.3), (0.5, 0.5, 0.8)), ((0.5, 0.5, 1.0), (1.0, 1.0, 2.0))),
    "mouse": (((0.1, 0.055, 0.03), (0.125, 0.07, 0.045)),),
    "keyboard": (((0.12, 0.35, 0.02), (0.18, 0.47, 0.04)),),
    "laptop": (((0.3, 0.3, 0.2), (0.42, 0.4, 0.3)), ((0.21, 0.3, 0.015), (0.26, 0.38, 0.03))),
    "cell phone": (((0.13, 0.06, 0.007), (0.17, 0.085, 0.012)),),
    "book": (((0.15, 0.2, 0.015), (0.23, 0.3, 0.06)), ((0.02, 0.15, 0.2), (0.06, 0.23, 0.3))),
    "clock": (((0.03, 0.2, 0.2), (0.07, 0.4, 0.4)), ((0.06, 0.1, 0.1), (0.1, 0.2, 0.2))),
    "chair": (((0.45, 0.42, 0.75), (0.65, 0.6, 1.3)), ((0.4, 0.4, 0.38), (0.6, 0.6, 0.6))),
    "table": (((0.6, 0.8, 0.7), (1.0, 1.8, 0.92)), ((0.4, 0.6, 0.3), (0.9, 1.3, 0.5))),
    "couch": (((0.8, 1.4, 0.75), (1.0, 2.4, 0.95)),),
    "bed": (((1.9, 0.9, 0.7), (2.2, 1.9, 1.2)),),
    "toilet": (((0.6, 0.35, 0.7), (0.75, 0.45, 0.85)), ((0.45, 0.35, 0.26), (0.7, 0.45, 0.45))),
    "tv": (((0.05, 0.45, 0.25), (0.25, 1.6, 1.0)),),
    "microwave": (((0.33, 0.45, 0.26), (0.42, 0.55, 0.32)),),
    "toaster": (((0.15, 0.25, 0.17), (0.2, 0.32, 0.22)),),
    "refrigerator": (((0.65, 0.6, 1.6), (0.85, 0.95, 1.95)),),
    "oven": (((0.55, 0.55, 0.85), (0.68, 0.77, 0.95)),),
    "sink": (((0.4, 0.45, 0.15), (0.6, 0.7, 0.25)), ((0.4, 0.45, 0.85), (0.6, 0.7, 1.0))),
    "person": (((0.3, 0.45, 1.5), (0.6, 0.75, 1.95)), ((0.5, 0.45, 1.15), (0.75, 0.6, 1.4))),
}


def typical_extent(class_name: str, rng: np.random.Generator) -> np.ndarray:
    """A plausible random full extent (dx, dy, dz) in metres for ``class_name`` (front at +x), for random scenes."""
    variants = _lookup(_TYPICAL, class_name, "class")
    lo, hi = (np.array(b) for b in variants[rng.integers(len(variants))])
    extent = rng.uniform(lo, hi)
    if class_name in ("bottle", "bowl", "wine glass", "apple", "orange", "cake"):
        extent[1] = extent[0] * rng.uniform(0.97, 1.03)
    if class_name == "clock":
        extent[2] = extent[1]
    if class_name == "tv":
        extent[2] = extent[1] * 9 / 16 * rng.uniform(1.0, 1.2)
    return extent
