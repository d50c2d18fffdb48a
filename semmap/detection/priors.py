"""Class priors: correcting a detector's probabilities for how often each class occurs where it is used.

The learned detectors and lift2d's calibration were fitted on random rooms
(``semmap.sources.synthetic.random_scene``). Up to version 3 every class was about equally common there (0.3-0.9
objects per room each); version 4 draws half of its classes from BenchBot's frequencies. BenchBot's scenes are
far from flat: in its ten develop ground truths chairs, bowls, potted plants, books, tables, cups and bottles
are 73 % of the objects, and cakes, wine glasses, ovens, microwaves, forks,
knives and cell phones never occur. A classifier's posterior carries the prior of its training set, so under
a different prior the Bayes-optimal posterior is the old one times the ratio of the new prior to the old,
renormalised (label shift; Saerens, Latinne and Decaestecker, Neural Computation 2002). ``shift_prior`` does
that to each object's class distribution and keeps its total mass, so the background share is unchanged.

``detector.class_prior=benchbot`` takes the new prior from the bundled BenchBot ground truths, leaving out
the environment being mapped (``exclude``; the pipeline passes the run's own), so a twin's score never uses
its own class counts. The prior a model was fitted under is read from its card (``semmap.detection.models``):
``{"kind": "counts", ...}`` with the class counts of its training layouts (the training scripts count them; a
test recounts them), or ``{"kind": "flat"}`` where every class was drawn equally often. A detector's weights
given by ``detector.weights`` take the card beside them, or the bundled model's where they have none. Both
priors are smoothed by ``SMOOTHING`` objects per class, so no class is ruled out.
"""

from __future__ import annotations

import logging
from collections import Counter
from functools import lru_cache
from pathlib import Path

import numpy as np

from semmap.detection.classes import OBJECT_CLASSES
from semmap.detection.models import CARD, card_beside, card_path, load_card

log = logging.getLogger(__name__)

#: ``detector.class_prior`` values.
CLASS_PRIORS = ("none", "benchbot")

#: Pseudo-count added to every class of both priors.
SMOOTHING = 0.5
#: The kinds of a card's ``class_prior``: ``counts``, the class counts of the training layouts; ``flat``, every
#: class equally often.
FITTED_PRIORS = ("counts", "flat")
#: The prior of a detector whose probabilities no model fitted (oracle, none).
FLAT = {"kind": "flat"}


def prior_card(model: str, weights: str | Path = "") -> tuple[Path, dict]:
    """The card (its path and contents) that states the prior of bundled model ``model``, or of the weights
    ``weights`` that stand in for it: the card beside them, else the bundled model's."""
    if weights:
        card = card_beside(weights)
        if card is not None:
            return Path(weights).parent / CARD, card
        log.info("no card beside %s: taking the class prior of the bundled %s", weights, model)
    return card_path(model), load_card(model)


def fitted_prior(model: str, weights: str | Path = "") -> dict | None:
    """The class prior (a card's ``class_prior``) that bundled model ``model``, or the weights ``weights`` in
    its place, was fitted under."""
    return prior_card(model, weights)[1]["class_prior"]


def _normalised(counts: dict[str, int] | Counter) -> np.ndarray:
    prior = np.array([counts.get(name, 0) for name in OBJECT_CLASSES], float) + SMOOTHING
    return prior / prior.sum()


@lru_cache(maxsize=16)
def benchbot_prior(exclude: str = "") -> np.ndarray:
    """The class prior of the bundled BenchBot ground truths, without the environment ``exclude``
    (``name:variant``, e.g. ``miniroom:1``; empty: all of them)."""
    from semmap.io.benchbot import bundled_class_counts

    return _normalised(bundled_class_counts(exclude))


def shift_prior(probs: np.ndarray, target: np.ndarray, source: np.ndarray) -> np.ndarray:
    """Class probabilities (N, 30) moved from the ``source`` prior to the ``target`` one, each row keeping its
    total mass (the rest is background)."""
    probs = np.asarray(probs, float)
    mass = probs.sum(1, keepdims=True)
    weighted = probs * (np.asarray(target, float) / np.asarray(source, float))
    total = weighted.sum(1, keepdims=True)
    return np.where(total > 0, weighted / np.where(total > 0, total, 1.0) * mass, 0.0)


def source_prior(fitted: dict | None) -> np.ndarray:
    """The class prior (over ``OBJECT_CLASSES``) of a card's ``class_prior`` (``FITTED_PRIORS``)."""
    kind = fitted.get("kind") if isinstance(fitted, dict) else None
    if kind == "counts":
        return _normalised(fitted["counts"])
    if kind == "flat":
        return np.full(len(OBJECT_CLASSES), 1.0 / len(OBJECT_CLASSES))
    raise ValueError(f"a model's class prior must be of a kind in {FITTED_PRIORS}, got {fitted!r}")


def apply_class_prior(probs: np.ndarray, name: str, fitted: dict | None, exclude: str = "") -> np.ndarray:
    """``probs`` of a model fitted under the prior ``fitted`` (a card's ``class_prior``) moved to the class
    prior ``name`` (``CLASS_PRIORS``); ``none`` returns them as they are."""
    if name == "none":
        return probs
    if name == "benchbot":
        return shift_prior(probs, benchbot_prior(exclude), source_prior(fitted))
    raise ValueError(f"detector.class_prior must be one of {CLASS_PRIORS}, got {name!r}")
