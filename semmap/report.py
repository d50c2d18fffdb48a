"""The student report's Table 1, reproduced: its reference rows beside semmap's measured ladder.

The ladder starts from the report's pipeline as semmap expresses it (``conf/experiment/report_pipeline.yaml``)
and adds one fix at a time, each an experiment config that inherits the one before:
``ladder_anchored`` (the known start pose instead of a hard-coded camera-to-world matrix), ``ladder_icp``
(guarded FGR + ICP instead of unguarded FGR), ``ladder_all_classes`` (all 30 classes instead of 5) and
``ladder_calibrated`` (class histograms instead of the top class at 0.9). Every rung runs on every scene as
one job of one Hydra sweep, so a re-run resumes and a failing job is marked, not fatal.
"""

from __future__ import annotations

import logging
import subprocess
from importlib import resources
from pathlib import Path

import pandas as pd

from semmap.tables import collect_runs

log = logging.getLogger(__name__)

#: (experiment config, the fix it adds), in ladder order.
LADDER: tuple[tuple[str, str], ...] = (
    ("report_pipeline", "the report's pipeline (unguarded FGR, hard-coded start, 5 classes, one-hot 0.9)"),
    ("ladder_anchored", "+ world-frame anchoring (known start pose)"),
    ("ladder_icp", "+ ICP refinement (guarded FGR + coloured ICP on a local map)"),
    ("ladder_all_classes", "+ a detector for all 30 classes"),
    ("ladder_calibrated", "+ calibrated label probabilities"),
)
SCENES: tuple[str, ...] = ("miniroom_1", "miniroom_2", "miniroom_3", "miniroom_4", "miniroom_5")
#: Table 1's columns, in the report's order.
COLUMNS: tuple[str, ...] = ("omq", "avg_label", "avg_spatial", "avg_fp_quality", "avg_pairwise")


def reference_rows() -> pd.DataFrame:
    """The report's own value and the challenge's best, with where each number comes from."""
    with resources.files("semmap").joinpath("data/report/table1_reference.csv").open() as handle:
        return pd.read_csv(handle)


def run_ladder(out: str | Path, scenes: tuple[str, ...] = SCENES, overrides: tuple[str, ...] = (),
               jobs: int = 2, rungs: tuple[str, ...] | None = None) -> subprocess.CompletedProcess:
    """Run the rungs (default: all) on every scene as one resumable ``semmap run -m`` sweep into ``out``."""
    from semmap.app import launch

    rungs = ",".join(rungs or [name for name, _ in LADDER])
    log.info("running the Table 1 ladder (%s) on %s into %s", rungs, ", ".join(scenes), out)
    return launch(["hydra/launcher=processes", f"hydra.launcher.n_jobs={jobs}", f"scene={','.join(scenes)}",
                   f"+experiment={rungs}", *overrides], out, multirun=True, check=False, capture=False)


def ladder_table(out: str | Path, focus: str = "miniroom_1") -> pd.DataFrame:
    """The measured rows: each rung on ``focus`` and its mean over every scene that finished.

    A rung's mean is over the scenes whose job finished (``n_scenes`` says how many); failed or unfinished
    jobs are counted in ``not_ok``, never silently averaged in.
    """
    runs = collect_runs(out)
    rows = []
    for name, fix in LADDER:
        mine = runs[runs["experiment"] == name] if "experiment" in runs else runs.iloc[:0]
        ok = mine[mine["status"] == "ok"]
        one = ok[ok["scene"] == focus]
        base = {"row": fix, "experiment": name}
        rows.append({**base, "scenes": focus, "n_scenes": len(one),
                     **{c: float(one[c].iloc[0]) if len(one) and c in one else None for c in COLUMNS},
                     "ate_rmse_m": float(one["ate_rmse_m"].iloc[0]) if len(one) else None,
                     "not_ok": int((mine["scene"] == focus).sum() - len(one))})
        rows.append({**base, "scenes": "mean", "n_scenes": len(ok),
                     **{c: float(ok[c].astype(float).mean()) if len(ok) and c in ok else None for c in COLUMNS},
                     "ate_rmse_m": float(ok["ate_rmse_m"].astype(float).mean()) if len(ok) else None,
                     "not_ok": int(len(mine) - len(ok))})
    return pd.DataFrame(rows)


def table1(out: str | Path, focus: str = "miniroom_1") -> pd.DataFrame:
    """Reference rows, then the measured ladder (``source`` says which is which)."""
    reference = reference_rows().assign(scenes="miniroom_1")
    measured = ladder_table(out, focus).assign(source="semmap, measured")
    cols = ["source", "row", "scenes", *COLUMNS, "ate_rmse_m", "n_scenes", "not_ok", "note"]
    return pd.concat([reference, measured], ignore_index=True).reindex(columns=cols)
