"""Benchmark: time to score a house-sized object map with OMQ (57 GT objects, 300 proposals).

Run with ``make bench`` or ``python experiments/bench_omq.py [--repeats N] [--proposals P]``. Prints the
median, minimum and 90th-percentile wall time of one ``evaluate`` call (sanitising, IoU, Hungarian
assignment, classification and both breakdown tables) over repeated runs on one fixed, seeded map.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

import numpy as np
import pandas as pd

from semmap.evaluation.omq import evaluate
from semmap.io.benchbot import DEFAULT_CLASS_LIST, ResultsFile, load_ground_truths
from semmap.tables import markdown
from semmap.types import ObjectMap

log = logging.getLogger("bench_omq")


def house_sized_map(n_proposals: int, seed: int = 0) -> tuple[ResultsFile, object]:
    """house:2's 57 GT objects and ``n_proposals`` proposals: noisy copies of most GT boxes plus clutter."""
    gt = load_ground_truths()["house:2"]
    rng = np.random.default_rng(seed)
    k = len(DEFAULT_CLASS_LIST)
    kept = rng.permutation(len(gt))[: int(0.9 * len(gt))]
    n_fp = n_proposals - len(kept)
    lo, hi = gt.centroids.min(axis=0), gt.centroids.max(axis=0)
    centroids = np.concatenate([gt.centroids[kept] + rng.normal(0, 0.05, (len(kept), 3)),
                                rng.uniform(lo, hi, (n_fp, 3))])
    extents = np.concatenate([gt.extents[kept] * rng.uniform(0.8, 1.25, (len(kept), 3)),
                              rng.uniform(0.05, 1.0, (n_fp, 3))])
    probs = rng.dirichlet(np.full(k, 0.3), n_proposals)
    for row, j in enumerate(kept):
        probs[row] *= 0.3
        probs[row, DEFAULT_CLASS_LIST.index(gt.classes[j])] += 0.7
    omap = ObjectMap(DEFAULT_CLASS_LIST, centroids, extents, probs)
    return ResultsFile(omap, {"name": "semantic_slam:passive:ground_truth", "results_format": "object_map"},
                       [{"name": "house", "variant": 2}]), gt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--proposals", type=int, default=300)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")

    results, gt = house_sized_map(args.proposals)
    scores = evaluate(results, [gt])                       # warm-up (imports, first allocation)
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        evaluate(results, [gt])
        times.append(time.perf_counter() - start)
    ms = np.array(times) * 1e3
    table = pd.DataFrame([{
        "GT": len(gt), "proposals": len(results.object_map), "repeats": args.repeats,
        "median_ms": float(np.median(ms)), "min_ms": float(ms.min()), "p90_ms": float(np.percentile(ms, 90)),
        "OMQ": scores.omq, "TP": scores.tp, "FP": scores.fp, "FN": scores.fn,
    }])
    sys.stdout.write("OMQ evaluation time, one house-sized map\n" + markdown(table, digits=3) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
