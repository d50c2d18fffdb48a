"""`semmap run` as a user runs it: one command, a run directory with config, metrics, trajectories and map."""

from __future__ import annotations

import json
import subprocess
import sys

import open3d as o3d
import pytest

from semmap.io.tum import read_tum_trajectory

SMALL = ["sensor.width=160", "sensor.height=120", "sensor.fx=131.25", "sensor.fy=131.25", "sensor.cx=79.5",
         "sensor.cy=59.5"]
METRICS = {"ate_rmse_m", "ate_aligned_rmse_m", "rpe_trans_m", "rpe_rot_deg", "n_frames", "frames_per_s",
           "registration_failures", "peak_rss_mb"}


def semmap_run(args, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "semmap.cli", "run", *args, f"hydra.run.dir={out}",
                           "progress=false"], capture_output=True, text=True, timeout=600)
    return proc, out


def test_run_on_a_twin_writes_config_metrics_trajectories_and_map(tmp_path):
    proc, out = semmap_run(["scene=miniroom_1", "registration=icp", "max_frames=6", *SMALL], tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRICS <= set(metrics) and metrics["n_frames"] == 6
    assert metrics["ate_rmse_m"] < 0.1
    assert (out / ".hydra" / "config.yaml").exists() and (out / "registration.csv").exists()
    assert len(read_tum_trajectory(out / "trajectory_est.txt")) == 6
    assert len(read_tum_trajectory(out / "trajectory_gt.txt")) == 6
    assert len(o3d.io.read_point_cloud(str(out / "map.ply")).points) > 1000


def test_run_on_the_real_tum_cabinet(tmp_path):
    proc, out = semmap_run(["scene=tum_fr3_cabinet", "registration=gt", "max_frames=3", "mapping=tsdf"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["n_frames"] == 3 and metrics["ate_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert len(o3d.io.read_triangle_mesh(str(out / "mesh.ply")).vertices) > 100


def test_unknown_registration_variant_fails_naming_the_options(tmp_path):
    proc, _ = semmap_run(["registration=magic"], tmp_path)
    assert proc.returncode != 0
    assert "registration" in proc.stderr and "fgr_icp" in proc.stderr
