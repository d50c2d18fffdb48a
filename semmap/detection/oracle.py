"""``oracle``: cuboids from the renderer's ground-truth instance masks, fused through the estimated poses.

Every labelled instance's pixels are lifted with depth and the *estimated* pose and fused per instance id,
so the boxes carry exactly the registration error of the run (and the partial views of its path) and
nothing else: the ceiling a perfect 2D-and-association front end could reach on this map. Its labels are
the true classes at probability 1.
"""

from __future__ import annotations

import logging

import numpy as np

from semmap.detection.base import OBJECT_CLASSES, Detector, DetectorConfig, finalise, floor_height
from semmap.detection.fusion import FusedObject, object_boxes, segment_keys
from semmap.types import Frame, ObjectMap

log = logging.getLogger(__name__)


class OracleDetector(Detector):
    """Fuses ground-truth instance masks per instance id; needs frames with ``instance_ids`` and ``class_ids``."""

    def __init__(self, config: DetectorConfig):
        super().__init__(config)
        self._objects: dict[int, FusedObject] = {}
        self._warned = False

    def observe(self, frame: Frame, pose: np.ndarray) -> None:
        if frame.instance_ids is None or frame.class_ids is None:
            if not self._warned:
                log.warning("oracle: frame %d has no instance masks; the oracle sees nothing of this scene",
                            frame.index)
                self._warned = True
            return
        stride = self.config.stride
        inst = frame.instance_ids[::stride, ::stride]
        cls = frame.class_ids[::stride, ::stride]
        for instance in np.unique(inst[cls > 0]):
            mask = np.zeros(frame.instance_ids.shape, bool)
            sub = inst == instance
            mask[::stride, ::stride] = sub
            class_id = int(np.bincount(cls[sub]).argmax())
            if class_id == 0:
                continue
            fine, coarse = segment_keys(frame, pose, mask, self.config, None)  # ids associate, not overlap
            if not len(fine):
                continue
            scores = np.zeros(len(OBJECT_CLASSES))
            scores[class_id - 1] = 1.0
            obj = self._objects.setdefault(int(instance), FusedObject(fine[:0], coarse))
            obj.add(fine, coarse, scores)

    def detect(self, world) -> ObjectMap:
        centroids, extents, scores, _ = object_boxes(list(self._objects.values()), self.config,
                                                     floor_height(world.points()[0]))
        return finalise(self.config, centroids, extents, scores)
