"""Render a synthetic scene along a robot path into a sequence folder: the job behind ``semmap scene render``.

A job is a typed config (``RenderJob``): which scene (a twin of a BenchBot environment or a random room),
which path, which sensor, which seed and where to write. The same job and seed always give byte-identical
images (every random draw comes from generators seeded by the job seed, the frame index and the purpose).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import open3d as o3d
from tqdm import tqdm

from semmap.config import register_schema
from semmap.geometry import back_project, point_cloud, voxel_downsample
from semmap.io.benchbot import load_ground_truths
from semmap.sources.sequence import SequenceWriter, load_sequence
from semmap.sources.synthetic.paths import PathConfig, RobotPath, plan_path
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.random_scene import change_pair, random_ground_truth
from semmap.sources.synthetic.render import Renderer, SensorConfig
from semmap.sources.synthetic.scene import KIND_CLUTTER, Scene, build_scene
from semmap.types import Frame, GroundTruthMap

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class RenderJob:
    """Everything ``semmap scene render`` needs."""

    scene: SceneSpec = field(default_factory=SceneSpec)
    path: PathConfig = field(default_factory=PathConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    #: Seeds the scene dressing, the odometry drift and the sensor noise.
    seed: int = 0
    #: Output sequence folder.
    out: str = "outputs/scenes/miniroom_1"


#: ``conf/render.yaml`` starts from this schema, so every field (``scene.random_room.max_small=28``) can be
#: overridden on the command line.
register_schema("render_schema", RenderJob)


def scene_ground_truth(spec: SceneSpec) -> GroundTruthMap:
    """The ground-truth map a scene is laid out from."""
    if spec.kind == "twin":
        gts = load_ground_truths()
        if spec.environment not in gts:
            raise ValueError(f"unknown twin environment {spec.environment!r}; known: {', '.join(sorted(gts))}")
        return gts[spec.environment]
    if spec.kind == "random":
        room = random_ground_truth(spec.layout_seed, spec.random_room)
        return change_pair(room, spec.layout_seed, spec.pair)[spec.visit - 1] if spec.visit else room
    raise ValueError(f"scene kind {spec.kind!r} is not synthetic (synthetic kinds: twin, random)")


def build_job_scene(job: RenderJob) -> tuple[Scene, RobotPath]:
    """The dressed scene and the robot's path through it (clutter is placed off the path)."""
    gt = scene_ground_truth(job.scene)
    seed = job.seed + 7919 * job.scene.layout_seed
    bare = build_scene(gt, seed, replace(job.scene.dressing, clutter_per_10m2=0.0), job.scene.name)
    path = plan_path(bare, job.path, seed)
    keep_free = path.base[:, :2]
    if gt.trajectory_poses is not None:
        keep_free = np.vstack([keep_free, gt.trajectory_poses[:, :2, 3]])
    return build_scene(gt, seed, job.scene.dressing, job.scene.name, keep_free=keep_free), path


def instance_table(scene: Scene) -> list[dict]:
    """What ``instances.json`` lists: every instance id with its kind, class, GT index and box."""
    return [{"instance_id": o.instance_id, "kind": o.kind, "class": o.class_name, "class_id": o.class_id,
             "gt_index": o.gt_index, "centroid": o.centroid.tolist(), "extent": o.extent.tolist()}
            for o in scene.objects]


def job_frames(job: RenderJob) -> tuple[Scene, RobotPath, Callable[[int], Frame]]:
    """The job's scene, its path, and a function rendering frame ``i`` of it (with odometry and masks)."""
    scene, path = build_job_scene(job)
    renderers: list[Renderer] = []   # built on the first frame rendered: cached frames need none
    seed = job.seed + 7919 * job.scene.layout_seed

    def render(i: int) -> Frame:
        if not renderers:
            renderers.append(Renderer(scene))
        return renderers[0].frame(i, path.camera_poses[i], job.sensor, seed, pose_odom=path.odometry_poses[i])

    return scene, path, render


def render_job(job: RenderJob, progress: bool = True) -> Path:
    """Render ``job`` into its sequence folder and return the folder."""
    start = time.perf_counter()
    scene, path, render = job_frames(job)
    metadata = {"scene": job.scene.name, "scene_kind": job.scene.kind, "environment": scene.ground_truth.environment.key,
                "path": path.kind, "seed": job.seed, "noise": job.sensor.noise.enabled,
                "n_clutter": sum(o.kind == KIND_CLUTTER for o in scene.objects)}
    writer = SequenceWriter(job.out, job.sensor.intrinsics, metadata, scene.ground_truth, instance_table(scene))
    for i in tqdm(range(len(path.camera_poses)), desc=f"render {job.scene.name}", unit="frame", disable=not progress):
        writer.add(render(i))
    out = writer.close()
    log.info("rendered %d frames of %s (%s path) into %s in %.1f s", len(path.camera_poses), job.scene.name,
             path.kind, out, time.perf_counter() - start)
    return out


def write_scene_cloud(folder: str | Path, voxel: float = 0.02, stride: int = 2) -> Path:
    """Fuse a sequence folder's frames with their true poses into ``cloud.ply`` (voxel-averaged, coloured).

    The cloud shows what the sensor saw (occlusions and noise included); the boxes are the folder's
    ``ground_truth.json``. Memory stays bounded: the cloud is re-voxelised after every frame.
    """
    seq = load_sequence(folder)
    points, colors = np.zeros((0, 3)), np.zeros((0, 3))
    for frame in seq:
        p, c = back_project(frame, stride=stride)
        points, colors = voxel_downsample(np.vstack([points, p]), np.vstack([colors, c]), voxel)
    pcd = point_cloud(points, colors)
    out = Path(folder) / "cloud.ply"
    tmp = out.with_name(".cloud.tmp.ply")
    if not o3d.io.write_point_cloud(str(tmp), pcd):
        raise OSError(f"could not write {tmp}")
    tmp.replace(out)
    return out


def render_random_scenes(job: RenderJob, out_root: str | Path, seeds: list[int], progress: bool = True) -> list[Path]:
    """Random training rooms, one sequence folder (plus ``cloud.ply``) per layout seed, under ``out_root``."""
    folders = []
    for seed in tqdm(seeds, desc="random scenes", unit="scene", disable=not progress):
        scene = replace(job.scene, name=f"random_{seed}", kind="random", layout_seed=seed)
        one = replace(job, scene=scene, out=str(Path(out_root) / f"random_{seed:05d}"))
        folder = render_job(one, progress=False)
        write_scene_cloud(folder)
        folders.append(folder)
    return folders
