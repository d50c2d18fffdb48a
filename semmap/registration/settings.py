"""Registration's settings: the parts every variant shares, and one part per variant family.

``registration.<part>.<field>`` on the command line or in a config file, e.g. ``registration.clouds.voxel_size``,
``registration.guard.max_rmse``, ``registration.online.model_horizon``. Each part checks its own fields, and every
error names the full dotted key. Which variant runs (``registration.method``) is ``RegistrationConfig``'s
(``semmap.registration.registry``): the variants read these settings only.

Shared parts (read by several variant families):

- ``clouds``: the clouds that are registered and the correspondence distance between them;
- ``guard``: when a result is accepted, and when a step counts as a jump;
- ``prior``: the motion prior, and the odometry fusion of accepted results;
- ``anchor``: where the first frame is placed.

Variant families: ``icp`` (``icp``, and the ICP in ``fgr_icp`` and ``multiway``), ``fgr`` (``fgr``, ``fgr_icp``,
``fgr_seed``), ``multiway``, ``online``, ``replay``.

This module imports nothing else of ``semmap.registration``, so every registration module may import it.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class CloudsConfig:
    """``registration.clouds``: the registration clouds (every variant that registers points reads them)."""

    #: Voxel size of the clouds that are registered, metres.
    voxel_size: float = 0.03
    #: Pixels farther than this are not used for registration, metres.
    max_depth: float = 3.0
    #: Use every stride-th pixel row and column for registration clouds ...
    stride: int = 2
    #: ... or, true, each stride x stride block of pixels whose depths agree, as the mean of its valid pixels'
    #: points (``semmap.geometry.block_means``): the sensor's per-pixel depth noise is averaged before the voxel
    #: grid, so a surface is not scattered over voxels in front of and behind it, and the clouds are smaller
    #: (reports/registration.md, "The default (`online`) on every twin").
    average_blocks: bool = False
    #: Correspondence distance, in voxel sizes. Shared: ICP's (``icp``, ``fgr_icp``, ``multiway``; each ICP scale
    #: multiplies it by its own voxel), ``online``'s tracking (times each model leaf), its loop check and its pose
    #: graph, ``multiway``'s pose graph, and the distance at which every variant's fitness and inlier RMSE are
    #: measured for the guard (comparable across methods) and its point-to-plane information for the odometry fusion.
    distance_voxels: float = 1.5
    #: The last trusted frames that make up the local model ``fgr``, ``fgr_icp``, ``icp`` (and ``multiway``'s
    #: streaming ICP) register against (``semmap.registration.local_model``: each frame added once, never rebuilt).
    #: Shared by the ICP and FGR families.
    local_map_frames: int = 8
    #: Snap this many of each frame's largest planes (RANSAC, Open3D) onto their fit in its registration cloud:
    #: points projected, normals the plane's (``semmap.registration.clouds.snap_planes``). 0 leaves the cloud as
    #: measured.
    snap_planes: int = 0
    #: A point within this of a plane is snapped onto it (metres); also the floor fit's distance of
    #: ``anchor.level_initial_pose`` ...
    snap_plane_distance_m: float = 0.02
    #: ... and a plane is snapped (or taken for the floor) only while it holds at least this share of the cloud's
    #: points.
    snap_plane_min_share: float = 0.1

    def __post_init__(self) -> None:
        if self.stride < 1:
            raise ValueError(f"registration.clouds.stride must be >= 1, got {self.stride!r}")
        if self.snap_planes < 0 or self.snap_plane_distance_m <= 0 or not 0 <= self.snap_plane_min_share <= 1:
            raise ValueError("registration.clouds.snap_planes must be >= 0, registration.clouds.snap_plane_distance_m "
                             "> 0 and registration.clouds.snap_plane_min_share in [0, 1]; got "
                             f"{self.snap_planes!r}, {self.snap_plane_distance_m!r}, {self.snap_plane_min_share!r}")


@dataclass(frozen=True)
class GuardConfig:
    """``registration.guard``: which results are accepted (the guarded variants), and what counts as a jump (all)."""

    #: A result is accepted only with at least this fitness (inlier fraction) ...
    min_fitness: float = 0.3
    #: ... at most this inlier RMSE (metres; ``online``'s loop check also requires it of a loop) ...
    max_rmse: float = 0.05
    #: ... and no further than this from a constant-velocity prior (metres) ...
    max_jump_m: float = 0.25
    #: ... and degrees (``max_jump_m`` and this also bound where ``fgr_icp`` takes FGR's result as an ICP start,
    #: which of ``icp.from_previous``'s results come first, and ``multiway``'s window and loop edges) ...
    max_jump_deg: float = 15.0
    #: ... or from an odometry prior, which is far more precise over one step (metres) ...
    max_jump_odometry_m: float = 0.04
    #: ... and degrees.
    max_jump_odometry_deg: float = 5.0
    #: A step whose pose moves further than this (metres) from the previous frame's is reported as a jump (dropped
    #: frames, a stalled camera, a kidnapped robot); the twins' active path moves 0.5 m or turns 10 degrees.
    jump_m: float = 1.0
    #: ... or turns further than this (degrees).
    jump_deg: float = 30.0


#: ``registration.prior.kind`` values.
PRIORS = ("odometry", "constant_velocity", "none")


@dataclass(frozen=True)
class PriorConfig:
    """``registration.prior``: the motion prior that seeds and guards each step, and the odometry's weight."""

    #: ``odometry`` (falls back to constant velocity without odometry), ``constant_velocity`` or ``none``
    #: (the previous pose).
    kind: str = "odometry"
    #: The wheel odometry's 1-sigma error over one step (metres). With an odometry prior, ``multiway``'s pose graph
    #: joins consecutive frames by an edge of the odometry's motion with this weight, and the guarded incremental
    #: variants (``fgr``, ``fgr_icp``, ``icp``, ``rgbd_odometry``, ``online``) fuse each accepted result with the
    #: prior by the two information matrices (``fuse_with_odometry``): the points decide the motions they constrain
    #: well, the odometry those they leave weak. The defaults are the twins' odometry over one step (2 % of a 0.5 m
    #: move plus its 1 % scale error, about 1.5 cm; 2 % of a 10 degree turn plus yaw drift, about 0.5 degrees); set
    #: your robot's. 0 (with ``odometry_sigma_deg`` 0) leaves the odometry out (the prior then only seeds and guards).
    odometry_sigma_m: float = 0.015
    #: The same in degrees; positive exactly when ``odometry_sigma_m`` is.
    odometry_sigma_deg: float = 0.5
    #: Fusion of the ICP variants (``fgr``, ``fgr_icp``, ``icp``) and ``online`` with the odometry: the motions that
    #: the registration's point-to-plane information constrains less than this fraction of its best-constrained one
    #: (a rotation counted as the motion of a point 1 m away) are left to the odometry alone (degeneracy-aware
    #: fusion, after Zhang, Kaess and Singh, ICRA 2016). On a real wall the normals' noise gives the free slide
    #: along it more information than one odometry step has; a ratio removes it. 0 (the default) keeps the
    #: information as computed. What it changed on the twins: reports/registration_options.md, "Degenerate
    #: motions" (it helped on the minirooms and hurt in the houses, probably because the odometry's systematic
    #: drift then decides more of each step). ``rgbd_odometry`` ignores it: its photometric term constrains those
    #: motions.
    degeneracy_ratio: float = 0.0
    #: Fit the odometry's heading drift per metre from the accepted steps as they arrive and remove it from
    #: every later odometry prior (``odometry.OdometryCalibration``): where the points leave the heading free,
    #: the fused step then no longer takes the odometry's bias.
    odometry_calibration: bool = False

    def __post_init__(self) -> None:
        if self.kind not in PRIORS:
            raise ValueError(f"registration.prior.kind must be odometry, constant_velocity or none, got {self.kind!r}")
        if self.odometry_sigma_m < 0 or self.odometry_sigma_deg < 0 or (self.odometry_sigma_m > 0) != (
                self.odometry_sigma_deg > 0):
            raise ValueError("registration.prior.odometry_sigma_m and registration.prior.odometry_sigma_deg must both "
                             "be positive, or both 0 (no odometry edges); got "
                             f"{self.odometry_sigma_m!r} and {self.odometry_sigma_deg!r}")
        if not 0 <= self.degeneracy_ratio < 1:
            raise ValueError(f"registration.prior.degeneracy_ratio must be in [0, 1), got {self.degeneracy_ratio!r}")


