"""What makes two jobs the same job: a hash of the resolved config and of the model files its results depend on,
and the check that a run directory holds a finished run of it. Sweeps skip such jobs (``semmap.app``), and
scene change detection keeps such a visit (``semmap.scd``).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from semmap.changes import change_model_path
from semmap.detection import model_files

#: Config keys that do not change a run's results (left out of its config hash): a cached or rendered-ahead frame
#: is the frame rendered in the run's own process, so ``frame_cache.*`` is one of them.
COSMETIC = ("progress", "resume", "frame_cache")


def config_hash(cfg: DictConfig) -> str:
    """A short hash of the job's resolved config, without the keys that do not change results, and of the
    contents of the detector's weights, calibration and class counts (``semmap.detection.model_files``) and, for
    scene change detection, of the change model: retraining the bundled weights changes it, so a resumed sweep
    reruns the jobs that used the old ones."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    for key in COSMETIC:
        plain.pop(key, None)
    detector = plain.get("detector") or {}
    files = model_files(str(detector.get("name", "")), str(detector.get("weights") or ""),
                        str(detector.get("class_prior") or "none"), str(detector.get("mask_provider") or ""))
    task = plain.get("task") or {}
    if task.get("name") == "scd":   # scene change detection's states come from its change model too
        files = [*files, change_model_path(str((task.get("changes") or {}).get("model") or ""))]
    if files:
        plain["_model_files"] = {str(f): file_digest(f) for f in files}
    return hashlib.sha256(json.dumps(plain, sort_keys=True, default=str).encode()).hexdigest()[:16]


def file_digest(path: Path) -> str:
    """The sha256 of a file's contents, or ``missing`` (the job then fails naming the file)."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "missing"


def finished(out: Path, metrics_name: str, digest: str) -> dict[str, Any] | None:
    """The metrics of a finished run of the same config in ``out``, or None."""
    try:
        metrics = json.loads((out / metrics_name).read_text())
    except (OSError, ValueError):
        return None
    if isinstance(metrics, dict) and metrics.get("status") == "ok" and metrics.get("config_hash") == digest:
        return metrics
    return None
