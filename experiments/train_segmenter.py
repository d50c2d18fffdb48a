"""Train the learned 2D segmenter (``lift2d``'s ``learned`` mask provider) on renders of random rooms only.

The frames are ``semmap.training.segmenter``'s: random layouts (never a twin) rendered along the active path
with the Kinect-like noisy sensor, every ``--frame-step``-th frame, labelled by the renderer's class masks and
cached under ``--cache`` (rendered when missing). Three disjoint seed ranges: ``--train-seeds`` for the
network, ``--val-seeds`` to pick the epoch kept, ``--held-seeds`` only to report (per-class IoU and mIoU). The
weights and their card (``card.json``, ``semmap.detection.models``; with the provider's measured time per
640x480 frame on one thread) go to ``--out`` (default: the bundled model, ``semmap/data/models/segmenter/``),
the note (``.md``) and the training log to ``--run-dir`` (``outputs/training/``).

    python experiments/train_segmenter.py                                  # the bundled weights
    python experiments/train_segmenter.py --epochs 1 --train-seeds 1000-1001 --out /tmp/segmenter.pt  # smoke
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import fields

from semmap.detection.base import DetectorSettings
from semmap.detection.models import model_dir
from semmap.detection.segmenter import MODEL, LearnedMasks, SegmenterModel
from semmap.training import segmenter
from semmap.training.cards import card_fields, save_trained
from semmap.training.options import add_room_arguments, start_run
from semmap.training.rooms import parse_seeds

log = logging.getLogger("train_segmenter")

#: The default seed ranges (inside the shared ones of ``semmap.training.options``).
TRAIN_SEEDS, VAL_SEEDS, HELD_SEEDS = "1000-1199", "1300-1309", "5000-5014"


def render_note(out, run, summary: dict, history: list[dict]) -> str:
    """The run's note: the command, the data, the history and the held-out scores."""
    held = summary["held"]
    rows = "\n".join(f"| {c} | {iou:.3f} | {held['pixels'][c]} |" for c, iou in sorted(held["per_class_iou"].items()))
    epochs = "\n".join(f"| {h['epoch']} | {h['loss']:.4f} | {h['val_miou']:.4f} | {h['seconds']:.0f} |"
                       for h in history)
    timing = summary["inference"]
    return (f"# `{out.name}`\n\nMade by `{run.command}` at `{run.commit}`.\n\n"
            f"{summary['train_frames']} training frames ({summary['train_rooms']} random rooms), "
            f"{summary['val_frames']} validation frames, {summary['held_frames']} held-out frames; "
            f"training took {summary['train_s']} s.\n\n"
            f"| epoch | loss | validation mIoU | s |\n|--:|--:|--:|--:|\n{epochs}\n\n"
            f"Held-out mIoU {held['miou']:.4f} over {len(held['per_class_iou'])} classes, background IoU "
            f"{held['background_iou']:.4f}, pixel accuracy {held['pixel_accuracy']:.4f}.\n\n"
            f"| class | IoU | pixels |\n|:--|--:|--:|\n{rows}\n\n"
            f"Provider time per {timing['frame']} frame on {timing['threads']} thread (network at "
            f"{timing['network_input']}): median {timing['ms_median']} ms, largest {timing['ms_max']} ms over "
            f"{timing['frames']} frames.\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_room_arguments(parser, model_dir(MODEL) / f"{MODEL}.pt", seen=False)
    parser.set_defaults(train_seeds=parse_seeds(TRAIN_SEEDS), val_seeds=parse_seeds(VAL_SEEDS),
                        held_seeds=parse_seeds(HELD_SEEDS), cache=segmenter.DEFAULT_CACHE, frame_step=12)
    defaults = segmenter.SegmenterTraining()
    parser.add_argument("--epochs", type=int, default=defaults.epochs)
    parser.add_argument("--batch", type=int, default=defaults.batch)
    parser.add_argument("--lr", type=float, default=defaults.lr)
    parser.add_argument("--weight-decay", type=float, default=defaults.weight_decay)
    parser.add_argument("--widths", type=lambda s: tuple(int(v) for v in s.split(",")), default=defaults.widths,
                        help="channels per encoder level, comma-separated")
    parser.add_argument("--max-weight", type=float, default=defaults.max_weight)
    parser.add_argument("--size", type=lambda s: tuple(int(v) for v in s.split("x")), default=(160, 120),
                        help="the network's input, WxH (640x480 and the 320x240 renders must be multiples of it)")
    parser.add_argument("--bench-frames", type=int, default=10, help="640x480 frames the provider is timed on")
    parser.add_argument("--train-seed", type=int, default=defaults.train_seed)
    parser.add_argument("--no-progress", action="store_true")
    args, rooms, splits, run, rng = start_run(parser, argv, "train_segmenter.py")
    options = segmenter.SegmenterTraining(**{f.name: getattr(args, f.name)
                                             for f in fields(segmenter.SegmenterTraining)})
    frames = segmenter.FrameSet(args.cache, args.frame_step, rooms.layout, args.size)
    progress = not args.no_progress

    start = time.perf_counter()
    data = {name: segmenter.load_frames(seeds, frames, f"{name} rooms", progress)
            for name, seeds in (("train", splits.train), ("val", splits.val), ("held", splits.held))}
    t_data = time.perf_counter() - start
    log.info("frames: %s; data in %.0f s", {k: len(v) for k, v in data.items()}, t_data)

    start = time.perf_counter()
    net, history = segmenter.train(data["train"], data["val"], options, rng, progress)
    t_train = time.perf_counter() - start
    held = segmenter.evaluate(net, data["held"])
    model = SegmenterModel(net, args.size, {"command": run.command, "held_miou": held["miou"]})
    model.save(args.out)
    provider = LearnedMasks(DetectorSettings(name="lift2d", mask_provider="learned", weights=str(args.out)))
    inference = segmenter.time_provider(provider, segmenter.benchmark_frames(splits.held[0], args.bench_frames,
                                                                             frames))
    summary = {"train_rooms": len(splits.train), "train_frames": len(data["train"]), "val_frames": len(data["val"]),
               "held_frames": len(data["held"]), "data_s": round(t_data), "train_s": round(t_train),
               "inference": inference, "held": held}
    log.info("summary %s", json.dumps(summary))
    card = card_fields(run, splits, rooms, options.train_seed, {"metric": "pixel IoU at the network's resolution",
                                                                "frames": len(data["held"]), **held},
                       network={"widths": list(options.widths), "input": "x".join(map(str, args.size)),
                                "outputs": "background + 30 classes", "epochs": options.epochs,
                                "batch": options.batch, "lr": options.lr},
                       validation={"history": history}, inference=inference)
    save_trained(model, args.out, run, render_note(args.out, run, summary, history), MODEL, card)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
