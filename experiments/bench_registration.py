"""Benchmark: every registration variant side by side on the twin miniroom:1 and on the real TUM cabinet.

``python experiments/bench_registration.py [--frames 300] [--methods ...]`` (``make bench`` runs the defaults).
For the twin (active path, Kinect-like noise on, 640x480) the frames are rendered once and every variant runs
on the same frames: ATE (anchored and aligned), RPE, guard failures, frames/s, and the time per frame over
frames 270-300 divided by that over frames 30-60 (cost flat = about 1). Then the 58 real TUM fr3/cabinet
keyframes. Each scene's registration settings are composed as ``semmap run scene=... registration=METHOD``
composes them. Targets from the issue are printed beside the measured values.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

import numpy as np
import pandas as pd

from semmap.config import compose_config
from semmap.evaluation.trajectory import trajectory_errors
from semmap.pipeline import PipelineConfig
from semmap.registration import ESTIMATORS, RegistrationConfig, make_registrar
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.paths import PathConfig
from semmap.tables import markdown
from semmap.types import Trajectory

log = logging.getLogger("bench_registration")


def registration_config(scene: str, method: str, overrides: list[str]) -> RegistrationConfig:
    """The registration settings ``semmap run scene=SCENE registration=METHOD OVERRIDES...`` runs with."""
    return compose_config("config", [f"scene={scene}", f"registration={method}", *overrides],
                          PipelineConfig).registration


def evaluate(config: RegistrationConfig, frames, times_window: bool) -> dict:
    method = config.method
    registrar = make_registrar(config)
    per_frame = []
    start = time.perf_counter()
    for f in frames:
        t = time.perf_counter()
        registrar.step(f)
        per_frame.append(time.perf_counter() - t)
    poses = registrar.finish()
    elapsed = time.perf_counter() - start
    stamps = np.array([f.timestamp for f in frames])
    err = trajectory_errors(Trajectory(stamps, poses), Trajectory(stamps, np.array([f.pose_gt for f in frames])))
    row = {"method": method, "frames": len(frames), **{k: v for k, v in err.as_dict().items() if k != "n_poses"},
           "failures": registrar.failures, "loop_closures": getattr(registrar, "loop_closures", 0),
           "frames_per_s": len(frames) / elapsed}
    if times_window and len(frames) >= 300:
        row["cost_ratio_270_300_vs_30_60"] = float(np.mean(per_frame[270:300]) / np.mean(per_frame[30:60]))
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--methods", nargs="*", default=list(ESTIMATORS))
    parser.add_argument("--twins", nargs="*", default=["miniroom_1"],
                        help="twin scenes to run (one 300-frame trajectory's ATE moves by centimetres with tiny "
                             "numerical differences: compare variants over several)")
    parser.add_argument("--only", choices=("twin", "tum"), help="run only the twins or only the TUM cabinet")
    parser.add_argument("--set", dest="overrides", nargs="+", default=[], metavar="KEY=VALUE",
                        help="Hydra overrides for every run, e.g. --set registration.max_depth=5")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("semmap.registration.multiway").setLevel(logging.WARNING)
    rows = []
    if args.only != "tum":
        for twin in args.twins:
            scene = compose_config("config", [f"scene={twin}"], PipelineConfig).scene
            source = open_source(scene, PathConfig(max_frames=args.frames), seed=0)
            log.info("rendering %d frames of the twin %s", source.n_frames, twin)
            frames = [source.frame(i) for i in range(source.n_frames)]
            for method in args.methods:
                log.info("twin %s: %s", twin, method)
                rows.append({"scene": f"twin {twin}",
                             **evaluate(registration_config(twin, method, args.overrides), frames, True)})
    if args.only != "twin":
        tum = open_source(SceneSpec(name="tum_fr3_cabinet", kind="tum"))
        tum_frames = [tum.frame(i) for i in range(tum.n_frames)]
        for method in args.methods:
            if method == "dead_reckoning":
                continue  # TUM has no odometry
            log.info("TUM fr3/cabinet: %s", method)
            rows.append({"scene": "TUM fr3/cabinet",
                         **evaluate(registration_config("tum_fr3_cabinet", method, args.overrides), tum_frames,
                                    False)})
    table = pd.DataFrame(rows)
    twins = table[table["scene"].str.startswith("twin")] if rows else table
    if len(args.twins) > 1 and len(twins):
        mean = twins.groupby("method", sort=False).mean(numeric_only=True).reset_index()
        table = pd.concat([table, mean.assign(scene=f"mean of {len(args.twins)} twins")], ignore_index=True)
    sys.stdout.write(f"Registration variants {' '.join(args.overrides)} (targets: twin fgr_icp ATE <= 0.03 m, "
                     "multiway <= 0.02 m; TUM best <= 0.05 m; cost ratio <= 1.3 for incremental variants)\n"
                     + markdown(table, digits=4) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
