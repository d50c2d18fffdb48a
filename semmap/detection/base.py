"""The detector interface and its configuration.

A detector turns the fused world map (and, for those that need them, the posed frames) into an
``ObjectMap``: axis-aligned world cuboids with ``label_probs`` over BenchBot's 30 classes plus background
(spec §6.3). Detectors that work per frame (``oracle``, ``lift2d``) see every frame through ``observe`` as
the pipeline registers it, so they keep only what they fuse, never the frames; detectors that work on the
map alone (``geometric``, ``bev``, ``votenet``) ignore ``observe``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import ClassVar

import numpy as np

from semmap.detection.classes import CLASS_LIST, OBJECT_CLASSES
from semmap.detection.models import bundled_file
from semmap.detection.priors import CLASS_PRIORS, FLAT, apply_class_prior, fitted_prior
from semmap.types import Frame, ObjectMap

log = logging.getLogger(__name__)

LABEL_MODES = ("calibrated", "scores", "one_hot")


@dataclass(frozen=True)
class MaskNoiseConfig:
    """How ``lift2d``'s mask provider degrades the renderer's masks to stand in for a real 2D segmenter."""

    #: Probability that an instance's mask is missing from a frame.
    miss_rate: float = 0.0
    #: Pixels by which each mask is eroded (positive) or dilated (negative) at its edge.
    erode_px: int = 0
    #: Probability that an instance's label in a frame is replaced by a random other class.
    confusion_rate: float = 0.0
    #: Masks smaller than this many pixels are dropped (a segmenter's minimum size).
    min_pixels: int = 200


#: ``lift2d``'s default ``detector.mask_provider``: the renderer's masks, degraded (``lift2d.MASK_PROVIDERS``).
DEFAULT_MASK_PROVIDER = "degraded_renderer"


@dataclass(frozen=True)
class DetectorSettings:
    """Which detector runs, the classes it may report and how its class scores become probabilities.

    Runs build ``semmap.detection.DetectorConfig``, which adds the check of ``name`` against the registry of
    detectors; the detectors themselves read these settings only, so that the registry may import them.
    """

    #: One of ``semmap.detection.DETECTORS`` (``none`` writes an empty map).
    name: str = "oracle"
    #: Classes the detector may report; empty = all 30. Others are dropped (the report's VoteNet knew 5).
    classes: list[str] = field(default_factory=list)
    #: ``calibrated``: the detector's class scores through its fitted calibration (``semmap/data/models/
    #: <name>_calibration/``, made by ``experiments/calibrate_detector.py``; mass moves to background on
    #: doubtful objects); ``scores``: the raw scores, sharpened or softened by ``temperature``;
    #: ``one_hot``: the top class alone at probability ``one_hot_confidence`` (the report's labels).
    labels: str = "calibrated"
    temperature: float = 1.0
    one_hot_confidence: float = 0.9
    #: Objects with fewer fused points (map voxels) than this are dropped (``oracle``, ``lift2d``, ``geometric``).
    min_points: int = 30
    #: Objects seen in fewer frames than this are dropped (``oracle``, ``lift2d``).
    min_observations: int = 3
    #: Voxel side used to fuse per-object points (``oracle``, ``lift2d``), metres.
    voxel_size: float = 0.01
    #: Box bounds are these lower/upper percentiles of an object's points (robust to stray points).
    bound_percentile: float = 1.0
    #: Only every stride-th pixel row and column is lifted (``oracle``, ``lift2d``).
    stride: int = 2
    #: ``oracle``, ``lift2d``: only every k-th frame (by its index in the sequence) is observed, the rest are
    #: fused into the map but not segmented; 1 observes every frame. ``min_observations`` counts observed frames.
    every: int = 1
    #: Pixels beyond this depth are not lifted, metres.
    max_depth: float = 5.0
    #: ``oracle``, ``lift2d``: a box whose bottom is at most this far above the floor, or above the top of a
    #: box beneath it, is extended down to rest on it (a camera at 0.6 m sees a cup on a 0.66 m table over the
    #: table's edge, never its foot); 0 turns it off. Metres.
    support_gap: float = 0.1
    #: ``lift2d``: where masks come from (``degraded_renderer``: the renderer's masks, degraded by ``masks``;
    #: ``learned``: the bundled 2D segmenter on the frames' RGB-D; ``tum_yolo``, the TUM cabinet's bundled 2D
    #: boxes; or a ``module:Class`` path) and how the renderer's are degraded.
    mask_provider: str = DEFAULT_MASK_PROVIDER
    masks: MaskNoiseConfig = field(default_factory=MaskNoiseConfig)
    #: ``lift2d``: a segment joins the object it overlaps most, by at least this fraction of the smaller
    #: voxel set, at voxels of ``associate_voxel`` metres (coarser than the map, to absorb pose jitter).
    associate_iou: float = 0.3
    associate_voxel: float = 0.05
    #: ``geometric``, ``bev``, ``votenet``: path of the weights; ``ensemble``: of its routing (class -> member);
    #: ``lift2d`` with ``mask_provider=learned``: of the segmenter's. Empty: the bundled ones.
    weights: str = ""
    #: ``benchbot``: each object's class probabilities are moved from the class prior the detector was fitted
    #: under (its training rooms') to that of BenchBot's develop ground truths, leaving out the mapped
    #: environment's own (``semmap.detection.priors``); ``none`` keeps them as the detector gives them.
    class_prior: str = "none"
    #: The environment (``name:variant``) whose ground truth the ``benchbot`` prior leaves out; the pipeline sets
    #: it to the scene's own.
    class_prior_exclude: str = ""
    #: Seeds mask degradation and any sampling.
    seed: int = 0

    def __post_init__(self) -> None:
        if self.labels not in LABEL_MODES:
            raise ValueError(f"detector.labels must be one of {LABEL_MODES}, got {self.labels!r}")
        unknown = sorted(set(self.classes) - set(OBJECT_CLASSES))
        if unknown:
            raise ValueError(f"detector.classes has unknown classes {unknown}; known: {list(OBJECT_CLASSES)}")
        if not 0 < self.one_hot_confidence <= 1:
            raise ValueError(f"detector.one_hot_confidence must be in (0, 1], got {self.one_hot_confidence!r}")
        if not self.temperature > 0:
            raise ValueError(f"detector.temperature must be positive, got {self.temperature!r}")
        ratio = self.associate_voxel / self.voxel_size
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6:   # lift2d's association grid nests the map's
            raise ValueError(f"detector.associate_voxel ({self.associate_voxel}) must be a whole multiple of "
                             f"detector.voxel_size ({self.voxel_size})")
        if self.class_prior not in CLASS_PRIORS:
            raise ValueError(f"detector.class_prior must be one of {CLASS_PRIORS}, got {self.class_prior!r}")
        if not self.support_gap >= 0:
            raise ValueError(f"detector.support_gap must be >= 0 metres, got {self.support_gap!r}")
        if not (isinstance(self.every, int) and self.every >= 1):
            raise ValueError(f"detector.every must be a whole number of frames >= 1, got {self.every!r}")


class Detector:
    """Base class: ``observe`` each posed frame (optional), then ``detect`` on the world map.

    The class attributes are what the registry (``semmap.detection.registry``) derives its lists from.
    """

    #: The bundled model (``semmap/data/models/<model>/``, ``semmap.detection.models``) whose weights the detector
    #: loads unless ``detector.weights`` names others; empty: the detector loads no weights.
    bundled_model: ClassVar[str] = ""
    #: Whether an ``ensemble`` may combine it: a learned detector of the map's points alone.
    ensemble_member: ClassVar[bool] = False
    #: Whether it reads the renderer's ground-truth instance masks whatever its config, and so finds nothing in
    #: a real camera's frames (a detector whose masks come from a configurable provider does not).
    needs_renderer_masks: ClassVar[bool] = False

    def __init__(self, config: DetectorSettings):
        self.config = config

    @property
    def masks(self) -> str | None:
        """Where its 2D masks come from, for ``metrics.json`` and the run's summary line (a configurable
        provider's name, ``renderer`` for a detector that reads the renderer's own); None: it reads none."""
        return "renderer" if self.needs_renderer_masks else None

    @cached_property
    def fitted_prior(self) -> dict | None:
        """The class prior its probabilities were fitted under (a card's ``class_prior``; ``finalise`` moves them
        from it to ``detector.class_prior``): its weights' card, or flat for a detector without weights."""
        return fitted_prior(self.bundled_model, self.config.weights) if self.bundled_model else FLAT

    @classmethod
    def build(cls, config: DetectorSettings, registry: Mapping[str, type[Detector]]) -> Detector:
        """The detector of ``config``. ``registry`` (every ``detector.name`` -> its class) is for detectors made
        of others (``ensemble``), which take their members' classes from it instead of importing them."""
        return cls(config)

    @classmethod
    def members(cls, weights: str, registry: Mapping[str, type[Detector]]) -> tuple[str, ...]:
        """The detectors of ``registry`` it is made of with ``weights`` (empty: its bundled ones), whose files
        its results depend on too; none for a detector of its own."""
        return ()

    @classmethod
    def mask_model(cls, mask_provider: str) -> str:
        """The bundled model its ``mask_provider`` loads (``lift2d``'s ``learned``: the segmenter), whose weights
        its results depend on unless ``detector.weights`` names others; empty: none."""
        return ""

    @classmethod
    def bundled_weights_path(cls) -> Path | None:
        """Where the detector's bundled weights live (None: it loads none)."""
        return bundled_file(cls.bundled_model) if cls.bundled_model else None

    def check(self, frame: Frame) -> None:
        """Raise ``InputError`` if this detector cannot read the scene's frames (``frame`` is its first). The
        pipeline calls it before registering anything, so a misconfigured run fails in seconds, not after a
        registration that may take many minutes."""

    def observes(self, frame: Frame) -> bool:
        """Whether ``observe`` should see ``frame``: every ``detector.every``-th frame of the sequence."""
        return frame.index % self.config.every == 0

    def observe(self, frame: Frame, pose: np.ndarray) -> None:
        """See one frame at its estimated pose (T_world_camera). Map-only detectors ignore it."""

    def detect(self, world) -> ObjectMap:
        """The object map of everything seen so far (``world`` is the fused ``WorldMap``)."""
        raise NotImplementedError


