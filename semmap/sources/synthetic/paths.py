"""Robot paths through a scene, the camera poses they give, and noisy odometry beside them.

The robot moves on the floor: a base pose is (x, y, yaw) in the world frame (base x forward, y left, z up).
The camera is mounted on the base at a configurable height, forward offset and downward pitch; its pose is
semmap's camera-to-world optical pose. Three kinds of path, as BenchBot's tasks drive:

- ``active``: the student report's path: from the map's start pose a full 360 degree turn in 10 degree
  steps, then 0.5 m forward moves and 10 degree turns that explore the free space (one frame per action);
- ``passive``: the ground-truth file's ``trajectory_poses``;
- ``smooth``: a closed, smooth loop through the free space at constant speed, looking slightly inwards.

Odometry integrates the true relative motions with a drift model (scale error, yaw bias and noise growing
with the motion), starting from the true start pose, as BenchBot's dead-reckoning task gives it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from semmap.sources.synthetic.scene import KIND_CLUTTER, Scene

log = logging.getLogger(__name__)

PATH_KINDS = ("active", "passive", "smooth")
#: Rotation taking optical-frame vectors (x right, y down, z forward) into the base frame (x fwd, y left, z up).
R_BASE_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class MountConfig:
    """Where the camera sits on the robot."""

    #: Camera height above the floor, metres.
    height: float = 0.6
    #: Camera ahead of the base centre, metres.
    forward: float = 0.1
    #: Downward pitch, degrees (0 = level).
    pitch_deg: float = 5.0


@dataclass(frozen=True)
class OdometryConfig:
    """Dead-reckoning drift: systematic errors plus noise proportional to each motion."""

    #: Distance scale error (0.01 = odometry reports 1 % more than driven).
    scale_error: float = 0.01
    #: Yaw drift per metre driven, radians.
    yaw_bias_per_m: float = 0.01
    #: Translation noise, fraction of the step length (1 sigma).
    trans_noise: float = 0.02
    #: Rotation noise, fraction of the turn (1 sigma) and radians per metre driven (1 sigma).
    rot_noise: float = 0.02
    rot_noise_per_m: float = 0.01


@dataclass(frozen=True)
class PathConfig:
    """Which path to drive and how."""

    kind: str = "active"
    #: Most frames to produce (active and smooth; passive uses the file's poses, capped to this).
    max_frames: int = 300
    #: Robot radius for collision checks, metres.
    robot_radius: float = 0.3
    #: Active path: forward step, metres, and turn step, degrees.
    step: float = 0.5
    turn_deg: float = 10.0
    #: Smooth path: distance between frames, metres.
    spacing: float = 0.05
    mount: MountConfig = field(default_factory=MountConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)

    def __post_init__(self) -> None:
        if self.kind not in PATH_KINDS:
            raise ValueError(f"path kind must be one of {PATH_KINDS}, got {self.kind!r}")


@dataclass(frozen=True)
class RobotPath:
    """Base poses (N, 3) as x, y, yaw, the camera poses they give and the odometry's camera poses."""

    kind: str
    base: np.ndarray
    camera_poses: np.ndarray
    odometry_poses: np.ndarray


def camera_pose(base: np.ndarray, mount: MountConfig) -> np.ndarray:
    """T_world_camera (optical) of a camera on a robot at base pose (x, y, yaw)."""
    x, y, yaw = base
    c, s = np.cos(yaw), np.sin(yaw)
    world_base = np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    p = np.deg2rad(mount.pitch_deg)
    pitch = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    base_cam = np.eye(4)
    base_cam[:3, :3] = pitch @ R_BASE_OPTICAL
    base_cam[:3, 3] = (mount.forward, 0.0, mount.height)
    return world_base @ base_cam


def base_from_pose(pose: np.ndarray) -> np.ndarray:
    """(x, y, yaw) of a 4x4 body pose (its x axis projected on the floor gives the yaw)."""
    return np.array([pose[0, 3], pose[1, 3], np.arctan2(pose[1, 0], pose[0, 0])])


