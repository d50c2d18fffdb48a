"""Fit the ``ensemble`` detector's routing (class -> member) on random validation rooms; score it on held-out ones.

    python experiments/fit_ensemble.py                       # bev + geometric, the bundled routing and its card
    python experiments/fit_ensemble.py --members bev geometric votenet --out /tmp/ensemble.json

Every member runs once on each room's budgeted map (the rooms of ``train_detector.py``: cached maps of random
layouts, never a twin). The routing starts with every class on the first member; then, class by class, each
class moves to the member that gives the higher mean validation OMQ of the combined maps, until a pass over
the classes changes nothing. A class no member reports stays where it is. The held-out rooms are scored only
at the end, for the card (``card.json`` beside ``<out>``) and the note (``outputs/training/``), beside each
member alone.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train_detector import RUN_DIR, add_room_arguments, budgeted, card_fields, load_room, start_run  # noqa: E402
from train_geometric import layout_text  # noqa: E402

from semmap.detection import ENSEMBLE_MEMBERS, DetectorConfig, make_detector  # noqa: E402
from semmap.detection.base import OBJECT_CLASSES  # noqa: E402
from semmap.detection.ensemble import bundled_weights_path, route  # noqa: E402
from semmap.detection.models import file_sha256, write_card  # noqa: E402
from semmap.evaluation.omq import score_map  # noqa: E402
from semmap.io.files import atomic_write_text  # noqa: E402

log = logging.getLogger("fit_ensemble")
MAX_PASSES = 5


def member_maps(rooms, detectors: dict, progress: bool) -> tuple[list[dict], list[float]]:
    """Each member detector's object map of each room's budgeted points, and each room's summed detection
    seconds."""
    maps, seconds = [], []
    for room in tqdm(rooms, desc="detect", unit="room", disable=not progress):
        points, colors = budgeted(room.points, room.colors)
        start = time.perf_counter()
        maps.append({m: d.detect_points(points, colors) for m, d in detectors.items()})
        seconds.append(time.perf_counter() - start)
    return maps, seconds


def mean_omq(rooms, maps: list[dict], routing: dict[str, str]) -> float:
    return float(np.mean([score_map(room.gt, route(m, routing)).omq for room, m in zip(rooms, maps)]))


def reported_classes(maps: list[dict]) -> set[str]:
    """The classes that are some object's top class in some member's map."""
    found = set()
    for room in maps:
        for objects in room.values():
            if len(objects):
                found |= set(np.asarray(OBJECT_CLASSES)[objects.label_probs[:, :len(OBJECT_CLASSES)].argmax(1)])
    return found


def fit_routing(rooms, maps: list[dict], members: list[str], progress: bool) -> tuple[dict[str, str], list[dict]]:
    """Coordinate ascent on the mean validation OMQ (module docstring); returns the routing and each move."""
    routing = {c: members[0] for c in OBJECT_CLASSES}
    best = mean_omq(rooms, maps, routing)
    moves = [{"pass": 0, "class": "", "member": members[0], "val_omq": best}]
    candidates = [c for c in OBJECT_CLASSES if c in reported_classes(maps)]
    for number in range(1, MAX_PASSES + 1):
        changed = False
        for cls in tqdm(candidates, desc=f"pass {number}", disable=not progress):
            for member in members:
                if member == routing[cls]:
                    continue
                trial = routing | {cls: member}
                omq = mean_omq(rooms, maps, trial)
                if omq > best + 1e-9:
                    routing, best, changed = trial, omq, True
                    moves.append({"pass": number, "class": cls, "member": member, "val_omq": omq})
        log.info("pass %d: validation OMQ %.4f", number, best)
        if not changed:
            break
    return routing, moves


def scores(rooms, maps: list[dict], routing: dict[str, str]) -> dict:
    per_room = [score_map(room.gt, route(m, routing)) for room, m in zip(rooms, maps)]
    return {"omq": float(np.mean([s.omq for s in per_room])), "tp": sum(s.tp for s in per_room),
            "fp": sum(s.fp for s in per_room), "fn": sum(s.fn for s in per_room)}


def render_note(args, command: str, routing: dict, moves: list[dict], held: dict, seconds: list[float],
                minutes: float) -> str:
    rows = "\n".join(f"| {name} | {s['omq']:.4f} | {s['tp']} | {s['fp']} | {s['fn']} |" for name, s in held.items())
    by_member = "\n".join(f"- {m}: {', '.join(c for c in OBJECT_CLASSES if routing[c] == m) or '(none)'}"
                          for m in args.members)
    steps = "\n".join(f"| {m['pass']} | {m['class'] or '(start: all)'} | {m['member']} | {m['val_omq']:.4f} |"
                      for m in moves)
    return f"""# `{args.out.name}`: the `ensemble` detector's routing

