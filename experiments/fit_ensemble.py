"""Fit the ``ensemble`` detector's routing (class -> member) on random validation rooms; score it on held-out ones.

    python experiments/fit_ensemble.py                       # the bundled routing and its card, anew
    python experiments/fit_ensemble.py --members bev geometric votenet --out /tmp/ensemble.json

Every member runs once on each room's budgeted map (the rooms of ``semmap.training.rooms``: cached maps of
random layouts, never a twin); the routing is fitted by ``semmap.training.ensemble`` (coordinate ascent on the
mean validation OMQ). The held-out rooms are scored only at the end, for the card (``card.json`` beside
``<out>``) and the note (``--run-dir``, ``outputs/training/``), beside each member alone.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

from semmap.detection import DetectorConfig, ensemble_members, make_detector
from semmap.detection.base import OBJECT_CLASSES
from semmap.detection.ensemble import bundled_weights_path, load_routing, members_of
from semmap.detection.models import file_sha256, write_card
from semmap.io.files import atomic_write_text
from semmap.training import ensemble
from semmap.training.cards import card_fields, write_note
from semmap.training.options import add_room_arguments, start_run
from semmap.training.rooms import load_rooms

log = logging.getLogger("fit_ensemble")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_room_arguments(parser, bundled_weights_path())
    candidates = ensemble_members()
    parser.add_argument("--members", nargs="+", default=list(members_of(load_routing("", candidates), candidates)),
                        choices=candidates, help="the detectors combined (default: the bundled routing's)")
    parser.add_argument("--train-seed", type=int, default=0, help="seeds torch and numpy (no training here)")
    parser.add_argument("--no-progress", action="store_true")
    args, rooms, splits, run, _ = start_run(parser, argv, "fit_ensemble.py")
    if len(set(args.members)) != len(args.members):
        parser.error(f"--members repeats a member: {args.members}")
    start = time.perf_counter()
    progress = not args.no_progress
    val = load_rooms(splits.val, rooms, "val rooms", progress)
    held = load_rooms(splits.held, rooms, "held rooms", progress)
    detectors = {m: make_detector(DetectorConfig(name=m)) for m in args.members}
    val_maps, val_seconds = ensemble.member_maps(val, detectors, progress)
    held_maps, held_seconds = ensemble.member_maps(held, detectors, progress)
    routing, moves = ensemble.fit_routing(val, val_maps, args.members, progress)
    results = {m: ensemble.scores(held, held_maps, {c: m for c in OBJECT_CLASSES}) for m in args.members}
    results["ensemble"] = ensemble.scores(held, held_maps, routing)
    log.info("held-out OMQ: %s", {k: round(v["omq"], 4) for k, v in results.items()})
    doc = {"routing": routing, "members": args.members, "validation_seeds": list(splits.val),
           "validation_omq": moves[-1]["val_omq"], "held_out_seeds": list(splits.held),
           "held_out": results, "command": run.command}
    atomic_write_text(args.out, json.dumps(doc, indent=1) + "\n")
    note = ensemble.render_note(args.out, run, rooms, splits, args.members, routing, moves, results,
                                val_seconds + held_seconds, (time.perf_counter() - start) / 60)
    members = {m: file_sha256(type(d).bundled_weights_path()) for m, d in detectors.items()}
    write_card(args.out, "ensemble", **card_fields(run, splits, rooms, args.train_seed, results["ensemble"],
                                                   prior=False, members=members,
                                                   validation={"omq": moves[-1]["val_omq"]}))
    write_note(run, args.out.stem, note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
