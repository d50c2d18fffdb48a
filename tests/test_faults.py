"""Faults tried on purpose: broken frames are caught by the registration guard and the map stays usable;
a crashing or killed job costs only itself, and re-running a sweep completes only what is missing."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from semmap.io.files import remove_partials
from semmap.tables import collect_runs

pytestmark = pytest.mark.slow   # end to end: make test runs it, make test-fast does not

SMALL = ["sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25", "sensor.cx=79.5",
         "sensor.cy=59.5", "record.enabled=false", "progress=false"]


def semmap_run(args, out, small=tuple(SMALL), **kwargs):
    return subprocess.run([sys.executable, "-m", "semmap.cli", "run", *args, *small, f"hydra.run.dir={out}"],
                          capture_output=True, text=True, timeout=600, **kwargs)


@pytest.mark.parametrize("registration", ["fgr_icp", "online"])
@pytest.mark.parametrize("fault,failures,jumps", [
    (["fault.swap_at=8"], 1, 0),                            # two frames out of order: their odometry disagrees
    (["fault.blank_at=6", "fault.blank_frames=4"], 4, 0),   # no depth: nothing to register
    (["fault.jump_at=4", "fault.jump_deg=90"], 1, 1),       # a 90 degree turn between two frames: no overlap
], ids=["swapped_pair", "no_depth", "jump_90"])
def test_registration_fault_is_caught_and_the_map_stays_usable(tmp_path, fault, failures, jumps, registration):
    """OMQ is compared with ground-truth poses on the same faulty frames: what registration lost, not the view."""
    metrics = {}
    for method in ("gt", registration):
        out = tmp_path / method
        proc = semmap_run([f"registration={method}", "detector=oracle", "max_frames=14", *fault], out)
        assert proc.returncode == 0, proc.stderr
        metrics[method] = json.loads((out / "metrics.json").read_text())
    got, ceiling = metrics[registration], metrics["gt"]
    print(f"{fault}: OMQ {got['omq']:.3f} (ground-truth poses {ceiling['omq']:.3f}), ATE {got['ate_rmse_m']:.4f} m, "
          f"registration failures {got['registration_failures']}, jumps {got['registration_jumps']}")
    assert got["registration_failures"] >= failures
    assert got["registration_jumps"] == jumps
    assert got["frames_not_fused"] == 0          # odometry covers every failed step
    assert got["ate_rmse_m"] < 0.05
    assert got["omq"] >= 0.8 * ceiling["omq"]


@pytest.mark.parametrize("registration", ["fgr_icp", "online"])
def test_a_90_degree_jump_without_odometry_loses_tracking_but_never_corrupts_the_map(tmp_path, registration):
    """No odometry: after the jump nothing overlaps the local map, so every later step fails; those frames'
    constant-velocity guesses are not fused, and the map equals the ground-truth-pose map of the frames before."""
    jump = ["detector=oracle", "max_frames=14", "fault.jump_at=4", "fault.jump_deg=90"]
    # Clouds to 3 m, as every variant but online registers by default: without odometry the first step's guess is
    # the previous pose, 10 degrees off on the spin, and online's reach to 4 m (for its odometry-seeded steps)
    # does not pull that in, so the frames before the jump would not be tracked either. Pixel blocks of 2: this
    # quarter-size camera's 3x3 blocks (online's) would each span 12x12 pixels of the 640x480 camera they are
    # set for, too few points to pull in that turn.
    lost = semmap_run([f"registration={registration}", "registration.prior.kind=constant_velocity",
                       "registration.clouds.max_depth=3.0", "registration.clouds.stride=2", *jump], tmp_path / "lost")
    before = semmap_run(["registration=gt", "detector=oracle", "max_frames=4"], tmp_path / "before")
    assert lost.returncode == 0 and before.returncode == 0, lost.stderr + before.stderr
    got = json.loads((tmp_path / "lost" / "metrics.json").read_text())
    ceiling = json.loads((tmp_path / "before" / "metrics.json").read_text())
    print(f"no odometry: OMQ {got['omq']:.3f} (frames before the jump, ground-truth poses {ceiling['omq']:.3f}), "
          f"failures {got['registration_failures']}, not fused {got['frames_not_fused']}")
    assert got["registration_failures"] >= 1 and got["frames_not_fused"] == got["registration_failures"]
    assert got["fp"] == 0
    assert got["omq"] == pytest.approx(ceiling["omq"], abs=0.01)


def test_a_crashing_job_writes_its_failure_and_no_metrics(tmp_path):
    proc = semmap_run(["registration=gt", "detector=none", "max_frames=6", "fault.raise_at=3"], tmp_path)
    assert proc.returncode != 0
    failure = json.loads((tmp_path / "failure.json").read_text())
    assert failure["type"] == "InjectedFault" and "frame 3" in failure["error"]
    assert not (tmp_path / "metrics.json").exists()


def test_a_killed_worker_costs_only_its_job_the_queued_jobs_still_run_and_a_rerun_completes_it(tmp_path):
    """Two jobs at a time: the long one is SIGKILLed mid-run while the third still waits in the queue."""
    sweep = tmp_path / "sweep"
    args = [sys.executable, "-m", "semmap.cli", "run", "-m", "hydra/launcher=processes", "hydra.launcher.n_jobs=2",
            "registration=icp", "detector=none", "max_frames=60,4,5", *SMALL, f"hydra.sweep.dir={sweep}"]
    sweep_proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    long_log = None
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and sweep_proc.poll() is None:
        logs = list(sweep.glob("*max_frames=60,*/app.log"))
        text = logs[0].read_text() if logs else ""
        if (match := re.search(r"runs in process (\d+)", text)) and "frames at" not in text:
            long_log = logs[0]
            os.kill(int(match.group(1)), signal.SIGKILL)  # mid-run: the 60-frame job has not logged its summary yet
            break
        time.sleep(0.2)
    assert long_log is not None, "the long job never started"
    out, err = sweep_proc.communicate(timeout=300)
    assert sweep_proc.returncode == 0, err
    assert "killed by SIGKILL" in out + err
    table = collect_runs(sweep).set_index("max_frames")
    assert table.loc[4, "status"] == "ok" and table.loc[5, "status"] == "ok"   # 5 waited for a free slot
    assert table.loc[60, "status"] == "failed"
    assert "SIGKILL" in table.loc[60, "error"]
    assert not (long_log.parent / "metrics.json").exists()
    stamps = {p: p.stat().st_mtime_ns for p in sweep.glob("*/metrics.json")}
    assert len(stamps) == 2
    rerun = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps    # the finished jobs were skipped
    assert (collect_runs(sweep)["status"] == "ok").all()


def test_a_writer_killed_mid_write_leaves_the_old_file_whole_and_only_a_hidden_leftover(tmp_path):
    target, halfway = tmp_path / "results.json", tmp_path / "halfway"
    target.write_text('{"old": true}')
    writer = textwrap.dedent("""
        import sys, time
        from pathlib import Path
        from semmap.io.files import atomic_write

        def write(tmp):
            with open(tmp, "w") as handle:
                handle.write('{"new": [' + "0," * 100000)
                handle.flush()
                Path(sys.argv[2]).touch()   # half written
                time.sleep(120)
                handle.write("0]}")

        atomic_write(sys.argv[1], write)
    """)
    proc = subprocess.Popen([sys.executable, "-c", writer, str(target), str(halfway)])
    deadline = time.monotonic() + 60
    while not halfway.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert halfway.exists(), "the writer never got half-way"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert target.read_text() == '{"old": true}'
    leftovers = list(tmp_path.glob(".results.json.*"))
    assert len(leftovers) == 1 and leftovers[0].stat().st_size > 200000   # it really was killed mid-write
    assert remove_partials(tmp_path) == leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == ["halfway", "results.json"]


def test_a_run_killed_mid_way_leaves_no_half_artifact_and_its_rerun_clears_the_leftovers(tmp_path):
    """Killed while its recording streams to disk: no truncated recording.rrd, no metrics.json."""
    small = [a for a in SMALL if not a.startswith("record.")]
    args = ["registration=gt", "detector=oracle", "max_frames=12", "record.frame_stride=1"]
    # Rerun batches rows before its file sink writes them; flushing every row makes the stream reach the disk
    # before the kill, so the run really dies mid-write.
    killed = semmap_run([*args, "fault.kill_at=8"], tmp_path, small, env={**os.environ, "RERUN_FLUSH_NUM_ROWS": "1"})
    assert killed.returncode == -signal.SIGKILL
    visible = {p.name for p in tmp_path.iterdir() if not p.name.startswith(".")}
    assert not visible & {"recording.rrd", "metrics.json", "results.json", "map.ply"}
    assert list(tmp_path.glob(".recording.rrd.*"))    # the stream was being written when the run died
    rerun = semmap_run(args, tmp_path, small)
    assert rerun.returncode == 0, rerun.stderr
    assert "left by a run killed while writing it" in rerun.stdout + rerun.stderr
    assert not list(tmp_path.glob(".*.tmp*"))
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "ok"
    assert (tmp_path / "recording.rrd").stat().st_size > 0
