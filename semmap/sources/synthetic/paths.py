"""Robot paths through a scene, the camera poses they give, and noisy odometry beside them.

The robot moves on the floor: a base pose is (x, y, yaw) in the world frame (base x forward, y left, z up).
The camera is mounted on the base at a configurable height, forward offset and downward pitch; its pose is
semmap's camera-to-world optical pose. Four kinds of path:

- ``active``: the student report's path: from the map's start pose a full 360 degree turn in 10 degree
  steps, then 0.5 m forward moves and 10 degree turns that explore the free space (one frame per action);
- ``passive``: the ground-truth file's ``trajectory_poses``;
- ``smooth``: a closed, smooth loop through the free space at constant speed, looking slightly inwards;
- ``explore``: the active path's actions (the spin, 0.5 m moves, 10 degree turns) chosen by a coverage
  explorer: the turn, or turn and step, that brings the most unseen floor into view per frame, and when
  none brings enough, a drive to the nearest edge of the seen floor (Yamauchi's frontier exploration).

Odometry integrates the true relative motions with a drift model (scale error, yaw bias and noise growing
with the motion), starting from the true start pose, as BenchBot's dead-reckoning task gives it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from semmap.arrays import sorted_unique, union_sorted
from semmap.sources.synthetic.scene import KIND_CLUTTER, Scene

log = logging.getLogger(__name__)

PATH_KINDS = ("active", "passive", "smooth", "explore")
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

    #: ``active`` (drive, stop and turn toward what is unseen), ``passive`` (the ground truth's own poses),
    #: ``smooth`` (a smooth loop at a fixed spacing) or ``explore`` (frontier exploration of the floor).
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
    #: Explore path: what the explorer counts as seen: floor within this range (metres; at 4 m the Kinect's
    #: depth noise is 2.6 cm; house:4's objects that the active path misses although they fill a segment
    #: are seen only from well beyond this range) and horizontal field of view (degrees; the Kinect's
    #: 640 px at 525 px focal see 62) with no obstacle taller than the camera between; an action is worth
    #: taking while it brings at least ``explore_min_gain_m2`` of unseen floor into view per frame.
    view_range: float = 4.0
    view_fov_deg: float = 60.0
    explore_min_gain_m2: float = 0.5
    #: Explore path: coverage passes. Once the floor is covered, a new pass forgets what was seen and covers it
    #: again from where the robot stands, so objects are seen a second time, from other places and sides
    #: (frames allowing). One pass against two: reports/detectors.md, "The robot's path".
    explore_passes: int = 2
    mount: MountConfig = field(default_factory=MountConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)

    def __post_init__(self) -> None:
        if self.kind not in PATH_KINDS:
            raise ValueError(f"path kind must be one of {PATH_KINDS}, got {self.kind!r}")
        if int(self.explore_passes) != self.explore_passes or self.explore_passes < 1:
            raise ValueError(f"path.explore_passes must be a positive integer, got {self.explore_passes!r}")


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


def footprints(objects, lo: np.ndarray, res: float, shape) -> np.ndarray:
    """A grid (cells of ``res`` from ``lo``) marking the objects' axis-aligned footprints and the room's edge."""
    grid = np.zeros(shape, dtype=bool)
    for o in objects:
        i0 = np.floor((o.centroid[:2] - o.extent[:2] / 2 - lo) / res).astype(int)
        i1 = np.ceil((o.centroid[:2] + o.extent[:2] / 2 - lo) / res).astype(int)
        grid[max(i0[0], 0):max(i1[0] + 1, 0), max(i0[1], 0):max(i1[1] + 1, 0)] = True
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    return grid


class FreeSpace:
    """Where the robot's centre may be: inside the room, at least ``radius`` from every obstacle footprint."""

    def __init__(self, scene: Scene, radius: float, resolution: float = 0.05):
        self.lo, self.res = scene.room_min, resolution
        shape = np.ceil((scene.room_max - scene.room_min) / resolution).astype(int) + 1
        # rugs can be driven over
        occupied = footprints([o for o in scene.objects if not (o.kind == KIND_CLUTTER and o.extent[2] < 0.03)],
                              self.lo, resolution, shape)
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

    def graph(self) -> sparse.csr_matrix:
        """The free cells as an 8-connected grid graph (edge weights in cells), each edge once."""
        shape = self.free.shape
        ids = np.arange(self.free.size).reshape(shape)

        def shifted(d: int, n: int) -> tuple[slice, slice]:
            return (slice(0, n - d), slice(d, n)) if d >= 0 else (slice(-d, n), slice(0, n + d))

        rows, cols, weights = [], [], []
        for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
            (a0, b0), (a1, b1) = shifted(dx, shape[0]), shifted(dy, shape[1])
            both = self.free[a0, a1] & self.free[b0, b1]
            rows.append(ids[a0, a1][both])
            cols.append(ids[b0, b1][both])
            weights.append(np.full(int(both.sum()), np.hypot(dx, dy)))
        return sparse.coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                                 shape=(self.free.size, self.free.size)).tocsr()

    def shortest_loop(self, waypoints: np.ndarray) -> np.ndarray:
        """A closed polyline of free cell centres visiting ``waypoints`` (free points) in order."""
        shape = self.free.shape
        ids = np.arange(self.free.size).reshape(shape)
        cells = self._cell(waypoints)
        nodes = ids[cells[:, 0], cells[:, 1]]
        _, pred = csgraph.dijkstra(self.graph(), directed=False, indices=nodes, return_predecessors=True)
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


