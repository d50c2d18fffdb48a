"""A Hydra launcher that runs every sweep job in its own process, so a killed job costs only itself.

Hydra's joblib launcher shares a loky worker pool between jobs: when the OOM killer or a scheduler sends one
worker SIGKILL, loky declares the whole pool broken, the jobs still queued are never run and the sweep ends
with ``TerminatedWorkerError``. Here each job gets a fresh process (``spawn`` by default), at most ``n_jobs``
at a time. A job that dies without returning (killed by a signal, or exiting early) is reported: its folder
gets ``failure.json`` naming the signal, the sweep's callbacks see it end, and the other jobs, running and
queued, go on. Re-running the sweep runs only the jobs without a finished result (``semmap.app.run_job``).

A job's process composes nothing: the parent composes each job's config (as Hydra's basic launcher does),
passes it with the Hydra context to the child through a pickle file and reads the child's ``JobReturn`` back
the same way. ``cloudpickle`` carries the task function, which ``hydra.main`` has wrapped, by value.
"""

import logging
import multiprocessing
import multiprocessing.connection
import os
import signal
import tempfile
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import cloudpickle
from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

log = logging.getLogger(__name__)

START_METHODS = ("spawn", "forkserver", "fork")


@dataclass
class _Job:
    position: int          # in this batch
    index: int             # in the sweep
    overrides: list[str]
    config: DictConfig     # the job's composed config
    result: Path           # where the child writes its JobReturn
    process: Any           # multiprocessing.Process


class ProcessesLauncher(Launcher):
    """Launch each job in a fresh process, ``n_jobs`` at a time (see the module docstring)."""

    def __init__(self, n_jobs: int = 2, start_method: str = "spawn") -> None:
        if start_method not in START_METHODS:
            raise ValueError(f"hydra.launcher.start_method must be one of {START_METHODS}, got {start_method!r}")
        self.n_jobs = n_jobs if n_jobs > 0 else (os.cpu_count() or 1)
        self.start_method = start_method
        self.config: DictConfig | None = None
        self.task_function: TaskFunction | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.task_function = task_function
        self.hydra_context = hydra_context

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        assert self.config is not None and self.hydra_context is not None and self.task_function is not None
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        log.info("launching %d jobs, %d at a time, each in its own process (%s); sweep output dir: %s",
                 len(job_overrides), self.n_jobs, self.start_method, sweep_dir)
        for i, overrides in enumerate(job_overrides):
            log.info("\t#%d : %s", initial_job_idx + i, " ".join(filter_overrides(overrides)))

        context = multiprocessing.get_context(self.start_method)
        state = Singleton.get_state()
        pending = deque(enumerate(job_overrides))
        returns: list[JobReturn | None] = [None] * len(job_overrides)
        running: dict[int, _Job] = {}
        with tempfile.TemporaryDirectory(prefix=".launcher-", dir=sweep_dir) as scratch:
            try:
                while pending or running:
                    while pending and len(running) < self.n_jobs:
                        position, overrides = pending.popleft()
                        job = self._start(context, position, initial_job_idx + position, list(overrides),
                                          state, Path(scratch))
                        running[job.process.sentinel] = job
                    for sentinel in multiprocessing.connection.wait(list(running)):
                        job = running.pop(sentinel)
                        job.process.join()
                        returns[job.position] = self._collect(job)
            finally:
                for job in running.values():   # interrupted (Ctrl-C): stop what still runs
                    job.process.terminate()
                    job.process.join(10)
            Singleton.set_state(state)
        return [r for r in returns if r is not None]

    # -- helpers --------------------------------------------------------------------------------------------

    def _start(self, context, position: int, index: int, overrides: list[str], state: dict,
               scratch: Path) -> _Job:
        assert self.config is not None and self.hydra_context is not None
        config = self.hydra_context.config_loader.load_sweep_config(self.config, overrides)
        with open_dict(config):
            config.hydra.job.id = f"{config.hydra.job.name}_{index}"
            config.hydra.job.num = index
        payload = scratch / f"{index}.job.pkl"
        result = scratch / f"{index}.return.pkl"
        payload.write_bytes(cloudpickle.dumps((self.hydra_context, config, self.task_function, state)))
        process = context.Process(target=run_pickled_job, args=(str(payload), str(result)),
                                  name=f"hydra-job-{index}")
        process.start()
        return _Job(position, index, overrides, config, result, process)

    def _collect(self, job: _Job) -> JobReturn:
        """The job's ``JobReturn``; for a job that died without one, a report of how it died."""
        if job.result.exists():
            return cloudpickle.loads(job.result.read_bytes())
        code = job.process.exitcode
        how = (f"killed by {signal.Signals(-code).name}" if code is not None and code < 0
               else f"exited with status {code} before it finished")
        HydraConfig.instance().set_config(job.config)
        out = Path(str(job.config.hydra.sweep.dir)) / str(job.config.hydra.sweep.subdir)
        log.error("job #%d (%s) was %s; the sweep goes on", job.index, " ".join(job.overrides), how)
        from semmap.app import record_failure   # semmap's failure.json, which `semmap table` reads

        record_failure(out, "WorkerDied", f"the job's process was {how} (pid {job.process.pid})")
        ret = JobReturn(overrides=job.overrides, cfg=job.config, hydra_cfg=job.config.hydra,
                        working_dir=str(out), task_name=str(job.config.hydra.job.name),
                        status=JobStatus.COMPLETED, _return_value=None)
        assert self.hydra_context is not None
        self.hydra_context.callbacks.on_job_end(config=job.config, job_return=ret)
        return ret


def run_pickled_job(payload: str, result: str) -> None:
    """In the job's process: run the job described in ``payload`` and pickle its ``JobReturn`` to ``result``."""
    hydra_context, config, task_function, state = cloudpickle.loads(Path(payload).read_bytes())
    setup_globals()
    Singleton.set_state(state)
    HydraConfig.instance().set_config(config)
    ret = run_job(hydra_context=hydra_context, task_function=task_function, config=config,
                  job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
    try:
        data = cloudpickle.dumps(ret)
    except Exception:   # an exception or value that does not pickle: keep its text
        ret._return_value = RuntimeError(repr(ret._return_value))
        data = cloudpickle.dumps(ret)
    from semmap.io.files import atomic_write_bytes

    atomic_write_bytes(result, data)
