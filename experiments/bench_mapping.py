"""Benchmark: fusion speed and bounded memory of the world map (``semmap.mapping``), twin miniroom:1.

Run with ``python experiments/bench_mapping.py`` (about 2-3 minutes on 2 cores; ``--frames``/``--total`` for a
shorter run). It renders the active path at 640x480 with the sensor noise on (rendering is not timed), then, in
one run, fuses the frames with their ground-truth poses and prints side by side:

1. fusion speed (``WorldMap.integrate``) at stride 1 and 2: mean time per frame over the path's frames;
2. map memory (``nbytes``, ``n_voxels``) after 100 frames, after one pass over the path and after ``--total``
   frames (the path's frames fused again cyclically), with ratios to 100 frames (target <= 1.5) and to one pass
   (memory follows the scene, not the frame count: frames 100-300 still see new parts of the room);
3. mean time per frame over frames 30-60 and 270-300 of the first pass, and their ratio (target <= 1.3: the
   per-frame cost does not grow with the map).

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

from semmap.mapping import MappingConfig, WorldMap
from semmap.sources.synthetic.generate import RenderJob, build_job_scene
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import Renderer
from semmap.tables import markdown
from semmap.types import Frame

log = logging.getLogger("bench_mapping")

#: Frame windows whose mean time per frame is compared (early map vs grown map).
EARLY, LATE = (30, 60), (270, 300)


def render_path(n_frames: int) -> list[Frame]:
    """The active path of twin miniroom:1 at 640x480 with sensor noise, masks dropped to save memory."""
    job = RenderJob(path=PathConfig(max_frames=n_frames))
    scene, path = build_job_scene(job)
    renderer = Renderer(scene)
    start = time.perf_counter()
    frames = [replace(renderer.frame(i, pose, job.sensor, job.seed), instance_ids=None, class_ids=None)
              for i, pose in enumerate(path.camera_poses)]
    log.info("rendered %d frames in %.1f s", len(frames), time.perf_counter() - start)
    return frames


def fuse(frames: list[Frame], config: MappingConfig, total: int, snapshots: tuple[int, ...]
         ) -> tuple[np.ndarray, dict[int, dict]]:
    """Fuse ``total`` frames (cycling through ``frames``): seconds per frame, and the map's size after each snapshot."""
    world = WorldMap(config)
    seconds = np.empty(total)
    sizes = {}
    for i in range(total):
        frame = frames[i % len(frames)]
        start = time.perf_counter()
        world.integrate(frame, frame.pose_gt)
        seconds[i] = time.perf_counter() - start
        if i + 1 in snapshots:
            sizes[i + 1] = {"frames_fused": i + 1, "n_voxels": world.n_voxels, "nbytes_MB": world.nbytes / 1e6}
    return seconds, sizes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames of the active path to render")
    parser.add_argument("--total", type=int, default=1000, help="frames fused for the memory comparison")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    log.info("load average at start: %s (cores: %d)", " ".join(f"{x:.2f}" for x in os.getloadavg()), os.cpu_count())
    frames = render_path(args.frames)
    n, total = len(frames), max(args.total, len(frames))
    early = min(100, total)

    seconds, sizes = fuse(frames, MappingConfig(stride=1), total, (early, n, total))
    seconds_2, sizes_2 = fuse(frames, MappingConfig(stride=2), n, (n,))
    speed = pd.DataFrame([{"stride": stride, "frames": n, "ms_per_frame": 1e3 * t[:n].mean(),
                           "ms_median": 1e3 * np.median(t[:n]), "fps": 1.0 / t[:n].mean(),
                           "n_voxels": size[n]["n_voxels"]}
                          for stride, t, size in ((1, seconds, sizes), (2, seconds_2, sizes_2))])
    memory = pd.DataFrame([sizes[k] for k in sorted(sizes)])
    memory["nbytes_vs_100"] = memory["nbytes_MB"] / sizes[early]["nbytes_MB"]
    memory["nbytes_vs_one_pass"] = memory["nbytes_MB"] / sizes[n]["nbytes_MB"]
    memory_ratio = sizes[total]["nbytes_MB"] / sizes[early]["nbytes_MB"]
    growth = pd.DataFrame([{"frames": f"{lo}-{hi}", "ms_per_frame": 1e3 * seconds[lo:hi].mean()}
                           for lo, hi in (EARLY, LATE) if hi <= n])
    time_ratio = growth["ms_per_frame"].iloc[-1] / growth["ms_per_frame"].iloc[0] if len(growth) == 2 else float("nan")

    out = sys.stdout
    out.write(f"Fusion speed at 640x480, twin miniroom:1 active path, noise on, true poses (mean over {n} frames)\n")
    out.write(markdown(speed, digits=2) + "\n\n")
    out.write(f"Map memory, stride 1: nbytes after {total} / after {early} frames = {memory_ratio:.3f} "
              f"(target <= 1.5); frames beyond {n} re-fuse the path\n" + markdown(memory, digits=3) + "\n\n")
    out.write(f"Time per frame as the map grows, stride 1: ratio {time_ratio:.3f} (target <= 1.3)\n"
              + markdown(growth, digits=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
