"""The ``ensemble`` detector's routing (class -> member, ``semmap.detection.ensemble``), fitted on random rooms.

Every member runs once on each room's budgeted map (``member_maps``); the routing is then searched on those
maps alone. It starts with every class on the first member; then, class by class, each class moves to the
member that gives the higher mean validation OMQ of the combined maps, until a pass over the classes changes
nothing (at most ``MAX_PASSES``). A class no member reports stays where it is: moving it changes nothing
OMQ can see. The held-out rooms are scored only at the end, beside each member alone.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from semmap.detection.base import OBJECT_CLASSES
from semmap.detection.ensemble import route
from semmap.evaluation.omq import score_map
from semmap.training.cards import Run
from semmap.training.rooms import Room, RoomSet, Splits, budgeted, layout_text

log = logging.getLogger(__name__)

#: Passes of the coordinate ascent over the classes, at most.
MAX_PASSES = 5


def member_maps(rooms: list[Room], detectors: dict, progress: bool = True) -> tuple[list[dict], list[float]]:
    """Each member detector's object map of each room's budgeted points, and each room's summed detection
    seconds."""
    maps, seconds = [], []
    for room in tqdm(rooms, desc="detect", unit="room", disable=not progress):
        points, colors = budgeted(room.points, room.colors)
        start = time.perf_counter()
        maps.append({m: d.detect_points(points, colors) for m, d in detectors.items()})
        seconds.append(time.perf_counter() - start)
    return maps, seconds


def mean_omq(rooms: list[Room], maps: list[dict], routing: dict[str, str]) -> float:
    """Mean OMQ of the rooms' member maps combined by ``routing``."""
    return float(np.mean([score_map(room.gt, route(m, routing)).omq for room, m in zip(rooms, maps)]))


def reported_classes(maps: list[dict]) -> set[str]:
    """The classes that are some object's top class in some member's map."""
    found = set()
    for room in maps:
        for objects in room.values():
            if len(objects):
                found |= set(np.asarray(OBJECT_CLASSES)[objects.label_probs[:, :len(OBJECT_CLASSES)].argmax(1)])
    return found


def fit_routing(rooms: list[Room], maps: list[dict], members: list[str],
                progress: bool = True) -> tuple[dict[str, str], list[dict]]:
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


def scores(rooms: list[Room], maps: list[dict], routing: dict[str, str]) -> dict:
    """Mean OMQ and summed TP/FP/FN of the rooms' member maps combined by ``routing``."""
    per_room = [score_map(room.gt, route(m, routing)) for room, m in zip(rooms, maps)]
    return {"omq": float(np.mean([s.omq for s in per_room])), "tp": sum(s.tp for s in per_room),
            "fp": sum(s.fp for s in per_room), "fn": sum(s.fn for s in per_room)}


def render_note(out: Path, run: Run, rooms: RoomSet, splits: Splits, members: list[str], routing: dict,
                moves: list[dict], held: dict, seconds: list[float], minutes: float) -> str:
    """The ``.md`` note of a fit: the routing at ``out``, how it was found and its held-out scores ``held``."""
    rows = "\n".join(f"| {name} | {s['omq']:.4f} | {s['tp']} | {s['fp']} | {s['fn']} |" for name, s in held.items())
    by_member = "\n".join(f"- {m}: {', '.join(c for c in OBJECT_CLASSES if routing[c] == m) or '(none)'}"
                          for m in members)
    steps = "\n".join(f"| {m['pass']} | {m['class'] or '(start: all)'} | {m['member']} | {m['val_omq']:.4f} |"
                      for m in moves)
    return f"""# `{out.name}`: the `ensemble` detector's routing

Made by `{run.command}` (`experiments/fit_ensemble.py`, {minutes:.1f} min on one thread of the 2-core CPU).
Members: {', '.join(members)}, each with its bundled weights. Fitted on validation rooms
{splits.val[0]}-{splits.val[-1]} ({len(splits.val)} random rooms, layouts {layout_text(rooms.layout)};
never a twin), the maps of `semmap.training.rooms` at its point budget; scored on held-out rooms
{splits.held[0]}-{splits.held[-1]} ({len(splits.held)}) only at the end.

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
