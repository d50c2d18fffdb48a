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
# # Registration ablation
#
# The report stitched its clouds with frame-to-map FGR and blamed degenerate registration for much of its
# low score. `conf/experiment/registration_variants.yaml` runs every variant on one scene with the oracle
# detector, so the OMQ differences are mapping loss alone. This notebook runs a subset of it as a Hydra
# sweep (two jobs in parallel), collects the sweep into one table and plots the trajectories.
# `QUICK` (set by the test suite) shrinks it to a few small frames and three variants.

# %%
import os
from pathlib import Path

from IPython.display import Image

from semmap.app import launch
from semmap.plots import plot_sweep
from semmap.tables import collect_runs

QUICK = os.environ.get("SEMMAP_NOTEBOOK_QUICK") == "1"
VARIANTS = "gt,dead_reckoning,icp" if QUICK else "gt,dead_reckoning,fgr,fgr_icp,icp,rgbd_odometry,multiway"
SMALL = ["max_frames=8", "sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25",
         "sensor.cx=79.5", "sensor.cy=59.5", "record.enabled=false"] if QUICK else []
sweep = Path("outputs/notebooks/registration_ablation")
launch(["+experiment=registration_variants", f"registration={VARIANTS}", "progress=false", *SMALL], sweep,
       multirun=True)

# %% [markdown]
# One row per job: its overrides, status and metrics (`semmap table DIR` prints and writes the same table).

# %%
table = collect_runs(sweep)
table[["registration", "status", "ate_rmse_m", "ate_aligned_rmse_m", "rpe_trans_m", "omq", "avg_spatial",
       "registration_failures", "frames_per_s"]]

# %% [markdown]
# Estimated trajectories against the ground truth, seen from above.

# %%
plots = plot_sweep(sweep, sweep / "plots", table)
Image(filename=str(next(p for p in plots if p.name == "trajectories.png")))
