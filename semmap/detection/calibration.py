"""Calibrated label probabilities: how much an object's class scores should be believed.

A fused object's raw scores (the mean over its segments of each segment's class scores) say which class
it is, not how likely it is to be a real object of that class: a one-frame fragment and an object seen in
forty frames both score 1.0. OMQ charges a false positive its highest class probability and rewards a true
positive with the probability of its true class, so over-confidence on doubtful objects costs directly.

The calibration maps raw scores ``s`` (over the 30 classes) and an object's support ``n`` (frames that saw
it) to ``p(class k) = p_object * q_k`` and ``p(background) = 1 - p_object``, with
``q = softmax(log s / temperature)`` and ``p_object = sigmoid(bias + w_support * log n + w_top * max(q))``.
Its four numbers are fitted by maximum likelihood (scipy's L-BFGS) on objects detected in held-out random
rooms, each labelled as OMQ's assignment sees it: the class of the ground-truth object it is matched to, or
background for a false positive (``experiments/calibrate_detector.py``). Temperature scaling alone (Guo et al., 2017) cannot move mass to
background; the extra logistic term on support and top share is Platt scaling on two features.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from semmap.detection.base import DEFAULT_MASK_PROVIDER, temper
from semmap.detection.models import bundled_file, card_path
from semmap.io.files import read_numbers, write_numbers


@dataclass(frozen=True)
class Calibration:
    """The fitted map from raw class scores and support to probabilities (see the module docstring)."""

    bias: float = 0.0
    w_support: float = 0.0
    w_top: float = 0.0
    temperature: float = 1.0

    def apply(self, scores: np.ndarray, support: np.ndarray) -> np.ndarray:
        """Calibrated probabilities (N, 30) whose rows sum to ``p_object`` (the rest is background)."""
        scores = np.asarray(scores, float)
        if not len(scores):
            return scores.reshape(0, scores.shape[-1] if scores.ndim == 2 else 30)
        mass = scores.sum(1, keepdims=True)
        q = temper(scores / np.where(mass > 0, mass, 1.0), self.temperature)
        logit = self.bias + self.w_support * np.log(np.maximum(support, 1.0)) + self.w_top * q.max(1)
        return q * (1.0 / (1.0 + np.exp(-logit)))[:, None]

    def save(self, path: str | Path, **provenance) -> None:
        """Write the four numbers (and how they were fitted) as JSON."""
        write_numbers(path, asdict(self), **provenance)

    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        """Read a calibration written by ``save``; InputError naming the file and field when it is not one."""
        return cls(**read_numbers(path, ("bias", "w_support", "w_top", "temperature"), "a calibration"))


def calibration_name(detector: str, mask_provider: str = "") -> str:
    """The name of the calibration model fitted for ``detector`` on ``mask_provider``'s masks
    (``semmap/data/models/<name>/``): ``<detector>_calibration`` for the default provider (or none given),
    ``<detector>_<provider>_calibration`` for another, since a learned segmenter's masks are wrong in other ways
    than the degraded renderer's and its objects need their own calibration."""
    if not mask_provider or mask_provider == DEFAULT_MASK_PROVIDER:
        return f"{detector}_calibration"
    return f"{detector}_{mask_provider}_calibration"


def calibration_model(detector: str, mask_provider: str = "") -> str:
    """The bundled calibration model ``detector`` uses with ``mask_provider``: the one fitted on that provider's
    masks where one is committed, else the default provider's (a provider without a fit of its own, such as
    ``tum_yolo``, is calibrated as the degraded renderer's masks are)."""
    name = calibration_name(detector, mask_provider)
    return name if card_path(name).is_file() else calibration_name(detector)


def bundled_calibration_path(detector: str, mask_provider: str = "") -> Path | None:
    """Where the committed calibration ``detector`` uses with ``mask_provider`` lives (None: it has none)."""
    name = calibration_model(detector, mask_provider)
    return bundled_file(name) if card_path(name).is_file() else None


def bundled_calibration(detector: str, mask_provider: str = "") -> Calibration | None:
    """The committed calibration ``detector`` uses with ``mask_provider``, if it has one."""
    path = bundled_calibration_path(detector, mask_provider)
    return Calibration.load(path) if path else None


def fit(scores: np.ndarray, support: np.ndarray, targets: np.ndarray) -> tuple[Calibration, float, float]:
    """Fit a calibration to objects' raw scores, support and target class (index, or -1 for background).

    Returns it with the mean negative log-likelihood per object before (raw scores as probabilities, no
    background mass, floored at 1e-6) and after.
    """
    scores, support, targets = np.asarray(scores, float), np.asarray(support, float), np.asarray(targets, int)

    def nll(cal: Calibration) -> float:
        probs = cal.apply(scores, support)
        p = np.where(targets >= 0, probs[np.arange(len(targets)), np.maximum(targets, 0)], 1.0 - probs.sum(1))
        return float(-np.mean(np.log(np.clip(p, 1e-6, 1.0))))

    def objective(x: np.ndarray) -> float:
        return nll(Calibration(x[0], x[1], x[2], float(np.exp(x[3]))))

    result = minimize(objective, np.array([2.0, 0.0, 0.0, 0.0]), method="L-BFGS-B",
                      bounds=[(-20, 20), (-10, 10), (-20, 20), (np.log(0.05), np.log(20.0))])
    fitted = Calibration(*map(float, result.x[:3]), temperature=float(np.exp(result.x[3])))
    raw = Calibration(bias=20.0)  # p_object ~ 1: the raw scores taken at their word
    return fitted, nll(raw), nll(fitted)
