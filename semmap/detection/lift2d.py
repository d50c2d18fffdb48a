"""``lift2d``: per-frame 2D instance masks lifted with depth and pose, associated in 3D, fused into objects.

Masks come from a ``MaskProvider``, named by ``detector.mask_provider`` in ``MASK_PROVIDERS``. The default,
``degraded_renderer`` (``RendererMasks``), hands out the renderer's instance masks, degraded as a real 2D
segmenter would be (``DetectorSettings.masks``: missed masks, eroded or dilated edges, label confusions, a
minimum size), and forgets the instance ids: association is by geometry alone, as it would be for a real
segmenter. It reads the renderer's masks, so its results measure a simulated segmenter, not a detector.
``learned`` (``semmap.detection.segmenter.LearnedMasks``) runs the bundled 2D segmenter, trained on renders of
random rooms, on the frames' RGB-D: it needs no masks, so it runs on a user's own recording. ``tum_yolo``
(``BoxMasks``) cuts masks out of the 2D detector boxes a recording carries with its frames (``Frame.boxes_2d``:
the TUM cabinet's YOLO boxes). Providers read only the frames they are given, never a source's files. A user's
own segmenter plugs in as a ``module:Class`` path (the class is built with the detector config and called once
per frame).

Association: a segment's coarse voxels (``associate_voxel``, coarser than the map so that registration
jitter still overlaps) are compared with every fused object's; it joins the object with the largest overlap
``|segment ∩ object| / min(|segment|, |object|)`` above ``associate_iou``, else starts a new object. At the
end, objects that overlap as much are merged (fragments of a large object seen in parts), and objects seen
in fewer than ``min_observations`` frames are dropped (a segmenter's one-off mistakes). The class histogram
of an object's segments, normalised, is its label distribution.
"""

from __future__ import annotations

import importlib
import logging
from functools import cached_property

import numpy as np
from scipy import ndimage

from semmap.detection.base import OBJECT_CLASSES, Detector, DetectorSettings, finalise, floor_height
from semmap.detection.calibration import bundled_calibration, calibration_model
from semmap.detection.fusion import (FusedObject, coarse_box, labelled_instances, lift_frame, merge_overlapping,
                                     object_boxes)
from semmap.detection.priors import fitted_prior
from semmap.detection.segments import SEGMENTER_MODEL, MaskProvider, Segment
from semmap.errors import InputError
from semmap.types import Frame, ObjectMap

log = logging.getLogger(__name__)


class RendererMasks:
    """The renderer's instance masks, degraded by ``config.masks`` with a generator seeded by ``config.seed``."""

    def __init__(self, config: DetectorSettings):
        self.noise = config.masks
        self.step = config.stride
        self.rng = np.random.default_rng(config.seed)

    def check(self, frame: Frame) -> None:
        """Raise ``InputError`` if ``frame`` has no renderer masks (a real camera's frames)."""
        if frame.instance_ids is None or frame.class_ids is None:
            raise InputError(f"frame {frame.index} has no instance masks for lift2d's degraded_renderer mask "
                             "provider; use a synthetic scene, a sequence folder with instance/ and class/ masks, or "
                             "set detector.mask_provider (learned: the bundled 2D segmenter; tum_yolo on frames with "
                             "2D boxes: the TUM cabinet)", field="detector.mask_provider")

    def __call__(self, frame: Frame) -> list[Segment]:
        self.check(frame)
        noise, rng = self.noise, self.rng
        ids, classes = frame.instance_ids, frame.class_ids
        pad = abs(noise.erode_px) + 1   # the crop around an instance holds its eroded or dilated mask
        step = self.step
        segments = []
        # Each instance is cut out by its bounding box: whole-image comparisons and erosions per instance
        # cost more than everything else lift2d does per frame. The boxes and each instance's class (its
        # pixels' most frequent one) are found on the pixels lift2d lifts (every ``stride``-th row and
        # column: a quarter of the work at 2), and the boxes widened by ``stride - 1``; an instance none of
        # those pixels sees is skipped (lift2d could lift only its dilated mask, if any), and so is one whose
        # class is 0 (walls, floor) before its full-resolution mask is cut out.
        strided = ids[::step, ::step]
        boxes = ndimage.find_objects(strided)
        for instance, class_id in zip(*labelled_instances(strided, classes[::step, ::step])):
            if instance == 0 or rng.random() < noise.miss_rate:   # id 0: no instance
                continue
            box = boxes[instance - 1]
            crop = tuple(slice(max(s.start * step - (step - 1) - pad, 0), s.stop * step + pad) for s in box)
            mask = ids[crop] == instance
            mask = erode(mask, noise.erode_px)
            if np.count_nonzero(mask) < noise.min_pixels:
                continue
            label = class_id - 1
            if rng.random() < noise.confusion_rate:
                label = int(rng.choice([c for c in range(len(OBJECT_CLASSES)) if c != label]))
            scores = np.zeros(len(OBJECT_CLASSES))
            scores[label] = 1.0
            segments.append(Segment(mask, scores, (crop[0].start, crop[1].start)))
        return segments


