"""Scene change detection on the eight consecutive twin pairs, scored by SCD OMQ, with the targets beside it.

    python experiments/eval_scd.py                                   # oracle, lift2d, bev, ensemble x {gt, online}
    python experiments/eval_scd.py --detectors oracle --registrations gt --pairs miniroom_1
    python experiments/eval_scd.py --csv-dir reports/scd             # also pairs.csv and means.csv there
    python experiments/eval_scd.py --set path=explore --out outputs/eval_scd_explore   # both visits explore

One resumable sweep per (registration, detector) (``semmap run -m task=scd``, two jobs at a time, each job in
its own process) into ``--out/REGISTRATION/DETECTOR/``: every pair miniroom:1->2 ... 4->5 and house:1->2 ...
4->5 (``scene_after=next``) mapped with the noisy sensor on the default path. The table gives, per pair and per
(registration, detector), SCD OMQ and its breakdown, the true changes found (TP), the changes reported that
are none (FP), the changes missed (FN) and the mean state probability of the found ones; then the mean over the
eight pairs (and over the four miniroom and the four house pairs) beside the targets. ``unseen`` counts the
candidates through whose box the other visit cast no unoccluded ray: objects of one visit whose place the other
never looked at. ``lift2d`` runs on the renderer's degraded masks (``degraded_renderer``), a simulated
segmenter: its rows are labelled so and give the ceiling a good segmenter would reach; ``bev`` and ``ensemble``
read no renderer masks.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import pandas as pd

from semmap.app import launch
from semmap.io.files import atomic_write_text
from semmap.reports import checkout_commit
from semmap.tables import collect_runs, markdown

log = logging.getLogger("eval_scd")
ROOT = Path(__file__).resolve().parents[1]
#: The first scene of every consecutive pair (the second is its next variant).
PAIRS = [f"miniroom_{i}" for i in range(1, 5)] + [f"house_{i}" for i in range(1, 5)]
#: Mean SCD OMQ over the eight pairs to reach with the default registration (issue 31): the oracle, and the best
#: detector that reads no renderer masks.
TARGETS = {"oracle": 0.60, "no renderer masks": 0.35}
NEEDS_RENDERER_MASKS = {"oracle", "lift2d"}
COLUMNS = ["omq", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality", "tp", "fp", "fn", "gt_changes",
           "n_candidates", "unseen", "scene_1.ate_rmse_m", "scene_2.ate_rmse_m"]


def sweep(out: Path, registration: str, detector: str, pairs: list[str], extra: list[str]) -> pd.DataFrame:
    """Run (or resume) the pairs for one (registration, detector) and collect them."""
    folder = out / registration / detector
    overrides = ["task=scd", f"scene={','.join(pairs)}", "scene_after=next", f"registration={registration}",
                 f"detector={detector}", "record.enabled=false", "progress=false",
                 "hydra/launcher=processes", "hydra.launcher.n_jobs=2", *extra]
    proc = launch(overrides, folder, multirun=True, check=False)
    if proc.returncode:
        log.warning("sweep %s exited %d: %s", folder, proc.returncode, proc.stderr[-2000:])
    runs = collect_runs(folder)
    runs["registration"], runs["detector"] = registration, detector
    runs["path"] = [folder / job for job in runs["job"]]
    return runs


def label(detector: str) -> str:
    return f"{detector} (degraded_renderer masks)" if detector == "lift2d" else detector


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--detectors", nargs="+", default=["oracle", "lift2d", "bev", "ensemble"])
    parser.add_argument("--registrations", nargs="+", default=["gt", "online"])
    parser.add_argument("--pairs", nargs="+", default=PAIRS, help="first scenes of the pairs")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="Hydra overrides for every run")
    parser.add_argument("--out", default="outputs/eval_scd")
    parser.add_argument("--csv-dir", help="also write the per-pair table and the means (with the commit) as "
                        "pairs.csv and means.csv into this folder")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    out = Path(args.out)
    runs = pd.concat([sweep(out, r, d, args.pairs, args.set) for r in args.registrations for d in args.detectors],
                     ignore_index=True)
    ok = runs[runs["status"] == "ok"].copy()
    failed = runs[runs["status"] != "ok"]
    for _, row in failed.iterrows():
        log.error("%s %s %s: %s", row["registration"], row["detector"], row.get("scene"), row.get("error"))
    ok["unseen"] = [int((pd.read_csv(folder / "changes.csv")["views"] == 0).sum()) for folder in ok["path"]]
    ok["pair"] = ok["scenes"].astype(str).str.replace(r'[\[\]" ]', "", regex=True).str.replace(",", " -> ")
    ok["detector"] = ok["detector"].map(label)
    ok["commit"] = checkout_commit(ROOT)
    table = ok[["registration", "detector", "pair", *[c for c in COLUMNS if c in ok], "commit"]]
    print(markdown(table.drop(columns="commit")))
    table = table.assign(family=table["pair"].str.split("_").str[0])
    parts = [table.assign(pairs="all")] + [group.assign(pairs=family) for family, group in table.groupby("family")]
    groups = pd.concat(parts).groupby(["registration", "detector", "pairs"], sort=False)
    means = groups[["omq", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality", "tp", "fp", "fn",
                    "unseen"]].mean().reset_index()
    means["pairs"] = [f"{name} ({n})" for name, n in zip(means["pairs"], groups.size().to_numpy())]
    order = {key: i for i, key in enumerate(dict.fromkeys(zip(table["registration"], table["detector"])))}
    rank = [order[key] for key in zip(means["registration"], means["detector"])]   # each sweep's rows together
    means = means.assign(rank=rank).sort_values("rank", kind="stable").drop(columns="rank")
    means["commit"] = table["commit"].iloc[0] if len(table) else ""
    table = table.drop(columns="family")
    print("\nMean over the pairs (targets, default registration: oracle >= %.2f, best detector without renderer "
          "masks >= %.2f)\n" % (TARGETS["oracle"], TARGETS["no renderer masks"]))
    print(markdown(means.drop(columns="commit")))
    if args.csv_dir:
        folder = Path(args.csv_dir)
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / "pairs.csv", table.to_csv(index=False))
        atomic_write_text(folder / "means.csv", means.to_csv(index=False))
    return 1 if len(failed) else 0


if __name__ == "__main__":
    raise SystemExit(main())