def spin(free: FreeSpace, start: np.ndarray, turn: float) -> list[np.ndarray]:
    """The paths' opening: the start pose (moved into free space if need be), then a full turn in ``turn`` steps."""
    pose = np.array(start, float)
    if not free.is_free(pose[:2])[0]:
        pose[:2] = free.snap(pose[:2])[0]
        log.warning("start pose is not in free space; moved to %s", np.round(pose[:2], 2))
    poses = [pose.copy()]
    for _ in range(int(round(2 * np.pi / turn))):
        pose[2] += turn
        poses.append(pose.copy())
    return poses


def active_path(scene: Scene, config: PathConfig, start: np.ndarray) -> np.ndarray:
    """Base poses of the report's active path: a 360 degree spin, then greedy exploration of free space."""
    free = FreeSpace(scene, config.robot_radius)
    turn = np.deg2rad(config.turn_deg)
    poses = spin(free, start, turn)
    pose = poses[-1].copy()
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


class FloorView:
    """Which floor cells a camera on the robot sees: within range and field of view, not behind tall obstacles.

    The grid is ``FreeSpace``'s. Obstacles are the footprints of objects whose top is above the camera (walls
    of the room shell included); lower furniture does not hide the floor beyond it, since the camera looks
    over it. The cells of a blocking obstacle count as seen when a ray reaches them.
    """

    #: Rays per degree of the field of view, and ray samples per grid cell.
    RAYS_PER_DEG = 1.0
    SAMPLES_PER_CELL = 2

    def __init__(self, scene: Scene, free: FreeSpace, config: PathConfig):
        self.lo, self.res, self.shape = free.lo, free.res, free.free.shape
        self.blocked = footprints([o for o in scene.objects if o.centroid[2] + o.extent[2] / 2 > config.mount.height],
                                  self.lo, self.res, self.shape)
        self.range, self.fov = config.view_range, np.deg2rad(config.view_fov_deg)
        n_rays = max(int(round(config.view_fov_deg * self.RAYS_PER_DEG)), 2)
        self._angles = np.linspace(-self.fov / 2, self.fov / 2, n_rays)
        self._radii = np.arange(1, int(self.range / self.res * self.SAMPLES_PER_CELL) + 1) * (
            self.res / self.SAMPLES_PER_CELL)

    def seen(self, xy: np.ndarray, yaw: float) -> np.ndarray:
        """Flat indices of the cells seen from ``xy`` looking along ``yaw``."""
        angles = yaw + self._angles
        points = xy + self._radii[None, :, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)[:, None, :]
        cells = np.round((points - self.lo) / self.res).astype(int)
        inside = np.all((cells >= 0) & (cells < np.array(self.shape)), axis=2)
        cells = np.clip(cells, 0, np.array(self.shape) - 1)
        hit = self.blocked[cells[..., 0], cells[..., 1]] | ~inside
        # a ray sees up to and including its first blocked sample
        visible = np.cumsum(hit, axis=1) - hit < 1
        visible &= inside
        return sorted_unique(np.ravel_multi_index((cells[..., 0][visible], cells[..., 1][visible]), self.shape))


#: The explorer drives on while its route's heading is within this many turn steps of its own.
ROUTE_TOLERANCE_TURNS = 1.5


