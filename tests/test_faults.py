"""Faults tried on purpose: broken frames are caught by the registration guard and the map stays usable;
a crashing or killed job costs only itself, and re-running a sweep completes only what is missing."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from semmap.tables import collect_runs

SMALL = ["sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25", "sensor.cx=79.5",
         "sensor.cy=59.5", "record.enabled=false", "progress=false"]


def semmap_run(args, out, **kwargs):
    return subprocess.run([sys.executable, "-m", "semmap.cli", "run", *args, *SMALL, f"hydra.run.dir={out}"],
                          capture_output=True, text=True, timeout=600, **kwargs)


@pytest.mark.parametrize("fault,failures", [
    (["fault.swap_at=8"], 1),                            # two frames out of order: their odometry disagrees
    (["fault.blank_at=6", "fault.blank_frames=4"], 4),   # no depth: nothing to register
    (["fault.jump_at=4", "fault.jump_deg=90"], 0),       # a 90 degree turn between two frames
], ids=["swapped_pair", "no_depth", "jump_90"])
def test_registration_fault_is_caught_and_the_map_stays_usable(tmp_path, fault, failures):
    """OMQ is compared with ground-truth poses on the same faulty frames: what registration lost, not the view."""
    metrics = {}
    for registration in ("gt", "fgr_icp"):
        out = tmp_path / registration
        proc = semmap_run([f"registration={registration}", "detector=oracle", "max_frames=24", *fault], out)
        assert proc.returncode == 0, proc.stderr
        metrics[registration] = json.loads((out / "metrics.json").read_text())
    got, ceiling = metrics["fgr_icp"], metrics["gt"]
    print(f"{fault}: OMQ {got['omq']:.3f} (ground-truth poses {ceiling['omq']:.3f}), ATE {got['ate_rmse_m']:.4f} m, "
          f"registration failures {got['registration_failures']}")
    assert got["registration_failures"] >= failures
    assert got["ate_rmse_m"] < 0.05
    assert got["omq"] >= 0.8 * ceiling["omq"]


def test_a_crashing_job_writes_its_failure_and_no_metrics(tmp_path):
    proc = semmap_run(["registration=gt", "detector=none", "max_frames=6", "fault.raise_at=3"], tmp_path)
    assert proc.returncode != 0
    failure = json.loads((tmp_path / "failure.json").read_text())
    assert failure["type"] == "InjectedFault" and "frame 3" in failure["error"]
    assert not (tmp_path / "metrics.json").exists()


def test_a_killed_worker_costs_only_its_job_and_a_rerun_completes_it(tmp_path):
    sweep = tmp_path / "sweep"
    args = [sys.executable, "-m", "semmap.cli", "run", "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
            "registration=icp", "detector=none", "max_frames=4,150", *SMALL, f"hydra.sweep.dir={sweep}"]
    sweep_proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    long_log = None
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        logs = [p for p in sweep.glob("*max_frames=150*/app.log")]
        text = logs[0].read_text() if logs else ""
        short_done = any(sweep.glob("*max_frames=4,*/metrics.json"))
        if short_done and (match := re.search(r"runs in process (\d+)", text)):
            long_log = logs[0]
            os.kill(int(match.group(1)), signal.SIGKILL)  # mid-run: the 150-frame job takes about a minute
            break
        time.sleep(0.5)
    assert long_log is not None, "the long job never started"
    sweep_proc.communicate(timeout=300)
    table = collect_runs(sweep).set_index("max_frames")
    assert table.loc[4, "status"] == "ok"
    assert table.loc[150, "status"] == "incomplete"
    assert not (long_log.parent / "metrics.json").exists()
    done = next(sweep.glob("*max_frames=4,*/metrics.json"))
    stamp = done.stat().st_mtime_ns
    rerun = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert done.stat().st_mtime_ns == stamp
    assert (collect_runs(sweep)["status"] == "ok").all()
