"""Augmentation of a training room: each step shows a network a fresh view of one room.

A view is the room turned by a multiple of 90 degrees and flipped (so the boxes stay axis-aligned, as the
detectors report them), shifted in xy and a little in z, with a random share of its points kept (``keep_min``
to all of them, as a point budget or a sparser sweep would thin the map) and its colours scaled and offset
(lighting and white balance differ between rooms). The same code serves every learned detector, so their
training data differ only in what each network is given of the view.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from semmap.training.rooms import Room

#: Largest xy shift (metres) and z shift (metres) of a view.
SHIFT_XY, SHIFT_Z = 1.0, 0.03


class View(NamedTuple):
    """One augmented room: points, colours (0..1, float32), and its target boxes' centroids and extents."""

    points: np.ndarray
    colors: np.ndarray
    centroids: np.ndarray
    extents: np.ndarray


def augment(room: Room, rng: np.random.Generator, keep_min: float) -> View:
    """One augmented view of ``room`` (module docstring), drawn from ``rng``."""
    keep = rng.random(len(room.points), dtype=np.float32) < rng.uniform(keep_min, 1.0)
    p = room.points[keep]
    col = room.colors[keep].astype(np.float32) / 255.0
    c, e = room.centroids.copy(), room.extents.copy()
    for _ in range(int(rng.integers(4))):         # rotate by 90 degrees: (x, y) -> (-y, x), extents swap
        p[:, :2] = np.column_stack([-p[:, 1], p[:, 0]])
        c[:, :2] = np.column_stack([-c[:, 1], c[:, 0]])
        e[:, :2] = e[:, [1, 0]]
    for axis in (0, 1):
        if rng.random() < 0.5:
            p[:, axis], c[:, axis] = -p[:, axis], -c[:, axis]
    shift = np.r_[rng.uniform(-SHIFT_XY, SHIFT_XY, 2), rng.uniform(-SHIFT_Z, SHIFT_Z)].astype(np.float32)
    p, c = p + shift, c + shift
    gain = (rng.uniform(0.8, 1.2, 3) * rng.uniform(0.85, 1.15)).astype(np.float32)
    col = np.clip(col * gain + rng.uniform(-0.05, 0.05, 3).astype(np.float32), 0, 1)
    return View(p, col, c, e)
