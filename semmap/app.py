"""The Hydra application behind ``semmap run``: compose ``conf/config.yaml``, run the pipeline in the run dir.

Hydra owns the command line here (overrides, ``-m`` sweeps, ``--cfg job``), writes the composed config to the
run directory's ``.hydra/``, and names the run directory (``hydra.run.dir`` / ``hydra.sweep.dir``).

Sweeps are fault tolerant and resumable: a job that fails writes ``failure.json`` (error and traceback) into
its directory and the sweep goes on; a job whose directory already holds a finished ``metrics.json`` for
the same config and the same detector weights (``config_hash``) is skipped (``resume=false`` reruns it), so
re-running a sweep into the same ``hydra.sweep.dir`` only runs what did not finish.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
import traceback
import uuid
from pathlib import Path
from typing import Any

# Sweep workers share the cores: one OpenMP thread each (Open3D, BLAS) unless the user says otherwise.
# This must be set before open3d is imported, so it happens at import time of the app.
if any(arg in ("-m", "--multirun") for arg in sys.argv[1:]):
    os.environ.setdefault("OMP_NUM_THREADS", "1")

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from hydra.core.utils import JobReturn  # noqa: E402
from hydra.experimental.callback import Callback  # noqa: E402
from hydra.types import RunMode  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from semmap.config import config_dir, moved_overrides, to_schema  # noqa: E402
from semmap.errors import InputError  # noqa: E402
from semmap.io.files import atomic_write_text, remove_partials  # noqa: E402
from semmap.jobs import config_hash, finished  # noqa: E402
from semmap.pipeline import PipelineConfig, run  # noqa: E402
from semmap.scd import run_scd  # noqa: E402

log = logging.getLogger("semmap")

FAILURE = "failure.json"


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
    for leftover in remove_partials(out):
        log.warning("removed %s, left by a run killed while writing it", leftover)
    log.info("job %s runs in process %d", out, os.getpid())
    try:
        task = run_scd if schema.task.name == "scd" else run
        return task(schema, out, extra={"config_hash": digest})
    except BaseException as err:
        record_failure(out, type(err).__name__, str(err), traceback.format_exc())
        raise


def record_failure(out: Path, kind: str, error: str, trace: str = "") -> None:
    """Write ``failure.json`` into the run directory ``out``: how the job failed (``semmap table`` reads it)."""
    atomic_write_text(Path(out) / FAILURE, json.dumps(
        {"status": "failed", "type": kind, "error": error, "traceback": trace}, indent=2))


class SweepProgress(Callback):
    """Progress of a sweep, logged as each job ends, and a summary when the sweep ends.

    The launchers run jobs in other processes (semmap's `processes` launcher, Ray tasks), so progress is counted
    from the sweep directory itself: the number of jobs (from the sweep's overrides, as Hydra's basic sweeper
    splits them) and a fresh id are written there when the sweep starts, and each job, as it ends, leaves a record
    under ``RECORDS/<id>/`` saying whether its folder holds ``metrics.json`` (ok) or ``failure.json``
    (failed). Only this sweep's records count: the jobs of an earlier sweep into the same directory do not.
    """

    TOTAL = ".semmap_sweep.json"
    RECORDS = ".semmap_progress"

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
        from hydra.core.override_parser.overrides_parser import OverridesParser

        params = [f"{k}={v}" for k, v in (config.hydra.sweeper.get("params") or {}).items()]
        try:
            overrides = OverridesParser.create().parse_overrides([*params, *config.hydra.overrides.task])
            total = sum(len(batch) for batch in BasicSweeper.split_arguments(overrides, None))
        except Exception as err:  # a sweeper other than the basic one: progress without a total
            log.debug("cannot count the sweep's jobs: %s", err)
            total = None
        sweep = Path(config.hydra.sweep.dir)
        sweep.mkdir(parents=True, exist_ok=True)
        atomic_write_text(sweep / self.TOTAL, json.dumps({"jobs": total, "id": uuid.uuid4().hex}))
        log.info("sweep of %s jobs into %s", total if total is not None else "?", sweep)

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs: Any) -> None:
        if HydraConfig.get().mode != RunMode.MULTIRUN:
            return
        sweep, job = Path(config.hydra.sweep.dir), Path(HydraConfig.get().runtime.output_dir)
        doc = self._total(sweep)
        sweep_id = doc.get("id")
        if sweep_id:
            metrics = job / str(OmegaConf.select(config, "output.metrics", default="metrics.json"))
            status = "failed" if (job / FAILURE).exists() else "ok" if metrics.exists() else "incomplete"
            name = hashlib.sha1(str(job.resolve()).encode()).hexdigest()[:16]
            atomic_write_text(sweep / self.RECORDS / sweep_id / name, status)
        log.info("sweep progress: %s", self._progress(sweep, doc))

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(config.hydra.sweep.dir)
        log.info("sweep finished: %s; collect it with: semmap table %s", self._progress(sweep), sweep)

    def _total(self, sweep: Path) -> dict:
        try:
            doc = json.loads((sweep / self.TOTAL).read_text())
        except (OSError, ValueError):
            return {}
        return doc if isinstance(doc, dict) else {}

    def _progress(self, sweep: Path, doc: dict | None = None) -> str:
        doc = self._total(sweep) if doc is None else doc
        total, sweep_id = doc.get("jobs"), doc.get("id")
        records = sorted((sweep / self.RECORDS / sweep_id).glob("*")) if sweep_id else []
        statuses = [p.read_text().strip() for p in records if not p.name.startswith(".")]
        ok, failed = statuses.count("ok"), statuses.count("failed")
        return f"{ok + failed} of {total if total is not None else '?'} jobs done ({ok} ok, {failed} failed)"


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
    """Run ``semmap run ARGS`` (Hydra overrides and flags); a key that has moved is an error saying where to."""
    moved = moved_overrides([a for a in argv if not a.startswith("-")], PipelineConfig)
    if moved:
        sys.stderr.write(f"semmap run: error: {'; '.join(f'{key} is {new} now' for key, new in moved)}\n")
        return 2
    sys.argv = ["semmap run", *argv]
    _main()
    return 0
