"""The bundled models and their cards: ``semmap/data/models/<name>/`` holds a model's file and ``card.json``.

A card says where the model came from, so that one command remakes it: the sha256 of its file, its parent's
(the weights it was trained on from; null when it was trained from scratch, with ``parent_source`` the git
object the parent is read from), the training data (random rooms: layout version and settings, seed ranges),
the seeds, the command (repository-relative paths only), the held-out metrics with the commit they were
measured at, and the class prior it was fitted under (``semmap.detection.priors`` reads it from here). A card
whose command the current code can no longer reproduce it with (its training data is of a layout version the
random rooms no longer give) says so in ``reproduce``: the command at its commit, the path it wrote the file
to there, and why (``REPRODUCE_FIELDS``). The
training scripts write a card beside every file they make (``write_card``); ``tests/detection/
test_detection_models.py`` checks every bundled card against its file.

This module imports no detector, so that the priors, the base class and every detector may import it.
"""

from __future__ import annotations

import hashlib
import json
import logging
from importlib import resources
from pathlib import Path

log = logging.getLogger(__name__)

#: The file name of a model's card, in the folder of its file.
CARD = "card.json"
#: The fields every card holds (null where a fact is not known; the card's ``notes`` say why).
REQUIRED_FIELDS = ("name", "file", "sha256", "parent", "parent_source", "commit", "training_data", "seeds",
                   "command", "held_out", "class_prior")
#: The fields of a card's ``reproduce``, for a model the current code no longer remakes: ``command`` is
#: ``git checkout <commit> && <the card's command>``, ``writes`` the repository path the file was written to at
#: that commit, ``why`` what changed since.
REPRODUCE_FIELDS = ("command", "writes", "why")
#: The bundled models, one folder each under ``semmap/data/models``.
BUNDLED = ("bev", "geometric", "votenet", "ensemble", "lift2d_calibration", "lift2d_learned_calibration", "segmenter",
           "change_model")


def models_root() -> Path:
    """``semmap/data/models``: one folder per bundled model."""
    return Path(str(resources.files("semmap") / "data" / "models"))


def model_dir(name: str) -> Path:
    """The folder of bundled model ``name``."""
    return models_root() / name


def card_path(name: str) -> Path:
    """The card of bundled model ``name``."""
    return model_dir(name) / CARD


def load_card(name: str) -> dict:
    """The card of bundled model ``name``."""
    return json.loads(card_path(name).read_text())


def bundled_file(name: str) -> Path:
    """The file of bundled model ``name`` (its card's ``file``, in its folder)."""
    return model_dir(name) / load_card(name)["file"]


def card_beside(path: str | Path) -> dict | None:
    """The card in the folder of the model file ``path`` that describes that file, or None."""
    path = Path(path)
    card = path.parent / CARD
    if not card.is_file():
        return None
    doc = json.loads(card.read_text())
    return doc if doc.get("file") == path.name else None


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def save_weights(state: dict, path: str | Path) -> None:
    """A model's ``state`` saved by ``torch.save`` under a temporary name and renamed into place, so that a reader
    never finds half a file."""
    import torch   # only where weights are saved: importing this module must not load PyTorch

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def loaded_net(net, state: dict, expected: dict, model: str, command: str):
    """``net`` with the weights of a saved ``state``, in eval mode, after checking that the state was made with the
    ``expected`` constants (a ValueError naming the first that differs and ``command``, which retrains them);
    half-precision weights are widened to float32."""
    for key, value in expected.items():
        if state.get(key) != value:
            raise ValueError(f"{model} weights were made with another {key}; retrain them ({command})")
    net.load_state_dict({k: (v.float() if v.is_floating_point() else v) for k, v in state["weights"].items()})
    net.eval()
    return net


def write_card(path: str | Path, name: str, **fields) -> Path:
    """Write the card of the model file ``path`` (named ``name``) beside it: ``fields`` hold the rest of
    ``REQUIRED_FIELDS`` (and any others, such as ``notes``); the file's name and sha256 are taken from it."""
    from semmap.io.files import atomic_write_text

    path = Path(path)
    doc = {"name": name, "file": path.name, "sha256": file_sha256(path), **fields}
    missing = [key for key in REQUIRED_FIELDS if key not in doc]
    if missing:
        raise ValueError(f"a model card needs {missing}")
    out = path.parent / CARD
    atomic_write_text(out, json.dumps(doc, indent=1) + "\n")
    log.info("wrote %s", out)
    return out
