"""Write the recorded BenchBot observation fixtures in this folder (run it from anywhere; output is deterministic).

The scene is a floor (z = 0) and a wall (x = WALL_X, from the floor up to WALL_TOP) in BenchBot's ``map`` frame.
Each observation is rendered the BenchBot way, independently of semmap: the camera pose is map <- camera with
the camera frame x right, y forward, z up (the official example's convention), so pixel (u, v) looks along
``((u-cx)/fx, 1, -(v-cy)/fy)`` and its depth is the forward distance to the first surface hit (NaN for none).
A horizontal laser scan at the camera's position sees the wall. ``truth.npz`` keeps the planes and which
surface each pixel shows, so tests can check semmap's conversion against the geometry. See README.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

HERE = Path(__file__).parent
WIDTH, HEIGHT = 80, 60
K = np.array([[62.0, 0.0, 40.3], [0.0, 60.5, 29.1], [0.0, 0.0, 1.0]])
WALL_X, WALL_TOP = 3.0, 1.4
FLOOR, WALL = 1, 2  # surface labels (0 = nothing hit)
RANGE_MIN, RANGE_MAX = 0.1, 10.0
LASER_BEAMS = 90

#: (camera position in the map, yaw, pitch, roll in degrees): the camera faces +x at yaw -90 (its y axis along
#: the map's x), pitched down, slightly rolled.
CAMERAS = [
    ((0.2, -0.3, 1.1), -90.0, -20.0, 0.0),
    ((0.8, 0.4, 0.9), -65.0, -12.0, 5.0),
    ((-0.5, 0.1, 1.3), -125.0, -28.0, -4.0),
]


def camera_rotation(yaw: float, pitch: float, roll: float) -> Rotation:
    """map <- camera: yaw about the map's z, pitch about the camera's x (right), roll about its y (forward)."""
    return Rotation.from_euler("ZXY", [yaw, pitch, roll], degrees=True)


def render(t: np.ndarray, rot: Rotation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth (float32, NaN where nothing is hit), RGB and surface labels of the floor-and-wall scene."""
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], np.ones_like(u), -(v - K[1, 2]) / K[1, 1]], axis=-1)
    dirs = rays @ rot.as_matrix().T                     # map-frame direction per unit forward distance
    with np.errstate(divide="ignore", invalid="ignore"):
        d_floor = np.where(dirs[..., 2] < 0, -t[2] / dirs[..., 2], np.inf)
        d_wall = np.where(dirs[..., 0] > 0, (WALL_X - t[0]) / dirs[..., 0], np.inf)
    wall_z = t[2] + d_wall * dirs[..., 2]
    d_wall = np.where((wall_z >= 0) & (wall_z <= WALL_TOP), d_wall, np.inf)
    depth = np.minimum(d_floor, d_wall)
    surface = np.where(np.isinf(depth), 0, np.where(d_floor <= d_wall, FLOOR, WALL)).astype(np.uint8)
    points = t + np.where(surface > 0, depth, 0.0)[..., None] * dirs
    checker = (np.floor(points[..., 0] * 2) + np.floor(points[..., 1] * 2)) % 2 == 0
    rgb = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    rgb[surface == FLOOR] = np.where(checker[surface == FLOOR, None], [200, 200, 190], [90, 90, 80])
    rgb[surface == WALL] = [180, 120, 60]
    return np.where(surface > 0, depth, np.nan).astype(np.float32), rgb, surface


def laser_scan(t: np.ndarray, yaw_forward: float) -> np.ndarray:
    """(N, 2) [range, angle] of a horizontal scan whose angle 0 is the robot's forward direction."""
    angles = np.linspace(-np.pi, np.pi, LASER_BEAMS, endpoint=False)
    heading = yaw_forward + angles
    with np.errstate(divide="ignore"):
        ranges = np.where(np.cos(heading) > 1e-9, (WALL_X - t[0]) / np.cos(heading), np.inf)
    ranges = np.where(ranges <= RANGE_MAX, ranges, np.inf)
    return np.stack([ranges, angles], axis=1)


def observation(position, yaw: float, pitch: float, roll: float) -> tuple[dict, np.ndarray]:
    """One observation dict in BenchBot's layout (spec §6.5) and its surface labels."""
    t = np.array(position, dtype=np.float64)
    rot = camera_rotation(yaw, pitch, roll)
    depth, rgb, surface = render(t, rot)
    info = {"frame_id": "camera_left", "height": HEIGHT, "width": WIDTH, "matrix_intrinsics": K.copy(),
            "matrix_projection": np.hstack([K, np.zeros((3, 1))])}
    obs = {
        "image_depth": depth,
        "image_depth_info": info,
        "image_rgb": rgb,
        "image_rgb_info": {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in info.items()},
        "laser": {"scans": laser_scan(t, np.deg2rad(yaw + 90.0)), "range_min": RANGE_MIN, "range_max": RANGE_MAX},
        "poses": {"camera": {"parent_frame": "map", "translation_xyz": t,
                             "rotation_xyzw": rot.as_quat(canonical=True), "rotation_rpy": rot.as_euler("xyz")}},
        "scene_number": 0,
    }
    return obs, surface


def split(tree: dict, prefix: str = "") -> tuple[dict, dict[str, np.ndarray]]:
    """The non-array part of a nested dict, and its arrays keyed by slash path (``poses/camera/rotation_xyzw``)."""
    plain, arrays = {}, {}
    for key, value in tree.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            plain[key], sub = split(value, f"{path}/")
            arrays.update(sub)
        elif isinstance(value, np.ndarray):
            arrays[path] = value
        else:
            plain[key] = value
    return plain, arrays


def main() -> None:
    truth = {"floor_plane": np.array([0.0, 0.0, 1.0, 0.0]), "wall_plane": np.array([1.0, 0.0, 0.0, -WALL_X]),
             "wall_top": np.array(WALL_TOP)}
    for i, camera in enumerate(CAMERAS):
        obs, surface = observation(*camera)
        plain, arrays = split(obs)
        (HERE / f"observation_{i}.json").write_text(json.dumps(plain, indent=1) + "\n")
        np.savez_compressed(HERE / f"observation_{i}.npz", **arrays)
        truth[f"surface_{i}"] = surface
        print(f"observation_{i}: floor {np.mean(surface == FLOOR):.0%}, wall {np.mean(surface == WALL):.0%}, "
              f"no hit {np.mean(surface == 0):.0%}")
    np.savez_compressed(HERE / "truth.npz", **truth)


if __name__ == "__main__":
    main()
