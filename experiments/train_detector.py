"""Train the learned map detector ``bev`` on random rooms (never a twin layout).

The rooms are ``semmap.training.rooms``' (the active path, the Kinect-like noisy sensor, every
``--frame-step``-th frame fused with ground-truth poses; cached under ``--cache``, rendered when missing) with
their layouts' ground truth; a GT object with fewer than ``--min-gt-points`` map points inside its box was
never seen and is left out of the targets. Three disjoint seed ranges: ``--train-seeds`` for the network,
``--val-seeds`` to fit the calibration and pick the peak threshold, ``--held-seeds`` only to report. The
training, calibration and evaluation are ``semmap.training.bev``'s. The weights and their card
(``card.json``, ``semmap.detection.models``) are written to ``--out`` (default: the bundled model,
``semmap/data/models/bev/``), the note (``.md``) and the training log to ``--run-dir`` (``outputs/training/``;
a bundled model's note is kept in reports/training/notes/). ``--flips`` calibrates and scores inference
averaged over the grid's four flips; ``--recalibrate`` trains nothing: it redoes the calibration, threshold
and evaluation for the weights at ``--out`` and appends to their note; ``--init`` starts the network from
other weights, a file or a git object ``REV:PATH`` (a longer schedule in two runs; the card names that parent).

    python experiments/train_detector.py                          # the bundled weights (a long CPU run)
    python experiments/train_detector.py --epochs 2 --out /tmp/bev.pt    # a smoke run
    python experiments/train_detector.py --recalibrate [--flips]  # calibration and threshold again
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import fields

from semmap.detection.bev import BevModel, bundled_weights_path
from semmap.training import bev
from semmap.training.cards import card_fields, read_parent, save_recalibrated, save_trained, validation_fields
from semmap.training.options import add_room_arguments, start_run
from semmap.training.rooms import load_rooms

log = logging.getLogger("train_detector")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--detector", default="bev", choices=["bev"])
    add_room_arguments(parser, bundled_weights_path())
    parser.add_argument("--epochs", type=int, default=25, help="passes over the training rooms")
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--weight-decay", type=float, default=1e-4)
    parser.add_argument("--reg-weight", type=float, default=1.0)
    parser.add_argument("--keep-min", type=float, default=0.3, help="smallest share of points kept per step")
    parser.add_argument("--eval-every", type=int, default=10, help="epochs between validation OMQs")
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--flips", action=argparse.BooleanOptionalAction, default=False,
                        help="average the network over the grid's four flips at inference (calibrated that way; "
                             "off by default: up to 4x the time, see reports/training.md)")
    parser.add_argument("--init", default=None, metavar="FILE|REV:PATH",
                        help="start from these weights (a file or a git object) instead of at random")
    parser.add_argument("--recalibrate", action="store_true",
                        help="no training: redo flips, calibration, threshold and evaluation of the weights at --out")
    parser.add_argument("--no-progress", action="store_true")
    args, rooms, splits, run, rng = start_run(parser, argv, "train_detector.py", append_log="recalibrate")
    options = bev.BevTraining(**{f.name: getattr(args, f.name) for f in fields(bev.BevTraining)})
    progress = not args.no_progress

    start = time.perf_counter()
    seeds = {"val": splits.val, "held": splits.held, **({} if args.recalibrate else {"train": splits.train})}
    data = {name: load_rooms(s, rooms, f"{name} rooms", progress) for name, s in seeds.items()}
    if args.recalibrate:
        model = BevModel.load(args.out)
        model.flips = options.flips
        post = bev.finish(model, data)
        log.info("summary %s", json.dumps(post))
        save_recalibrated(model, args.out, run, post, bev.results_text(post), "bev")
        return 0
    t_data = time.perf_counter() - start
    train = data["train"]
    log.info("rooms: %s; %d seen GT objects in the training rooms (of %d); data in %.0f s",
             {k: len(v) for k, v in data.items()}, sum(len(r.class_ids) for r in train),
             sum(len(r.gt) for r in train), t_data)

    parent = read_parent(options.init) if options.init else None
    start = time.perf_counter()
    model, history = bev.train(bev.initial_net(parent), train, data["val"], options, rng, progress)
    t_train = time.perf_counter() - start
    model.flips = options.flips
    post = bev.finish(model, data)
    steps = options.epochs * len(train)
    summary = {"train_rooms": len(train), "val_rooms": len(data["val"]), "held_rooms": len(data["held"]),
               "steps": steps, "data_s": round(t_data), "train_s": round(t_train),
               "s_per_step": round(t_train / steps, 3), **post}
    log.info("summary %s", json.dumps(summary))
    model.provenance = {"command": run.command, "train_seeds": f"{splits.train[0]}-{splits.train[-1]}",
                        "epochs": options.epochs, "held_omq": post["held"]["omq"],
                        **({"init": options.init} if options.init else {})}
    card = card_fields(run, splits, rooms, options.train_seed, post["held"], parent, options.init,
                       validation=validation_fields(post))
    log_path = run.notes / f"{args.out.stem}_train.log"
    note = bev.render_note(args.out, run, rooms, splits, options, summary, history, log_path)
    save_trained(model, args.out, run, note, "bev", card)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
