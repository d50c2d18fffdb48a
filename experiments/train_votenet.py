"""Train the learned point detector ``votenet`` on random rooms (never a twin layout).

The data are ``bev``'s (``semmap.training.rooms``: the cached random-room maps with their layouts' ground
truth, unseen GT objects left out of the targets), the same seed ranges (``--train-seeds`` for the network,
``--val-seeds`` for the calibration and the objectness threshold, ``--held-seeds`` only to report) and its
augmentation (``semmap.training.augment``). The loss, the schedule (a one-cycle over the larger of the share
of ``--epochs`` steps done and the share of ``--minutes`` spent, so a run on a shared machine ends in time)
and the choice of calibration and threshold are ``semmap.training.votenet``'s. ``--recalibrate`` redoes only
the calibration, threshold and evaluation of the weights at ``--out``, and adds its results to their note.
The held-out rooms are scored with OMQ as ``detect`` runs, ``--twins`` (default ``miniroom_1``) are rendered,
fused with ground-truth poses and scored for reference only, and the weights and their card (``card.json``) go
to ``--out`` (default: the bundled model, ``semmap/data/models/votenet/``), the note (``.md``) and the
training log to ``--run-dir`` (``outputs/training/``).

    python experiments/train_votenet.py                                   # the bundled weights (a long CPU run)
    python experiments/train_votenet.py --recalibrate                     # calibration and threshold only
    python experiments/train_votenet.py --epochs 2 --out /tmp/votenet.pt --twins ""   # a smoke run
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import fields

from tqdm import tqdm

from semmap.detection.votenet import VoteNet, VoteNetModel, bundled_weights_path
from semmap.training import votenet
from semmap.training.cards import card_fields, save_recalibrated, save_trained, validation_fields
from semmap.training.options import add_room_arguments, start_run
from semmap.training.rooms import load_rooms

log = logging.getLogger("train_votenet")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_room_arguments(parser, bundled_weights_path())
    parser.add_argument("--epochs", type=int, default=36, help="passes over the training rooms (at most)")
    parser.add_argument("--minutes", type=float, default=34.0, help="training time at most (0: no limit)")
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--weight-decay", type=float, default=1e-4)
    parser.add_argument("--size-weight", type=float, default=0.5)
    parser.add_argument("--sem-weight", type=float, default=0.5)
    parser.add_argument("--keep-min", type=float, default=0.3, help="smallest share of points kept per step")
    parser.add_argument("--eval-every", type=int, default=4, help="epochs between validation OMQs")
    parser.add_argument("--twins", default="miniroom_1", help="comma-separated twins scored at the end (reference)")
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--recalibrate", action="store_true",
                        help="no training: redo calibration, threshold and evaluation of the weights at --out")
    parser.add_argument("--no-progress", action="store_true")
    args, rooms, splits, run, rng = start_run(parser, argv, "train_votenet.py", append_log="recalibrate")
    options = votenet.VoteNetTraining(**{f.name: getattr(args, f.name) for f in fields(votenet.VoteNetTraining)})
    progress = not args.no_progress
    twins = [name for name in args.twins.split(",") if name]

    start = time.perf_counter()
    seeds = {"val": splits.val, "held": splits.held, **({} if args.recalibrate else {"train": splits.train})}
    data = {name: load_rooms(s, rooms, f"{name} rooms", progress) for name, s in seeds.items()}
    if args.recalibrate:
        model = VoteNetModel.load(args.out)
        post = votenet.finish(model, data, twins, progress)
        log.info("summary %s", json.dumps(post))
        save_recalibrated(model, args.out, run, post, votenet.labels_and_results(post), "votenet")
        return 0
    train = [votenet.without_structure(room) for room in tqdm(data["train"], desc="structure", disable=not progress)]
    t_data = time.perf_counter() - start
    log.info("rooms: %s; %d seen GT objects in the training rooms (of %d); data in %.0f s",
             {k: len(v) for k, v in data.items()}, sum(len(r.class_ids) for r, _ in train),
             sum(len(r.gt) for r, _ in train), t_data)

    start = time.perf_counter()
    model, history, steps = votenet.train(VoteNet(), train, data["val"], options, rng, progress)
    t_train = time.perf_counter() - start
    post = votenet.finish(model, data, twins, progress)
    summary = {"train_rooms": len(train), "steps": steps, "planned_steps": options.epochs * len(train),
               "epochs_run": len(history), "data_s": round(t_data), "train_s": round(t_train),
               "s_per_step": round(t_train / steps, 3), **post}
    log.info("summary %s", json.dumps(summary))
    model.provenance = {"command": run.command, "train_seeds": f"{splits.train[0]}-{splits.train[-1]}",
                        "steps": steps, "held_omq": post["held"]["omq"]}
    card = card_fields(run, splits, rooms, options.train_seed, post["held"], validation=validation_fields(post))
    log_path = run.notes / f"{args.out.stem}_train.log"
    note = votenet.render_note(args.out, run, rooms, splits, options, summary, history, log_path)
    save_trained(model, args.out, run, note, "votenet", card)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
