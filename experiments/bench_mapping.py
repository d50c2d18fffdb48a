"""Benchmark: fusion speed and bounded memory of the world map (``semmap.mapping``), twin miniroom:1.

Run with ``python experiments/bench_mapping.py`` (``--frames``/``--total`` for a shorter run). It renders at
640x480 with the sensor noise on (rendering is not timed), fuses the frames with their ground-truth poses and
prints side by side:

1. fusion speed (``WorldMap.integrate``) at stride 1 and 2, keeping every voxel (``prune_after=0``, the default)
   and pruning unconfirmed ones (``PRUNE_AFTER``): mean time per frame over the active path's frames;
2. map memory (``nbytes``: what the map allocates; ``n_voxels``: what it holds) after 100 frames, after one pass
   over the path and after ``--total`` frames, on the active path (``--frames`` long) and on the explore path
   (one coverage pass, which stops once the floor is seen; its length on miniroom:1: reports/mapping.md,
   "Memory"). Beyond one pass the robot drives the same path again, each frame rendered anew with its own
   sensor noise (a patrol, not a copy of the first pass: fresh noise puts points into voxels the first pass
   missed). Ratios to 100 frames (the issue's target
   <= 1.5) and to one pass: the second is the bound on memory once the scene is seen; the first also counts
   the parts of the room first seen after frame 100. ``nbytes`` is what the arrays allocate: they double when
   full and are not shrunk, so it moves in steps of 2 and keeps the high-water mark; ``n_voxels`` is exact;
3. mean time per frame over frames 30-60 and 270-300 of the first active pass, and their ratio (target <= 1.3:
   the per-frame cost does not grow with the map).

Timings depend on the machine's load: the script logs the load average when it starts.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from dataclasses import replace

import numpy as np
import pandas as pd
from tqdm import tqdm

from semmap.mapping import MappingConfig, WorldMap
from semmap.sources.synthetic.generate import RenderJob, build_job_scene
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import Renderer
from semmap.tables import markdown
from semmap.types import Frame

log = logging.getLogger("bench_mapping")

#: The ``mapping.prune_after`` compared with keeping every voxel (the default).
PRUNE_AFTER = 50
#: Frame windows whose mean time per frame is compared (early map vs grown map).
EARLY, LATE = (30, 60), (270, 300)


class Patrol:
    """A path of twin miniroom:1 at 640x480 with sensor noise, driven again and again: frame ``i`` is taken at
    pose ``i % n`` with the noise of frame index ``i``, so no two frames are copies. Masks are dropped."""

    def __init__(self, kind: str, max_frames: int):
        # one coverage pass of the explorer: the question is what the map holds once the room has been seen
        self.job = RenderJob(path=PathConfig(kind=kind, max_frames=max_frames, explore_passes=1))
        scene, path = build_job_scene(self.job)
        self.renderer, self.poses = Renderer(scene), path.camera_poses

    def frame(self, i: int) -> Frame:
        frame = self.renderer.frame(i, self.poses[i % len(self.poses)], self.job.sensor, self.job.seed)
        return replace(frame, instance_ids=None, class_ids=None)


def fuse(frames: Patrol, configs: dict[tuple[int, int], MappingConfig], total: int, snapshots: tuple[int, ...],
         desc: str, progress: bool = True) -> dict[tuple[int, int], tuple[np.ndarray, dict[int, dict]]]:
    """Fuse frames ``0 .. total-1`` into one map per config, each frame rendered once and fused into every map
    in turn, timing only the fusion: per config, seconds per frame and the map's size after each snapshot."""
    worlds = {name: WorldMap(config) for name, config in configs.items()}
    seconds = {name: np.empty(total) for name in configs}
    sizes: dict[tuple[int, int], dict[int, dict]] = {name: {} for name in configs}
    for i in tqdm(range(total), desc=desc, unit="frame", disable=not progress):
        frame = frames.frame(i)
        for name, world in worlds.items():
            start = time.perf_counter()
            world.integrate(frame, frame.pose_gt)
            seconds[name][i] = time.perf_counter() - start
            if i + 1 in snapshots:
                sizes[name][i + 1] = {"frames_fused": i + 1, "n_voxels": world.n_voxels,
                                      "nbytes_MB": world.nbytes / 1e6}
    return {name: (seconds[name], sizes[name]) for name in configs}


