"""Fit scene change detection's change model on random change pairs (never a twin pair).

    python experiments/calibrate_changes.py                       # 12 fit pairs, 4 held out, the default run
    python experiments/calibrate_changes.py --fit-seeds 7000 7001 --held-out-seeds 7100 --set max_frames=100

Each random room (``scene=random scene.layout_seed=SEED``) gives a change pair (``scene.visit`` 1 and 2: objects
removed, added and moved between the visits, ``random_scene.change_pair``). Both visits are mapped as
``semmap run task=scd`` maps them (the default path, sensor, registration and detector, or the ``--set``
overrides), into ``--out/random_SEED/`` (a finished visit is kept, so a re-run only fits). Every candidate of every
pair, with its ray evidence, is labelled a true change when a true change of its state overlaps its box
(``changes.label_candidates``); the logistic change model is fitted on the fit pairs' candidates and checked on the
held-out pairs' (the mean log-loss per candidate, beside that of a fit to the held-out pairs themselves). Then the
mean SCD OMQ of the fit and of the held-out pairs for each reporting threshold (``task.changes.min_change_prob``)
and state mode (``task.changes.states``): the default threshold is the one the fit pairs score best with. The
model is written to ``semmap/data/models/change_model/`` with a card that says how it was made; the candidates
and the threshold table go to ``reports/scd/`` (``--csv-dir``).
"""

from __future__ import annotations

import argparse
import logging
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from semmap.changes import (CHANGE_MODEL, STATE_MODES, ChangeConfig, ChangeModel, Evidence, fit_change_model,
                            label_candidates)
from semmap.config import compose_config
from semmap.detection.models import model_dir, write_card
from semmap.evaluation.omq import score_changes
from semmap.evaluation.scd import scene_changes
from semmap.io.files import atomic_write_text
from semmap.pipeline import PipelineConfig, open_scene
from semmap.reports import checkout_commit
from semmap.scd import PairEvidence, pair_evidence, run_visits
from semmap.sources.synthetic.random_scene import LAYOUT_VERSION

log = logging.getLogger("calibrate_changes")
ROOT = Path(__file__).resolve().parents[1]
#: The reporting thresholds compared on the pairs (``task.changes.min_change_prob``).
THRESHOLDS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)


def pair_config(seed: int, overrides: list[str]) -> PipelineConfig:
    return compose_config("config", ["task=scd", "scene=random", f"scene.layout_seed={seed}", "scene.visit=1",
                                     "record.enabled=false", "progress=false", *overrides], PipelineConfig)


