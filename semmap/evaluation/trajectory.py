"""Trajectory error metrics of an estimated camera trajectory against ground truth, computed with evo.

A semantic map is built by placing each frame's objects with that frame's estimated pose, so the pose error
decides where the objects land. The metrics answer different questions:

- **anchored ATE** (``ate_rmse_m``, ``ate_max_m``): estimated and GT camera positions compared as given, with
  no alignment. OMQ scores the map in the GT world frame, so only a small anchored ATE means the objects are
  where the ground truth expects them; a constant offset or a wrong start pose shows up here and nowhere else.
- **aligned ATE** (``ate_aligned_rmse_m``): the same after the rigid (SE(3), no scale) Umeyama alignment that
  fits the estimate best onto the GT. It isolates the shape of the drift: a map with a large anchored but small
  aligned ATE is internally consistent and only misplaced as a whole.
- **RPE** (``rpe_trans_m``, ``rpe_rot_deg``): RMSE of the relative-motion error between consecutive associated
  frames (delta = 1 frame), the local odometry error that smears an object seen over several frames.

Poses are associated by timestamp (nearest stamp within ``max_time_difference`` seconds), so trajectories of
different lengths or rates can be compared; every metric uses only the associated pairs, and RPE's
"consecutive" means consecutive among those. evo (``evo.core``: ``sync``, ``metrics.APE``/``RPE``,
``PoseTrajectory3D.align``) is the implementation; this module converts ``semmap.types.Trajectory`` to evo's
type, copies so that evo's in-place alignment never touches the inputs, and turns evo's exceptions into
``InputError``. evo reports through the ``evo`` loggers of ``logging`` and prints nothing on these paths.

Edge cases: zero poses, or no associated pair, raise ``InputError``. With one associated pose the ATE is that
pose's error and RPE is 0.0 (there is no pair to compare). The aligned ATE is NaN, with a logged warning, when
evo's Umeyama alignment is undefined because the associated positions do not span a plane (one pose, a
stationary camera, a straight line).
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from evo.core import metrics, sync
from evo.core.geometry import GeometryException
from evo.core.trajectory import PoseTrajectory3D
from evo.core.units import Unit

from semmap.errors import InputError
from semmap.types import Trajectory

log = logging.getLogger(__name__)

#: Default largest gap (seconds) between two timestamps that are taken to be the same instant (evo's default).
DEFAULT_MAX_TIME_DIFFERENCE = 0.01


@dataclass(frozen=True)
class TrajectoryErrors:
    """The headline trajectory errors of one estimate against ground truth (metres, degrees).

    ``ate_*`` compare camera positions: ``ate_rmse_m``/``ate_max_m`` as given (anchored), ``ate_aligned_rmse_m``
    after a rigid Umeyama alignment (NaN where that is undefined). ``rpe_*`` are RMSEs over consecutive
    associated frame pairs. ``n_poses`` is the number of associated pose pairs all of them were computed on.
    """

    ate_rmse_m: float
    ate_aligned_rmse_m: float
    ate_max_m: float
    rpe_trans_m: float
    rpe_rot_deg: float
    n_poses: int

    def as_dict(self) -> dict[str, float | int]:
        """The fields as one flat row for tables."""
        return asdict(self)


def trajectory_errors(estimated: Trajectory, ground_truth: Trajectory,
                      max_time_difference: float = DEFAULT_MAX_TIME_DIFFERENCE) -> TrajectoryErrors:
    """Anchored and aligned ATE, and frame-to-frame RPE, of ``estimated`` against ``ground_truth``.

    Poses are associated by nearest timestamp within ``max_time_difference`` seconds. Raises InputError for an
    empty trajectory or when no timestamps associate. The inputs are not modified.
    """
    gt, est = _associate(estimated, ground_truth, max_time_difference)
    anchored = _ape(gt, est, metrics.PoseRelation.translation_part)
    return TrajectoryErrors(
        ate_rmse_m=_stat(anchored, metrics.StatisticsType.rmse),
        ate_aligned_rmse_m=_aligned_ate(gt, est),
        ate_max_m=_stat(anchored, metrics.StatisticsType.max),
        rpe_trans_m=_rpe(gt, est, metrics.PoseRelation.translation_part),
        rpe_rot_deg=_rpe(gt, est, metrics.PoseRelation.rotation_angle_deg),
        n_poses=est.num_poses,
    )


def per_frame_errors(estimated: Trajectory, ground_truth: Trajectory,
                     max_time_difference: float = DEFAULT_MAX_TIME_DIFFERENCE) -> pd.DataFrame:
    """Anchored error of every associated pose, for plots and tables.

    One row per associated pair, in time order: ``timestamp`` (the estimated pose's), ``trans_err_m`` (distance
    between the camera positions) and ``rot_err_deg`` (angle of the rotation between the two orientations).
    Association and errors are as in ``trajectory_errors``.
    """
    gt, est = _associate(estimated, ground_truth, max_time_difference)
    return pd.DataFrame({
        "timestamp": est.timestamps,
        "trans_err_m": _ape(gt, est, metrics.PoseRelation.translation_part).error,
        "rot_err_deg": _ape(gt, est, metrics.PoseRelation.rotation_angle_deg).error,
    })


def _to_evo(traj: Trajectory, name: str) -> PoseTrajectory3D:
    """``traj`` as evo's trajectory type, on copies of its arrays (evo transforms poses in place)."""
    if len(traj) == 0:
        raise InputError("trajectory has no poses", field=f"{name}.poses")
    return PoseTrajectory3D(timestamps=np.array(traj.timestamps), poses_se3=[np.array(p) for p in traj.poses],
                            name=name)


