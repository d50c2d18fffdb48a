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
a test recounts it) for the detectors trained on those layouts; lift2d's calibration and votenet were fitted on
version 2 rooms, which drew every class equally often, so theirs is taken as flat. Each detector class says
which it was fitted under (``Detector.fitted_prior``, one of ``FITTED_PRIORS``) and ``finalise`` passes it here.
Both priors are smoothed by ``SMOOTHING`` objects per class, so no class is ruled out.
"""

from __future__ import annotations

import json
from collections import Counter
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from semmap.detection.classes import OBJECT_CLASSES

#: ``detector.class_prior`` values.
CLASS_PRIORS = ("none", "benchbot")

#: Pseudo-count added to every class of both priors.
SMOOTHING = 0.5
#: The random layout seeds the bundled ``geometric`` and ``bev`` weights were trained on.
TRAINING_SEEDS = range(1000, 1300)
#: The class priors a detector's bundled model may have been fitted under: ``training``, the counted training
#: layouts (``TRAINING_SEEDS`` at the current layout version); ``flat``, every class equally often.
FITTED_PRIORS = ("flat", "training")


def training_counts_path() -> Path:
    """``semmap/data/weights/training_class_counts.json``: the class counts of the training layouts."""
    return Path(str(resources.files("semmap") / "data" / "weights" / "training_class_counts.json"))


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


def source_prior(fitted: str) -> np.ndarray:
    """The class prior named by ``fitted`` (``FITTED_PRIORS``): the counted training layouts' or a flat one."""
    if fitted == "training":
        return training_prior()
    if fitted == "flat":
        return np.full(len(OBJECT_CLASSES), 1.0 / len(OBJECT_CLASSES))
    raise ValueError(f"a detector's fitted prior must be one of {FITTED_PRIORS}, got {fitted!r}")


def apply_class_prior(probs: np.ndarray, name: str, fitted: str, exclude: str = "") -> np.ndarray:
    """``probs`` of a detector fitted under the prior ``fitted`` (``FITTED_PRIORS``) moved to the class prior
    ``name`` (``CLASS_PRIORS``); ``none`` returns them as they are."""
    if name == "none":
        return probs
    if name == "benchbot":
        return shift_prior(probs, benchbot_prior(exclude), source_prior(fitted))
    raise ValueError(f"detector.class_prior must be one of {CLASS_PRIORS}, got {name!r}")