def pair_of(seed: int, overrides: list[str], out: str) -> tuple[int, PairEvidence, tuple]:
    """Map both visits of pair ``seed``: its evidence (every candidate) and its two ground truths."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    cfg = pair_config(seed, overrides)
    configs, dirs, _ = run_visits(cfg, Path(out) / f"random_{seed}")
    sources = tuple(open_scene(c) for c in configs)
    return seed, pair_evidence(configs, sources, dirs), tuple(source.ground_truth for source in sources)


def candidates_of(seed: int, evidence: PairEvidence, truths: tuple) -> pd.DataFrame:
    """Every candidate of a pair with its evidence, labelled a true change or not."""
    table = evidence.changes(ChangeConfig(min_change_prob=0.0), ChangeModel()).candidates.copy()
    truth = scene_changes(*truths)
    table["target"] = label_candidates(table, truth.centroids, truth.extents, truth.state_names)
    table.insert(0, "seed", seed)
    table["true_changes"] = len(truth)
    return table


def threshold_table(pairs: list, fit_seeds: list[int], model: ChangeModel) -> pd.DataFrame:
    """Mean SCD OMQ of the fit and the held-out pairs with ``model`` for each reporting threshold and state mode."""
    rows = []
    for threshold in THRESHOLDS:
        for states in STATE_MODES:
            config = ChangeConfig(min_change_prob=threshold, states=states)
            omq = {seed: score_changes(*truths, evidence.changes(config, model).objects).omq
                   for seed, evidence, truths in pairs}
            rows.append({"min_change_prob": threshold, "states": states,
                         "fit pairs": float(np.mean([v for k, v in omq.items() if k in fit_seeds])),
                         "held-out pairs": float(np.mean([v for k, v in omq.items() if k not in fit_seeds]))})
    return pd.DataFrame(rows)


def _evidence(table: pd.DataFrame) -> Evidence:
    return Evidence(*(table[c].to_numpy() for c in ("hit", "free", "occluded", "views")))


def log_loss(model: ChangeModel, table: pd.DataFrame) -> float:
    """Mean negative log-likelihood per candidate of ``table``'s targets under ``model``."""
    p = np.clip(model.change_probability(table["confidence"].to_numpy(), _evidence(table)), 1e-9, 1 - 1e-9)
    y = table["target"].to_numpy(float)
    return float(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit-seeds", type=int, nargs="+", default=list(range(7000, 7012)))
    parser.add_argument("--held-out-seeds", type=int, nargs="+", default=list(range(7100, 7104)))
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="Hydra overrides for every run")
    parser.add_argument("--out", default="outputs/calibrate_changes")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--csv-dir", default=str(ROOT / "reports" / "scd"),
                        help="where calibration_candidates.csv and thresholds.csv go")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    seeds = args.fit_seeds + args.held_out_seeds
    with ProcessPoolExecutor(args.jobs) as pool:
        pairs = list(pool.map(pair_of, seeds, [args.set] * len(seeds), [args.out] * len(seeds)))
    table = pd.concat([candidates_of(*pair) for pair in pairs], ignore_index=True)
    fit_rows = table["seed"].isin(args.fit_seeds)
    model, _ = fit_change_model(table[fit_rows], table.loc[fit_rows, "target"].to_numpy())
    held = table[~fit_rows]
    own, _ = fit_change_model(held, held["target"].to_numpy())
    thresholds = threshold_table(pairs, args.fit_seeds, model)
    default = ChangeConfig()
    table["change_prob"] = model.change_probability(table["confidence"].to_numpy(), _evidence(table))
    table["reported"] = table["change_prob"] >= default.min_change_prob
    chosen = thresholds[(thresholds["min_change_prob"] == default.min_change_prob)
                        & (thresholds["states"] == default.states)].iloc[0]
    commit = checkout_commit(ROOT)
    folder = model_dir(CHANGE_MODEL)
    folder.mkdir(parents=True, exist_ok=True)
    command = "python experiments/calibrate_changes.py" + (f" --set {' '.join(args.set)}" if args.set else "")
    model.save(folder / f"{CHANGE_MODEL}.json", commit=commit, command=command)
    write_card(folder / f"{CHANGE_MODEL}.json", CHANGE_MODEL, parent=None, parent_source=None, commit=commit,
               training_data={"kind": "random_change_pairs", "layout_version": LAYOUT_VERSION,
                              "fit_seeds": args.fit_seeds, "overrides": args.set,
                              "candidates": int(fit_rows.sum()),
                              "true_changes_among_them": int(table.loc[fit_rows, "target"].sum())},
               seeds={"pairs": "scene.layout_seed of each pair; the changes are drawn from it too"},
               command=command, class_prior=None,
               held_out={"measured_at": commit, "seeds": args.held_out_seeds, "candidates": int(len(held)),
                         "true_changes_among_them": int(held["target"].sum()),
                         "log_loss": round(log_loss(model, held), 4),
                         "log_loss_of_a_fit_to_them": round(log_loss(own, held), 4),
                         "fit_log_loss": round(log_loss(model, table[fit_rows]), 4),
                         "scd_omq": {"fit_pairs": round(float(chosen["fit pairs"]), 4),
                                     "held_out_pairs": round(float(chosen["held-out pairs"]), 4),
                                     "settings": {"min_change_prob": default.min_change_prob,
                                                  "states": default.states}}})
    csv_dir = Path(args.csv_dir)
    csv_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(csv_dir / "calibration_candidates.csv", table.assign(commit=commit).to_csv(index=False))
    atomic_write_text(csv_dir / "thresholds.csv", thresholds.assign(commit=commit).to_csv(index=False))
    log.info("change model %s; held-out log-loss %.4f; mean SCD OMQ per threshold and state mode:\n%s", model,
             log_loss(model, held), thresholds.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