#: ``registration.anchor.kind`` values.
ANCHORS = ("initial_pose", "fixed")


@dataclass(frozen=True)
class AnchorConfig:
    """``registration.anchor``: where the first frame is placed (every variant that estimates poses)."""

    #: ``initial_pose`` (the known start pose: the map is in the world frame) or ``fixed`` (the student report's
    #: hard-coded camera-to-world matrix, ``base.FIXED_CAMERA_TO_WORLD``, whatever the robot's start pose: the map
    #: is off by the start pose's error).
    kind: str = "initial_pose"
    #: With ``kind=initial_pose``: turn the known initial pose about its camera centre until the first frame's
    #: floor (its largest plane within ``level_max_tilt_deg`` of horizontal, below the camera; fitted as
    #: ``clouds.snap_plane_distance_m`` and ``clouds.snap_plane_min_share`` say) is level, as the world frame's
    #: z-up floor is. For starts whose tilt is less certain than a floor fit: the TUM cabinet's motion-capture pose
    #: of keyframe 0 is tilted against its floor (reports/tum_cabinet.md). BenchBot's start pose is exact,
    #: so the twins leave it off.
    level_initial_pose: bool = False
    #: The floor's largest tilt from horizontal that ``level_initial_pose`` accepts (degrees, in (0, 90)).
    level_max_tilt_deg: float = 10.0

    def __post_init__(self) -> None:
        if self.kind not in ANCHORS:
            raise ValueError(f"registration.anchor.kind must be initial_pose or fixed, got {self.kind!r}")
        if not 0 < self.level_max_tilt_deg < 90:
            raise ValueError("registration.anchor.level_max_tilt_deg must be in (0, 90), got "
                             f"{self.level_max_tilt_deg!r}")


