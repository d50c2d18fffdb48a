"""`semmap table`: run directories and Hydra sweeps become one row per job, files and plots, never a crash
on a broken job; a missing or empty directory is a one-line user error."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from semmap.cli import main
from semmap.io.tum import write_tum_trajectory
from semmap.plots import plot_sweep
from semmap.tables import OVERRIDES_ATTR, collect_runs, find_runs, summary_columns, write_table
from semmap.types import Trajectory

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def trajectory(offset: float) -> Trajectory:
    """Ten poses on a quarter circle, shifted in x by ``offset`` (identity rotations)."""
    angles = np.linspace(0, np.pi / 2, 10)
    poses = np.tile(np.eye(4), (10, 1, 1))
    poses[:, 0, 3], poses[:, 1, 3] = np.cos(angles) + offset, np.sin(angles)
    return Trajectory(np.arange(10.0), poses)


def make_job(folder: Path, overrides: list[str], metrics: dict | str | None = None, failure: dict | None = None,
             offset: float | None = None) -> Path:
    """A job directory as ``semmap run`` leaves it: ``.hydra/``, then metrics (dict or raw text) or a failure."""
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    (folder / ".hydra" / "config.yaml").write_text("seed: 0\n")
    (folder / ".hydra" / "hydra.yaml").write_text("hydra: {}\n")
    if metrics is not None:
        (folder / "metrics.json").write_text(metrics if isinstance(metrics, str) else json.dumps(metrics))
    if failure is not None:
        (folder / "failure.json").write_text(json.dumps(failure))
    if offset is not None:
        write_tum_trajectory(folder / "trajectory_est.txt", trajectory(offset))
        write_tum_trajectory(folder / "trajectory_gt.txt", trajectory(0.0))
    return folder


def metrics(omq: float, ate: float, tp: int = 10) -> dict:
    return {"status": "ok", "scene": "miniroom_1", "n_frames": 30, "omq": omq, "avg_pairwise": omq + 0.1,
            "tp": tp, "fp": 3, "fn": 8, "ate_rmse_m": ate, "frames_per_s": 20.123456789,
            "seconds": {"source": 1.0, "registration": 3.0}}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    """A sweep of registration x voxel size: four finished jobs, a failed, an unfinished and a corrupt one."""
    root = tmp_path_factory.mktemp("sweep")
    (root / "multirun.yaml").write_text("hydra: {}\n")
    jobs = [("icp", 0.02, 0.41, 0.031), ("icp", 0.05, 0.35, 0.052), ("gt", 0.02, 0.52, 0.0), ("gt", 0.05, 0.47, 0.0)]
    for number, (method, voxel, omq, ate) in enumerate(jobs):
        make_job(root / f"{number}_registration={method},mapping.voxel_size={voxel}",
                 [f"registration={method}", f"mapping.voxel_size={voxel}", "+experiment=voxel_sizes"],
                 metrics={**metrics(omq, ate), "registration": method}, offset=0.1 * number)
    base = ["+experiment=voxel_sizes", "mapping.voxel_size=0.1"]
    make_job(root / "4_registration=fgr,mapping.voxel_size=0.1", ["registration=fgr", *base],
             failure={"status": "failed", "error": "FGR found no correspondences", "type": "ValueError",
                      "traceback": "Traceback ..."})
    make_job(root / "5_registration=multiway,mapping.voxel_size=0.1", ["registration=multiway", *base])
    make_job(root / "10_registration=fgr_icp,mapping.voxel_size=0.1", ["registration=fgr_icp", *base],
             metrics='{"omq": 0.4,')
    return root


@pytest.fixture(scope="module")
def table(sweep) -> pd.DataFrame:
    return collect_runs(sweep)


def test_collection_gives_one_row_per_job_in_job_number_order(table):
    assert table["job"].str.split("_").str[0].tolist() == ["0", "1", "2", "3", "4", "5", "10"]
    assert table["status"].tolist() == ["ok"] * 4 + ["failed", "incomplete", "failed"]
    assert table.columns[:5].tolist() == ["job", "status", "registration", "mapping.voxel_size", "experiment"]


def test_override_values_are_typed_and_plus_prefixes_dropped(table):
    assert table.attrs[OVERRIDES_ATTR] == ["registration", "mapping.voxel_size", "experiment"]
    assert table["mapping.voxel_size"].tolist() == [0.02, 0.05, 0.02, 0.05, 0.1, 0.1, 0.1]
    assert set(table["experiment"]) == {"voxel_sizes"}
    assert table.loc[4, "registration"] == "fgr"


def test_metrics_are_flattened_and_counts_stay_integers_beside_failed_jobs(table):
    assert table.loc[0, "seconds.registration"] == 3.0 and table.loc[0, "omq"] == 0.41
    assert str(table["tp"].dtype) == "Int64" and pd.isna(table.loc[4, "tp"])


def test_failed_job_gives_its_error_type_and_message(table):
    assert table.loc[4, "error"] == "ValueError: FGR found no correspondences"
    assert pd.isna(table.loc[0, "error"]) and pd.isna(table.loc[5, "error"])


def test_corrupt_metrics_marks_the_job_failed_naming_the_file(table):
    assert table.loc[6, "status"] == "failed"
    assert table.loc[6, "error"].startswith("metrics.json: invalid JSON")


@pytest.mark.parametrize("name, text, reason", [
    ("metrics.json", "[1, 2]", "metrics.json: expected a JSON object, got list"),
    ("failure.json", "{\n", "failure.json: invalid JSON"),
    (".hydra/overrides.yaml", "- a=1\n- b: [\n", ".hydra/overrides.yaml: cannot read overrides (ParserError"),
])
def test_any_unreadable_file_marks_the_job_failed_naming_the_file_on_one_line(tmp_path, name, text, reason):
    run = make_job(tmp_path / "run", ["registration=icp"], metrics=metrics(0.5, 0.0))
    (run / name).write_text(text)
    row = collect_runs(run).iloc[0]
    assert row["status"] == "failed" and row["error"].startswith(reason) and "\n" not in row["error"]


def test_single_run_is_its_own_job_and_a_differing_metric_keeps_the_override_column(tmp_path):
    run = make_job(tmp_path / "run", ["scene=random", "progress=false"], metrics={"scene": "random_0", "omq": 0.2})
    assert find_runs(run) == [run]
    table = collect_runs(run)
    assert table[["job", "status", "scene", "metrics.scene"]].values.tolist() == [["run", "ok", "random", "random_0"]]
    assert table["progress"].tolist() == [False]


def test_write_table_keeps_every_column_in_csv_and_the_summary_in_markdown(table, tmp_path):
    csv_path, md_path = write_table(table, tmp_path / "out")
    back = pd.read_csv(csv_path)
    assert back.columns.tolist() == table.columns.tolist() and back.loc[0, "frames_per_s"] == 20.123456789
    md = md_path.read_text()
    header = md.splitlines()[0]
    assert all(c in header for c in summary_columns(table)) and "seconds.source" not in header
    assert "20.1235" in md and "FGR found no correspondences" in md and "| incomplete" in md


def assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 5000, path


def test_plot_sweep_draws_metrics_against_the_swept_number_and_a_trajectory_overlay(sweep, table, tmp_path):
    written = plot_sweep(sweep, tmp_path, table)
    assert sorted(p.name for p in written) == ["omq_vs_mapping.voxel_size.png", "trajectories.png"]
    for path in written:
        assert_png(path)


def test_plot_sweep_of_a_single_run_draws_per_class_bars(tmp_path):
    run = make_job(tmp_path / "run", ["registration=gt"], metrics=metrics(0.5, 0.0))
    pd.DataFrame({"environment": "miniroom:1", "class": ["sofa", "chair", "bed"], "n_gt": 1, "tp": [1, 1, 0],
                  "fn": [0, 0, 1], "fp": 0, "fp_cost": 0.0, "sum_pairwise": [0.6, 0.3, 0.0], "omq": [0.6, 0.3, 0.0],
                  "avg_pairwise": [0.6, 0.3, None], "avg_spatial": [0.5, 0.4, None], "avg_label": [0.9, 0.8, None]}
                 ).to_csv(run / "per_class.csv", index=False)
    written = plot_sweep(run, tmp_path / "plots")
    assert [p.name for p in written] == ["per_class.png"]
    assert_png(written[0])


def test_table_command_prints_the_markdown_and_exits_0_despite_failed_jobs(sweep, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["table", str(sweep), "--out", str(out), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    assert printed == (out / "table.md").read_text()
    assert "registration=icp,mapping.voxel_size=0.02" in printed and "metrics.json: invalid JSON" in printed
    assert sorted(p.name for p in out.iterdir()) == ["table.csv", "table.md"]


@pytest.mark.parametrize("make_dir, reason", [(False, "no such directory"),
                                              (True, "no run directories (folders with .hydra/) in it")],
                         ids=["missing", "empty"])
def test_table_command_exits_2_with_one_line_for_a_dir_without_runs(tmp_path, capsys, make_dir, reason):
    target = tmp_path / "runs"
    if make_dir:
        target.mkdir()
    assert main(["table", str(target)]) == 2
    assert capsys.readouterr().err == f"semmap table: error: {target}: {reason}\n"
