"""Benchmark: the learned segmenter's held-out IoU per class and the ``learned`` mask provider's time per frame.

``python experiments/bench_segmenter.py`` reads the bundled weights (``--weights`` for others), scores them on
the held-out random rooms (the frames ``semmap.training.segmenter`` caches; the seeds of the weights' card) and
times the provider (network pass, instance split, masks) on 640x480 frames of the first held-out room on one
thread (the machine's load average, taken when the timing ends, goes beside it: other jobs slow it). It writes
``reports/segmenter/per_class_iou.csv``, ``summary.csv`` and ``inference.csv`` (``--out`` for elsewhere), and
the weights' training history from their card (``history.csv``): the tables of ``reports/segmenter.md``.
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

import pandas as pd
import torch

from semmap.detection.base import DetectorSettings
from semmap.detection.models import card_beside, load_card
from semmap.detection.segmenter import MODEL, LearnedMasks, SegmenterModel
from semmap.sources.synthetic.random_scene import RandomRoomConfig
from semmap.training import segmenter
from semmap.training.cards import code_commit

log = logging.getLogger("bench_segmenter")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default="", help="the segmenter's weights (empty: the bundled ones)")
    parser.add_argument("--cache", type=Path, default=segmenter.DEFAULT_CACHE)
    parser.add_argument("--frames", type=int, default=20, help="640x480 frames the provider is timed on")
    parser.add_argument("--out", type=Path, default=Path("reports/segmenter"))
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    log.info("load average at start: %s", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    torch.set_num_threads(1)
    card = card_beside(args.weights) if args.weights else load_card(MODEL)
    if card is None or card["training_data"]["layout"]:
        raise SystemExit("the weights need their card, trained on the default random layouts")
    data = card["training_data"]
    first, last = data["held_seeds"]
    model = SegmenterModel.load(args.weights)
    frames = segmenter.FrameSet(args.cache, data["frame_step"], RandomRoomConfig(), model.size)
    held_frames = segmenter.load_frames(range(first, last + 1), frames, "held rooms", not args.no_progress)
    held = segmenter.evaluate(model.net, held_frames)
    provider = LearnedMasks(DetectorSettings(name="lift2d", mask_provider="learned", weights=args.weights), model)
    timing = segmenter.time_provider(provider, segmenter.benchmark_frames(first, args.frames, frames))
    commit = code_commit()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [{"class": c, "IoU": iou, "held-out pixels": held["pixels"][c]} for c, iou in held["per_class_iou"].items()]
    pd.DataFrame(rows).sort_values("IoU", ascending=False).to_csv(args.out / "per_class_iou.csv", index=False)
    pd.DataFrame([{"held-out rooms": f"{first}-{last}", "frames": len(held_frames),
                   "mIoU (object classes present)": held["miou"], "classes present": len(held["per_class_iou"]),
                   "background IoU": held["background_iou"], "pixel accuracy": held["pixel_accuracy"],
                   "commit": commit}]).to_csv(args.out / "summary.csv", index=False)
    load = os.getloadavg()[0]
    history = pd.DataFrame(card["validation"]["history"]).rename(
        columns={"loss": "training loss", "val_miou": "validation mIoU", "seconds": "seconds"})
    history.to_csv(args.out / "history.csv", index=False)
    pd.DataFrame([{**timing, "load average (1 min, 2 cores)": round(load, 2), "commit": commit}]).to_csv(
        args.out / "inference.csv", index=False)
    log.info("held-out mIoU %.4f; provider %.1f ms per frame (median), %.1f ms at most", held["miou"],
             timing["ms_median"], timing["ms_max"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
