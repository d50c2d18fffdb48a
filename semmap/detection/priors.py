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
its own class counts. The training prior is counted once from the training layouts
(``experiments/count_training_classes.py`` writes ``semmap/data/weights/training_class_counts.json``;
a test recounts it) for the detectors trained on those layouts (``COUNTED_DETECTORS``); lift2d's calibration
and votenet were fitted on version 2 rooms, which drew every class equally often, so theirs is taken as flat.
Both priors are smoothed by ``SMOOTHING`` objects per class, so no class is ruled out.
"""

from __future__ import annotations

import json
from collections import Counter
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from semmap.detection.base import CLASS_PRIORS, OBJECT_CLASSES

#: Pseudo-count added to every class of both priors.
SMOOTHING = 0.5
#: The random layout seeds the bundled ``geometric`` and ``bev`` weights were trained on.
TRAINING_SEEDS = range(1000, 1300)
#: The detectors whose bundled weights were trained on the counted layouts (``TRAINING_SEEDS``, current version).
COUNTED_DETECTORS = ("geometric", "bev")


def training_counts_path() -> Path:
    """``semmap/data/weights/training_class_counts.json``: the class counts of the training layouts."""
    return Path(str(resources.files("semmap") / "data" / "weights" / "training_class_counts.json"))


def count_training_classes(seeds=TRAINING_SEEDS) -> dict[str, int]:
    """Objects per class in the random layouts of ``seeds`` (the layouts only: nothing is rendered)."""
    from semmap.sources.synthetic.random_scene import random_ground_truth

    counts: Counter[str] = Counter()
    for seed in seeds:
        counts.update(random_ground_truth(seed).classes)
    return {name: int(counts[name]) for name in OBJECT_CLASSES}


def _normalised(counts: dict[str, int] | Counter) -> np.ndarray:
    prior = np.array([counts.get(name, 0) for name in OBJECT_CLASSES], float) + SMOOTHING
    return prior / prior.sum()


@lru_cache(maxsize=1)
def training_prior() -> np.ndarray:
    """The class prior (over ``OBJECT_CLASSES``) of the training layouts, from the bundled counts."""
    data = json.loads(training_counts_path().read_text())
    return _normalised(data["counts"])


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


def source_prior(detector: str) -> np.ndarray:
    """The class prior ``detector``'s bundled model was fitted under: the counted training layouts for
    ``COUNTED_DETECTORS``, flat for the others (fitted on version 2 rooms, every class drawn equally often)."""
    if detector in COUNTED_DETECTORS:
        return training_prior()
    return np.full(len(OBJECT_CLASSES), 1.0 / len(OBJECT_CLASSES))


def apply_class_prior(probs: np.ndarray, name: str, detector: str, exclude: str = "") -> np.ndarray:
    """``probs`` of ``detector`` under the class prior ``name`` (``CLASS_PRIORS``); ``none`` returns them as
    they are."""
    if name == "none":
        return probs
    if name == "benchbot":
        return shift_prior(probs, benchbot_prior(exclude), source_prior(detector))
    raise ValueError(f"detector.class_prior must be one of {CLASS_PRIORS}, got {name!r}")
