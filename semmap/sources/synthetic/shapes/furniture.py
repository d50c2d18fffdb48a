"""Furniture: the RVSU furniture classes (chair, table, couch, bed, toilet, sink) and the supports that small
objects stand on (counter, shelf, cabinet, nightstand).

Builders here and in ``appliances``, ``objects`` and ``clutter`` take the local extent e = (depth X, width Y,
height Z) with the front at +x and a generator, and return parts filling the box [0, e]; the public builders
in ``semmap.sources.synthetic.shapes`` centre and turn them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from semmap.sources.synthetic.shapes.palettes import jit, rgb
from semmap.sources.synthetic.shapes.primitives import Mesh, blob, box, cbox, cylinder, hexa, lathe, torus


def _legs(x0: float, x1: float, y0: float, y1: float, size: float, z0: float, z1: float, color,
          rng: np.random.Generator, round_legs: bool | None = None) -> list[Mesh]:
    """Four legs at the corners of the rectangle [x0, x1] x [y0, y1], square or round, maybe tapered."""
    round_legs = rng.random() < 0.4 if round_legs is None else round_legs
    taper = rng.uniform(0.6, 1.0)
    legs = []
    for x in (x0, x1 - size):
        for y in (y0, y1 - size):
            lo, hi = np.array([x, y, z0]), np.array([x + size, y + size, z1])
            legs.append(cylinder(lo, hi, color, segments=8, bottom=taper) if round_legs else box(lo, hi, color))
    return legs


def _chair(e, rng):
    """Four legs, a seat and a backrest (a solid panel, or posts with a rail and slats) at the rear."""
    X, Y, Z = e
    frame = rgb(rng, "wood" if rng.random() < 0.65 else "metal")
    seat_color = rgb(rng, "fabric") if rng.random() < 0.6 else jit(rng, frame, 0.1)
    seat_top = Z * rng.uniform(0.42, 0.56)
    seat_t = seat_top * rng.uniform(0.06, 0.14)
    leg = min(X, Y) * rng.uniform(0.05, 0.1)
    parts = [box([0, 0, seat_top - seat_t], [X, Y, seat_top], seat_color)]
    if rng.random() < 0.5:
        back_t = min(X * 0.12, 0.05) * rng.uniform(0.6, 1.0)
        slant = min(X * 0.1, 0.06) * rng.uniform(0.0, 1.0)
        margin = Y * rng.uniform(0.0, 0.08)
        back_color = seat_color if rng.random() < 0.5 else jit(rng, frame)
        parts.append(hexa(lambda i, j, k: np.array([slant * (1 - k) + back_t * i, margin + (Y - 2 * margin) * j,
                                                    seat_top + (Z - seat_top) * k]), back_color))
        parts += _legs(0, X, 0, Y, leg, 0, seat_top - seat_t, frame, rng)
    else:
        round_legs = rng.random() < 0.4
        parts += _legs(0, X, 0, Y, leg, 0, seat_top - seat_t, frame, rng, round_legs)[2:]  # the front pair
        for y in (0, Y - leg):
            parts.append(box([0, y, 0], [leg, y + leg, Z], frame))
        rail = (Z - seat_top) * rng.uniform(0.15, 0.35)
        parts.append(box([0, leg, Z - rail], [leg * 0.8, Y - leg, Z], jit(rng, frame)))
        slats = int(rng.integers(0, 5))
        for s in range(slats):
            w = (Y - 2 * leg) / (2 * slats + 1)
            y0 = leg + w * (2 * s + 1)
            parts.append(box([leg * 0.1, y0, seat_top], [leg * 0.7, y0 + w, Z - rail], jit(rng, frame)))
    if rng.random() < 0.5:
        z = (seat_top - seat_t) * rng.uniform(0.15, 0.35)
        for y in (0, Y - leg):
            parts.append(box([leg, y + leg * 0.2, z], [X - leg, y + leg * 0.8, z + leg * 0.6], frame))
    return parts


def _table(e, rng):
    """A top on four legs (with or without an apron) or on a pedestal; the top is round now and then."""
    X, Y, Z = e
    top_color = rgb(rng, "wood" if rng.random() < 0.7 else "stone")
    leg_color = jit(rng, top_color, 0.12) if rng.random() < 0.5 else rgb(rng, "metal")
    top_t = Z * rng.uniform(0.03, 0.08)
    round_top = abs(X - Y) < 0.15 * max(X, Y) and rng.random() < 0.35
    lo, hi = np.array([0, 0, Z - top_t]), np.array([X, Y, Z])
    parts = [cylinder(lo, hi, top_color, segments=32) if round_top else box(lo, hi, top_color)]
    if rng.random() < (0.6 if round_top else 0.2):
        radius = min(X, Y) * rng.uniform(0.04, 0.08)
        foot_h = Z * rng.uniform(0.02, 0.05)
        parts.append(cylinder(*cbox(X / 2, Y / 2, radius, radius, foot_h * 0.5, Z - top_t), leg_color))
        spread = rng.uniform(0.25, 0.4)
        parts.append(cylinder(*cbox(X / 2, Y / 2, X * spread, Y * spread, 0, foot_h), jit(rng, leg_color),
                              segments=24, top=0.7))
        return parts
    leg = min(X, Y) * rng.uniform(0.04, 0.08)
    inset = min(X, Y) * (0.16 if round_top else rng.uniform(0.0, 0.06))
    parts += _legs(inset, X - inset, inset, Y - inset, leg, 0, Z - top_t, leg_color, rng)
    if rng.random() < 0.6:
        apron = Z * rng.uniform(0.06, 0.12)
        z0, z1 = Z - top_t - apron, Z - top_t
        a0, a1 = inset + leg * 0.2, leg * 0.6
        parts += [box([inset + leg, a0, z0], [X - inset - leg, a0 + a1, z1], leg_color),
                  box([inset + leg, Y - a0 - a1, z0], [X - inset - leg, Y - a0, z1], leg_color),
                  box([a0, inset + leg, z0], [a0 + a1, Y - inset - leg, z1], leg_color),
                  box([X - a0 - a1, inset + leg, z0], [X - a0, Y - inset - leg, z1], leg_color)]
    return parts


def _couch(e, rng):
    """Base on short legs, a backrest at the rear, two armrests, seat and back cushions, maybe throw pillows."""
    X, Y, Z = e
    fabric = rgb(rng, "fabric")
    cushion = jit(rng, fabric, 0.08) if rng.random() < 0.6 else rgb(rng, "fabric")
    leg_h = Z * rng.uniform(0.04, 0.12)
    seat_h = Z * rng.uniform(0.45, 0.55)
    cushion_t = (seat_h - leg_h) * rng.uniform(0.25, 0.4)
    base_top = seat_h - cushion_t
    back_d = X * rng.uniform(0.15, 0.25)
    arm_w = min(Y * 0.15, 0.25) * rng.uniform(0.5, 1.0) if rng.random() < 0.85 else 0.0
    arm_h = base_top + (Z - base_top) * rng.uniform(0.3, 0.6)
    leg = min(X, Y) * 0.05
    parts = _legs(0, X, 0, Y, leg, 0, leg_h, rgb(rng, "dark" if rng.random() < 0.5 else "wood"), rng)
    parts += [box([0, 0, leg_h], [X, Y, base_top], jit(rng, fabric)),
              box([0, 0, base_top], [back_d, Y, Z], fabric)]
    if arm_w:
        parts += [box([back_d, 0, base_top], [X, arm_w, arm_h], jit(rng, fabric)),
                  box([back_d, Y - arm_w, base_top], [X, Y, arm_h], jit(rng, fabric))]
    inner = Y - 2 * arm_w
    count = max(1, int(round(inner / rng.uniform(0.55, 0.75))))
    gap = inner * 0.01
    back_top = seat_h + (Z - seat_h) * rng.uniform(0.7, 0.95)
    back_c = (X - back_d) * rng.uniform(0.15, 0.25)
    for c in range(count):
        y0, y1 = arm_w + inner * c / count + gap, arm_w + inner * (c + 1) / count - gap
        parts.append(blob([back_d, y0, base_top], [X * rng.uniform(0.97, 1.0), y1, seat_h], jit(rng, cushion),
                          roundness=0.3, flat=0.4))
        parts.append(blob([back_d, y0, seat_h], [back_d + back_c, y1, back_top], jit(rng, cushion),
                          roundness=0.3, flat=0.5))
    for p in range(int(rng.integers(0, 3))):
        size = min(inner, X - back_d) * rng.uniform(0.2, 0.3)
        y0 = arm_w + gap if p == 0 else Y - arm_w - gap - size
        parts.append(blob([back_d + back_c, y0, seat_h], [back_d + back_c + size * 0.4, y0 + size,
                                                         min(seat_h + size, Z)], rgb(rng, "fabric"), 0.5))
    return parts


def _bed(e, rng):
    """Headboard at the rear, frame on legs, mattress, maybe a duvet and a footboard, one or two pillows."""
    X, Y, Z = e
    wood = rgb(rng, "wood" if rng.random() < 0.6 else "fabric")
    head_t = min(0.1, X * 0.05) * rng.uniform(0.6, 1.0)
    leg_h = Z * rng.uniform(0.05, 0.15)
    frame_top = Z * rng.uniform(0.3, 0.4)
    mattress_top = frame_top + (Z - frame_top) * rng.uniform(0.35, 0.55)
    foot_t = head_t * rng.uniform(0.6, 1.0) if rng.random() < 0.4 else 0.0
    parts = [box([0, 0, 0], [head_t, Y, Z], wood),
             box([head_t, 0, leg_h], [X - foot_t, Y, frame_top], jit(rng, wood))]
    leg = min(X, Y) * 0.04
    if foot_t:
        parts.append(box([X - foot_t, 0, 0], [X, Y, frame_top + (mattress_top - frame_top) * rng.uniform(1.0, 1.6)],
                         jit(rng, wood)))
    else:
        parts += [box([X - leg, y, 0], [X, y + leg, leg_h], jit(rng, wood)) for y in (0, Y - leg)]
    inset = min(X, Y) * rng.uniform(0.0, 0.02)
    parts.append(blob([head_t + inset, inset, frame_top], [X - foot_t - inset, Y - inset, mattress_top],
                      rgb(rng, "bedding"), roundness=0.15, flat=0.3))
    if rng.random() < 0.7:
        quilt_lo = [head_t + (X - head_t) * rng.uniform(0.25, 0.35), inset * 0.5,
                    frame_top + (mattress_top - frame_top) * 0.4]
        quilt_top = mattress_top + (Z - mattress_top) * rng.uniform(0.05, 0.15)
        quilt_hi = [X - foot_t - inset * 0.5, Y - inset * 0.5, quilt_top]
        parts.append(blob(quilt_lo, quilt_hi, rgb(rng, "bedding"), roundness=0.15, flat=0.25))
    pillows = 1 if Y < 1.2 else 2
    pillow_h = min(0.16, (Z - mattress_top) * 0.9) * rng.uniform(0.6, 1.0)
    pillow_d = (X - head_t) * rng.uniform(0.12, 0.18)
    color = rgb(rng, "bedding")
    for p in range(pillows):
        y0, y1 = Y * (0.08 + 0.86 * p / pillows), Y * (0.08 + 0.86 * (p + 1) / pillows) - Y * 0.02
        parts.append(blob([head_t + 0.01 * X, y0, mattress_top - pillow_h * 0.2],
                          [head_t + 0.01 * X + pillow_d, y1, mattress_top + pillow_h * 0.8], jit(rng, color),
                          roundness=0.45, flat=0.6))
    return parts


def _toilet(e, rng):
    """Pedestal bowl with a seat ring and lid, a tank at the rear with a flush lever (no tank if the box is low)."""
    X, Y, Z = e
    white = rgb(rng, "white", 0.03)
    seat = jit(rng, white, 0.05) if rng.random() < 0.7 else rgb(rng, "wood" if rng.random() < 0.5 else "dark")
    has_tank = Z > 0.5
    tank_d = X * rng.uniform(0.25, 0.33)
    seat_top = Z * rng.uniform(0.5, 0.58) if has_tank else Z
    seat_t = seat_top * rng.uniform(0.05, 0.08)
    parts = []
    if has_tank:
        lid_t = (Z - seat_top) * rng.uniform(0.08, 0.15)
        tank_z0 = seat_top * rng.uniform(0.75, 1.0)
        parts += [box([0, 0.03 * Y, tank_z0], [tank_d * 0.95, 0.97 * Y, Z - lid_t], jit(rng, white)),
                  box([0, 0, Z - lid_t], [tank_d, Y, Z], jit(rng, white)),
                  box([tank_d * 0.95, 0.75 * Y, Z - lid_t * 3], [tank_d * 0.95 + X * 0.03, 0.9 * Y, Z - lid_t * 2],
                      rgb(rng, "metal"))]
        bowl_y = (0.08 * Y, 0.92 * Y)
    else:
        parts.append(box([0, 0.25 * Y, Z * 0.2], [X * 0.2, 0.75 * Y, Z * 0.9], jit(rng, white)))
        bowl_y = (0.0, Y)
    x0 = tank_d * 0.3 if has_tank else X * 0.15
    foot = rng.uniform(0.45, 0.6)
    parts.append(lathe([(0, 0), (foot, 0), (foot * 0.9, 0.3), (0.85, 0.7), (1.0, 0.95), (1.0, 1.0), (0.8, 1.0),
                        (0.55, 0.6), (0, 0.55)], [x0, bowl_y[0], 0], [X, bowl_y[1], seat_top - seat_t],
                       [white] * 6 + [rgb(rng, "white", 0.08)] * 2))
    ring_lo, ring_hi = [x0 + (X - x0) * 0.02, bowl_y[0], seat_top - seat_t], [X, bowl_y[1], seat_top]
    parts.append(torus(ring_lo, ring_hi, seat, tube=0.3))
    if has_tank and rng.random() < 0.5:
        lid_len = min(X - x0, Z - seat_top) * 0.9
        parts.append(blob([tank_d, bowl_y[0] + 0.02 * Y, seat_top], [tank_d + seat_t, bowl_y[1] - 0.02 * Y,
                                                                    seat_top + lid_len], jit(rng, seat), 0.5))
    elif has_tank:
        parts.append(blob([x0 + (X - x0) * 0.04, bowl_y[0] + 0.01 * Y, seat_top - seat_t * 0.5],
                          [X, bowl_y[1] - 0.01 * Y, seat_top + seat_t * 0.5], jit(rng, seat), 0.9, flat=0.4))
    return parts


def _tap(x0: float, x1: float, yc: float, z0: float, z1: float, reach: float, color) -> list[Mesh]:
    """A column tap standing in [x0, x1] on z0 with a spout reaching forward to ``reach`` at the top z1."""
    r = (x1 - x0) / 2
    return [cylinder([x0, yc - r, z0], [x1, yc + r, z1 - r], color, segments=8),
            cylinder([x0, yc - r * 0.7, z1 - 1.4 * r], [reach, yc + r * 0.7, z1], color, axis=0, segments=8),
            blob([x0 - r * 0.3, yc - 3 * r, z0 + (z1 - z0) * 0.25], [x1 + r * 0.3, yc - r, z0 + (z1 - z0) * 0.45],
                 color, 0.6),
            blob([x0 - r * 0.3, yc + r, z0 + (z1 - z0) * 0.25], [x1 + r * 0.3, yc + 3 * r, z0 + (z1 - z0) * 0.45],
                 color, 0.6)]


def _sink(e, rng):
    """A basin block with a recessed bowl and a tap at the rear, on a pedestal or vanity cabinet if the box is tall."""
    X, Y, Z = e
    ceramic = rgb(rng, "white", 0.03)
    metal = rgb(rng, "metal")
    tap_h = min(0.3, Z * rng.uniform(0.2, 0.35))
    top = Z - tap_h
    tall = Z > 0.5
    block_h = min(top, rng.uniform(0.12, 0.2)) if tall else top
    z_block = top - block_h
    rim = min(X, Y) * rng.uniform(0.1, 0.16)
    rear = max(rim, min(X * 0.3, Y * 0.3, rim * 1.8))
    recess = block_h * rng.uniform(0.5, 0.8)
    floor = top - recess
    parts = [box([0, 0, z_block], [X, Y, floor], ceramic),
             box([0, 0, floor], [rear, Y, top], jit(rng, ceramic, 0.02)),
             box([X - rim, 0, floor], [X, Y, top], jit(rng, ceramic, 0.02)),
             box([rear, 0, floor], [X - rim, rim, top], jit(rng, ceramic, 0.02)),
             box([rear, Y - rim, floor], [X - rim, Y, top], jit(rng, ceramic, 0.02)),
             lathe([(0, 0), (0.7, 0), (1.0, 1.0), (0.96, 1.0), (0.66, 0.12), (0, 0.12)],
                   [rear, rim, floor], [X - rim, Y - rim, top * 0.999 + floor * 0.001],
                   [ceramic, ceramic, ceramic, rgb(rng, "white", 0.06), rgb(rng, "white", 0.06)], segments=20),
             cylinder(*cbox((rear + X - rim) / 2, Y / 2, rim * 0.15, rim * 0.15, floor, floor + recess * 0.13),
                      rgb(rng, "dark"), segments=8)]
    radius = min(rear * 0.25, Y * 0.04, tap_h * 0.25)
    xc = rear * 0.5
    parts += _tap(xc - radius, xc + radius, Y / 2, top, Z, rear + (X - rear - rim) * 0.3, metal)
    if tall and rng.random() < 0.5:
        radius = min(X, Y) * rng.uniform(0.12, 0.2)
        parts.append(cylinder(*cbox(X * 0.45, Y / 2, radius, radius, 0, z_block), jit(rng, ceramic, 0.02),
                              segments=16, bottom=rng.uniform(1.0, 1.5) / 1.5, top=1.0))
    elif tall:
        parts += _cabinet_front(np.array([X * 0.97, Y, z_block]), rng, rgb(rng, "wood"), plinth=True)
    return parts


def _cabinet_front(e, rng, color, plinth: bool, drawers_on_top: bool = False) -> list[Mesh]:
    """Carcass with a row of doors (and a row of drawers on top) and their handles on the front face."""
    X, Y, Z = e
    handle_d = min(0.03, X * 0.06)
    door_t = min(0.02, X * 0.05)
    front = X - handle_d - door_t
    base = Z * rng.uniform(0.03, 0.1) if plinth else 0.0
    parts = [box([0, 0, base], [front, Y, Z], color)]
    if plinth:
        parts.append(box([0, 0, 0], [front * 0.95, Y, base], rgb(rng, "dark")))
    gap = min(0.004, Y * 0.01, Z * 0.01)
    handle = rgb(rng, "metal")
    columns = int(np.clip(round(Y / rng.uniform(0.4, 0.6)), 1, 8))
    drawer_h = min(0.18, (Z - base) * 0.25) if drawers_on_top else 0.0
    for c in range(columns):
        y0, y1 = Y * c / columns + gap, Y * (c + 1) / columns - gap
        door_color = jit(rng, color, 0.03)
        z0, z1 = base + gap, Z - drawer_h - gap
        parts.append(box([front, y0, z0], [X - handle_d, y1, z1], door_color))
        hw = min(0.02, (y1 - y0) * 0.1, drawer_h * 0.3) if drawers_on_top else min(0.02, (y1 - y0) * 0.1)
        hy = y1 - 3 * hw if c % 2 == 0 else y0 + 2 * hw  # doors open in pairs: handles near the shared edge
        zc = z1 - (z1 - z0) * 0.2
        parts.append(box([X - handle_d, hy, zc - min(0.15, (z1 - z0) * 0.3)], [X, hy + hw, zc], handle))
        if drawers_on_top:
            parts.append(box([front, y0, Z - drawer_h + gap], [X - handle_d, y1, Z - gap], jit(rng, color, 0.03)))
            half, yc, zc = min(0.06, (y1 - y0) * 0.2), (y0 + y1) / 2, Z - drawer_h / 2
            parts.append(box([X - handle_d, yc - half, zc - hw / 2], [X, yc + half, zc + hw / 2], handle))
    return parts


# --- supports ------------------------------------------------------------------------------------------------

def _counter(e, rng):
    """A kitchen counter: a cabinet run with doors (maybe drawers), a recessed kick board and an overhanging top."""
    X, Y, Z = e
    top_t = Z * rng.uniform(0.03, 0.06)
    overhang = X * rng.uniform(0.03, 0.06)
    kick = Z * rng.uniform(0.06, 0.12)
    color = rgb(rng, "wood" if rng.random() < 0.5 else "paint")
    body = _cabinet_front(np.array([X - overhang, Y, Z - top_t - kick]), rng, color, plinth=False,
                          drawers_on_top=rng.random() < 0.6)
    lifted = [Mesh(m.vertices + [0, 0, kick], m.triangles, m.colors) for m in body]
    return lifted + [box([0, 0, 0], [(X - overhang) * 0.93, Y, kick], rgb(rng, "dark")),
                     box([0, 0, Z - top_t], [X, Y, Z], rgb(rng, "stone"))]


def _cabinet(e, rng):
    """A box carcass with doors and handles, on a plinth or short legs, with a top slab."""
    X, Y, Z = e
    color = rgb(rng, "wood" if rng.random() < 0.6 else "paint")
    top_t = Z * rng.uniform(0.02, 0.04)
    on_legs = rng.random() < 0.4
    leg_h = Z * rng.uniform(0.05, 0.12) if on_legs else 0.0
    body = _cabinet_front(np.array([X, Y, Z - top_t - leg_h]), rng, color, plinth=not on_legs,
                          drawers_on_top=rng.random() < 0.3)
    parts = [Mesh(m.vertices + [0, 0, leg_h], m.triangles, m.colors) for m in body]
    parts.append(box([0, 0, Z - top_t], [X * 0.96, Y, Z], jit(rng, color, 0.06)))
    if on_legs:
        parts += _legs(0, X * 0.9, 0, Y, min(X, Y) * 0.06, 0, leg_h, rgb(rng, "dark"), rng)
    return parts


def _nightstand(e, rng):
    """A small cabinet on legs or a plinth with one to three drawers (knobs) above an optional door."""
    X, Y, Z = e
    color = rgb(rng, "wood" if rng.random() < 0.7 else "paint")
    knob_d = min(0.03, X * 0.07)
    front_t = min(0.02, X * 0.05)
    front = X - knob_d - front_t
    top_t = Z * rng.uniform(0.03, 0.06)
    on_legs = rng.random() < 0.6
    base = Z * rng.uniform(0.08, 0.2) if on_legs else Z * 0.04
    parts = [box([0, 0, base], [front, Y, Z - top_t], color),
             box([0, 0, Z - top_t], [X - knob_d, Y, Z], jit(rng, color, 0.06))]
    if on_legs:
        parts += _legs(0, front, 0, Y, min(X, Y) * 0.07, 0, base, jit(rng, color, 0.1), rng)
    else:
        parts.append(box([0, 0, 0], [front * 0.95, Y, base], rgb(rng, "dark")))
    drawers = int(rng.integers(1, 4))
    with_door = drawers < 3 and rng.random() < 0.5
    height = Z - top_t - base
    drawer_h = height * (0.3 if with_door else 1.0 / drawers)
    gap = min(0.003, height * 0.01)
    knob = rgb(rng, "metal" if rng.random() < 0.5 else "wood")
    fronts = [(Z - top_t - (d + 1) * drawer_h, Z - top_t - d * drawer_h) for d in range(drawers if not with_door
                                                                                         else 1)]
    if with_door:
        fronts.append((base, Z - top_t - drawer_h))
    kr = min(Y * 0.04, drawer_h * 0.15)
    for z0, z1 in fronts:
        parts.append(box([front, gap, z0 + gap], [X - knob_d, Y - gap, z1 - gap], jit(rng, color, 0.04)))
        zc = (z0 + z1) / 2 if z1 - z0 <= drawer_h * 1.01 else z1 - drawer_h * 0.5
        parts.append(cylinder([X - knob_d, Y / 2 - kr, zc - kr], [X, Y / 2 + kr, zc + kr], knob, axis=0,
                              segments=8))
    return parts


def _shelf(e, rng):
    """Open shelving: side panels (or corner posts), evenly spaced boards, maybe a back panel and a kick board."""
    X, Y, Z = e
    color = rgb(rng, "wood" if rng.random() < 0.7 else "paint")
    board_t = min(0.025, Z * 0.03) * rng.uniform(0.7, 1.0)
    levels = int(np.clip(round(Z / rng.uniform(0.28, 0.42)), 1, 8))
    posts = rng.random() < 0.3
    parts = []
    if posts:
        post = min(X, Y) * 0.06
        parts += _legs(0, X, 0, Y, post, 0, Z, rgb(rng, "metal"), rng, round_legs=True)
        side = 0.0
        back = 0.0
        bottom = Z * 0.05
    else:
        side = min(0.025, Y * 0.06) * rng.uniform(0.7, 1.0)
        parts += [box([0, 0, 0], [X, side, Z], color), box([0, Y - side, 0], [X, Y, Z], jit(rng, color, 0.03))]
        back = min(0.01, X * 0.05) if rng.random() < 0.6 else 0.0
        bottom = Z * rng.uniform(0.0, 0.08)
        if back:
            parts.append(box([0, side, bottom], [back, Y - side, Z], jit(rng, color, 0.15)))
        if bottom:
            parts.append(box([X * 0.05, side, 0], [X * 0.95, Y - side, bottom], rgb(rng, "dark")))
    for z in np.linspace(bottom, Z - board_t, levels + 1):
        parts.append(box([back, side, z], [X, Y - side, z + board_t], jit(rng, color, 0.03)))
    return parts


#: Builders of the RVSU furniture classes, by class name.
OBJECTS: dict[str, Callable] = {"chair": _chair, "table": _table, "couch": _couch, "bed": _bed, "toilet": _toilet,
                                "sink": _sink}
#: Builders of the supports, by kind.
SUPPORTS: dict[str, Callable] = {"counter": _counter, "shelf": _shelf, "cabinet": _cabinet,
                                 "nightstand": _nightstand}