#: ``registration.icp.method`` values.
ICP_METHODS = ("point_to_plane", "colored")


@dataclass(frozen=True)
class IcpConfig:
    """``registration.icp``: Open3D's ICP, as ``icp`` runs it and ``fgr_icp`` and ``multiway`` run it too."""

    #: ``point_to_plane`` or ``colored`` ICP.
    method: str = "colored"
    #: ICP iterations per scale.
    iterations: int = 30
    #: Coarse-to-fine ICP scales, in voxel sizes (the last should be 1).
    scales: list[float] = field(default_factory=lambda: [4.0, 2.0, 1.0])
    #: ``icp``, ``fgr_icp`` (and ``multiway``'s streaming ICP): also run ICP from the previous pose (no motion) beside
    #: its other starts and keep the best fit among the results inside the guard's jump bounds. Without odometry the
    #: constant-velocity guess can be far off where the camera slows or turns (TUM's sparse keyframes:
    #: reports/tum_cabinet.md), and one result refused there loses the track: every later guess extrapolates the
    #: refused one.
    from_previous: bool = False

    def __post_init__(self) -> None:
        if self.method not in ICP_METHODS:
            raise ValueError(f"registration.icp.method must be point_to_plane or colored, got {self.method!r}")


#: ``registration.fgr.icp_init`` values.
FGR_ICP_INITS = ("fgr", "best")