class PointMapDetector(Detector):
    """A detector of the map's points alone: at most ``mapping.point_budget`` of them (the report's VoteNet
    saw 500,000), drawn with the detector's seed, so every map-only detector sees the same input."""

    def detect(self, world) -> ObjectMap:
        start = time.perf_counter()
        points, colors = world.budgeted_points(self.config.seed)
        result = self.detect_points(points, colors)
        log.debug("%s: %d points, %d objects in %.2f s", self.config.name, len(points), len(result),
                  time.perf_counter() - start)
        return result

    def detect_points(self, points: np.ndarray, colors: np.ndarray) -> ObjectMap:
        """The object map of world points (N, 3) and their colours (N, 3, in [0, 1])."""
        raise NotImplementedError


def finalise(config: DetectorSettings, centroids: np.ndarray, extents: np.ndarray, scores: np.ndarray,
             support: np.ndarray | None = None, calibration=None, prior: dict | None = None) -> ObjectMap:
    """An ``ObjectMap`` from per-object class scores (N, 30) that sum to at most 1 per row.

    Applies the config's class restriction (scores of other classes are zeroed; objects left with none are
    dropped), then its label mode: ``one_hot``, ``scores`` (tempered by ``temperature``) or ``calibrated``
    (``calibration.apply(scores, support)``; without a calibration, as ``scores``). The class prior
    (``class_prior``) moves the probabilities last, after calibration (the calibration was fitted under the
    training rooms' prior), and before the arg-max of ``one_hot``; ``prior`` is the prior the detector was
    fitted under (its ``Detector.fitted_prior``, from its model's card; None: flat).
    """
    scores = np.asarray(scores, float).reshape(-1, len(OBJECT_CLASSES))
    support = np.ones(len(scores)) if support is None else np.asarray(support, float)
    if config.classes:
        scores = scores * np.isin(OBJECT_CLASSES, config.classes)
    keep = scores.sum(1) > 0
    centroids, extents = np.asarray(centroids).reshape(-1, 3)[keep], np.asarray(extents).reshape(-1, 3)[keep]
    scores, support = scores[keep], support[keep]
    if config.labels == "one_hot":
        top = apply_class_prior(scores, config.class_prior, prior or FLAT, config.class_prior_exclude).argmax(1)
        probs = np.zeros_like(scores)
        probs[np.arange(len(scores)), top] = config.one_hot_confidence
    elif config.labels == "calibrated" and calibration is not None:
        probs = temper(calibration.apply(scores, support), config.temperature)
    else:
        probs = temper(scores, config.temperature)
    if config.labels != "one_hot":
        probs = apply_class_prior(probs, config.class_prior, prior or FLAT, config.class_prior_exclude)
    full = np.zeros((len(probs), len(CLASS_LIST)))
    full[:, :len(OBJECT_CLASSES)] = probs
    return ObjectMap(CLASS_LIST, centroids, extents, full)


