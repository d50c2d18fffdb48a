# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.7
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # OMQ breakdown of one object map
#
# Object Map Quality (OMQ) scores a map of cuboids with class distributions against BenchBot's ground
# truth. This notebook scores the bundled example results file for `miniroom:1` (the real ground truth,
# perturbed) and breaks the score down per class and per object. Everything is computed by
# `semmap.evaluation.omq`, which matches the official `benchbot_eval` to 1e-6.

# %%
from pathlib import Path

import matplotlib.pyplot as plt

import semmap
from semmap.evaluation.omq import evaluate_files, loss_breakdown
from semmap.io.benchbot import load_results

EXAMPLE = Path(semmap.__file__).parent / "data" / "examples" / "miniroom_1_perturbed_results.json"
results = load_results(EXAMPLE)
(scores,), final = evaluate_files([results])
scores.official()

# %% [markdown]
# Per class: `omq` is the class's summed pairwise quality over its share of the denominator
# (TP + FN + FP cost), so the classes' numerators and denominators add up to the map's OMQ.

# %%
per_class = scores.per_class.set_index("class")
per_class

# %%
ax = per_class[["omq", "avg_spatial", "avg_label"]].plot.bar(figsize=(10, 3.5), ylim=(0, 1))
ax.set_ylabel("quality")
ax.set_title(f"{scores.environment}: OMQ {scores.omq:.3f}")
plt.tight_layout()

# %% [markdown]
# Per object: the missed ground-truth objects and the false positives, with what each FP costs.

# %%
table = scores.per_object
table[table["status"] != "TP"]

# %% [markdown]
# Where the score is lost: OMQ factors as `found` (the OMQ perfect matches would give: recall and FP cost)
# times `avg_pairwise`; the `omq_true_*` columns keep the assignment and make the labels, the boxes or the
# false positives perfect. `experiments/eval_detectors.py` prints the same breakdown for every detector.

# %%
loss_breakdown(scores.per_object).T