def _associate(estimated: Trajectory, ground_truth: Trajectory,
               max_time_difference: float) -> tuple[PoseTrajectory3D, PoseTrajectory3D]:
    """The (ground truth, estimated) evo trajectories reduced to their timestamp-associated poses."""
    if not (math.isfinite(max_time_difference) and max_time_difference >= 0):
        raise InputError(f"must be a finite number of seconds >= 0, got {max_time_difference!r}",
                         field="max_time_difference")
    gt = _to_evo(ground_truth, "ground_truth")
    est = _to_evo(estimated, "estimated")
    try:
        gt, est = sync.associate_trajectories(gt, est, max_diff=max_time_difference)
    except sync.SyncException:
        raise InputError(
            f"no estimated pose is within {max_time_difference} s of a ground-truth pose (estimated "
            f"{estimated.timestamps[0]!r}..{estimated.timestamps[-1]!r} s, ground truth "
            f"{ground_truth.timestamps[0]!r}..{ground_truth.timestamps[-1]!r} s)", field="timestamps") from None
    log.debug("associated %d poses of %d estimated and %d ground-truth", est.num_poses, len(estimated),
              len(ground_truth))
    return gt, est


def _ape(gt: PoseTrajectory3D, est: PoseTrajectory3D, relation: metrics.PoseRelation) -> metrics.APE:
    """evo's absolute pose error of associated ``est`` against ``gt`` for one pose relation."""
    ape = metrics.APE(relation)
    ape.process_data((gt, est))
    return ape


def _stat(metric: metrics.PE, statistic: metrics.StatisticsType) -> float:
    """One statistic of an evo metric as a plain float."""
    return float(metric.get_statistic(statistic))


def _aligned_ate(gt: PoseTrajectory3D, est: PoseTrajectory3D) -> float:
    """ATE RMSE after evo's rigid Umeyama alignment of a copy of ``est`` onto ``gt``; NaN where undefined."""
    aligned = PoseTrajectory3D(timestamps=est.timestamps, poses_se3=[p.copy() for p in est.poses_se3])
    try:
        aligned.align(gt, correct_scale=False)
    except GeometryException as err:
        log.warning("aligned ATE is NaN: evo cannot align %d poses whose positions do not span a plane (%s)",
                    est.num_poses, err)
        return math.nan
    return _stat(_ape(gt, aligned, metrics.PoseRelation.translation_part), metrics.StatisticsType.rmse)


def _rpe(gt: PoseTrajectory3D, est: PoseTrajectory3D, relation: metrics.PoseRelation) -> float:
    """evo's RPE RMSE over consecutive associated pose pairs (delta = 1 frame); 0.0 for a single pose."""
    if est.num_poses < 2:
        return 0.0
    rpe = metrics.RPE(relation, delta=1, delta_unit=Unit.frames, all_pairs=False)
    rpe.process_data((gt, est))
    return _stat(rpe, metrics.StatisticsType.rmse)
