"""The Hydra application behind ``semmap run``: compose ``conf/config.yaml``, run the pipeline in the run dir.

Hydra owns the command line here (overrides, ``-m`` sweeps, ``--cfg job``), writes the composed config to the
run directory's ``.hydra/``, and names the run directory (``hydra.run.dir`` / ``hydra.sweep.dir``).

Sweeps are fault tolerant and resumable: a job that fails writes ``failure.json`` (error and traceback) into
its directory and the sweep goes on; a job whose directory already holds a finished ``metrics.json`` for
the same config is skipped (``resume=false`` reruns it), so re-running a sweep into the same
``hydra.sweep.dir`` only runs what did not finish.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
import traceback
from pathlib import Path
from typing import Any

# Sweep workers share the cores: one OpenMP thread each (Open3D, BLAS) unless the user says otherwise.
# This must be set before open3d is imported, so it happens at import time of the app.
if any(arg in ("-m", "--multirun") for arg in sys.argv[1:]):
    os.environ.setdefault("OMP_NUM_THREADS", "1")

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from hydra.types import RunMode  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from semmap.config import config_dir, to_schema  # noqa: E402
from semmap.errors import InputError  # noqa: E402
from semmap.io.files import atomic_write_text  # noqa: E402
from semmap.pipeline import PipelineConfig, run  # noqa: E402

log = logging.getLogger("semmap")

FAILURE = "failure.json"
#: Config keys that do not change a run's results (left out of its config hash).
_COSMETIC = ("progress", "resume")


def config_hash(cfg: DictConfig) -> str:
    """A short hash of the job's resolved config, without the keys that do not change results."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    for key in _COSMETIC:
        plain.pop(key, None)
    return hashlib.sha256(json.dumps(plain, sort_keys=True, default=str).encode()).hexdigest()[:16]


def finished(out: Path, metrics_name: str, digest: str) -> dict[str, Any] | None:
    """The metrics of a finished run of the same config in ``out``, or None."""
    try:
        metrics = json.loads((out / metrics_name).read_text())
    except (OSError, ValueError):
        return None
    if isinstance(metrics, dict) and metrics.get("status") == "ok" and metrics.get("config_hash") == digest:
        return metrics
    return None


def run_job(cfg: DictConfig, out_dir: str | Path) -> dict[str, Any] | None:
    """One job: skip it if finished, else run it; a failure is written to ``failure.json`` and re-raised."""
    out = Path(out_dir)
    digest = config_hash(cfg)
    schema = to_schema(cfg, PipelineConfig)
    if cfg.get("resume", True):
        done = finished(out, schema.output.metrics, digest)
        if done is not None:
            log.info("%s already holds a finished run of this config; skipping it (resume=false reruns)", out)
            return done
    (out / FAILURE).unlink(missing_ok=True)
    try:
        return run(schema, out, extra={"config_hash": digest})
    except BaseException as err:
        atomic_write_text(out / FAILURE, json.dumps({
            "status": "failed", "type": type(err).__name__, "error": str(err),
            "traceback": traceback.format_exc()}, indent=2))
        raise


@hydra.main(config_path=str(config_dir()), config_name="config", version_base="1.3")
def _main(cfg: DictConfig) -> dict | None:
    hydra_cfg = HydraConfig.get()
    out_dir = hydra_cfg.runtime.output_dir
    try:
        return run_job(cfg, out_dir)
    except Exception as err:
        if isinstance(err, InputError):
            log.error("%s", err)
            sys.stderr.write(f"semmap run: error: {err}\n")
        else:
            log.exception("job %s failed", out_dir)
        if hydra_cfg.mode == RunMode.RUN:
            if isinstance(err, InputError):
                raise SystemExit(2) from None
            raise
        log.error("job %s failed (%s: %s); see %s; the sweep goes on", out_dir, type(err).__name__, err,
                  Path(out_dir) / FAILURE)
        return None


def launch(overrides: list[str], out_dir: str | Path, multirun: bool = False, check: bool = True,
           capture: bool = True) -> subprocess.CompletedProcess:
    """Run ``semmap run [-m] OVERRIDES`` into ``out_dir`` in a subprocess, as a user would from the shell.

    For notebooks and scripts: Hydra keeps global state and reconfigures logging, so a subprocess leaves
    the caller untouched. ``out_dir`` is the run directory (or, with ``multirun``, the sweep directory);
    ``capture=False`` lets the job's progress and logs through to the caller's terminal.
    """
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    cmd = [sys.executable, "-m", "semmap.cli", "run", *(["-m"] if multirun else []), *overrides,
           f"{key}={Path(out_dir).resolve()}"]
    log.info("launching: %s", " ".join(cmd))
    return subprocess.run(cmd, check=check, capture_output=capture, text=True)


def main(argv: list[str]) -> int:
    """Run ``semmap run ARGS`` (Hydra overrides and flags)."""
    sys.argv = ["semmap run", *argv]
    _main()
    return 0
