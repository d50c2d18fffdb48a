"""Scale-out: a sweep runs on a Ray cluster through hydra-ray-launcher (a local head on loopback here)."""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from semmap.tables import collect_runs

pytestmark = pytest.mark.slow   # end to end: make test runs it, make test-fast does not

RAY = Path(sys.executable).with_name("ray")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture
def ray_head():
    """A Ray head on 127.0.0.1 (own session, own temp dir, token auth); yields its address and environment."""
    port = free_port()
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # Ray's socket paths must stay short
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_USAGE_STATS_ENABLED": "0"}
    head = subprocess.Popen([str(RAY), "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}",
                             "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
                             f"--temp-dir={temp}"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    address = f"127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while subprocess.run([str(RAY), "status", f"--address={address}"], env=env, capture_output=True).returncode:
        if head.poll() is not None or time.monotonic() > deadline:
            os.killpg(head.pid, signal.SIGKILL)
            pytest.fail(f"the Ray head did not start: {head.stderr.read().decode()[-2000:]}")
        time.sleep(1)
    try:
        yield address, env
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
        shutil.rmtree(temp, ignore_errors=True)


def test_two_job_sweep_runs_through_a_ray_cluster(ray_head, tmp_path):
    address, env = ray_head
    sweep = tmp_path / "sweep"
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", "run", "-m", "hydra/launcher=ray_cluster",
                           "scene=tum_fr3_cabinet", "registration=gt,icp", "max_frames=2", "detector=none",
                           "record.enabled=false", f"hydra.sweep.dir={sweep}", "progress=false"],
                          env={**env, "RAY_ADDRESS": address}, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    table = collect_runs(sweep)
    assert sorted(table["registration"]) == ["gt", "icp"]
    assert (table["status"] == "ok").all()
    assert "Ray Launcher is launching 2 jobs" in proc.stdout + proc.stderr
