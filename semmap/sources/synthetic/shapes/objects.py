"""The other RVSU classes: books and clocks, tabletop things (bottles, cups, glasses, bowls, cutlery, fruit,
cake), potted plants and people.

Builders follow ``furniture``'s convention: parts in the box [0, e] of the local extent, front at +x. Things
without a front of their own (fruit, utensils, books) take their long axis from the extent.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from semmap.sources.synthetic.shapes.palettes import jit, rgb
from semmap.sources.synthetic.shapes.primitives import (Mesh, blob, box, cbox, cylinder, fit, hexa, lathe, long_first,
                                                        long_x, slab, torus, tube)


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
        parts.append(box(b_lo, b_hi, cover))
    s_lo = lo.copy()
    s_lo[spine_axis] = hi[spine_axis] - spine
    parts.append(box(s_lo, hi, jit(rng, cover, 0.1)))
    p_lo, p_hi = lo + inset, hi - inset
    p_lo[thick_axis], p_hi[thick_axis] = lo[thick_axis] + board, hi[thick_axis] - board
    p_hi[spine_axis] = hi[spine_axis] - spine
    parts.append(box(p_lo, p_hi, rgb(rng, "paper", 0.03)))
    return parts


def _book(e, rng):
    """A single book, its thickness along the extent's smallest side, its spine facing the middle one's high end."""
    thick = int(np.argmin(e))
    rest = [a for a in range(3) if a != thick]
    spine = rest[int(np.argmin(e[rest]))]
    return _book_parts([0, 0, 0], e, thick, spine, rgb(rng, "cover"), rng)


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
                                 rgb(rng, "cover"), rng)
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
        parts += _book_parts(lo, hi, along, 1 - along, rgb(rng, "cover"), rng)
    return parts


def _clock(e, rng):
    """A wall clock (rim, face, hands) when one side is thin, else a desk clock: a rounded box with a round face."""
    thin = int(np.argmin(e))
    rest = np.delete(e, thin)
    frame = rgb(rng, "wood" if rng.random() < 0.4 else "plastic")
    face = rgb(rng, "white", 0.04)
    hands = rgb(rng, "dark")
    lo, hi = np.zeros(3), np.array(e, dtype=np.float64)
    if e[thin] < 0.5 * rest.min():
        t = e[thin]
        face_lo, face_hi = lo + e * 0.1, hi - e * 0.1
        face_lo[thin], face_hi[thin] = t * 0.2, t * 0.6
        parts = [torus(lo, hi, frame, axis=thin, tube=0.12, segments=24),
                 cylinder(face_lo, face_hi, face, axis=thin, segments=24)]
        for axis, reach in zip((a for a in range(3) if a != thin), rng.permutation([0.85, 0.72])):
            hand_lo, hand_hi = e * 0.48, e * 0.52
            hand_lo[thin], hand_hi[thin] = t * 0.6, t * 0.7
            hand_hi[axis] = e[axis] * reach
            parts.append(box(hand_lo, hand_hi, hands))
        return parts
    X, Y, Z = e
    depth = X * rng.uniform(0.05, 0.1)
    r = min(Y, Z) * rng.uniform(0.3, 0.42)
    return [blob([0, 0, 0], [X - depth, Y, Z], frame, roundness=0.3, flat=0.3),
            cylinder([X - depth * 1.5, Y / 2 - r, Z / 2 - r], [X - depth * 0.5, Y / 2 + r, Z / 2 + r], face,
                     axis=0, segments=20),
            box([X - depth * 0.5, Y / 2 - r * 0.05, Z / 2 - r * 0.05], [X, Y / 2 + r * 0.05, Z / 2 + r * 0.8], hands)]


# --- small objects ---------------------------------------------------------------------------------------------

def _bottle(e, rng):
    """A body with a label band, shoulders, a neck and a cap; upright unless the box is long and low."""
    X, Y, Z = e
    axis = 2 if Z >= 0.55 * max(X, Y) else (0 if X >= Y else 1)
    glass = rgb(rng, "bottle")
    neck = rng.uniform(0.25, 0.45)
    shoulder = rng.uniform(0.5, 0.7)
    neck_top = rng.uniform(0.85, 0.93)
    label = [glass, glass, glass, rgb(rng, "label"), glass, glass, glass, glass]
    l0, l1 = shoulder * rng.uniform(0.15, 0.3), shoulder * rng.uniform(0.7, 0.9)
    profile = [(0, 0), (0.95, 0), (1, 0.02), (1, l0), (1, l1), (1, shoulder), (neck, shoulder + (neck_top - shoulder)
                                                                               * 0.4), (neck, neck_top), (0, neck_top)]
    cap_lo, cap_hi = np.zeros(3), np.array(e, dtype=np.float64)
    for a in range(3):
        if a == axis:
            cap_lo[a] = e[a] * (neck_top - 0.03)
        else:
            cap_lo[a], cap_hi[a] = e[a] * (0.5 - neck * 0.6), e[a] * (0.5 + neck * 0.6)
    return [lathe(profile, [0, 0, 0], e, label, axis=axis, segments=16),
            cylinder(cap_lo, cap_hi, rgb(rng, "plastic"), axis=axis, segments=12)]


def _cup(e, rng):
    """An open-topped cup, tapered and handleless when round, a mug with a ring handle when the box is longer."""
    X, Y, Z = e
    ceramic = rgb(rng, "ceramic")
    inner = jit(rng, ceramic, 0.08)
    floor = rgb(rng, "soil") if rng.random() < 0.3 else inner
    handle = X > 1.12 * Y
    foot = 1.0 if handle else rng.uniform(0.7, 0.9)
    wall = 0.1
    profile = [(0, 0), (foot, 0), (1, 1), (1 - wall, 1), (foot - wall, 0.1), (0, 0.1)]
    body_x = max(Y, X * 0.75) if handle else X
    parts = [lathe(profile, [0, 0, 0], [body_x, Y, Z], [ceramic, ceramic, ceramic, inner, floor], segments=20)]
    if handle:
        parts.append(torus([body_x - (X - body_x) * 0.6, Y / 2 - Y * 0.06, Z * 0.2], [X, Y / 2 + Y * 0.06, Z * 0.85],
                           jit(rng, ceramic, 0.05), axis=1, tube=0.3, segments=16, sides=8))
    return parts


def _wine_glass(e, rng):
    """A foot, a thin stem and an open bowl, in two tints of glass."""
    glass = rgb(rng, "glass", 0.03)
    stem_color = jit(rng, glass, 0.06)
    foot = rng.uniform(0.6, 0.85)
    stem = rng.uniform(0.06, 0.1)
    st = rng.uniform(0.3, 0.5)
    bowl = [(0.35, st + 0.06), (0.85, st + 0.25 * (1 - st)), (1.0, st + 0.55 * (1 - st)), (0.92, 1.0)]
    wall = 0.05
    inner = [(r - wall, h) for r, h in reversed(bowl)]
    inner[-1] = (0.3, st + 0.09)
    profile = [(0, 0), (foot, 0), (foot * 0.95, 0.02), (stem, 0.06), (stem, st)] + bowl + inner + [(0, st + 0.08)]
    colors = [stem_color] * 4 + [glass] * (len(profile) - 5)
    return [lathe(profile, [0, 0, 0], e, colors, segments=20)]


def _bowl(e, rng):
    """An open hemispherical bowl on a foot ring, glazed in another colour inside."""
    outer_color = rgb(rng, "ceramic")
    inner_color = jit(rng, outer_color, 0.1) if rng.random() < 0.5 else rgb(rng, "ceramic")
    foot = rng.uniform(0.35, 0.55)
    foot_h = rng.uniform(0.04, 0.08)
    wall = rng.uniform(0.05, 0.08)
    start = np.arcsin(foot)
    outer = [(float(np.sin(a)), foot_h + (1 - foot_h) * float((np.cos(start) - np.cos(a)) / np.cos(start)))
             for a in np.linspace(start, np.pi / 2, 6)]
    inner = [(r - wall, min(h + wall * 0.5, 1.0)) for r, h in reversed(outer)]
    profile = [(0, 0), (foot, 0)] + outer + inner + [(0, inner[-1][1])]
    colors = [outer_color] * (len(outer) + 1) + [inner_color] * (len(inner) + 1)
    return [lathe(profile, [0, 0, 0], e, colors, segments=20)]


def _knife(e, rng):
    """A handle with a bolster and a blade tapering to its tip (length, width, thickness)."""
    L, W, T = e
    handle_l = L * rng.uniform(0.35, 0.45)
    blade_t = T * 0.25
    handle = rgb(rng, "wood" if rng.random() < 0.4 else "dark")
    steel = rgb(rng, "metal")
    return [blob([0, W * 0.35, 0], [handle_l, W, T], handle, roundness=0.5, flat=0.6),
            box([handle_l * 0.95, W * 0.3, T * 0.15], [handle_l * 1.05, W, T * 0.85], jit(rng, steel)),
            hexa(lambda i, j, k: np.array([handle_l + (L - handle_l) * i, W * (0.85 * i + (1 - 0.85 * i) * j),
                                           T / 2 + (k - 0.5) * blade_t]), steel)]


def _bent_handle(L: float, W: float, T: float, end: float, width: float, color) -> Mesh:
    """A utensil handle from the top of the box at a = 0 down to its bottom at a = ``end``, ``width`` relative."""
    t = T * 0.3
    return hexa(lambda i, j, k: np.array([end * i, W * (0.5 + (j - 0.5) * width * (1 - 0.3 * i)),
                                          (T - t) * (1 - i) + t * k]), color)


def _fork(e, rng):
    """A bent handle, a neck widening to the head and three or four tines (length, width, thickness)."""
    L, W, T = e
    metal = rgb(rng, "metal")
    handle_color = metal if rng.random() < 0.6 else rgb(rng, "plastic")
    handle_l, tine_l = L * rng.uniform(0.55, 0.62), L * rng.uniform(0.2, 0.28)
    t = T * 0.3
    parts = [_bent_handle(L, W, T, handle_l, 0.35, jit(rng, handle_color)),
             hexa(lambda i, j, k: np.array([handle_l + (L - tine_l - handle_l) * i,
                                            W * (0.5 + (j - 0.5) * (0.25 + 0.75 * i)), t * k]), jit(rng, metal))]
    tines = int(rng.integers(3, 5))
    width = W / (tines * 1.6 - 0.6)
    for n in range(tines):
        y0 = n * width * 1.6
        parts.append(box([L - tine_l, y0, 0], [L, y0 + width, t], metal))
    return parts


def _spoon(e, rng):
    """A bent handle and an oval head (length, width, thickness)."""
    L, W, T = e
    metal = rgb(rng, "metal")
    handle_color = metal if rng.random() < 0.6 else rgb(rng, "plastic")
    handle_l = L * rng.uniform(0.6, 0.7)
    return [_bent_handle(L, W, T, handle_l, 0.3, jit(rng, handle_color)),
            blob([handle_l * 0.95, 0, 0], [L, W, T * 0.45], jit(rng, metal), roundness=0.9, flat=0.8)]


def _banana(e, rng):
    """A curved tapering tube, yellow with a dark tip and a stalk at the other end (length, bend, thickness)."""
    L, B, D = e
    k = 9
    s = np.linspace(0.0, 1.0, k)
    sag = max(B - D, 0.0) / max(L, 1e-9)
    points = np.column_stack([s, sag * (2 * s - 1) ** 2, np.zeros(k)])
    radii = D / L / 2 * np.clip(np.sin(np.pi * (0.08 + 0.84 * s)) ** 0.5, 0.3, 1.0)
    radii[-2:] = radii.max() * 0.3
    yellow = jit(rng, np.array([0.6, 0.75, 0.2] if rng.random() < 0.15 else [0.9, 0.8, 0.2]), 0.06)
    colors = [rgb(rng, "soil")] * 2 + [yellow] * (k - 3) + [rgb(rng, "bark")] * 2
    return [fit([tube(points, radii, colors, segments=10)], [0, 0, 0], e)]


def _apple(e, rng):
    """A dimpled body with a stalk standing in the top dimple, maybe a leaf."""
    body = rgb(rng, "fruit")
    stalk = rgb(rng, "bark")
    profile = [(0, 0.06), (0.5, 0), (0.85, 0.12), (1, 0.45), (0.9, 0.78), (0.55, 0.92), (0.2, 0.86), (0, 0.82)]
    parts = [lathe(profile, [0, 0, 0], e, body, segments=16),
             cylinder([e[0] * 0.47, e[1] * 0.47, e[2] * 0.78], [e[0] * 0.53, e[1] * 0.53, e[2]], stalk, segments=6)]
    if rng.random() < 0.4:
        parts.append(blob([e[0] * 0.53, e[1] * 0.45, e[2] * 0.9], [e[0] * 0.75, e[1] * 0.55, e[2] * 0.96],
                          rgb(rng, "foliage"), rings=4, segments=8))
    return parts


def _orange(e, rng):
    """A sphere with a small green calyx on top."""
    body = np.array([0.95, 0.55, 0.1]) + rng.uniform(-0.05, 0.05, 3)
    return [blob([0, 0, 0], [e[0], e[1], e[2] * 0.98], np.clip(body, 0, 1), rings=10, segments=16),
            cylinder(*cbox(e[0] / 2, e[1] / 2, e[0] * 0.08, e[1] * 0.08, e[2] * 0.95, e[2]), rgb(rng, "foliage"),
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
    sponge, cream = rgb(rng, "sponge"), rgb(rng, "icing")

    def layer(z0, z1, r, color):
        lo, hi = cbox(X / 2, Y / 2, X / 2 * r, Y / 2 * r, z0, z1)
        return box(lo, hi, color) if square else cylinder(lo, hi, color, segments=24)

    parts = [layer(0, plate_h, 1.0, rgb(rng, "white"))] if plate else []
    layers = int(rng.integers(2, 4))
    top = Z - deco_h
    edges = np.linspace(plate_h, top, 2 * layers)
    for i in range(2 * layers - 1):
        parts.append(layer(edges[i], edges[i + 1], radius * 0.99 if i % 2 == 0 else radius,
                           jit(rng, sponge if i % 2 == 0 else cream)))
    if deco:
        candles = rng.random() < 0.5
        color = rgb(rng, "plastic") if candles else rgb(rng, "berry")
        n = int(rng.integers(3, 8))
        size = min(X, Y) * (0.03 if candles else 0.06)
        for i in range(n):
            a = 2 * np.pi * i / n
            cx, cy = X / 2 + X / 2 * radius * 0.6 * np.cos(a), Y / 2 + Y / 2 * radius * 0.6 * np.sin(a)
            spot = cbox(cx, cy, size, size, top - deco_h * 0.05, Z)
            parts.append(cylinder(*spot, color, segments=6) if candles else blob(*spot, color, rings=4, segments=6))
    return parts


def _potted_plant(e, rng):
    """A pot with soil and foliage: a bush of leafy blobs, a small tree on a trunk, or a fan of long leaves."""
    X, Y, Z = e
    pot_r = min(X, Y) / 2 * rng.uniform(0.45, 0.8)
    pot_h = Z * (rng.uniform(0.15, 0.25) if Z > 1.0 else rng.uniform(0.25, 0.4))
    pot = rgb(rng, "pot")
    parts = [lathe([(0, 0), (0.72, 0), (0.95, 0.85), (1, 0.87), (1, 1), (0.88, 1), (0.88, 0.94), (0, 0.94)],
                   *cbox(X / 2, Y / 2, pot_r, pot_r, 0, pot_h),
                   [pot, pot, pot, pot, pot, pot, rgb(rng, "soil")], segments=16)]
    leaf = rgb(rng, "foliage")
    style = rng.integers(3) if Z > 1.0 else rng.choice([0, 2])
    foliage = []
    if style == 2:
        for _ in range(int(rng.integers(3, 6))):  # leaves in opposite pairs keep the fan centred on the pot
            a, lean = rng.uniform(0, np.pi), rng.uniform(0.2, 0.8)
            for side in (1, -1):
                tip = np.array([side * np.cos(a) * lean, side * np.sin(a) * lean, 1.0])
                foliage.append(slab([0, 0, 0], tip, [-np.sin(a), np.cos(a), 0], 0.1, 0.01, jit(rng, leaf, 0.06),
                                    tip_width=0.01))
        canopy_z = pot_h * 0.85
    else:
        for _ in range(int(rng.integers(6, 12))):
            c = rng.uniform(-1, 1, 3)
            r = rng.uniform(0.3, 0.55)
            foliage.append(blob(c - r, c + r, jit(rng, leaf, 0.08), rings=6, segments=10))
        canopy_z = pot_h * 0.8 if style == 0 else Z * rng.uniform(0.45, 0.6)
    parts.append(fit(foliage, [0, 0, canopy_z], [X, Y, Z]))
    if style == 1:
        trunk = min(X, Y) * 0.03
        parts.append(cylinder(*cbox(X / 2, Y / 2, trunk, trunk, pot_h * 0.9, canopy_z + (Z - canopy_z) * 0.3),
                              rgb(rng, "bark"), segments=8))
    return parts


def _person(e, rng):
    """Legs, torso, arms, neck, head and hair: standing if the box is at least 1.45 m tall, else sitting."""
    X, Y, Z = e
    skin, hair = rgb(rng, "skin", 0.03), rgb(rng, "hair", 0.03)
    shirt, trousers, shoes = rgb(rng, "clothes"), rgb(rng, "trousers"), rgb(rng, "dark")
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
        parts.append(tube([hip, knee, ankle], [0.075, 0.06, 0.05], trousers, segments=10))
        parts.append(blob(ankle + [-0.06, -0.05, -0.09], ankle + [0.19, 0.05, -0.01], shoes, 0.5, rings=4,
                          segments=8))
        shoulder = np.array([0.0, side * 0.21, shoulder_z])
        if standing:
            hand = np.array([rng.uniform(-0.12, 0.15), side * (0.25 + spread), hip_z - rng.uniform(0.0, 0.1)])
        else:
            hand = np.array([knee[0] * 0.7, side * (0.18 + spread), hip_z + 0.08])
        elbow = (shoulder + hand) / 2 + np.array([-0.05 if standing else 0.0, side * 0.02, 0.0 if standing else 0.1])
        sleeve = shirt if long_sleeves else skin
        parts.append(tube([shoulder, (shoulder + elbow) / 2, elbow, hand], [0.05, 0.045, 0.04, 0.035],
                          [shirt, shirt, shirt, sleeve, sleeve], segments=8))
        parts.append(blob(hand - 0.045, hand + 0.045, skin, rings=4, segments=8))
    parts.append(blob([-0.12, -0.2, hip_z - 0.05], [0.12, 0.2, shoulder_z + 0.06], shirt, 0.5, rings=6,
                      segments=12))
    neck_top = shoulder_z + 0.12
    parts.append(cylinder([-0.05, -0.05, shoulder_z], [0.05, 0.05, neck_top], skin, segments=8))
    head_top = height - 0.015
    parts.append(blob([-0.1, -0.08, neck_top - 0.03], [0.1, 0.08, head_top], skin, rings=8, segments=12))
    parts.append(blob([-0.11, -0.085, head_top - 0.14], [0.07, 0.085, height], hair, 0.8, rings=6, segments=12))
    return [fit(parts, [0, 0, 0], e)]


#: Builders of this module's RVSU classes, by class name; long thin things take their long side from the extent.
OBJECTS: dict[str, Callable] = {
    "bottle": _bottle, "cup": long_x(_cup), "knife": long_first(_knife), "bowl": _bowl, "wine glass": _wine_glass,
    "fork": long_first(_fork), "spoon": long_first(_spoon), "banana": long_first(_banana), "apple": _apple,
    "orange": _orange, "cake": _cake, "potted plant": _potted_plant, "book": _book, "clock": _clock,
    "person": _person,
}
#: Builders of a group (BenchBot's ``isgroup``) for the classes whose groups are more than a row of singles.
GROUPS: dict[str, Callable] = {"book": _book_group}
