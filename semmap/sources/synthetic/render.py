"""RGB-D rendering of a synthetic scene with Open3D's ray casting, and a Kinect-like sensor model.

One ray per pixel through the pixel's centre convention used everywhere in semmap: pixel (u, v) back-projects
to ``((u - cx) z / fx, (v - cy) z / fy, z)``. Rays are built with camera-z component 1, so the ray parameter
of the hit *is* the z-depth. Colour is the triangle's albedo, modulated by a procedural texture of the
world hit point (so that colour-based registration has something to lock on to) and shaded by a head light
and a fixed ceiling light.

The sensor model (all of it off with ``NoiseConfig(enabled=False)``, for exact tests) follows the usual
Kinect v1 description: axial noise growing with the square of depth (Nguyen et al., 2012), disparity
quantisation, no depth below the minimum or beyond the maximum range, missing depth at depth
discontinuities and at random, and RGB read noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from semmap.sources.synthetic.scene import Scene
from semmap.types import Frame, Intrinsics


@dataclass(frozen=True)
class NoiseConfig:
    """Kinect-like sensor imperfections; ``enabled=False`` renders exact depth and colour."""

    #: Apply the sensor model (false: exact depth and colour).
    enabled: bool = True
    #: Axial depth noise sigma(z) = sigma_base + sigma_quadratic * (z - 0.4)^2, metres.
    sigma_base: float = 0.0012
    sigma_quadratic: float = 0.0019
    #: Baseline x focal length of the disparity (metres x pixels) and the disparity step (pixels).
    baseline_focal: float = 0.075 * 580.0
    disparity_step: float = 0.125
    #: Valid depth range, metres.
    min_depth: float = 0.4
    max_depth: float = 6.0
    #: Pixels next to a depth jump larger than this (metres, relative to depth) lose their depth ...
    edge_jump: float = 0.05
    #: ... with this probability.
    edge_dropout: float = 0.7
    #: Random missing depth, fraction of pixels.
    random_dropout: float = 0.01
    #: RGB read noise, grey levels (0-255).
    rgb_sigma: float = 3.0


@dataclass(frozen=True)
class SensorConfig:
    """The camera: pinhole intrinsics and image size (default: a 640x480 Kinect-like camera)."""

    #: Image size, pixels.
    width: int = 640
    height: int = 480
    #: Focal lengths and principal point, pixels.
    fx: float = 525.0
    fy: float = 525.0
    cx: float = 319.5
    cy: float = 239.5
    noise: NoiseConfig = field(default_factory=NoiseConfig)

    @property
    def intrinsics(self) -> Intrinsics:
        return Intrinsics(self.fx, self.fy, self.cx, self.cy, self.width, self.height)


@dataclass(frozen=True)
class RenderedView:
    """What one exact render returns before the sensor model is applied."""

    depth: np.ndarray        # (H, W) float32 z-depth, metres, 0 = no hit
    rgb: np.ndarray          # (H, W, 3) float32 linear colour in [0, 1]
    instance_ids: np.ndarray  # (H, W) uint16, 0 = shell or nothing
    class_ids: np.ndarray    # (H, W) uint8, 0 = unlabelled


class Renderer:
    """Ray casts one scene from any camera; the scene's triangles are uploaded once."""

    def __init__(self, scene: Scene):
        meshes = [scene.shell] + [o.mesh for o in scene.objects]
        self._instance = np.concatenate([np.zeros(len(scene.shell.triangles), np.uint16)]
                                        + [np.full(len(o.mesh.triangles), o.instance_id, np.uint16)
                                           for o in scene.objects])
        self._class = np.concatenate([np.zeros(len(scene.shell.triangles), np.uint8)]
                                     + [np.full(len(o.mesh.triangles), o.class_id, np.uint8) for o in scene.objects])
        vertices, triangles, colors = [], [], []
        offset = 0
        for m in meshes:
            vertices.append(m.vertices)
            triangles.append(m.triangles + offset)
            colors.append(m.colors)
            offset += len(m.vertices)
        self._colors = np.concatenate(colors).astype(np.float32)
        self._raycast = o3d.t.geometry.RaycastingScene()
        self._raycast.add_triangles(o3d.core.Tensor(np.concatenate(vertices).astype(np.float32)),
                                    o3d.core.Tensor(np.concatenate(triangles).astype(np.uint32)))
        self.n_triangles = len(self._colors)
        self._ray_cache: dict[Intrinsics, tuple[np.ndarray, np.ndarray]] = {}

    def _rays(self, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame ray directions with z = 1 (N, 3) and their unit vectors, cached per camera."""
        if intrinsics not in self._ray_cache:
            u, v = np.meshgrid(np.arange(intrinsics.width, dtype=np.float32),
                               np.arange(intrinsics.height, dtype=np.float32))
            dirs = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                             np.ones_like(u)], axis=-1).reshape(-1, 3).astype(np.float32)
            self._ray_cache[intrinsics] = (dirs, dirs / np.linalg.norm(dirs, axis=1, keepdims=True))
        return self._ray_cache[intrinsics]

    def render(self, pose: np.ndarray, intrinsics: Intrinsics) -> RenderedView:
        """Exact depth, colour and masks seen by a camera at ``pose`` (T_world_camera, optical frame)."""
        h, w = intrinsics.height, intrinsics.width
        dirs_cam, unit_cam = self._rays(intrinsics)
        rot = pose[:3, :3].astype(np.float32)
        dirs = dirs_cam @ rot.T
        origin = pose[:3, 3].astype(np.float32)
        rays = np.empty((len(dirs), 6), np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = dirs
        hit = self._raycast.cast_rays(o3d.core.Tensor(rays))
        t = hit["t_hit"].numpy()
        valid = np.isfinite(t)
        t = np.where(valid, t, np.float32(0.0))
        prim = np.where(valid, hit["primitive_ids"].numpy(), 0).astype(np.int64)
        normals = hit["primitive_normals"].numpy()
        points = origin + dirs * t[:, None]
        head = np.abs(np.einsum("ij,ij->i", normals, unit_cam @ rot.T))
        shade = 0.25 + 0.55 * head + 0.2 * np.clip(normals[:, 2], 0.0, 1.0)
        rgb = self._colors[prim] * (_texture(points) * shade * valid)[:, None]
        return RenderedView(
            depth=t.reshape(h, w),
            rgb=np.clip(rgb, 0.0, 1.0).reshape(h, w, 3),
            instance_ids=np.where(valid, self._instance[prim], 0).astype(np.uint16).reshape(h, w),
            class_ids=np.where(valid, self._class[prim], 0).astype(np.uint8).reshape(h, w),
        )

    def frame(self, index: int, pose: np.ndarray, sensor: SensorConfig, seed: int,
              pose_odom: np.ndarray | None = None, timestamp: float | None = None) -> Frame:
        """A semmap Frame: the exact view passed through the sensor model, seeded by (seed, index)."""
        view = self.render(pose, sensor.intrinsics)
        rng = np.random.default_rng([seed, index])
        depth, rgb = apply_sensor_noise(view, sensor.noise, rng)
        return Frame(index=index, timestamp=float(index) if timestamp is None else timestamp, rgb=rgb, depth=depth,
                     intrinsics=sensor.intrinsics, pose_gt=pose, pose_odom=pose_odom,
                     instance_ids=view.instance_ids, class_ids=view.class_ids)


def _hash01(cells: np.ndarray, salt: int) -> np.ndarray:
    """A deterministic pseudo-random value in [0, 1) per integer 3D cell."""
    c = cells.astype(np.int64)
    h = (c[:, 0] * 73856093) ^ (c[:, 1] * 19349663) ^ (c[:, 2] * 83492791) ^ (salt * 2654435761)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFF).astype(np.float64) / 65536.0


def _texture(points: np.ndarray) -> np.ndarray:
    """Brightness modulation in about [0.75, 1.2] from blocky value noise at 2, 6 and 20 cm."""
    out = np.ones(len(points), np.float32)
    for scale, amp, salt in ((0.02, 0.08, 1), (0.06, 0.12, 2), (0.2, 0.12, 3)):
        out += np.float32(amp) * (2 * _hash01(np.floor(points / scale), salt) - 1).astype(np.float32)
    return out


def apply_sensor_noise(view: RenderedView, noise: NoiseConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Depth (float32 metres, 0 invalid) and RGB (uint8) as a Kinect-like sensor would report the view."""
    depth = view.depth.astype(np.float64)
    rgb = view.rgb.astype(np.float64) * 255.0
    if noise.enabled:
        valid = depth > 0
        sigma = noise.sigma_base + noise.sigma_quadratic * (depth - 0.4) ** 2
        depth = depth + rng.normal(0.0, 1.0, depth.shape) * sigma
        disparity = noise.baseline_focal / np.where(valid, depth, 1.0)
        disparity = np.round(disparity / noise.disparity_step) * noise.disparity_step
        depth = np.where(valid, noise.baseline_focal / np.maximum(disparity, 1e-6), 0.0)
        jump = _depth_jumps(view.depth) > noise.edge_jump * np.maximum(view.depth, 0.5)
        drop = (jump & (rng.random(depth.shape) < noise.edge_dropout)) | (rng.random(depth.shape) < noise.random_dropout)
        depth[drop | (depth < noise.min_depth) | (depth > noise.max_depth) | ~valid] = 0.0
        rgb = rgb + rng.normal(0.0, noise.rgb_sigma, rgb.shape)
    return depth.astype(np.float32), np.clip(np.round(rgb), 0, 255).astype(np.uint8)


def _depth_jumps(depth: np.ndarray) -> np.ndarray:
    """Largest absolute depth difference to any 4-neighbour (invalid neighbours count as far jumps)."""
    d = np.where(depth > 0, depth, 1e3)
    pad = np.pad(d, 1, mode="edge")
    diffs = [np.abs(pad[1:-1, 1:-1] - pad[1 + dy:pad.shape[0] - 1 + dy, 1 + dx:pad.shape[1] - 1 + dx])
             for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1))]
    return np.max(diffs, axis=0)