def erode(mask: np.ndarray, pixels: int) -> np.ndarray:
    """``mask`` eroded (``pixels`` > 0) or dilated (< 0) by that many steps of the 4-neighbour cross, with
    nothing outside the array: what ``scipy.ndimage.binary_erosion``/``binary_dilation`` give with their
    default structure, ``iterations=abs(pixels)`` and ``border_value=0`` (a test compares them).

    Written out as four shifted ANDs (ORs) per step because scipy's loop over a general structuring element
    was slower on every crop size timed, and by far on large crops: it was the largest per-frame cost of the
    degraded renderer's mask provider.
    """
    for _ in range(abs(pixels)):
        out = mask.copy()
        if pixels > 0:
            out[1:] &= mask[:-1]
            out[:-1] &= mask[1:]
            out[:, 1:] &= mask[:, :-1]
            out[:, :-1] &= mask[:, 1:]
            out[0] = out[-1] = False
            out[:, 0] = out[:, -1] = False
        else:
            out[1:] |= mask[:-1]
            out[:-1] |= mask[1:]
            out[:, 1:] |= mask[:, :-1]
            out[:, :-1] |= mask[:, 1:]
        mask = out
    return mask


class BoxMasks:
    """Class-agnostic 2D detector boxes carried by the frames (``Frame.boxes_2d``) turned into masks.

    A box holds its object and whatever lies behind or beside it; only the pixels whose depth lies within
    ``BOX_DEPTH_BAND`` metres of the box's median depth are kept. The TUM cabinet's YOLO boxes carry no RVSU
    class (the cabinet is none of the 30), so each segment's score is spread evenly over the 30 classes at the
    detection's confidence: the boxes are measured, the labels say "an object, class unknown".
    """

    BOX_DEPTH_BAND = 0.3

    def __init__(self, config: DetectorSettings):
        self.min_score = 0.3

    def check(self, frame: Frame) -> None:
        """Raise ``InputError`` if ``frame`` carries no 2D boxes (its source has no detections for it)."""
        if frame.boxes_2d is None:
            raise InputError(f"frame {frame.index} carries no 2D boxes for lift2d's tum_yolo mask provider; use a TUM "
                             "keyframe sequence with detections_2d_yolo/ (the TUM cabinet)",
                             field="detector.mask_provider")

    def __call__(self, frame: Frame) -> list[Segment]:
        self.check(frame)
        segments = []
        for x, y, w, h, score in frame.boxes_2d:
            if score < self.min_score:
                continue
            mask = np.zeros(frame.depth.shape, bool)
            mask[max(int(y), 0):int(y + h), max(int(x), 0):int(x + w)] = True
            depth = np.where(mask, frame.depth, 0.0)
            if not (depth > 0).any():
                continue
            median = np.median(depth[depth > 0])
            mask &= (depth > 0) & (np.abs(depth - median) < self.BOX_DEPTH_BAND)
            segments.append(Segment(mask, np.full(len(OBJECT_CLASSES), score / len(OBJECT_CLASSES))))
        return segments


#: Every named ``detector.mask_provider`` and where its class lives (``module:Class``, built with the detector
#: config), imported when the provider is built: ``learned`` loads PyTorch, a run of the others does not. Any
#: other value is a ``module:Class`` path of its own.
MASK_PROVIDERS: dict[str, str] = {
    "degraded_renderer": "semmap.detection.lift2d:RendererMasks",
    "tum_yolo": "semmap.detection.lift2d:BoxMasks",
    "learned": "semmap.detection.segmenter:LearnedMasks",
}

#: The bundled model (``semmap/data/models/<name>/``) a named provider loads unless ``detector.weights`` names
#: other weights: a run's results depend on its file too (``semmap.detection.model_files``).
PROVIDER_MODELS: dict[str, str] = {"learned": SEGMENTER_MODEL}


