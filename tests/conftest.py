"""Shared fixtures: the reference OMQ and SCD vectors and small builders for maps."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from semmap.io.benchbot import DEFAULT_CLASS_LIST

DATA = Path(__file__).parent / "data"
VECTORS = sorted((DATA / "omq_vectors").glob("*.json"))
SCD_VECTORS = sorted((DATA / "scd_vectors").glob("*.json"))


def load_vector(name: str, folder: str = "omq_vectors") -> dict:
    """One reference case by file stem (``folder="scd_vectors"``: a scene change detection case)."""
    return json.loads((DATA / folder / f"{name}.json").read_text())


def one_hot(cls: str, p: float = 1.0) -> list[float]:
    """A label_probs list over the default class list with ``p`` on ``cls``."""
    probs = [0.0] * len(DEFAULT_CLASS_LIST)
    probs[DEFAULT_CLASS_LIST.index(cls)] = p
    return probs


def results_doc(objects: list[dict], env=("miniroom", 1), class_list=DEFAULT_CLASS_LIST) -> dict:
    """A minimal valid results document."""
    return {
        "task_details": {"name": "semantic_slam:passive:ground_truth", "results_format": "object_map"},
        "environment_details": [{"name": env[0], "variant": env[1]}],
        "results": {"class_list": list(class_list), "objects": objects},
    }


def scd_results_doc(objects: list[dict], envs=(("testroom", 1), ("testroom", 2)), class_list=DEFAULT_CLASS_LIST,
                    state_list=("added", "removed", "unchanged")) -> dict:
    """A minimal valid scene change detection (``object_map_with_states``) results document."""
    return {
        "task_details": {"name": "scd:passive:ground_truth", "results_format": "object_map_with_states"},
        "environment_details": [{"name": name, "variant": variant} for name, variant in envs],
        "results": {"class_list": list(class_list), "state_list": list(state_list), "objects": objects},
    }


def gt_doc(objects: list[dict], env=("testroom", 1), synonyms=None) -> dict:
    """A minimal valid ground-truth document."""
    gt = {"class_list": list(DEFAULT_CLASS_LIST), "objects": objects}
    gt["synonyms"] = {} if synonyms is None else synonyms
    return {"environment": {"name": env[0], "variant": env[1]}, "format": {"name": "object_map_ground_truth"},
            "ground_truth": gt}


def pytest_configure(config) -> None:
    """`make test` runs two pytest-xdist workers on the two cores: each runs OpenMP (open3d, small_gicp, torch) on
    one thread, as a sweep's jobs do, so that two pools of spinning threads do not contend for the cores. A test
    that is about thread counts sets them itself."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
