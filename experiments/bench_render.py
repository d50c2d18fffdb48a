"""Benchmark: synthetic RGB-D rendering speed at 640x480 (frames per second), twin miniroom:1 and house:1.

``make bench`` runs it. For each scene it renders the same frames of the active path with the sensor noise on
and off, side by side in one run, and prints frames per second (median over frames) and triangle counts. Then
miniroom:1's first ``--ahead-frames`` frames through ``open_source`` into an empty frame cache, as ``semmap run``
reads them: rendered in this process, and rendered ahead by ``--workers`` worker processes
(``semmap.sources.ahead``), with the wall time of each, start included, and their ratio. The frames are taken
as fast as they come (a run that registers them leaves the workers more time).
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np
import pandas as pd

from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.cache import FrameCacheConfig
from semmap.sources.synthetic.generate import RenderJob, build_job_scene
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import NoiseConfig, Renderer
from semmap.tables import markdown

log = logging.getLogger("bench_render")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--ahead-frames", type=int, default=60)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    rows = []
    for env in ("miniroom:1", "house:1"):
        name = env.replace(":", "_")
        job = RenderJob(scene=SceneSpec(name=name, environment=env), path=PathConfig(max_frames=args.frames + 1))
        start = time.perf_counter()
        scene, path = build_job_scene(job)
        renderer = Renderer(scene)
        build_s = time.perf_counter() - start
        for noise in (True, False):
            sensor = replace(job.sensor, noise=NoiseConfig(enabled=noise))
            renderer.frame(0, path.camera_poses[0], sensor, 0)           # warm-up
            times = []
            for i in range(1, args.frames + 1):
                t0 = time.perf_counter()
                renderer.frame(i, path.camera_poses[i], sensor, 0)
                times.append(time.perf_counter() - t0)
            rows.append({"scene": env, "noise": noise, "triangles": renderer.n_triangles,
                         "scene_build_s": build_s, "frames": args.frames,
                         "fps_median": 1.0 / float(np.median(times)), "ms_per_frame": 1e3 * float(np.median(times))})
    sys.stdout.write("Synthetic rendering at 640x480\n" + markdown(pd.DataFrame(rows), digits=2) + "\n")
    ahead = []
    for workers in (0, args.workers):
        with tempfile.TemporaryDirectory() as cache:
            start = time.perf_counter()
            source = open_source(SceneSpec(name="miniroom_1", environment="miniroom:1"),
                                 PathConfig(max_frames=args.ahead_frames), max_frames=args.ahead_frames,
                                 cache=FrameCacheConfig(dir=cache, render_workers=workers))
            for i in range(source.n_frames):
                source.frame(i)
            source.frame.cache.flush()
            ahead.append({"scene": "miniroom:1", "frames": source.n_frames, "render_workers": workers,
                          "wall_s": time.perf_counter() - start})
    table = pd.DataFrame(ahead)
    table["time_vs_in_process"] = table["wall_s"] / table["wall_s"].iloc[0]
    sys.stdout.write("Frames through open_source into an empty cache, in process and rendered ahead\n"
                     + markdown(table, digits=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
