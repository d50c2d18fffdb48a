"""The registry of detectors (``detector.name`` -> class), and the config that names one.

``REGISTRY`` is the one place a detector is added: each name maps to where its class lives
(``module:Class``), and the module is imported when the class is first looked up. So ``import
semmap.detection`` (and with it the pipeline's config, ``semmap eval``, a run of the oracle) imports no
detector's module, and the learned detectors' PyTorch loads only when one of them is built. The lists the rest
of the package needs follow from the registry and from the classes' own attributes (``Detector.bundled_model``,
``ensemble_member``, ``needs_renderer_masks``): ``DETECTORS`` by name alone, ``ensemble_members()`` by looking
the classes up. ``DetectorConfig`` checks ``detector.name`` against it, and ``make_detector`` builds from it.
None of the detectors imports it (the ensemble is handed the registry when it is built), so the detection
modules import one another without a cycle (``tests/test_imports.py``).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from semmap.detection.base import Detector, DetectorSettings
from semmap.detection.calibration import bundled_calibration_path, calibration_model
from semmap.detection.ensemble import member_candidates
from semmap.detection.lift2d import MASK_PROVIDERS
from semmap.detection.models import bundled_file
from semmap.detection.priors import prior_card
from semmap.errors import InputError


class DetectorRegistry(Mapping[str, type[Detector]]):
    """``detector.name`` -> its class, imported from its ``module:Class`` path when first looked up.

    Iterating, ``len`` and ``in`` read the names only; looking a name up (``registry[name]``, ``items()``)
    imports its module. An unknown name is a ``KeyError`` here and an ``InputError`` listing the known ones
    through ``detector_class``.
    """

    def __init__(self, paths: dict[str, str]):
        self._paths = dict(paths)

    def __getitem__(self, name: str) -> type[Detector]:
        module, _, cls = self._paths[name].partition(":")
        return getattr(importlib.import_module(module), cls)

    def __iter__(self) -> Iterator[str]:
        return iter(self._paths)

    def __len__(self) -> int:
        return len(self._paths)

    def __contains__(self, name: object) -> bool:
        return name in self._paths

    def path(self, name: str) -> str:
        """Where the class of ``name`` lives, ``module:Class``."""
        return self._paths[name]


#: Every ``detector.name`` and its class, in the order tables and sweeps list them.
REGISTRY = DetectorRegistry({
    "none": "semmap.detection.base:NoDetector",
    "oracle": "semmap.detection.oracle:OracleDetector",
    "lift2d": "semmap.detection.lift2d:Lift2dDetector",
    "geometric": "semmap.detection.geometric:GeometricDetector",
    "bev": "semmap.detection.bev:BevDetector",
    "votenet": "semmap.detection.votenet:VoteNetDetector",
    "ensemble": "semmap.detection.ensemble:EnsembleDetector",
})
#: Every ``detector.name``.
DETECTORS = tuple(REGISTRY)


def check_detector_name(name: str) -> None:
    """An ``InputError`` listing the known detectors unless ``name`` is one; imports nothing."""
    if name not in REGISTRY:
        raise InputError(f"unknown detector {name!r}; known: {', '.join(DETECTORS)}", field="detector.name")


def detector_class(name: str) -> type[Detector]:
    """The class of detector ``name`` (its module imported); an unknown name is an ``InputError`` listing the
    known ones."""
    check_detector_name(name)
    return REGISTRY[name]


def ensemble_members() -> tuple[str, ...]:
    """The detectors an ensemble may combine (``Detector.ensemble_member``: the learned detectors of the map's
    points alone), in the registry's order. Imports every detector's module."""
    return member_candidates(REGISTRY)


@dataclass(frozen=True)
class DetectorConfig(DetectorSettings):
    """Which detector runs (``detector.name``, one of ``DETECTORS``) and its settings (``DetectorSettings``)."""

    def __post_init__(self) -> None:
        check_detector_name(self.name)
        if self.mask_provider not in MASK_PROVIDERS and ":" not in self.mask_provider:
            raise InputError(f"unknown mask provider {self.mask_provider!r}; known: {', '.join(MASK_PROVIDERS)}, "
                             "or a module:Class path", field="detector.mask_provider")
        super().__post_init__()


def make_detector(config: DetectorSettings) -> Detector:
    """The detector for ``config.name``."""
    return detector_class(config.name).build(config, REGISTRY)


def model_files(name: str, weights: str = "", class_prior: str = "none", mask_provider: str = "") -> list[Path]:
    """The files detector ``name``'s results depend on beyond its config: its weights (``weights``, or the
    bundled ones; an ensemble's routing and then its members' files; ``lift2d``'s with a ``mask_provider`` that
    loads a model, ``Detector.mask_model``), the bundled calibration it uses with ``mask_provider``, where it
    has them, and with a ``class_prior`` the cards that state the prior its models were fitted under. A resumed
    sweep hashes their contents with the config, so retrained weights (or recounted layouts) rerun the jobs
    that used the old ones."""
    cls = detector_class(name)
    files = []
    if cls.bundled_model:
        files.append(Path(weights) if weights else cls.bundled_weights_path())
    elif mask_model := cls.mask_model(mask_provider):
        files.append(Path(weights) if weights else bundled_file(mask_model))
    members = cls.members(weights, REGISTRY)
    for member in members:
        files += model_files(member, "", class_prior)
    calibration = bundled_calibration_path(name, mask_provider)
    if calibration is not None:
        files.append(calibration)
    if class_prior != "none" and not members:   # a detector made of others moves no probabilities itself
        if cls.bundled_model:
            files.append(prior_card(cls.bundled_model, weights)[0])
        elif calibration is not None:
            files.append(prior_card(calibration_model(name, mask_provider))[0])
    return list(dict.fromkeys(files))
