"""Size tables: plausible full extents per RVSU class, for objects of random rooms that are not given a box.

Twins take every box from their BenchBot ground truth; random rooms draw a class's box from these ranges or,
for a share of their objects, from BenchBot's own (``random_scene.RandomRoomConfig.benchbot_size_share``); how
many of BenchBot's boxes the ranges cover is counted in ``reports/training.md``.
"""

from __future__ import annotations

import numpy as np

#: Plausible (min, max) full extents (depth, width, height) per class, front at +x, following the per-class sizes
#: of BenchBot's ground truths and catalogue furniture; some classes have two variants (open / closed laptop,
#: standing / sitting person, chair / stool, dining / coffee table, whole toilet / bowl only).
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
    if class_name not in _TYPICAL:
        raise ValueError(f"unknown class {class_name!r}; known: {', '.join(_TYPICAL)}")
    variants = _TYPICAL[class_name]
    lo, hi = (np.array(b) for b in variants[rng.integers(len(variants))])
    extent = rng.uniform(lo, hi)
    if class_name in ("bottle", "bowl", "wine glass", "apple", "orange", "cake"):
        extent[1] = extent[0] * rng.uniform(0.97, 1.03)
    if class_name == "clock":
        extent[2] = extent[1]
    if class_name == "tv":
        extent[2] = extent[1] * 9 / 16 * rng.uniform(1.0, 1.2)
    return extent
