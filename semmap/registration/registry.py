"""The registry of registration variants (``registration.method`` -> class), and the config that names one.

``REGISTRY`` is the one place a variant is added; ``METHODS`` and ``ESTIMATORS`` are derived from it, and
``RegistrationConfig`` checks ``registration.method`` against it. This module imports the variants; none of them
imports it, so ``semmap.registration``'s modules import one another without a cycle
(``tests/test_registration_imports.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from semmap.errors import InputError
from semmap.registration.base import Registrar
from semmap.registration.multiway import Multiway
from semmap.registration.online import Online
from semmap.registration.settings import RegistrationSettings
from semmap.registration.variants import DeadReckoning, Fgr, FgrIcp, FgrSeed, GroundTruth, Icp, Replay, RgbdOdometry

#: Every ``registration.method`` and its class, in the order tables and sweeps list them.
REGISTRY: dict[str, type[Registrar]] = {
    "gt": GroundTruth,
    "dead_reckoning": DeadReckoning,
    "fgr_seed": FgrSeed,
    "fgr": Fgr,
    "fgr_icp": FgrIcp,
    "icp": Icp,
    "rgbd_odometry": RgbdOdometry,
    "multiway": Multiway,
    "online": Online,
    "replay": Replay,
}
#: Every ``registration.method``: the estimators and ``replay`` (poses from a trajectory file).
METHODS = tuple(REGISTRY)
#: The variants that estimate poses from the frames (or take the frames' own ground truth or odometry).
ESTIMATORS = tuple(name for name, cls in REGISTRY.items() if cls.estimator)


@dataclass(frozen=True)
class RegistrationConfig(RegistrationSettings):
    """Which registration variant runs (``registration.method``) and its settings (``RegistrationSettings``' parts)."""

    #: One of ``METHODS``.
    method: str = "fgr_icp"

    def __post_init__(self) -> None:
        if self.method not in REGISTRY:
            raise InputError(f"unknown method {self.method!r}; known: {', '.join(METHODS)}",
                             field="registration.method")
        if self.method == "replay" and not self.replay.trajectory:
            raise ValueError("registration=replay needs registration.replay.trajectory=PATH (a TUM trajectory file)")


def make_registrar(config: RegistrationConfig) -> Registrar:
    """The registrar for ``config.method``."""
    return REGISTRY[config.method](config)