def temper(probs: np.ndarray, temperature: float) -> np.ndarray:
    """Probabilities raised to ``1 / temperature`` and renormalised to each row's original total mass.

    ``temperature`` > 1 softens, < 1 sharpens; the mass left for background (1 - row sum) is unchanged.
    """
    probs = np.asarray(probs, float)
    mass = probs.sum(1, keepdims=True)
    with np.errstate(divide="ignore"):
        logits = np.where(probs > 0, np.log(np.where(probs > 0, probs, 1.0)), -np.inf) / temperature
    logits -= np.max(np.where(np.isfinite(logits), logits, -1e300), axis=1, keepdims=True)
    weights = np.exp(logits)
    total = weights.sum(1, keepdims=True)
    return np.where(total > 0, weights / np.where(total > 0, total, 1.0) * mass, 0.0)


def box_from_points(points: np.ndarray, percentile: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and full extent of the axis-aligned box spanning the ``percentile``..``100-percentile`` bounds."""
    lo = np.percentile(points, percentile, axis=0)
    hi = np.percentile(points, 100.0 - percentile, axis=0)
    return (lo + hi) / 2.0, np.maximum(hi - lo, 1e-3)


#: ``rest_on_supports``: a supporting box's top may lie this far above the bottom it supports (both are
#: estimates; a book's box may sink a voxel or two into its shelf's), metres.
SUPPORT_TOLERANCE = 0.02
#: ``floor_height``: histogram bin of point heights, and the share of all points the floor's bin must hold.
FLOOR_BIN = 0.01
FLOOR_MIN_SHARE = 0.05
#: ``floor_height`` looks for the floor this far above the lowest points (the 0.5th percentile), metres.
FLOOR_SEARCH = 0.5


def rest_on_supports(centroids: np.ndarray, extents: np.ndarray, floor_z: float | None,
                     max_gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Boxes whose bottoms are extended down to what they stand on: the floor or the top of a box beneath.

    Fused partial views miss the foot of an object whenever something hides it, most often the edge of the
    surface it stands on (a camera below a table top sees the objects on it over the edge), so their boxes
    float above their support and lose IoU in z. The support of box ``i`` is the highest of the floor and of
    the tops of the other boxes whose footprint holds ``i``'s centre and whose top is at most
    ``SUPPORT_TOLERANCE`` above ``i``'s bottom; the bottom moves down to it when the gap is at most
    ``max_gap``. Tops never move, so the result does not depend on the boxes' order. ``max_gap=0`` or no
    boxes returns the input.
    """
    centroids = np.asarray(centroids, float).reshape(-1, 3)
    extents = np.asarray(extents, float).reshape(-1, 3)
    if max_gap <= 0 or not len(centroids):
        return centroids, extents
    lo, hi = centroids - extents / 2, centroids + extents / 2
    under = np.all((centroids[:, None, :2] >= lo[None, :, :2]) & (centroids[:, None, :2] <= hi[None, :, :2]), axis=2)
    gap = lo[:, None, 2] - hi[None, :, 2]                       # [i, j]: bottom of i above the top of j
    candidate = under & (gap >= -SUPPORT_TOLERANCE) & (gap <= max_gap)
    np.fill_diagonal(candidate, False)
    tops = np.where(candidate, hi[None, :, 2], -np.inf).max(axis=1)
    if floor_z is not None:
        floor_ok = (lo[:, 2] - floor_z >= -SUPPORT_TOLERANCE) & (lo[:, 2] - floor_z <= max_gap)
        tops = np.where(floor_ok, np.maximum(tops, floor_z), tops)
    bottom = np.where(np.isfinite(tops), np.minimum(lo[:, 2], tops), lo[:, 2])
    lo = lo.copy()
    lo[:, 2] = bottom
    return (lo + hi) / 2.0, np.maximum(hi - lo, 1e-3)


def floor_height(z: np.ndarray) -> float | None:
    """The floor's height in a world map (z up) from its points' heights ``z``: the densest ``FLOOR_BIN``
    layer of heights within ``FLOOR_SEARCH`` of the lowest points, refined to the median height around it;
    None when no layer holds ``FLOOR_MIN_SHARE`` of the points (no floor in view).

    A height histogram rather than a RANSAC plane fit (``geometric.find_structure`` does that): on the twins'
    maps it took a fraction of the plane fit's time, and a detector's whole inference has 2 s.
    """
    z = np.asarray(z, float).ravel()
    if len(z) < 100:
        return None
    lowest = float(np.percentile(z, 0.5))
    band = z[(z >= lowest - FLOOR_BIN) & (z < lowest + FLOOR_SEARCH)]
    counts, edges = np.histogram(band, bins=max(int(round((FLOOR_SEARCH + FLOOR_BIN) / FLOOR_BIN)), 1),
                                 range=(lowest - FLOOR_BIN, lowest + FLOOR_SEARCH))
    peak = int(counts.argmax())
    if counts[peak] < FLOOR_MIN_SHARE * len(z):
        return None
    near = band[(band >= edges[peak] - FLOOR_BIN) & (band < edges[peak + 1] + FLOOR_BIN)]
    return float(np.median(near))


class NoDetector(Detector):
    """``none``: an empty map, for mapping-only runs."""

    def detect(self, world) -> ObjectMap:
        return ObjectMap.empty(CLASS_LIST)