@dataclass(frozen=True)
class FgrConfig:
    """``registration.fgr``: Open3D's Fast Global Registration (``fgr``, ``fgr_icp``, ``fgr_seed``, and ``online``'s
    wide loop check)."""

    #: ``fgr``, ``fgr_icp`` and ``online``'s wide loop check (``online.loop_global``): FPFH and FGR run on the
    #: registration cloud down-sampled to this many voxel sizes
    #: (``clouds.voxel_size``); FPFH's radius and FGR's correspondence distance scale with it. 1 registers the
    #: registration cloud itself: several times the cost for no better track on the twins measured
    #: (reports/registration.md, "The ICP family on a persistent local model").
    voxel_scale: float = 2.0
    #: FGR correspondence distance, in FGR voxels.
    distance_voxels: float = 1.5
    #: ``fgr_icp``: where ICP starts: ``best`` (from FGR's result and from the prior, the result with the higher
    #: fitness, then lower RMSE, kept) or ``fgr`` (FGR's result when it lands near the prior, else the prior).
    #: ``best`` drifted less on the twins measured, for slightly fewer frames/s (reports/registration_options.md): a
    #: wrong FGR match inside the jump bounds no longer decides the step.
    icp_init: str = "best"
    #: ``fgr_seed`` voxel size: the report's 8e-5 in millimetre-scaled units is 8 cm.
    seed_voxel_size: float = 0.08
    #: ``fgr`` and ``fgr_icp`` register by FGR onto the last keyframe (its FPFH computed once): a trusted frame
    #: becomes a keyframe once the camera has moved this far (metres) from the last one ...
    keyframe_m: float = 0.3
    #: ... or turned this far (degrees). ``fgr_icp`` runs FGR only where a frame reaches these bounds from the
    #: last keyframe, or where ICP from the prior fails the guard (relocalisation); ICP alone tracks the rest.
    keyframe_deg: float = 15.0

    def __post_init__(self) -> None:
        if self.icp_init not in FGR_ICP_INITS:
            raise ValueError(f"registration.fgr.icp_init must be fgr or best, got {self.icp_init!r}")
        if self.voxel_scale < 1:
            raise ValueError(f"registration.fgr.voxel_scale must be >= 1, got {self.voxel_scale!r}")
        for name in ("keyframe_m", "keyframe_deg"):
            if getattr(self, name) <= 0:
                raise ValueError(f"registration.fgr.{name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class MultiwayConfig:
    """``registration.multiway``: its pose graph (its streaming ICP is ``registration.icp``'s)."""

    #: A keyframe every this many frames ...
    keyframe_every: int = 5
    #: ... loop-closure candidates are keyframes at least this many frames apart ...
    loop_min_gap: int = 30
    #: ... whose camera centres are within this (metres).
    loop_radius_m: float = 1.0
    #: Each frame is also joined to the frames up to ``graph_window`` after it (beyond the next one) by uncertain ICP
    #: edges, started from the streamed poses; 1 adds none. On sparse keyframes (TUM's) one slipped step otherwise
    #: bends the whole trajectory.
    graph_window: int = 1
    #: The distance (metres) that Open3D's global optimisation sets its line process by: an uncertain edge that
    #: disagrees with the rest by much more is pruned. 0: the ICP correspondence distance (Open3D's reconstruction
    #: system's choice), which prunes edges that correct more than a few centimetres of drift.
    graph_distance_m: float = 0.0
    #: Pose-graph edges (window and loop) below this fitness are not added.
    loop_min_fitness: float = 0.4

    def __post_init__(self) -> None:
        if self.graph_window < 1 or self.graph_distance_m < 0:
            raise ValueError("registration.multiway.graph_window must be >= 1 and "
                             "registration.multiway.graph_distance_m >= 0; got "
                             f"{self.graph_window!r} and {self.graph_distance_m!r}")


@dataclass(frozen=True)
class OnlineConfig:
    """``registration.online``: ``registration=online``'s own fields (clouds, guard and prior are the shared parts)."""

    #: Leaf sizes of the persistent voxel models, coarse to fine, in voxel sizes (``registration.clouds.voxel_size``).
    #: Tracking registers against each in turn: the coarse model pulls in priors that are many centimetres off
    #: (no odometry, sparse keyframes), the fine one is precise.
    model_leaves: list[float] = field(default_factory=lambda: [1.5])
    #: A voxel that no insertion has touched in this many trusted frames leaves the models (the age bound).
    model_horizon: int = 100
    #: Neighbours for each point's covariance.
    neighbours: int = 10
    #: GICP iterations per model.
    iterations: int = 20
    #: A trusted frame is inserted into the models only if its view constrains every motion: the weakest
    #: eigenvalue of its point-to-plane information (a rotation counted as the motion of a point 1 m away) at least
    #: this fraction of the strongest. A view of floor and one wall lets tracking slide along the wall, and a slid
    #: view inserted drags every later frame with it; the frame is still tracked, fused with the odometry and
    #: recorded. The first frame is always inserted. 0: every trusted frame is.
    insert_min_conditioning: float = 0.0
    #: Threads for the per-point work (k-d trees, covariances, nearest neighbours), whose results do not depend
    #: on their number; 0 takes OpenMP's default as the process started (``OMP_NUM_THREADS``, which a sweep sets
    #: to 1 per job, else every core). GICP's sums stay on one thread: small_gicp adds them in an order that
    #: changes with the threads.
    threads: int = 0
    #: A new keyframe once the camera has moved this far (metres) from the last keyframe ...
    keyframe_m: float = 0.3
    #: ... or turned this far (degrees).
    keyframe_deg: float = 15.0
    #: Loop-closure candidates: keyframes at least this many frames older ...
    loop_min_gap: int = 30
    #: ... whose estimated camera centres are within this (metres, widened by the drift bound below) ...
    loop_radius_m: float = 1.0
    #: ... at most this many of them (the nearest) per new keyframe ...
    loop_candidates: int = 3
    #: ... each verified only if its camera faces within this many degrees of the new keyframe's (for the wide
    #: check, the camera of one keyframe of its submap): views turned further apart than about the camera's field
    #: of view share too little to pass ``loop_min_fitness`` (what skipping them saved and lost on the twins:
    #: reports/registration.md, "Per-point threads and loop candidates facing away"). 180 verifies every
    #: candidate.
    loop_max_view_deg: float = 75.0
    #: The drift the estimate may gather per metre driven: the bound on how far two keyframes may be off against
    #: each other is this times the path driven between them since a loop last closed. The bound widens
    #: ``loop_radius_m``; where it exceeds ``loop_max_correction_m`` the candidate gets the wide check (the old
    #: keyframe's submap, coarse to fine over ``loop_leaves``, the correction allowed to reach
    #: ``loop_max_correction_m`` plus the bound), else the narrow one (the old keyframe alone, the finest leaf).
    #: 0: every check is narrow.
    loop_drift_per_m: float = 0.02
    #: The wide check's submap: the old keyframe's observation and those of this many keyframes on either side of
    #: it, placed by the graph's poses (more of the place than one view holds).
    loop_submap_keyframes: int = 2
    #: Leaf sizes of the wide check's coarse-to-fine registration, in voxel sizes; the narrow check uses the last
    #: (which should be the tracking model's finest).
    loop_leaves: list[float] = field(default_factory=lambda: [4.0, 1.5])
    #: The wide check also tries Fast Global Registration (Open3D's FGR on FPFH features at ``fgr.voxel_scale``
    #: voxels, a keyframe's features computed once) of the new keyframe onto the old keyframe's submap, and
    #: VGICP from its result, where VGICP from the estimated relative pose fails: a loop the estimate has drifted
    #: too far from to converge, the same bounds deciding. Off: on the twins it closed no loop the estimate did
    #: not, at a cost (reports/registration.md, "Global registration in the wide loop check").
    loop_global: bool = False
    #: A new keyframe looks for loops only if its view constrains every motion: the weakest eigenvalue of its
    #: point-to-plane information (a rotation counted as the motion of a point 1 m away) at least this fraction
    #: of the strongest. A view of floor and one wall lets a loop fit slide along the wall with a perfect fitness.
    loop_min_conditioning: float = 1e-4
    #: A loop fit becomes an edge only if its overlap constrains every motion as well: the new keyframe's points
    #: within the correspondence distance of the old keyframe's, by the same measure, at least this fraction. A
    #: view that constrains everything can still meet the old keyframe only on its floor and one wall (a wide
    #: check's fitness is against the whole submap), and such a fit slides along the wall. 0: not checked.
    loop_min_overlap_conditioning: float = 1e-4
    #: A loop candidate's GICP result becomes an edge only with at least this fitness (and the guard's RMSE,
    #: ``registration.guard.max_rmse``).
    loop_min_fitness: float = 0.8
    #: A loop edge may correct the estimated relative pose by at most this much (metres) ...
    loop_max_correction_m: float = 0.1
    #: ... and this much (degrees).
    loop_max_correction_deg: float = 10.0
    #: A loop that corrects more than this (metres) or ``loop_optimise_deg`` has the graph optimised at once;
    #: smaller corrections are optimised in ``finish()``.
    loop_optimise_m: float = 0.03
    #: The same in degrees.
    loop_optimise_deg: float = 1.0

    def __post_init__(self) -> None:
        if not self.model_leaves or any(leaf <= 0 for leaf in self.model_leaves):
            raise ValueError("registration.online.model_leaves must be positive voxel sizes, got "
                             f"{self.model_leaves!r}")
        for name, low in (("model_horizon", 1), ("neighbours", 3), ("iterations", 1), ("threads", 0),
                          ("loop_min_gap", 1), ("loop_candidates", 0)):
            if getattr(self, name) < low:
                raise ValueError(f"registration.online.{name} must be >= {low}, got {getattr(self, name)!r}")
        if not self.loop_leaves or any(leaf <= 0 for leaf in self.loop_leaves):
            raise ValueError(f"registration.online.loop_leaves must be positive voxel sizes, got {self.loop_leaves!r}")
        for name in ("insert_min_conditioning", "loop_min_conditioning", "loop_min_overlap_conditioning"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"registration.online.{name} must be in [0, 1), got {getattr(self, name)!r}")
        if self.loop_drift_per_m < 0 or self.loop_submap_keyframes < 0:
            raise ValueError("registration.online.loop_drift_per_m and registration.online.loop_submap_keyframes "
                             f"must be >= 0, got {self.loop_drift_per_m!r} and {self.loop_submap_keyframes!r}")
        if not 0 < self.loop_max_view_deg <= 180:
            raise ValueError("registration.online.loop_max_view_deg must be in (0, 180], got "
                             f"{self.loop_max_view_deg!r}")
        for name in ("keyframe_m", "keyframe_deg", "loop_radius_m", "loop_max_correction_m", "loop_max_correction_deg"):
            if getattr(self, name) <= 0:
                raise ValueError(f"registration.online.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("loop_optimise_m", "loop_optimise_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"registration.online.{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class ReplayConfig:
    """``registration.replay``: the trajectory file that ``registration=replay`` takes its poses from."""

    #: A TUM trajectory file (camera-to-world, world frame), e.g. another run's ``trajectory_est.txt``; required by
    #: ``registration=replay``.
    trajectory: str = ""
    #: Each frame takes the pose whose timestamp is within this of its own (seconds).
    max_dt_s: float = 0.005


@dataclass(frozen=True)
class RegistrationSettings:
    """Every part of registration's configuration: what the variants read (``RegistrationConfig`` adds ``method``)."""

    #: The registration clouds and their correspondence distance (shared).
    clouds: CloudsConfig = field(default_factory=CloudsConfig)
    #: The acceptance guard and the jump report (shared).
    guard: GuardConfig = field(default_factory=GuardConfig)
    #: The motion prior and the odometry fusion (shared).
    prior: PriorConfig = field(default_factory=PriorConfig)
    #: Where the first frame is placed (shared).
    anchor: AnchorConfig = field(default_factory=AnchorConfig)
    #: ICP (``icp``, ``fgr_icp``, ``multiway``).
    icp: IcpConfig = field(default_factory=IcpConfig)
    #: FGR (``fgr``, ``fgr_icp``, ``fgr_seed``).
    fgr: FgrConfig = field(default_factory=FgrConfig)
    #: ``multiway``'s pose graph.
    multiway: MultiwayConfig = field(default_factory=MultiwayConfig)
    #: ``online``'s own settings.
    online: OnlineConfig = field(default_factory=OnlineConfig)
    #: ``replay``'s trajectory file.
    replay: ReplayConfig = field(default_factory=ReplayConfig)
