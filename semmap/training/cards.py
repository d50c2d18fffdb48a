"""What a training run writes beside its weights: the model card, and the note that explains the numbers.

A card (``card.json``, schema in ``semmap.detection.models``) says how the weights were made, so a bundled
model can be remade and a sweep resumed on other weights reruns: the command and the commit of the code, the
random rooms trained on (layouts and seed ranges, never a twin), the seeds, the parent weights it started
from (hashed, so no machine path leaks into it), the held-out scores and the class prior its probabilities
were fitted under (the training layouts' class counts). The note (``<weights stem>.md``) and the training log
go to the run folder (``RUN_DIR`` by default), outside the package: only weights and cards are bundled.
"""

from __future__ import annotations

import hashlib
import logging
import subprocess
from dataclasses import dataclass
from pathlib import Path

from semmap.detection.models import card_beside, write_card
from semmap.io.files import atomic_write_text
from semmap.reports import checkout_commit
from semmap.sources.synthetic.random_scene import LAYOUT_VERSION, RandomRoomConfig, class_counts
from semmap.training.rooms import RoomSet, Splits, layout_fields

log = logging.getLogger(__name__)

#: Where a run's log and note go by default (relative to the working directory).
RUN_DIR = Path("outputs/training")
#: The checkout the package is imported from: the code that trains.
CHECKOUT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Run:
    """One training run's provenance: its command line, the commit of the code and where its note goes."""

    command: str
    #: ``semmap.reports.checkout_commit`` when the run started, None outside a git checkout.
    commit: str | None
    #: The folder of the note (and the training log).
    notes: Path = RUN_DIR


def code_commit() -> str | None:
    """The commit of the checkout semmap is imported from (``+changes`` when tracked files differ), or None
    when it is not a git checkout (an installed package)."""
    try:
        return checkout_commit(CHECKOUT)
    except (OSError, subprocess.CalledProcessError):
        return None


def read_parent(spec: str) -> bytes:
    """The bytes of the weights ``spec``: a file, or a git object ``REV:PATH`` of the checkout (so a card's
    command names its parent without a machine path)."""
    if Path(spec).is_file():
        return Path(spec).read_bytes()
    result = subprocess.run(["git", "show", spec], capture_output=True, cwd=CHECKOUT)
    if result.returncode:
        raise SystemExit(f"--init {spec}: neither a file nor a git object ({result.stderr.decode().strip()})")
    return result.stdout


def counted_prior(seeds, layout: RandomRoomConfig) -> dict:
    """A card's ``class_prior`` for a model trained on the random layouts ``seeds`` (a contiguous range)."""
    return {"kind": "counts", "layout_version": LAYOUT_VERSION, "layout": layout_fields(layout),
            "seeds": [seeds[0], seeds[-1]], "counts": class_counts(seeds, layout)}


def card_fields(run: Run, splits: Splits, rooms: RoomSet, train_seed: int, held: dict | None,
                parent: bytes | None = None, parent_source: str | None = None, prior: bool = True,
                **extra) -> dict:
    """The card of weights trained on the random rooms ``rooms`` of ``splits``
    (``semmap.detection.models.REQUIRED_FIELDS`` but the name, file and hash): ``held`` the held-out scores,
    ``parent`` the bytes of the weights it started from (``parent_source`` naming them), ``prior`` whether its
    class prior is its training layouts' counts (else none); ``extra`` adds fields (``validation``)."""
    seen = {"min_gt_points": rooms.min_gt_points} if rooms.min_gt_points is not None else {}
    return {"parent": hashlib.sha256(parent).hexdigest() if parent is not None else None,
            "parent_source": parent_source if parent is not None else None, "commit": run.commit,
            "training_data": {"kind": "random_rooms", "layout_version": LAYOUT_VERSION,
                              "layout": layout_fields(rooms.layout), **splits.ranges(),
                              "frame_step": rooms.frame_step, **seen},
            "seeds": {"train_seed": train_seed}, "command": run.command,
            "held_out": {"measured_at": run.commit, **held} if held is not None else None,
            "class_prior": counted_prior(splits.train, rooms.layout) if prior else None, **extra}


def validation_fields(post: dict) -> dict:
    """A card's ``validation``: what was fitted on the validation rooms (flips, threshold, calibration, NLL)."""
    return {k: post[k] for k in ("flips", "threshold", "calibration", "val_nll_raw", "val_nll") if k in post}


def write_note(run: Run, stem: str, text: str) -> Path:
    """Write a run's note ``<stem>.md`` into its notes folder."""
    path = run.notes / f"{stem}.md"
    run.notes.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)
    log.info("wrote %s", path)
    return path


def save_trained(model, out: Path, run: Run, note: str, name: str, card: dict) -> None:
    """Write a learned detector's weights (``model.save``) to ``out`` with their ``card`` beside them, and
    its note."""
    model.save(out)
    log.info("wrote %s (%d bytes)", out, out.stat().st_size)
    write_card(out, name, **card)
    write_note(run, out.stem, note)


def save_recalibrated(model, out: Path, run: Run, post: dict, results: str, name: str) -> None:
    """Write recalibrated weights to ``out``, their card updated (the command, held-out scores and validation
    fits of the recalibration), and append a section with ``results`` to their note."""
    model.provenance = {**model.provenance, "recalibrated": run.command, "held_omq": post["held"]["omq"]}
    card = {k: v for k, v in (card_beside(out) or {}).items() if k not in ("name", "file", "sha256")}
    card.update(recalibrated={"command": run.command, "commit": run.commit}, validation=validation_fields(post),
                held_out={"measured_at": run.commit, **post["held"]})
    for key in ("parent", "parent_source", "commit", "training_data", "seeds", "command", "class_prior"):
        card.setdefault(key, None)
    note = run.notes / f"{out.stem}.md"
    before = note.read_text() if note.exists() else ""
    save_trained(model, out, run, before + f"\n## Recalibrated by `{run.command}`\n\n{results}", name, card)
