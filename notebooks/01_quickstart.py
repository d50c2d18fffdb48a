# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Quickstart: one run, end to end
#
# `semmap run` renders the embedded twin of BenchBot's `miniroom:1`, registers the frames (`fgr_icp`),
# fuses them into a world map, detects objects (`lift2d` on degraded masks) and scores the object map with
# OMQ. Everything lands in one run directory. This notebook runs it, then reads what it wrote.
# `QUICK` (set by the test suite) shrinks the run to a few small frames.

# %%
import json
import os
from pathlib import Path

import pandas as pd

from semmap.app import launch
from semmap.io.benchbot import load_results
from semmap.record import read_recording

QUICK = os.environ.get("SEMMAP_NOTEBOOK_QUICK") == "1"
SMALL = ["max_frames=6", "sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25",
         "sensor.cx=79.5", "sensor.cy=59.5"] if QUICK else []
run_dir = Path("outputs/notebooks/quickstart")
launch(["scene=miniroom_1", "registration=fgr_icp", "detector=lift2d", "progress=false", *SMALL], run_dir)
sorted(p.name for p in run_dir.iterdir())

# %% [markdown]
# `metrics.json`: trajectory errors (evo), OMQ and its breakdown, counts, speed and time per stage.

# %%
metrics = json.loads((run_dir / "metrics.json").read_text())
pd.Series({k: v for k, v in metrics.items() if not isinstance(v, dict)})

# %% [markdown]
# `results.json` is a BenchBot `object_map` results file: `semmap eval` (or the official `benchbot_eval`)
# scores it to the same OMQ. The per-class table splits the score by class.

# %%
objects = load_results(run_dir / "results.json").object_map
print(f"{len(objects)} objects; OMQ {metrics['omq']:.4f}")
pd.read_csv(run_dir / "per_class.csv").set_index("class")[["n_gt", "tp", "fn", "fp", "omq", "avg_spatial"]]

# %% [markdown]
# `recording.rrd` holds frames, trajectories, the map and the boxes (`rerun outputs/notebooks/quickstart/recording.rrd`
# opens it). Its entity tree, read back without the viewer:

# %%
recording = read_recording(run_dir / "recording.rrd")
sorted(e for e in recording if e.startswith("world/"))
