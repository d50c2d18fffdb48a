"""Benchmark: every detector's inference time per map, side by side on the same frames and the same map.

``python experiments/bench_detection.py`` (``make bench`` runs the defaults: twin house:5 on the two-pass
explore path, 1,000 frames, the largest map the twins give; nearly all of its time goes to rendering and
fusing). Each frame is read once as ``semmap run`` reads it (``semmap.pipeline.open_scene``: rendered or from
the frame cache; not timed), fused into the world map with its ground-truth pose (not timed) and handed to
every per-frame detector in turn (``oracle``, ``lift2d``: their ``observe`` is timed frame by frame, so load
changes hit all of them alike). Each detector is configured as ``semmap run`` configures it
(``semmap.pipeline.detector_config_for``). At the end every detector's ``detect`` is timed on the same map
(read once before, untimed). The table shows, per detector, the per-frame work, the map-level work, their sum
(the inference per map that the issue bounds by 2 s) and its ratio to 2 s, with the OMQ of its map as a check
that the detector did its job.

Other scenes and paths: ``--set scene=miniroom_1 path=active`` (Hydra overrides, as ``semmap run`` takes
them). Timings depend on the machine's load: the script logs the load average when it starts.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time

import pandas as pd
from tqdm import tqdm

from semmap.config import compose_config
from semmap.detection import DETECTORS as REGISTERED
from semmap.detection import make_detector
from semmap.evaluation.omq import score_map
from semmap.io.benchbot import ClassVocabulary
from semmap.mapping import WorldMap
from semmap.pipeline import PipelineConfig, detector_config_for, open_scene
from semmap.tables import markdown

log = logging.getLogger("bench_detection")

#: The issue's bound on a detector's inference per map, seconds.
MAX_SECONDS = 2.0
#: Every detector that finds objects (the registry's, ``none`` aside).
DETECTORS = tuple(name for name in REGISTERED if name != "none")
DEFAULTS = ("scene=house_5", "path=explore", "path.max_frames=1000")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--detectors", nargs="+", default=list(DETECTORS), choices=DETECTORS)
    parser.add_argument("--set", dest="overrides", nargs="+", default=[], metavar="KEY=VALUE",
                        help="Hydra overrides after the defaults " + " ".join(DEFAULTS))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    log.info("load average at start: %s", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    overrides = [*DEFAULTS, *args.overrides]
    configs = {name: compose_config("config", [*overrides, f"detector={name}"], PipelineConfig)
               for name in args.detectors}
    cfg = next(iter(configs.values()))
    source = open_scene(cfg)
    detectors = {name: make_detector(detector_config_for(c.detector, source.ground_truth))
                 for name, c in configs.items()}
    world = WorldMap(cfg.mapping)
    observe = dict.fromkeys(detectors, 0.0)
    for i in tqdm(range(source.n_frames), desc=f"{cfg.scene.name} frames", unit="frame"):
        frame = source.frame(i)
        world.integrate(frame, frame.pose_gt)
        for name, detector in detectors.items():
            start = time.perf_counter()
            detector.observe(frame, frame.pose_gt)
            observe[name] += time.perf_counter() - start
    vocabulary = ClassVocabulary.from_ground_truths([source.ground_truth])
    world.points()   # touch the map's arrays once: the first detector timed must not pay their page faults alone
    rows = []
    for name, detector in detectors.items():
        start = time.perf_counter()
        object_map = detector.detect(world)
        detect = time.perf_counter() - start
        total = observe[name] + detect
        rows.append({"detector": name, "frames": source.n_frames, "observe_s": observe[name],
                     "observe_ms_per_frame": 1000 * observe[name] / source.n_frames, "detect_s": detect,
                     "inference_s": total, "inference_vs_2s": total / MAX_SECONDS,
                     "objects": len(object_map), "omq": score_map(source.ground_truth, object_map, vocabulary).omq})
        log.info("%s: %.2f s per map (%.2f s per-frame work, %.2f s on the map)", name, total, observe[name], detect)
    table = pd.DataFrame(rows)
    print(f"\n## Detector inference per map: {cfg.scene.name}, path {cfg.path.kind}, {source.n_frames} frames, "
          f"{world.n_voxels:,} map voxels, ground-truth poses (target: at most {MAX_SECONDS:g} s, ratio <= 1)\n")
    print(markdown(table, digits=3))
    return 0


if __name__ == "__main__":
    sys.exit(main())