def load_provider(spec: str, config: DetectorSettings) -> MaskProvider:
    """The mask provider named by ``spec``: a name in ``MASK_PROVIDERS`` or ``package.module:Class``."""
    module, colon, name = MASK_PROVIDERS.get(spec, spec).partition(":")
    if not colon:
        raise InputError(f"unknown mask provider {spec!r}; known: {', '.join(MASK_PROVIDERS)}, or a module:Class "
                         "path", field="detector.mask_provider")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as err:
        raise InputError(f"cannot load mask provider {spec!r} ({err}); expected one of "
                         f"{', '.join(MASK_PROVIDERS)} or 'module:Class'", field="detector.mask_provider") from None
    return cls(config)


class Lift2dDetector(Detector):
    """Lifts each frame's 2D segments to 3D and fuses them into objects by 3D overlap."""

    def __init__(self, config: DetectorSettings):
        super().__init__(config)
        self.provider = load_provider(config.mask_provider, config)
        self.calibration = (bundled_calibration("lift2d", config.mask_provider) if config.labels == "calibrated"
                            else None)
        self._objects: list[FusedObject] = []
        self._bounds = np.zeros((0, 6), np.int64)   # per object: its coarse cells' lowest and highest corner

    @classmethod
    def mask_model(cls, mask_provider: str) -> str:
        return PROVIDER_MODELS.get(mask_provider, "")

    @property
    def masks(self) -> str:
        """``detector.mask_provider``: a simulated segmenter (``degraded_renderer``) and a learned one differ."""
        return self.config.mask_provider

    @cached_property
    def fitted_prior(self) -> dict | None:
        """Its labels were fitted with its calibration: the prior is its calibration card's."""
        return fitted_prior(calibration_model("lift2d", self.config.mask_provider))

    def check(self, frame: Frame) -> None:
        """The mask provider's own ``check``, where it has one (a user's provider need not)."""
        provider_check = getattr(self.provider, "check", None)
        if provider_check is not None:
            provider_check(frame)

    def observe(self, frame: Frame, pose: np.ndarray) -> None:
        segments = self.provider(frame)
        if not segments:
            return
        stride = self.config.stride
        height, width = frame.depth.shape
        parts = []
        union = np.zeros(frame.depth[::stride, ::stride].shape, bool)   # only the lifted (strided) pixels
        for segment in segments:
            r0, c0 = segment.offset
            if segment.mask.ndim != 2 or r0 < 0 or c0 < 0 or r0 + segment.mask.shape[0] > height or (
                    c0 + segment.mask.shape[1] > width):
                raise InputError(f"frame {frame.index}: a segment's mask {segment.mask.shape} at offset "
                                 f"{segment.offset} does not lie inside the {height}x{width} image",
                                 field="detector.mask_provider")
            part = segment.strided(stride)
            mask, r, c = part
            union[r:r + mask.shape[0], c:c + mask.shape[1]] |= mask
            parts.append(part)
        lifted = lift_frame(frame, pose, self.config, union, self.config.associate_voxel)
        for segment, (mask, r, c) in zip(segments, parts):
            fine, coarse = lifted.keys(mask, r, c)
            if not len(fine):
                continue
            lo, hi = map(np.array, coarse_box(coarse))
            # only objects whose coarse bounding box meets the segment's can share a voxel with it
            near = np.flatnonzero(np.all(self._bounds[:, :3] <= hi, 1) & np.all(self._bounds[:, 3:] >= lo, 1))
            best, best_overlap = None, self.config.associate_iou
            for i in near:
                shared = np.intersect1d(coarse, self._objects[i].coarse, assume_unique=True).size
                if shared:
                    overlap = shared / min(len(coarse), len(self._objects[i].coarse))
                    if overlap >= best_overlap:
                        best, best_overlap = i, overlap
            if best is None:
                best = len(self._objects)
                self._objects.append(FusedObject(fine[:0], coarse[:0]))
                self._bounds = np.vstack([self._bounds, np.concatenate([lo, hi])])
            self._objects[best].add(fine, coarse, segment.scores)
            self._bounds[best, :3] = np.minimum(self._bounds[best, :3], lo)
            self._bounds[best, 3:] = np.maximum(self._bounds[best, 3:], hi)

    def candidates(self, floor_z: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Fused objects worth reporting, before labels: centroids, extents, raw class scores, support.

        ``floor_z`` is the floor the boxes may rest on (``object_boxes``); None rests them on each other only.
        """
        self._objects = merge_overlapping(self._objects, self.config.associate_iou)
        self._bounds = np.array([np.concatenate(coarse_box(o.coarse)) for o in self._objects], np.int64).reshape(-1, 6)
        return object_boxes(self._objects, self.config, floor_z)

    def detect(self, world) -> ObjectMap:
        return finalise(self.config, *self.candidates(floor_height(world.heights())), self.calibration,
                        prior=self.fitted_prior)
