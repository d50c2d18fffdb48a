"""Axis-aligned boxes given by centroid and full extent: their pairwise overlaps.

One computation for every stage that compares boxes (OMQ's spatial quality, a detector's non-maximum
suppression, training's matching of segments to ground truth), in a module below them all so that no stage
imports another's for it.
"""

from __future__ import annotations

import numpy as np


def box_overlaps(c_a: np.ndarray, e_a: np.ndarray, c_b: np.ndarray, e_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairwise axis-aligned intersection volumes (A x B) and IoUs of boxes given by centroid and full extent."""
    lo = np.maximum((c_a - e_a / 2)[:, None], (c_b - e_b / 2)[None])
    hi = np.minimum((c_a + e_a / 2)[:, None], (c_b + e_b / 2)[None])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=-1)
    union = np.prod(e_a, axis=1)[:, None] + np.prod(e_b, axis=1)[None] - inter
    iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
    return inter, iou
