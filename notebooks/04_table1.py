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
# # The report's Table 1, reproduced
#
# The report's pipeline reached OMQ 0.02 on `miniroom:1`. `semmap.report` runs it as semmap expresses it
# (`+experiment=report_pipeline`), then a ladder that adds one fix at a time: world-frame anchoring, ICP
# refinement, a detector for all classes, calibrated label probabilities. Each rung on each scene is one
# job of a resumable sweep. `experiments/reproduce_table1.py` runs the whole ladder (one to two hours);
# this notebook shows its table if it has run (`outputs/table1`), else runs the ladder on `miniroom:1`.
# `QUICK` (set by the test suite) runs a few small frames instead.

# %%
import os
from pathlib import Path

from semmap.report import COLUMNS, run_ladder, table1

QUICK = os.environ.get("SEMMAP_NOTEBOOK_QUICK") == "1"
out = Path("outputs/table1")
if QUICK or not out.is_dir():
    out = Path("outputs/notebooks/table1")
    small = ("max_frames=4", "sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25",
             "sensor.cx=79.5", "sensor.cy=59.5", "record.enabled=false", "progress=false") if QUICK else ()
    run_ladder(out, scenes=("miniroom_1",), overrides=small)
table = table1(out)
table

# %% [markdown]
# OMQ by row: the reference rows (the report, the best challenge team) and semmap's ladder on `miniroom:1`.

# %%
shown = table[table["scenes"] == "miniroom_1"].set_index("row")
ax = shown["omq"].plot.barh(figsize=(8, 4), xlim=(0, 1))
ax.invert_yaxis()
ax.set_xlabel("OMQ on miniroom:1")
shown[list(COLUMNS)]