def explore_path(scene: Scene, config: PathConfig, start: np.ndarray) -> np.ndarray:
    """Base poses of a frontier explorer with the active path's actions (one frame per action).

    After the active path's spin, each decision weighs every heading ``k`` turn steps away: turning there and
    looking, or turning there and stepping ``step`` forward, by the unseen floor (``FloorView``) it brings into
    view per frame it costs. The best of them is taken while it brings at least ``explore_min_gain_m2`` a
    frame. Otherwise the robot drives along the shortest free route to the nearest frontier (a free cell
    beside unseen floor, not one it has stood near without gain: Yamauchi's frontier exploration), turning
    towards the route first, and weighs again. When no frontier is left it starts the next of
    ``explore_passes`` coverage passes, everything unseen again, or stops; it also stops at ``max_frames``. It
    uses the scene's free space as its map, as the active path's collision checks do, and knows nothing about
    the objects: it covers floor.
    """
    free = FreeSpace(scene, config.robot_radius)
    view = FloorView(scene, free, config)
    turn = np.deg2rad(config.turn_deg)
    n_dirs = int(round(2 * np.pi / turn))
    poses = spin(free, start, turn)
    pose = poses[-1].copy()
    seen = np.zeros(free.free.size, bool)
    for x, y, yaw in poses:
        seen[view.seen(np.array([x, y]), yaw)] = True

    def record() -> None:
        poses.append(pose.copy())
        seen[view.seen(pose[:2], pose[2])] = True

    graph = free.graph()
    floor = ~view.blocked.ravel()
    exhausted = np.zeros(free.free.size, bool)   # frontier cells that gave nothing worth a turn when reached
    cell_xy = free.lo + np.array(np.unravel_index(np.arange(free.free.size), free.free.shape)).T * free.res
    turns = np.arange(-(n_dirs // 2) + 1, n_dirs // 2 + 1)
    coverage_pass = 1

    def turn_by(steps: int) -> None:
        for _ in range(abs(steps)):
            if len(poses) >= config.max_frames:
                return
            pose[2] += np.sign(steps) * turn
            record()

    def gain(cells: np.ndarray) -> float:
        return np.count_nonzero(~seen[cells] & floor[cells]) * free.res ** 2

    while len(poses) < config.max_frames:
        # each action's unseen floor per frame it costs: turn k steps and look, or turn k steps and step forward
        best_rate, best_action = 0.0, None
        for k in turns:
            heading = pose[2] + k * turn
            here = view.seen(pose[:2], heading) if k else None   # nothing new where the robot looks now
            look = gain(here) if k else 0.0
            if k and look / abs(k) > best_rate:
                best_rate, best_action = look / abs(k), (int(k), False)
            ahead = pose[:2] + config.step * np.array([np.cos(heading), np.sin(heading)])
            if free.segment_free(pose[:2], ahead):
                there = view.seen(ahead, heading)
                walk = gain(there if here is None else union_sorted(here, there))
                if walk / (abs(k) + 1) > best_rate:
                    best_rate, best_action = walk / (abs(k) + 1), (int(k), True)
        if best_action is not None and best_rate >= config.explore_min_gain_m2:
            k, walk = best_action
            turn_by(k)
            if walk and len(poses) < config.max_frames:
                pose[:2] += config.step * np.array([np.cos(pose[2]), np.sin(pose[2])])
                record()
            continue
        exhausted |= np.linalg.norm(cell_xy - pose[:2], axis=1) <= config.step
        route = _route_to_frontier(free, graph, seen & ~exhausted, floor & ~seen, pose[:2])
        if route is None:
            log.info("explore path: no frontier left after %d frames (pass %d of %d)", len(poses), coverage_pass,
                     config.explore_passes)
            if coverage_pass == config.explore_passes:
                break
            coverage_pass += 1
            seen[:] = False
            exhausted[:] = False
            seen[view.seen(pose[:2], pose[2])] = True
            continue
        reach = np.flatnonzero(np.linalg.norm(route - pose[:2], axis=1) <= config.step)
        target = next((route[j] for j in reach[::-1] if j and free.segment_free(pose[:2], route[j])), route[1])
        heading = np.arctan2(target[1] - pose[1], target[0] - pose[0])
        error = np.arctan2(np.sin(heading - pose[2]), np.cos(heading - pose[2]))
        if abs(error) > ROUTE_TOLERANCE_TURNS * turn:
            turn_by(int(np.round(error / turn)))
            continue
        move = min(config.step, float(np.linalg.norm(target - pose[:2])))
        goal = pose[:2] + move * np.array([np.cos(pose[2]), np.sin(pose[2])])
        if not free.segment_free(pose[:2], goal):
            goal = target   # the route is free where the heading, off by up to the tolerance, is not
            if not free.segment_free(pose[:2], goal):   # the robot stands off the grid's free cells
                goal = route[1]
        pose[:2] = goal
        record()
    out = np.array(poses[: config.max_frames])
    out[:, 2] = np.arctan2(np.sin(out[:, 2]), np.cos(out[:, 2]))
    return out


def _route_to_frontier(free: FreeSpace, graph: sparse.csr_matrix, candidates: np.ndarray, unseen: np.ndarray,
                       xy: np.ndarray) -> np.ndarray | None:
    """Free cell centres (M, 2) from ``xy`` to the nearest frontier: a free ``candidates`` cell beside ``unseen`` floor."""
    shape = free.free.shape
    beside = ndimage.binary_dilation(unseen.reshape(shape), np.ones((3, 3), bool))
    frontier = (free.free & candidates.reshape(shape) & beside).ravel()
    start = np.ravel_multi_index(tuple(free._cell(xy)[0]), shape)
    dist, pred = csgraph.dijkstra(graph, directed=False, indices=start, return_predecessors=True)
    dist[~frontier] = np.inf
    dist[start] = np.inf
    goal = int(np.argmin(dist))
    if not np.isfinite(dist[goal]):
        return None
    route = [goal]
    while route[-1] != start:
        route.append(int(pred[route[-1]]))
    idx = np.array(np.unravel_index(np.array(route[::-1]), shape)).T
    return free.lo + idx * free.res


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
        base = (explore_path if config.kind == "explore" else active_path)(scene, config, start)
    odom = odometry(base, config.odometry, np.random.default_rng([seed, 7]))
    cams = np.array([camera_pose(b, config.mount) for b in base])
    odom_cams = np.array([camera_pose(b, config.mount) for b in odom])
    return RobotPath(config.kind, base, cams, odom_cams)
