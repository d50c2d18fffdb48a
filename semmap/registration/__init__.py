"""Registration: camera poses in the world frame for a stream of RGB-D frames, one interface for every variant.

Every variant starts from the known initial pose (BenchBot always gives it, TUM's ground truth has it), so
the map is in world coordinates without any hand-tuned matrix. Incremental variants report, per frame, the
pose, the registration's fitness and inlier RMSE, and whether the result was accepted; a result that fails
the guard (fitness too low, RMSE too high, or a jump too far from the motion prior) is replaced by the prior
(odometry when the frames carry it, else constant velocity) and counted, so one bad step never corrupts the
map. Batch variants (``multiway``) re-optimise all poses in ``finish()``.

Variants (``registration.method``):

``gt``             ground-truth poses (the ceiling for mapping and detection)
``dead_reckoning`` the odometry, anchored at the initial pose
``fgr_seed``       the student report's Algorithm 1 as written: FGR (FPFH) between the accumulated map of full
                   clouds and the new frame, at the report's voxel size (8e-5 in its millimetre-scaled units =
                   8 cm), no guard; its cost grows with the map
``fgr``            FGR between the new frame and a local map of the last frames, guarded
``fgr_icp``        ``fgr``, then ICP refinement (from the prior when FGR is rejected)
``icp``            point-to-plane (or coloured) ICP against the local map from the motion prior
``rgbd_odometry``  Open3D's RGB-D odometry between consecutive frames from the motion prior
``multiway``       ``icp`` odometry, then a pose graph with loop closures between keyframes, optimised globally
``online``         the default: VGICP tracking (small_gicp) against a persistent Gaussian voxel model, fused with
                   the odometry, and a keyframe pose graph whose loops are verified and optimised as frames arrive
``replay``         the poses of a TUM trajectory file (another run's estimate), matched by timestamp

Settings (``semmap.registration.settings``): ``registration.method``, then one part per concern, each
``registration.<part>.<field>``: the shared ``clouds``, ``guard``, ``prior`` and ``anchor``, and the variant
families' ``icp``, ``fgr``, ``multiway``, ``online`` and ``replay``. The variants are registered (name -> class) in
``semmap.registration.registry``.
"""

from semmap.registration.base import Registrar, StepReport
from semmap.registration.registry import ESTIMATORS, METHODS, REGISTRY, RegistrationConfig, make_registrar
from semmap.registration.settings import (AnchorConfig, CloudsConfig, FgrConfig, GuardConfig, IcpConfig,
                                          MultiwayConfig, OnlineConfig, PriorConfig, RegistrationSettings,
                                          ReplayConfig)

__all__ = ["ESTIMATORS", "METHODS", "REGISTRY", "AnchorConfig", "CloudsConfig", "FgrConfig", "GuardConfig", "IcpConfig",
           "MultiwayConfig", "OnlineConfig", "PriorConfig", "RegistrationConfig", "RegistrationSettings", "Registrar",
           "ReplayConfig", "StepReport", "make_registrar"]
