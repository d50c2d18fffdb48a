"""``oracle``: cuboids from the renderer's ground-truth instance masks, fused through the estimated poses.

Every labelled instance's pixels are lifted with depth and the *estimated* pose and fused per instance id,
so the boxes carry exactly the registration error of the run (and the partial views of its path) and
nothing else: the ceiling a perfect 2D-and-association front end could reach on this map. Its labels are
the true classes at probability 1.
"""

from __future__ import annotations

import logging

import numpy as np

from semmap.detection.base import OBJECT_CLASSES, Detector, DetectorSettings, finalise, floor_height
from semmap.detection.fusion import FusedObject, instance_mask, labelled_instances, lift_frame, object_boxes
from semmap.types import Frame, ObjectMap

log = logging.getLogger(__name__)


class OracleDetector(Detector):
    """Fuses ground-truth instance masks per instance id; needs frames with ``instance_ids`` and ``class_ids``."""

    needs_renderer_masks = True

    def __init__(self, config: DetectorSettings):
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
        ids = frame.instance_ids[::stride, ::stride]
        instances, classes = labelled_instances(ids, frame.class_ids[::stride, ::stride])
        # ids associate, not overlap: no coarse keys
        lifted = lift_frame(frame, pose, self.config, instance_mask(ids, instances), None)
        # the instance of each lifted pixel, in row order, in the frame's own integer type: a stable sort of
        # 16-bit ids is a radix sort
        point_inst = ids.ravel()[lifted.pixels]
        order = np.argsort(point_inst, kind="stable")
        bounds = np.searchsorted(point_inst[order], np.stack([instances, instances + 1]))
        for instance, class_id, lo, hi in zip(instances, classes, bounds[0], bounds[1]):
            if lo == hi:
                continue
            fine, coarse = lifted.keys_of_rows(order[lo:hi])
            scores = np.zeros(len(OBJECT_CLASSES))
            scores[class_id - 1] = 1.0
            obj = self._objects.setdefault(int(instance), FusedObject(fine[:0], coarse))
            obj.add(fine, coarse, scores)

    def detect(self, world) -> ObjectMap:
        centroids, extents, scores, _ = object_boxes(list(self._objects.values()), self.config,
                                                     floor_height(world.heights()))
        return finalise(self.config, centroids, extents, scores)

