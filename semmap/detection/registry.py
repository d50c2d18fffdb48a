"""The registry of detectors (``detector.name`` -> class), and the config that names one.

``REGISTRY`` is the one place a detector is added. The lists the rest of the package needs follow from it and
from the classes' own attributes (``Detector.bundled_model``, ``ensemble_member``):
``DETECTORS``, ``LEARNED`` and ``ENSEMBLE_MEMBERS``. ``DetectorConfig`` checks ``detector.name`` against it, and
``make_detector`` builds from it. This module imports the detectors; none of them imports it (the ensemble is
handed the registry when it is built), so the detection modules import one another without a cycle
(``tests/test_imports.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from semmap.detection.base import Detector, DetectorSettings, NoDetector
from semmap.detection.bev import BevDetector
from semmap.detection.calibration import bundled_calibration_path, calibration_model
from semmap.detection.ensemble import EnsembleDetector, load_routing, members_of
from semmap.detection.geometric import GeometricDetector
from semmap.detection.lift2d import MASK_PROVIDERS, Lift2dDetector
from semmap.detection.oracle import OracleDetector
from semmap.detection.priors import prior_card
from semmap.detection.votenet import VoteNetDetector
from semmap.errors import InputError

#: Every ``detector.name`` and its class, in the order tables and sweeps list them.
REGISTRY: dict[str, type[Detector]] = {
    "none": NoDetector,
    "oracle": OracleDetector,
    "lift2d": Lift2dDetector,
    "geometric": GeometricDetector,
    "bev": BevDetector,
    "votenet": VoteNetDetector,
    "ensemble": EnsembleDetector,
}
#: Every ``detector.name``.
DETECTORS = tuple(REGISTRY)
#: The detectors that load weights (``detector.weights``, or their bundled ones; the ensemble's are its routing).
LEARNED = tuple(name for name, cls in REGISTRY.items() if cls.bundled_model)
#: The detectors an ensemble may combine: the learned detectors of the map's points alone.
ENSEMBLE_MEMBERS = tuple(name for name, cls in REGISTRY.items() if cls.ensemble_member)


@dataclass(frozen=True)
class DetectorConfig(DetectorSettings):
    """Which detector runs (``detector.name``, one of ``DETECTORS``) and its settings (``DetectorSettings``)."""

    def __post_init__(self) -> None:
        if self.name not in REGISTRY:
            raise InputError(f"unknown detector {self.name!r}; known: {', '.join(DETECTORS)}", field="detector.name")
        if self.mask_provider not in MASK_PROVIDERS and ":" not in self.mask_provider:
            raise InputError(f"unknown mask provider {self.mask_provider!r}; known: {', '.join(MASK_PROVIDERS)}, "
                             "or a module:Class path", field="detector.mask_provider")
        super().__post_init__()


def make_detector(config: DetectorSettings) -> Detector:
    """The detector for ``config.name``."""
    cls = REGISTRY.get(config.name)
    if cls is None:
        raise InputError(f"unknown detector {config.name!r}; known: {', '.join(DETECTORS)}", field="detector.name")
    return cls.build(config, REGISTRY)


def model_files(name: str, weights: str = "", class_prior: str = "none") -> list[Path]:
    """The files detector ``name``'s results depend on beyond its config: its weights (``weights``, or the
    bundled ones; an ensemble's routing and then its members' files), its bundled calibration, where it has
    them, and with a ``class_prior`` the cards that state the prior its models were fitted under. A resumed
    sweep hashes their contents with the config, so retrained weights (or recounted layouts) rerun the jobs
    that used the old ones."""
    cls = REGISTRY[name]
    files = []
    if cls.bundled_model:
        files.append(Path(weights) if weights else cls.bundled_weights_path())
    if cls is EnsembleDetector:
        for member in members_of(load_routing(weights, ENSEMBLE_MEMBERS), ENSEMBLE_MEMBERS):
            files += model_files(member, "", class_prior)
    calibration = bundled_calibration_path(name)
    if calibration is not None:
        files.append(calibration)
    if class_prior != "none" and cls is not EnsembleDetector:
        if cls.bundled_model:
            files.append(prior_card(cls.bundled_model, weights)[0])
        elif calibration is not None:
            files.append(prior_card(calibration_model(name))[0])
    return list(dict.fromkeys(files))