Made by `{command}` (`experiments/fit_ensemble.py`, {minutes:.1f} min on one thread of the 2-core CPU).
Members: {', '.join(args.members)}, each with its bundled weights. Fitted on validation rooms
{args.val_seeds[0]}-{args.val_seeds[-1]} ({len(args.val_seeds)} random rooms, layouts {layout_text(args.layout)};
never a twin), the maps of `train_detector.py` at its point budget; scored on held-out rooms
{args.held_seeds[0]}-{args.held_seeds[-1]} ({len(args.held_seeds)}) only at the end.

## Routing (class -> member)

{by_member}

## Coordinate ascent on the mean validation OMQ

| pass | class | to member | validation OMQ |
|---:|---|---|---:|
{steps}

## Held-out random rooms (ground-truth poses)

| detector | mean OMQ | TP | FP | FN |
|---|---:|---:|---:|---:|
{rows}

All members together took {np.mean(seconds):.2f} s a map on average, {np.max(seconds):.2f} s at most
(validation and held-out rooms).
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_room_arguments(parser, bundled_weights_path())
    parser.add_argument("--members", nargs="+", default=["bev", "geometric"], choices=ENSEMBLE_MEMBERS)
    parser.add_argument("--train-seed", type=int, default=0, help="seeds torch and numpy (no training here)")
    parser.add_argument("--no-progress", action="store_true")
    args, command, _, _ = start_run(parser, argv, "fit_ensemble.py")
    if len(set(args.members)) != len(args.members):
        parser.error(f"--members repeats a member: {args.members}")
    start = time.perf_counter()
    progress = not args.no_progress
    val = [load_room(s, args) for s in tqdm(args.val_seeds, desc="val rooms", disable=not progress)]
    held = [load_room(s, args) for s in tqdm(args.held_seeds, desc="held rooms", disable=not progress)]
    detectors = {m: make_detector(DetectorConfig(name=m)) for m in args.members}
    val_maps, val_seconds = member_maps(val, detectors, progress)
    held_maps, held_seconds = member_maps(held, detectors, progress)
    routing, moves = fit_routing(val, val_maps, args.members, progress)
    results = {m: scores(held, held_maps, {c: m for c in OBJECT_CLASSES}) for m in args.members}
    results["ensemble"] = scores(held, held_maps, routing)
    log.info("held-out OMQ: %s", {k: round(v["omq"], 4) for k, v in results.items()})
    doc = {"routing": routing, "members": args.members, "validation_seeds": args.val_seeds,
           "validation_omq": moves[-1]["val_omq"], "held_out_seeds": args.held_seeds,
           "held_out": results, "command": command}
    atomic_write_text(args.out, json.dumps(doc, indent=1) + "\n")
    note = render_note(args, command, routing, moves, results, val_seconds + held_seconds,
                       (time.perf_counter() - start) / 60)
    members = {m: file_sha256(type(d).bundled_weights_path()) for m, d in detectors.items()}
    write_card(args.out, "ensemble", **card_fields(args, command, results["ensemble"], prior=False, members=members,
                                                   validation={"omq": moves[-1]["val_omq"]}))
    atomic_write_text(RUN_DIR / f"{args.out.stem}.md", note)
    log.info("wrote %s and %s", args.out, RUN_DIR / f"{args.out.stem}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