class FreeSpace:
    """Where the robot's centre may be: inside the room, at least ``radius`` from every obstacle footprint."""

    def __init__(self, scene: Scene, radius: float, resolution: float = 0.05):
        self.lo, self.res = scene.room_min, resolution
        shape = np.ceil((scene.room_max - scene.room_min) / resolution).astype(int) + 1
        occupied = np.zeros(shape, dtype=bool)
        for o in scene.objects:
            if o.kind == KIND_CLUTTER and o.extent[2] < 0.03:  # rugs can be driven over
                continue
            i0 = np.floor((o.centroid[:2] - o.extent[:2] / 2 - self.lo) / resolution).astype(int)
            i1 = np.ceil((o.centroid[:2] + o.extent[:2] / 2 - self.lo) / resolution).astype(int)
            occupied[max(i0[0], 0):max(i1[0] + 1, 0), max(i0[1], 0):max(i1[1] + 1, 0)] = True
        occupied[[0, -1], :] = True
        occupied[:, [0, -1]] = True
        self.distance, self.nearest = ndimage.distance_transform_edt(~occupied, return_indices=True)
        self.distance *= resolution
        self.radius = radius
        self.free = self.distance > radius

    def _cell(self, xy: np.ndarray) -> np.ndarray:
        idx = np.round((np.atleast_2d(xy) - self.lo) / self.res).astype(int)
        return np.clip(idx, 0, np.array(self.free.shape) - 1)

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """Whether each xy point (N, 2) is a free robot position."""
        c = self._cell(xy)
        inside = np.all((np.atleast_2d(xy) >= self.lo) & (np.atleast_2d(xy) <= self.lo + self.res
                                                          * (np.array(self.free.shape) - 1)), axis=1)
        return inside & self.free[c[:, 0], c[:, 1]]

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight drive from a to b stays in free space."""
        n = max(int(np.ceil(np.linalg.norm(b - a) / (self.res / 2))), 1)
        return bool(np.all(self.is_free(a + (b - a) * np.linspace(0, 1, n + 1)[:, None])))

    def shortest_loop(self, waypoints: np.ndarray) -> np.ndarray:
        """A closed polyline of free cell centres visiting ``waypoints`` (free points) in order."""
        shape = self.free.shape
        ids = np.arange(self.free.size).reshape(shape)

        def shifted(d: int, n: int) -> tuple[slice, slice]:
            return (slice(0, n - d), slice(d, n)) if d >= 0 else (slice(-d, n), slice(0, n + d))

        rows, cols, weights = [], [], []
        for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):  # 8-connected grid, each edge once
            (a0, b0), (a1, b1) = shifted(dx, shape[0]), shifted(dy, shape[1])
            both = self.free[a0, a1] & self.free[b0, b1]
            rows.append(ids[a0, a1][both])
            cols.append(ids[b0, b1][both])
            weights.append(np.full(int(both.sum()), np.hypot(dx, dy)))
        graph = sparse.coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                                  shape=(self.free.size, self.free.size)).tocsr()
        cells = self._cell(waypoints)
        nodes = ids[cells[:, 0], cells[:, 1]]
        _, pred = csgraph.dijkstra(graph, directed=False, indices=nodes, return_predecessors=True)
        loop: list[int] = []
        for k in range(len(nodes)):
            leg, node = [], nodes[(k + 1) % len(nodes)]
            while node != nodes[k] and node >= 0:   # walk back from the next waypoint (-9999: unreachable)
                leg.append(node)
                node = pred[k, node]
            loop.extend(reversed(leg))
        unspiked: list[int] = []
        for node in loop:  # drop dead-end legs: a leg that comes back the way it went in
            if len(unspiked) >= 2 and unspiked[-2] == node:
                unspiked.pop()
            else:
                unspiked.append(node)
        if not unspiked:
            raise ValueError("no loop through the free space")
        idx = np.array(np.unravel_index(np.array(unspiked, dtype=int), shape)).T
        return self.lo + idx * self.res

    def snap(self, xy: np.ndarray) -> np.ndarray:
        """The nearest free position to each point (N, 2)."""
        c = self._cell(xy)
        free_idx = np.argwhere(self.free)
        if not len(free_idx):
            raise ValueError("the scene has no free floor space for the robot")
        out = []
        for ci, p in zip(c, np.atleast_2d(xy)):
            if self.free[ci[0], ci[1]]:
                out.append(p)
            else:
                k = free_idx[np.argmin(np.sum((free_idx - ci) ** 2, axis=1))]
                out.append(self.lo + k * self.res)
        return np.array(out)


def active_path(scene: Scene, config: PathConfig, start: np.ndarray) -> np.ndarray:
    """Base poses of the report's active path: a 360 degree spin, then greedy exploration of free space."""
    free = FreeSpace(scene, config.robot_radius)
    turn = np.deg2rad(config.turn_deg)
    pose = np.array(start, float)
    if not free.is_free(pose[:2])[0]:
        pose[:2] = free.snap(pose[:2])[0]
        log.warning("start pose is not in free space; moved to %s", np.round(pose[:2], 2))
    poses = [pose.copy()]
    for _ in range(int(round(2 * np.pi / turn))):
        pose[2] += turn
        poses.append(pose.copy())
    visits: dict[tuple[int, int], int] = {}

    def cell(xy):
        return tuple(np.floor(xy / config.step).astype(int))

    visits[cell(pose[:2])] = 1
    while len(poses) < config.max_frames:
        best, best_score = None, -np.inf
        n_dirs = int(round(2 * np.pi / turn))
        for k in range(-(n_dirs // 2) + 1, n_dirs // 2 + 1):
            heading = pose[2] + k * turn
            d = np.array([np.cos(heading), np.sin(heading)])
            target = pose[:2] + config.step * d
            if not free.segment_free(pose[:2], target):
                continue
            reach = sum(free.segment_free(pose[:2], pose[:2] + r * d) for r in (1.0, 1.5, 2.0))
            score = 1.0 / (1.0 + visits.get(cell(target), 0)) + 0.1 * reach - 0.005 * abs(k)
            if score > best_score:
                best, best_score = k, score
        if best is None:
            log.warning("active path: robot boxed in after %d frames", len(poses))
            break
        for _ in range(abs(best)):
            if len(poses) >= config.max_frames:
                break
            pose[2] += np.sign(best) * turn
            poses.append(pose.copy())
        if len(poses) >= config.max_frames:
            break
        pose[:2] += config.step * np.array([np.cos(pose[2]), np.sin(pose[2])])
        visits[cell(pose[:2])] = visits.get(cell(pose[:2]), 0) + 1
        poses.append(pose.copy())
    out = np.array(poses[: config.max_frames])
    out[:, 2] = np.arctan2(np.sin(out[:, 2]), np.cos(out[:, 2]))
    return out


def passive_path(scene: Scene, config: PathConfig) -> np.ndarray:
    """Base poses from the ground truth's ``trajectory_poses`` (yaw only; capped at ``max_frames``)."""
    traj = scene.ground_truth.trajectory_poses
    if traj is None or not len(traj):
        raise ValueError(f"{scene.name}: the ground truth has no trajectory_poses for a passive path")
    return np.array([base_from_pose(p) for p in traj[: config.max_frames]])


def smooth_path(scene: Scene, config: PathConfig) -> np.ndarray:
    """Base poses on a closed smooth loop through free space, constant speed, looking slightly inwards.

    The loop visits 12 waypoints on an ellipse around the free space's centre, joined by shortest paths over
    the free grid (so it never leaves free space), then relaxed into a smooth curve whose points may only
    move within free space.
    """
    free = FreeSpace(scene, config.robot_radius)
    centre = np.argwhere(free.free).mean(axis=0) * free.res + free.lo
    half = (scene.room_max - scene.room_min) / 2
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = free.snap(centre + 0.45 * half * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    loop = free.shortest_loop(ring)
    for _ in range(200):  # Laplacian relaxation, each point kept inside free space
        moved = 0.5 * loop + 0.25 * (np.roll(loop, 1, axis=0) + np.roll(loop, -1, axis=0))
        ok = free.is_free(moved)
        loop[ok] = moved[ok]
    closed = np.vstack([loop, loop[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    n = min(config.max_frames, max(int(arc[-1] / config.spacing), 2))
    s = np.linspace(0, arc[-1], n, endpoint=False)
    xy = np.stack([np.interp(s, arc, closed[:, 0]), np.interp(s, arc, closed[:, 1])], axis=1)
    velocity = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)          # the loop is closed: periodic
    heading = np.arctan2(velocity[:, 1], velocity[:, 0])
    inwards = np.arctan2(centre[1] - xy[:, 1], centre[0] - xy[:, 0])
    weight = 0.4 * np.clip(np.linalg.norm(xy - centre, axis=1), 0.0, 1.0)   # the inward look fades near the centre
    blend = heading + weight * np.arctan2(np.sin(inwards - heading), np.cos(inwards - heading))
    sigma = 6 if len(blend) > 12 else 0.01
    yaw = np.arctan2(ndimage.gaussian_filter1d(np.sin(blend), sigma, mode="wrap"),
                     ndimage.gaussian_filter1d(np.cos(blend), sigma, mode="wrap"))
    return np.column_stack([xy, yaw])


def odometry(base: np.ndarray, config: OdometryConfig, rng: np.random.Generator) -> np.ndarray:
    """Dead-reckoned base poses: true relative motions with drift, integrated from the true start."""
    out = [base[0].copy()]
    for prev, cur in zip(base[:-1], base[1:]):
        c, s = np.cos(prev[2]), np.sin(prev[2])
        dx, dy = c * (cur[0] - prev[0]) + s * (cur[1] - prev[1]), -s * (cur[0] - prev[0]) + c * (cur[1] - prev[1])
        dth = np.arctan2(np.sin(cur[2] - prev[2]), np.cos(cur[2] - prev[2]))
        dist = np.hypot(dx, dy)
        dx, dy = (np.array([dx, dy]) * (1 + config.scale_error) + rng.normal(0, config.trans_noise * dist + 1e-9, 2))
        dth = dth + config.yaw_bias_per_m * dist + rng.normal(0, config.rot_noise * abs(dth)
                                                              + config.rot_noise_per_m * dist + 1e-9)
        o = out[-1]
        co, so = np.cos(o[2]), np.sin(o[2])
        out.append(np.array([o[0] + co * dx - so * dy, o[1] + so * dx + co * dy, o[2] + dth]))
    return np.array(out)


def plan_path(scene: Scene, config: PathConfig, seed: int = 0) -> RobotPath:
    """The configured path through ``scene`` with its camera poses and odometry."""
    start = base_from_pose(scene.ground_truth.start_pose) if scene.ground_truth.start_pose is not None else None
    if config.kind == "passive":
        base = passive_path(scene, config)
    elif config.kind == "smooth":
        base = smooth_path(scene, config)
    else:
        if start is None:
            start = np.r_[FreeSpace(scene, config.robot_radius).snap((scene.room_min + scene.room_max) / 2)[0], 0.0]
        base = active_path(scene, config, start)
    odom = odometry(base, config.odometry, np.random.default_rng([seed, 7]))
    cams = np.array([camera_pose(b, config.mount) for b in base])
    odom_cams = np.array([camera_pose(b, config.mount) for b in odom])
    return RobotPath(config.kind, base, cams, odom_cams)
