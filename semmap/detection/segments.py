"""What a 2D mask provider hands ``lift2d``: ``Segment`` (a mask and its class scores) and the ``MaskProvider``
protocol.

Kept apart from ``semmap.detection.lift2d`` so that a provider in a module of its own (the learned segmenter,
``semmap.detection.segmenter``) builds segments without importing the detector that lifts them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from semmap.types import Frame


#: The bundled 2D segmenter (``semmap/data/models/segmenter/``): ``lift2d``'s ``learned`` mask provider loads it.
SEGMENTER_MODEL = "segmenter"


@dataclass(frozen=True)
class Segment:
    """One 2D instance in a frame: its pixel mask and its class scores over ``OBJECT_CLASSES`` (sum <= 1).

    ``mask`` covers the whole image, or only a crop of it whose top-left pixel is ``offset`` (row, column):
    a crop around the instance costs what the instance costs, a whole-image mask what the image costs, and a
    house frame holds dozens of instances.
    """

    mask: np.ndarray
    scores: np.ndarray
    offset: tuple[int, int] = (0, 0)

    def strided(self, stride: int) -> tuple[np.ndarray, int, int]:
        """The mask's pixels on the image's every-``stride``-th row and column, and where that part starts in
        the strided image (row, column). Any mask that is not boolean (0/1 integers) is read as one."""
        r0, c0 = self.offset
        first_r, first_c = -r0 % stride, -c0 % stride
        part = np.asarray(self.mask[first_r::stride, first_c::stride], dtype=bool)
        return part, (r0 + first_r) // stride, (c0 + first_c) // stride


class MaskProvider(Protocol):
    """Anything that turns a frame into 2D instance segments."""

    def __call__(self, frame: Frame) -> list[Segment]: ...
