"""The command-line options the training scripts share, and the start of a run (seeds, logging, provenance).

Every learned detector is trained and scored on the same kind of rooms, so the scripts in ``experiments/``
take the same options for them (seed ranges, the room cache, the layouts, the output) and turn them into
the typed ``RoomSet``, ``Splits`` and ``Run`` the rest of ``semmap.training`` works with.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np
import torch

from semmap.sources.synthetic.random_scene import parse_room_config
from semmap.training.cards import RUN_DIR, Run, code_commit
from semmap.training.rooms import DEFAULT_CACHE, RoomSet, Splits, parse_seeds

log = logging.getLogger(__name__)

#: The default seed ranges: training, validation (calibration, thresholds, routing) and held-out rooms.
TRAIN_SEEDS, VAL_SEEDS, HELD_SEEDS = "1000-1299", "1300-1319", "5000-5014"


def add_room_arguments(parser: argparse.ArgumentParser, out: Path, validation: bool = True,
                       seen: bool = True) -> None:
    """The options of a training on random rooms: seed ranges (``validation``: with validation seeds), the
    room cache and layouts, the output file and the notes' folder (``seen``: with ``--min-gt-points``)."""
    parser.add_argument("--train-seeds", type=parse_seeds, default=parse_seeds(TRAIN_SEEDS))
    if validation:
        parser.add_argument("--val-seeds", type=parse_seeds, default=parse_seeds(VAL_SEEDS))
    parser.add_argument("--held-seeds", type=parse_seeds, default=parse_seeds(HELD_SEEDS))
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    parser.add_argument("--out", type=Path, default=out)
    parser.add_argument("--run-dir", type=Path, default=RUN_DIR, help="where the note and the training log go")
    parser.add_argument("--frame-step", type=int, default=3, help="fuse every n-th frame (rooms not cached)")
    if seen:
        parser.add_argument("--min-gt-points", type=int, default=10)
    parser.add_argument("--layout", action="append", default=[], metavar="KEY=VALUE",
                        help="a RandomRoomConfig field for the random rooms (repeatable; default: the defaults)")


def start_run(parser: argparse.ArgumentParser, argv: list[str] | None, script: str,
              append_log: str | None = None) -> tuple[argparse.Namespace, RoomSet, Splits, Run, np.random.Generator]:
    """Parse the options and start a run: refuse overlapping seed sets, log to ``<run dir>/<out>_train.log``
    (appended to when the boolean option named ``append_log`` is set: a rerun that only re-evaluates), seed
    torch and numpy from ``--train-seed`` on one thread. Returns the options, the rooms, the splits, the
    run's provenance and the numpy generator."""
    args = parser.parse_args(argv)
    try:
        splits = Splits(tuple(args.train_seeds), tuple(getattr(args, "val_seeds", ())), tuple(args.held_seeds))
        rooms = RoomSet(args.cache, args.frame_step, parse_room_config(args.layout),
                        getattr(args, "min_gt_points", None))
    except ValueError as err:
        parser.error(str(err))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.run_dir.mkdir(parents=True, exist_ok=True)
    log_path = args.run_dir / f"{args.out.stem}_train.log"
    mode = "a" if append_log and getattr(args, append_log) else "w"
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        handlers=[logging.StreamHandler(sys.stderr), logging.FileHandler(log_path, mode=mode)])
    run = Run(command_line(script, argv), code_commit(), args.run_dir)
    log.info("%s", run.command)
    torch.set_num_threads(1)
    torch.manual_seed(args.train_seed)
    return args, rooms, splits, run, np.random.default_rng(args.train_seed)


def command_line(script: str, argv: list[str] | None) -> str:
    """The command line of a run of ``experiments/<script>``, as a card and a note give it."""
    return " ".join([f"python experiments/{script}", *(argv if argv is not None else sys.argv[1:])])
