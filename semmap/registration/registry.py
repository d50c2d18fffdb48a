"""The registry of registration variants (``registration.method`` -> class), and the config that names one.

``REGISTRY`` is the one place a variant is added; ``METHODS`` and ``ESTIMATORS`` are derived from it, and
``RegistrationConfig`` checks ``registration.method`` against it. This module imports the variants; none of them
imports it, so ``semmap.registration``'s modules import one another without a cycle
(``tests/test_imports.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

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
    #: The flat keys of before the parts, each where it is now (``semmap.config`` names it in the error).
    MOVED_KEYS: ClassVar[dict[str, str]] = {
        "voxel_size": "clouds.voxel_size", "max_depth": "clouds.max_depth", "stride": "clouds.stride",
        "icp_distance_voxels": "clouds.distance_voxels", "local_map_frames": "clouds.local_map_frames",
        "snap_planes": "clouds.snap_planes", "snap_plane_distance_m": "clouds.snap_plane_distance_m",
        "snap_plane_min_share": "clouds.snap_plane_min_share",
        "min_fitness": "guard.min_fitness", "max_rmse": "guard.max_rmse", "max_jump_m": "guard.max_jump_m",
        "max_jump_deg": "guard.max_jump_deg", "max_jump_odometry_m": "guard.max_jump_odometry_m",
        "max_jump_odometry_deg": "guard.max_jump_odometry_deg", "jump_m": "guard.jump_m", "jump_deg": "guard.jump_deg",
        "prior": "prior.kind", "odometry_sigma_m": "prior.odometry_sigma_m",
        "odometry_sigma_deg": "prior.odometry_sigma_deg", "degeneracy_ratio": "prior.degeneracy_ratio",
        "anchor": "anchor.kind", "level_initial_pose": "anchor.level_initial_pose",
        "level_max_tilt_deg": "anchor.level_max_tilt_deg",
        "icp_method": "icp.method", "icp_iterations": "icp.iterations", "icp_scales": "icp.scales",
        "icp_from_previous": "icp.from_previous",
        "fgr_distance_voxels": "fgr.distance_voxels", "fgr_icp_init": "fgr.icp_init",
        "fgr_seed_voxel_size": "fgr.seed_voxel_size",
        "keyframe_every": "multiway.keyframe_every", "loop_min_gap": "multiway.loop_min_gap",
        "loop_radius_m": "multiway.loop_radius_m", "graph_window": "multiway.graph_window",
        "graph_distance_m": "multiway.graph_distance_m", "loop_min_fitness": "multiway.loop_min_fitness",
        "trajectory": "replay.trajectory", "replay_max_dt_s": "replay.max_dt_s",
    }

    def __post_init__(self) -> None:
        if self.method not in REGISTRY:
            raise InputError(f"unknown method {self.method!r}; known: {', '.join(METHODS)}",
                             field="registration.method")
        if self.method == "replay" and not self.replay.trajectory:
            raise ValueError("registration=replay needs registration.replay.trajectory=PATH (a TUM trajectory file)")


def make_registrar(config: RegistrationConfig) -> Registrar:
    """The registrar for ``config.method``."""
    return REGISTRY[config.method](config)
