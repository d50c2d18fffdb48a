"""Train the ``geometric`` detector's cluster classifier on random rooms (never a twin layout).

The rooms are ``semmap.training.rooms``' (the active path, the Kinect-like noisy sensor, every
``--frame-step``-th frame fused with ground-truth poses; cached under ``--cache`` so reruns only retrain).
``--layout KEY=VALUE`` (repeatable) sets a field of ``RandomRoomConfig`` for the training and held-out rooms
alike, e.g. ``--layout benchbot_class_share=0.5``. The segmentation, labelling, MLP and temperature are
``semmap.training.geometric``'s. The held-out accuracy and per-class table are printed, and the weights (numpy
arrays, ``.npz``) and their card (``card.json``) are written to ``--out`` (default: the bundled model,
``semmap/data/models/geometric/``), the note (``.md``) and the training log to ``--run-dir``
(``outputs/training/``).

    python experiments/train_geometric.py                        # default seeds, writes the bundled weights
    python experiments/train_geometric.py --bench                # time segmentation (grid vs DBSCAN) on a room
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import fields

from semmap.detection.geometric import bundled_weights_path
from semmap.detection.models import write_card
from semmap.training import geometric
from semmap.training.cards import card_fields, write_note
from semmap.training.options import add_room_arguments, start_run
from semmap.training.rooms import room_map

log = logging.getLogger("train_geometric")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_room_arguments(parser, bundled_weights_path(), validation=False, seen=False)
    parser.add_argument("--label-iou", type=float, default=0.15)
    parser.add_argument("--min-points", type=int, default=30)
    parser.add_argument("--bound-percentile", type=float, default=1.0)
    parser.add_argument("--hidden", type=int, default=256)
    parser.add_argument("--layers", type=int, default=3)
    parser.add_argument("--dropout", type=float, default=0.3)
    parser.add_argument("--epochs", type=int, default=100)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--lr", type=float, default=3e-3)
    parser.add_argument("--weight-decay", type=float, default=1e-2)
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--bench", action="store_true", help="only time the segmentation on the first room")
    parser.add_argument("--no-progress", action="store_true")
    args, rooms, splits, run, _ = start_run(parser, argv, "train_geometric.py")
    options = geometric.GeometricTraining(**{f.name: getattr(args, f.name)
                                             for f in fields(geometric.GeometricTraining)})
    progress = not args.no_progress
    if args.bench:
        points, colors, _ = room_map(splits.train[0], rooms)
        t = geometric.time_segmentation(points, colors, options)
        print(f"{t['points']} points, {t['after_structure']} after structure removal ({t['structure_s']:.2f} s)")
        print(f"grid components: {t['grid_components']} in {t['grid_s']:.3f} s; DBSCAN eps={t['dbscan_eps']:.3f}: "
              f"{t['dbscan_components']} in {t['dbscan_s']:.2f} s")
        print(f"full segmentation: {t['clusters']} clusters, {t['candidates']} candidates in {t['segment_s']:.2f} s")
        return 0
    start = time.perf_counter()
    train = geometric.collect(splits.train, rooms, options, "train rooms", progress)
    held = geometric.collect(splits.held, rooms, options, "held-out rooms", progress)
    arrays, summary, table = geometric.fit(train, held, rooms, options, time.perf_counter() - start)
    print(json.dumps(summary, indent=1))
    print(table)
    geometric.save_arrays(args.out, arrays)
    write_card(args.out, "geometric", **card_fields(run, splits, rooms, options.train_seed,
                                                   geometric.held_out_fields(summary),
                                                   validation={"temperature": summary["temperature"]}))
    write_note(run, args.out.stem, geometric.render_note(args.out, run, rooms, splits, options, summary, table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