def memory_rows(kind: str, prune_after: int, one_pass: int, sizes: dict[int, dict]) -> list[dict]:
    """The memory table's rows of one path and map: sizes after each snapshot, with ratios to 100 frames and one pass."""
    early = min(sizes)
    return [{"path": kind, "prune_after": prune_after, **size,
             "voxels_vs_100": size["n_voxels"] / sizes[early]["n_voxels"],
             "voxels_vs_one_pass": size["n_voxels"] / sizes[one_pass]["n_voxels"],
             "nbytes_vs_100": size["nbytes_MB"] / sizes[early]["nbytes_MB"],
             "nbytes_vs_one_pass": size["nbytes_MB"] / sizes[one_pass]["nbytes_MB"]} for _, size in sorted(sizes.items())]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames of the active path to render")
    parser.add_argument("--total", type=int, default=1000, help="frames fused for the memory comparison")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    progress = not args.no_progress
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    log.info("load average at start: %s (cores: %d)", " ".join(f"{x:.2f}" for x in os.getloadavg()), os.cpu_count())
    rows, speed_rows, seconds = [], [], None
    for kind in ("active", "explore"):
        patrol = Patrol(kind, args.frames if kind == "active" else args.total)
        one_pass, total = len(patrol.poses), max(args.total, len(patrol.poses))
        early = min(100, one_pass)
        configs = {(stride, p): MappingConfig(stride=stride, prune_after=p)
                   for stride in ((1, 2) if kind == "active" else (1,)) for p in (PRUNE_AFTER, 0)}
        runs = fuse(patrol, configs, total, (early, one_pass, total), f"{kind} path", progress)
        for (stride, p), (t, sizes) in runs.items():
            if kind == "active":
                speed_rows.append({"stride": stride, "prune_after": p, "frames": one_pass,
                                   "ms_per_frame": 1e3 * t[:one_pass].mean(), "ms_median": 1e3 * np.median(t[:one_pass]),
                                   "fps": 1.0 / t[:one_pass].mean(), "n_voxels": sizes[one_pass]["n_voxels"]})
            if stride == 1:
                rows += memory_rows(kind, p, one_pass, sizes)
        if kind == "active":
            seconds, n = runs[1, 0][0], one_pass   # the default map
    speed, memory = pd.DataFrame(speed_rows), pd.DataFrame(rows)
    growth = pd.DataFrame([{"frames": f"{lo}-{hi}", "ms_per_frame": 1e3 * seconds[lo:hi].mean()}
                           for lo, hi in (EARLY, LATE) if hi <= n])
    time_ratio = growth["ms_per_frame"].iloc[-1] / growth["ms_per_frame"].iloc[0] if len(growth) == 2 else float("nan")

    out = sys.stdout
    out.write(f"Fusion speed at 640x480, twin miniroom:1 active path, noise on, true poses (mean over {n} frames)\n")
    out.write(markdown(speed, digits=2) + "\n\n")
    last = memory.groupby(["path", "prune_after"], sort=False).last()   # each map's row after its last frame
    summary = "; ".join(f"{kind} path, prune_after {p}: {ratio:.3f}" for (kind, p), ratio in last["nbytes_vs_100"].items())
    out.write(f"Map memory, stride 1: nbytes after {args.total} / after 100 frames: {summary} (target <= 1.5); "
              "beyond one pass the path is driven again with fresh sensor noise\n" + markdown(memory, digits=3) + "\n\n")
    out.write(f"Time per frame as the map grows, stride 1: ratio {time_ratio:.3f} (target <= 1.3)\n"
              + markdown(growth, digits=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
