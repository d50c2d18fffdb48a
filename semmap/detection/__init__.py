"""Detectors: from the fused world map (and the posed frames) to an ``ObjectMap`` over the 30 RVSU classes.

``make_detector(config)`` builds the one named by ``config.name``:

- ``none``: an empty map (mapping-only runs);
- ``oracle``: the renderer's instance masks fused through the estimated poses (the mapping ceiling);
- ``lift2d``: 2D masks (the renderer's, degraded, or a user's segmenter) lifted and fused by 3D overlap;
- ``geometric``: planes removed, clusters boxed, classified by a small classifier on shape and colour;
- ``bev``: a bird's-eye-view grid of height slices and colour into a small 2D CNN with CenterPoint-style heads;
- ``votenet``: VoteNet (PointNet++ set abstraction, Hough voting, vote-cluster proposals) on the map's points;
- ``ensemble``: map-only detectors on the same points, each class taken from the member routed to it.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from semmap.detection.base import CLASS_LIST, DETECTORS, Detector, DetectorConfig, MaskNoiseConfig
from semmap.types import ObjectMap

__all__ = ["CLASS_LIST", "DETECTORS", "Detector", "DetectorConfig", "MaskNoiseConfig", "make_detector", "model_files"]

#: Detectors that load weights (``detector.weights``, or their module's ``bundled_weights_path()``; the
#: ensemble's are its routing).
LEARNED = ("geometric", "bev", "votenet", "ensemble")


def model_files(name: str, weights: str = "", class_prior: str = "none") -> list[Path]:
    """The files detector ``name``'s results depend on beyond its config: its weights (``weights``, or the
    bundled ones; an ensemble's routing and then its members' files), its bundled calibration, where it has
    them, and with a ``class_prior`` the training rooms' class counts. A resumed sweep hashes their contents
    with the config, so retrained weights (or recounted layouts) rerun the jobs that used the old ones."""
    from semmap.detection.calibration import bundled_calibration_path
    from semmap.detection.priors import training_counts_path

    files = []
    if name in LEARNED:
        module = importlib.import_module(f"semmap.detection.{name}")
        files.append(Path(weights) if weights else module.bundled_weights_path())
    if name == "ensemble":
        for member in module.members_of(module.load_routing(weights)):
            files += model_files(member, "", class_prior)
    calibration = bundled_calibration_path(name)
    if calibration.is_file():
        files.append(calibration)
    if class_prior != "none":
        files.append(training_counts_path())
    return list(dict.fromkeys(files))   # the ensemble's members share the class counts


class _NoDetector(Detector):
    def detect(self, world) -> ObjectMap:
        return ObjectMap.empty(CLASS_LIST)


def make_detector(config: DetectorConfig) -> Detector:
    """The detector for ``config.name``."""
    if config.name == "none":
        return _NoDetector(config)
    if config.name == "oracle":
        from semmap.detection.oracle import OracleDetector

        return OracleDetector(config)
    if config.name == "lift2d":
        from semmap.detection.lift2d import Lift2dDetector

        return Lift2dDetector(config)
    if config.name == "bev":
        from semmap.detection.bev import BevDetector

        return BevDetector(config)
    if config.name == "votenet":
        from semmap.detection.votenet import VoteNetDetector

        return VoteNetDetector(config)
    if config.name == "ensemble":
        from semmap.detection.ensemble import EnsembleDetector

        return EnsembleDetector(config)
    from semmap.detection.geometric import GeometricDetector

    return GeometricDetector(config)
