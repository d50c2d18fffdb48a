"""The same config and seed give byte-identical results.json and metrics.json (times and memory excluded),
run after run and whatever the OpenMP thread count."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow   # end to end: make test runs it, make test-fast does not

SMALL = ["sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25", "sensor.cx=79.5",
         "sensor.cy=59.5", "max_frames=6", "record.enabled=false", "progress=false", "resume=false"]
#: Metrics that measure the machine, not the result.
VOLATILE = ("frames_per_s", "peak_rss_mb", "seconds")


def run(tmp_path, name, threads, *extra):
    """``semmap run`` with ``OMP_NUM_THREADS=threads`` (None: unset, as in a shell that never set it)."""
    out = tmp_path / name
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    if threads is not None:
        env["OMP_NUM_THREADS"] = str(threads)
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", "run", "registration=fgr_icp", "detector=lift2d",
                           *SMALL, *extra, f"hydra.run.dir={out}"], capture_output=True, text=True, timeout=600,
                          env=env)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    for key in VOLATILE:
        metrics.pop(key)
    return (out / "results.json").read_bytes(), metrics, (out / "trajectory_est.txt").read_bytes()


def test_repeated_runs_and_thread_counts_give_identical_results(tmp_path):
    first = run(tmp_path, "a", 1)
    assert run(tmp_path, "b", 1) == first
    assert run(tmp_path, "c", None) == first   # unset: every core, and Open3D sizes its loops by the cores


def test_a_different_seed_gives_different_noise_and_so_a_different_trajectory(tmp_path):
    assert run(tmp_path, "a", 1)[2] != run(tmp_path, "b", 1, "seed=1")[2]
