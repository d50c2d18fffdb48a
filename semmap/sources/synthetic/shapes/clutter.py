"""Clutter: non-RVSU distractors (door, rug, shelf, cardboard box) that a detector must learn to ignore.

Builders follow ``furniture``'s convention: parts in the box [0, e] of the local extent, front at +x.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from semmap.sources.synthetic.shapes.furniture import SUPPORTS
from semmap.sources.synthetic.shapes.palettes import jit, rgb
from semmap.sources.synthetic.shapes.primitives import box, cylinder


def _door(e, rng):
    """A door in its frame: jambs and header, a leaf (maybe with raised panels) and a lever handle on both faces."""
    X, Y, Z = e
    paint = rgb(rng, "paint")
    leaf_color = rgb(rng, "wood") if rng.random() < 0.5 else jit(rng, paint, 0.1)
    frame = min(0.08, Y * 0.08, Z * 0.05) * rng.uniform(0.6, 1.0)
    leaf_t = X * rng.uniform(0.35, 0.6)
    x0, x1 = (X - leaf_t) / 2, (X + leaf_t) / 2
    gap = min(0.004, Y * 0.005, Z * 0.005)
    parts = [box([0, 0, 0], [X, frame, Z], paint), box([0, Y - frame, 0], [X, Y, Z], paint),
             box([0, frame, Z - frame], [X, Y - frame, Z], jit(rng, paint, 0.03)),
             box([x0, frame + gap, gap], [x1, Y - frame - gap, Z - frame - gap], leaf_color)]
    proud = (X - leaf_t) / 2 * 0.25
    inner_w, inner_h = Y - 2 * frame, Z - frame
    if rng.random() < 0.6:
        rows = int(rng.integers(1, 4))
        for r in range(rows):
            for c in range(2):
                y0 = frame + inner_w * (0.1 + 0.43 * c)
                z0 = inner_h * (0.08 + 0.88 * r / rows)
                lo, hi = [x0 - proud, y0, z0], [x0, y0 + inner_w * 0.37, z0 + inner_h * 0.88 / rows * 0.85]
                parts.append(box(lo, hi, jit(rng, leaf_color, 0.05)))
                parts.append(box([x1, lo[1], lo[2]], [x1 + proud, hi[1], hi[2]], jit(rng, leaf_color, 0.05)))
    metal = rgb(rng, "metal")
    zh = min(1.0, Z * 0.47)
    yh = Y - frame - inner_w * 0.1
    reach = (X - leaf_t) / 2 * 0.9
    r = min(0.03, inner_w * 0.04, Z * 0.02)
    lever = jit(rng, metal)
    for rose, grip in (((x0 - reach * 0.5, x0), (x0 - reach, x0 - reach * 0.45)),
                       ((x1, x1 + reach * 0.5), (x1 + reach * 0.45, x1 + reach))):
        parts.append(cylinder([rose[0], yh - r, zh - r], [rose[1], yh + r, zh + r], metal, axis=0, segments=8))
        parts.append(box([grip[0], yh - inner_w * 0.15, zh - r * 0.4], [grip[1], yh + r * 0.4, zh + r * 0.4], lever))
    return parts


def _rug(e, rng):
    """A very thin slab tiled with coloured patches: a border round a field of stripes or checks."""
    X, Y, Z = e
    colors = [rgb(rng, "rug") for _ in range(3)]
    parts = []
    border = min(X, Y) * rng.uniform(0.06, 0.14) if rng.random() < 0.7 else 0.0
    if border:
        parts += [box([0, 0, 0], [X, border, Z], colors[0]), box([0, Y - border, 0], [X, Y, Z], colors[0]),
                  box([0, border, 0], [border, Y - border, Z], colors[0]),
                  box([X - border, border, 0], [X, Y - border, Z], colors[0])]
    x0, y0, x1, y1 = border, border, X - border, Y - border
    if rng.random() < 0.5:
        nx, ny = int(rng.integers(2, 6)), int(rng.integers(2, 6))
        xs, ys = np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1)
        for i in range(nx):
            for j in range(ny):
                parts.append(box([xs[i], ys[j], 0], [xs[i + 1], ys[j + 1], Z], jit(rng, colors[1 + (i + j) % 2])))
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
            parts.append(box(lo, hi, jit(rng, colors[s % 3])))
    return parts


def _cardboard_box(e, rng):
    """A cardboard box with a tape strip over the top and down two ends, maybe a shipping label."""
    X, Y, Z = e
    tape_t = min(0.0015, Z * 0.02, X * 0.02)
    tape_w = min(0.05, Y * 0.2) * rng.uniform(0.6, 1.0)
    tape = rgb(rng, "tape", 0.03)
    yc = Y / 2
    parts = [box([tape_t, 0, 0], [X - tape_t, Y, Z - tape_t], rgb(rng, "cardboard", 0.03)),
             box([0, yc - tape_w / 2, Z - tape_t], [X, yc + tape_w / 2, Z], tape),
             box([0, yc - tape_w / 2, Z * 0.75], [tape_t, yc + tape_w / 2, Z - tape_t], tape),
             box([X - tape_t, yc - tape_w / 2, Z * 0.75], [X, yc + tape_w / 2, Z - tape_t], tape)]
    if rng.random() < 0.5:
        parts.append(box([X * 0.15, yc + tape_w, Z - tape_t], [X * 0.45, min(yc + tape_w + Y * 0.25, Y * 0.95), Z],
                         rgb(rng, "white")))
    return parts


#: Builders of the clutter kinds; a shelf is the same furniture whether things stand on it or not.
CLUTTER: dict[str, Callable] = {"door": _door, "rug": _rug, "shelf": SUPPORTS["shelf"], "box": _cardboard_box}
