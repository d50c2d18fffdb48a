"""Appliances and electronics: the RVSU classes tv, refrigerator, oven, microwave, toaster, laptop, keyboard,
mouse and cell phone.

Builders follow ``furniture``'s convention: parts in the box [0, e] of the local extent, front at +x.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from semmap.sources.synthetic.shapes.palettes import jit, rgb
from semmap.sources.synthetic.shapes.primitives import blob, box, cbox, cylinder, hexa, lathe, long_first, long_x


def _tv(e, rng):
    """A thin dark screen in a bezel facing front, on a central or two-foot stand or on a wall bracket."""
    X, Y, Z = e
    bezel = rgb(rng, "dark" if rng.random() < 0.7 else "metal")
    screen = rgb(rng, "screen", 0.02)
    on_wall = rng.random() < 0.4
    panel_d = X * (rng.uniform(0.4, 0.7) if on_wall else rng.uniform(0.25, 0.5))
    proud = panel_d * 0.08
    border = min(Y, Z) * rng.uniform(0.01, 0.04)
    z_panel = 0.0 if on_wall else Z * rng.uniform(0.08, 0.18)
    parts = [box([X - panel_d, 0, z_panel], [X - proud, Y, Z], bezel),
             box([X - panel_d * 0.5, border, z_panel + border], [X, Y - border, Z - border], screen)]
    stand = rgb(rng, "metal" if rng.random() < 0.5 else "dark")
    if on_wall:
        parts.append(box([0, Y * 0.3, Z * 0.3], [X - panel_d, Y * 0.7, Z * 0.7], stand))
        return parts
    foot_t = z_panel * rng.uniform(0.1, 0.25)
    xc = X - panel_d * 0.6
    if rng.random() < 0.5:
        neck = min(Y * 0.05, panel_d * 0.4)
        half = Y * rng.uniform(0.12, 0.25)
        parts += [box([xc - neck, Y / 2 - neck * 2, foot_t], [xc + neck, Y / 2 + neck * 2, z_panel + border],
                      stand),
                  box([0, Y / 2 - half, 0], [X, Y / 2 + half, foot_t], jit(rng, stand))]
    else:
        foot_w = Y * 0.03
        for y in (Y * 0.12, Y * 0.88 - foot_w):
            parts.append(hexa(lambda i, j, k, y=y: np.array([i * X * (1 - k) + (xc + (i - 0.5) * panel_d * 0.3) * k,
                                                               y + foot_w * j, z_panel * 1.02 * k]), stand))
    return parts


def _refrigerator(e, rng):
    """A tall body with one, two stacked or two side-by-side doors, vertical handles and a bottom grille."""
    X, Y, Z = e
    body = rgb(rng, "appliance", 0.02)
    handle = rgb(rng, "metal" if rng.random() < 0.6 else "dark")
    handle_d = min(0.05, X * 0.06)
    door_t = min(0.06, X * 0.07)
    front = X - handle_d - door_t
    grille = Z * rng.uniform(0.03, 0.06)
    gap = min(0.006, Z * 0.004, Y * 0.01)
    parts = [box([0, 0, 0], [front, Y, Z], jit(rng, body, 0.03)),
             box([front, gap, 0], [X - handle_d, Y - gap, grille - gap], rgb(rng, "dark"))]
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
        parts.append(box([front, y0 + gap, z0 + gap], [X - handle_d, y1 - gap, z1 - gap], jit(rng, body, 0.02)))
        hw = min(0.03, (y1 - y0) * 0.06)
        near_high = (k == 0) if layout == 1 else hand_high
        hy = y1 - 3 * hw if near_high else y0 + 2 * hw
        length = (z1 - z0) * rng.uniform(0.3, 0.5)
        if layout == 0:  # stacked doors: handles near the split between them
            z_lo = z1 - gap - length * 1.3 if k == 0 else z0 + gap + length * 0.3
        else:
            z_lo = z0 + (z1 - z0) * 0.35
        parts.append(cylinder([X - handle_d, hy, z_lo], [X, hy + hw, z_lo + length], handle, segments=8))
    return parts


def _oven(e, rng):
    """A box with a dark-windowed door, a bar handle, a control strip with knobs, burners or a backsplash on top."""
    X, Y, Z = e
    body = rgb(rng, "appliance", 0.02)
    dark = rgb(rng, "dark")
    metal = rgb(rng, "metal")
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
                parts.append(cylinder(*cbox(front * bx, Y * by, r, r, body_top - top_h, Z), dark, segments=16))
    else:
        splash = min(0.12, Z * 0.12)
        body_top = Z - splash
        parts.append(box([0, 0, body_top], [min(0.05, front * 0.1), Y, Z], jit(rng, body, 0.05)))
    panel_h = (body_top - 0.0) * rng.uniform(0.1, 0.16)
    drawer_h = body_top * rng.uniform(0.08, 0.15) if rng.random() < 0.5 else 0.0
    gap = min(0.004, Z * 0.005)
    parts += [box([0, 0, 0], [front, Y, body_top], body),
              box([front, 0, body_top - panel_h], [X - handle_d, Y, body_top], jit(rng, body, 0.08)),
              box([front, gap, drawer_h + gap], [X - handle_d, Y - gap, body_top - panel_h - gap],
                  jit(rng, body, 0.03))]
    if drawer_h:
        parts.append(box([front, gap, gap], [X - handle_d, Y - gap, drawer_h - gap], jit(rng, body, 0.03)))
    door_h = body_top - panel_h - drawer_h
    parts.append(box([front + door_t * 0.5, Y * 0.15, drawer_h + door_h * 0.15],
                     [X - handle_d * 0.7, Y * 0.85, drawer_h + door_h * 0.7], rgb(rng, "screen")))
    hr = min(handle_d, door_h * 0.05)
    zh = drawer_h + door_h * 0.85
    parts.append(cylinder([X - handle_d, Y * 0.1, zh - hr / 2], [X, Y * 0.9, zh + hr / 2], metal, axis=1,
                          segments=8))
    knobs = int(rng.integers(2, 7))
    kr = min(panel_h * 0.3, Y / (4 * knobs))
    for k in range(knobs):
        yc = Y * (k + 1) / (knobs + 1)
        zc = body_top - panel_h / 2
        parts.append(cylinder([front, yc - kr, zc - kr], [X, yc + kr, zc + kr], dark, axis=0, segments=8))
    return parts


def _microwave(e, rng):
    """A box on small feet with a dark-windowed door, a handle and a button panel on one side."""
    X, Y, Z = e
    body = rgb(rng, "appliance", 0.02)
    handle_d = min(0.025, X * 0.06)
    door_t = min(0.02, X * 0.05)
    front = X - handle_d - door_t
    foot = Z * rng.uniform(0.02, 0.05)
    panel_left = rng.random() < 0.5
    split = Y * rng.uniform(0.68, 0.78)
    door_y, panel_y = ((Y - split, Y), (0, Y - split)) if panel_left else ((0, split), (split, Y))
    gap = min(0.003, Y * 0.01)
    parts = [box([0, 0, foot], [front, Y, Z], jit(rng, body, 0.03)),
             box([front, door_y[0] + gap, foot + gap], [X - handle_d, door_y[1] - gap, Z - gap], body),
             box([front, panel_y[0] + gap, foot + gap], [X - handle_d, panel_y[1] - gap, Z - gap],
                 rgb(rng, "dark" if rng.random() < 0.5 else "metal"))]
    fs = min(X, Y) * 0.06
    parts += [box([x, y, 0], [x + fs, y + fs, foot], rgb(rng, "dark")) for x in (0, front - fs) for y in (0, Y - fs)]
    w = (door_y[1] - door_y[0])
    parts.append(box([front + door_t * 0.5, door_y[0] + w * 0.1, foot + (Z - foot) * 0.15],
                     [X - handle_d * 0.7, door_y[1] - w * 0.1 - (w * 0.1 if not panel_left else 0),
                      Z - (Z - foot) * 0.15], rgb(rng, "screen")))
    hy = door_y[1] - w * 0.06 if not panel_left else door_y[0] + w * 0.02
    parts.append(box([X - handle_d, hy, foot + (Z - foot) * 0.25], [X, hy + w * 0.04, Z - (Z - foot) * 0.25],
                     rgb(rng, "metal")))
    pw = panel_y[1] - panel_y[0]
    button = rgb(rng, "plastic")
    for row in range(4):
        for col in range(2):
            y0 = panel_y[0] + pw * (0.15 + 0.4 * col)
            z0 = foot + (Z - foot) * (0.15 + 0.15 * row)
            parts.append(box([X - handle_d, y0, z0], [X - handle_d * 0.5, y0 + pw * 0.3, z0 + (Z - foot) * 0.1],
                             button))
    return parts


def _toaster(e, rng):
    """A rounded body on feet with dark bread slots on top and a lever at one end."""
    X, Y, Z = e
    body = rgb(rng, "metal" if rng.random() < 0.5 else "plastic")
    lever_d = X * rng.uniform(0.05, 0.08)
    feet = Z * rng.uniform(0.02, 0.04)
    slot_up = Z * 0.01
    parts = [blob([lever_d, 0, feet], [X, Y, Z - slot_up], body, roundness=0.25, flat=0.3, rings=10, segments=20),
             box([0, Y * 0.42, Z * 0.45], [lever_d * 1.5, Y * 0.58, Z * 0.55], rgb(rng, "dark"))]
    fs = min(X, Y) * 0.08
    parts += [box([x, y, 0], [x + fs, y + fs, feet * 1.5], rgb(rng, "dark"))
              for x in (lever_d + X * 0.1, X * 0.9 - fs) for y in (Y * 0.1, Y * 0.9 - fs)]
    slot = rgb(rng, "dark")
    for s in range(2):
        yc = Y * (s + 0.5) / 2
        for x0, x1 in ([(0.25, 0.88)] if X < 0.3 or rng.random() < 0.5 else [(0.2, 0.52), (0.58, 0.9)]):
            parts.append(box([lever_d + (X - lever_d) * x0, yc - Y * 0.05, Z * 0.6],
                             [lever_d + (X - lever_d) * x1, yc + Y * 0.05, Z], slot))
    return parts


def _laptop(e, rng):
    """Open: a base with keyboard and touchpad and a tilted screen at the rear; closed when the box is flat."""
    X, Y, Z = e
    shell = rgb(rng, "metal" if rng.random() < 0.6 else "dark")
    if Z < 0.3 * min(X, Y):
        logo_t = Z * 0.05
        return [box([0, 0, 0], [X, Y, Z * 0.5], shell),
                box([0, Y * 0.005, Z * 0.5], [X * 0.99, Y * 0.995, Z - logo_t], jit(rng, shell, 0.08)),
                cylinder(*cbox(X * 0.45, Y / 2, min(X, Y) * 0.05, min(X, Y) * 0.05, Z - logo_t * 2, Z),
                         rgb(rng, "white"), segments=12)]
    hinge = X * rng.uniform(0.1, 0.35)
    base_t = Z * rng.uniform(0.05, 0.08)
    lid_t = min(0.01, base_t * 0.6, hinge * 0.5 + 0.002)
    depth = X - hinge
    keys = rgb(rng, "dark")
    parts = [box([hinge, 0, 0], [X, Y, base_t], shell),
             box([hinge + depth * 0.08, Y * 0.06, base_t], [hinge + depth * 0.55, Y * 0.94, base_t * 1.08], keys),
             box([hinge + depth * 0.62, Y * 0.35, base_t], [hinge + depth * 0.9, Y * 0.65, base_t * 1.04],
                 jit(rng, shell, 0.1)),
             hexa(lambda i, j, k: np.array([hinge * (1 - k) + lid_t * i, Y * j, Z * k]), jit(rng, shell, 0.03))]
    direction = np.array([-hinge, Z])
    length = np.linalg.norm(direction)
    normal = np.array([Z, hinge]) / length
    s = min(lid_t * 0.4, 0.002)

    def screen_corner(i, j, k):
        along = 0.05 + 0.9 * k
        x, z = np.array([hinge + lid_t, 0.0]) + along * np.array([-hinge, Z]) + i * s * normal
        return np.array([x, Y * (0.04 + 0.92 * j), z])

    parts.append(hexa(screen_corner, rgb(rng, "screen")))
    return parts


def _keyboard(e, rng):
    """A flat slab with a grid of key bumps, rows along the long side and a space bar in the front row."""
    X, Y, Z = e
    body = rgb(rng, "plastic")
    keys = jit(rng, body, 0.15)
    slab_top = Z * rng.uniform(0.4, 0.6)
    margin = Y * 0.06
    rows = int(np.clip((Y - 2 * margin) // 0.019, 2, 6))
    cols = int(np.clip((X - 2 * margin) // 0.019, 3, 22))
    px, py = (X - 2 * margin) / cols, (Y - 2 * margin) / rows
    parts = [box([0, 0, 0], [X, Y, slab_top], body)]
    for r in range(rows):
        y0 = margin + r * py
        spans = [(c, c + 1) for c in range(cols)]
        if r == rows - 1 and cols >= 8:
            a, b = int(cols * 0.3), int(cols * 0.75)
            spans = [(c, c + 1) for c in range(a)] + [(a, b)] + [(c, c + 1) for c in range(b, cols)]
        for c0, c1 in spans:
            parts.append(box([margin + c0 * px + px * 0.08, y0 + py * 0.08, slab_top],
                             [margin + c1 * px - px * 0.08, y0 + py * 0.92, Z], keys))
    return parts


def _mouse(e, rng):
    """A domed body with a dark scroll wheel near the front."""
    X, Y, Z = e
    body = rgb(rng, "plastic")
    parts = [lathe([(0, 0), (1, 0), (1, 0.15), (0.85, 0.6), (0.5, 0.92), (0, 1)], [0, 0, 0], [X, Y, Z], body,
                   segments=16)]
    parts.append(cylinder([X * 0.7, Y * 0.45, Z * 0.55], [X * 0.82, Y * 0.55, Z * 0.97], jit(rng, body, 0.3)
                          if rng.random() < 0.3 else rgb(rng, "dark"), axis=1, segments=8))
    return parts


def _cell_phone(e, rng):
    """A thin rounded slab (length, width, thickness) with a dark screen on its top face."""
    L, W, T = e
    body = rgb(rng, "metal" if rng.random() < 0.5 else "plastic")
    screen_up = T * 0.12
    return [blob([0, 0, 0], [L, W, T - screen_up], body, roundness=0.2, flat=0.4),
            box([L * 0.04, W * 0.06, T * 0.5], [L * 0.96, W * 0.94, T], rgb(rng, "screen", 0.02))]


#: Builders of this module's RVSU classes, by class name; long thin things take their long side from the extent.
OBJECTS: dict[str, Callable] = {
    "mouse": long_x(_mouse), "keyboard": long_x(_keyboard), "laptop": _laptop, "cell phone": long_first(_cell_phone),
    "tv": _tv, "microwave": _microwave, "toaster": long_x(_toaster), "refrigerator": _refrigerator, "oven": _oven,
}
