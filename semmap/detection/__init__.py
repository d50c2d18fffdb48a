"""Detectors: from the fused world map (and the posed frames) to an ``ObjectMap`` over the 30 RVSU classes.

``make_detector(config)`` builds the one named by ``config.name`` from the registry
(``semmap.detection.registry``, which imports a detector's module only when it is looked up, so importing this
package loads no PyTorch):

- ``none``: an empty map (mapping-only runs);
- ``oracle``: the renderer's instance masks fused through the estimated poses (the mapping ceiling);
- ``lift2d``: 2D masks (the renderer's, degraded; the bundled learned segmenter's; or a user's segmenter) lifted
  and fused by 3D overlap;
- ``geometric``: planes removed, clusters boxed, classified by a small classifier on shape and colour;
- ``bev``: a bird's-eye-view grid of height slices and colour into a small 2D CNN with CenterPoint-style heads;
- ``votenet``: VoteNet (PointNet++ set abstraction, Hough voting, vote-cluster proposals) on the map's points;
- ``ensemble``: map-only detectors on the same points, each class taken from the member routed to it.
"""

from semmap.detection.base import CLASS_LIST, Detector, DetectorSettings, MaskNoiseConfig
from semmap.detection.registry import (DETECTORS, REGISTRY, DetectorConfig, detector_class, ensemble_members,
                                       make_detector, model_files)

__all__ = ["CLASS_LIST", "DETECTORS", "REGISTRY", "Detector", "DetectorConfig", "DetectorSettings", "MaskNoiseConfig",
           "detector_class", "ensemble_members", "make_detector", "model_files"]
