"""Set operations on integer key arrays that numpy does slowly for semmap's sizes.

numpy 2.4's ``np.unique`` of a plain array goes through a hash table and then sorts what it found: on the
int64 voxel keys that the detectors handle (a few thousand per segment), several times slower than one sort
and a comparison of neighbours (``python experiments/bench_detection.py``'s per-frame work is mostly this).
"""

from __future__ import annotations

import numpy as np


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """The sorted distinct values of a 1-D array (``np.unique``'s result, by sorting)."""
    values = np.sort(np.ravel(values))
    if len(values) < 2:
        return values
    keep = np.empty(len(values), bool)
    keep[0] = True
    np.not_equal(values[1:], values[:-1], out=keep[1:])
    return values[keep]


def union_sorted(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The sorted union of two sorted unique key arrays (a merge: ``np.union1d`` re-hashes both every time)."""
    if not len(a) or not len(b):
        return (b if not len(a) else a).copy()
    merged = np.concatenate([a, b])
    merged.sort(kind="stable")   # two sorted runs: timsort merges them in linear time
    keep = np.empty(len(merged), bool)
    keep[0] = True
    np.not_equal(merged[1:], merged[:-1], out=keep[1:])
    return merged[keep]
