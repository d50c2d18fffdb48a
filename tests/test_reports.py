"""Every table in reports/ and docs/ is what its CSV gives: a stale table fails the suite."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from semmap.errors import InputError
from semmap.reports import render, render_tables

ROOT = Path(__file__).resolve().parents[1]


def test_every_generated_table_matches_its_csv():
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "make_reports.py"), "--check"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_a_marked_table_is_rewritten_from_its_csv_and_the_rest_kept(tmp_path):
    (tmp_path / "t.csv").write_text("scene,ate_m\nminiroom_1,0.01234\n")
    text = "# R\n\n<!-- table: t.csv digits=3 -->\n| old |\n<!-- end table -->\nafter\n"
    fresh = render_tables(text, tmp_path)
    assert fresh.startswith("# R\n\n<!-- table: t.csv digits=3 -->\n| scene")
    assert "0.012" in fresh and "| old |" not in fresh and fresh.endswith("<!-- end table -->\nafter\n")
    assert render_tables(fresh, tmp_path) == fresh


def test_a_table_whose_csv_is_missing_names_the_file(tmp_path):
    with pytest.raises(InputError, match="missing.csv"):
        render_tables("<!-- table: missing.csv -->\n<!-- end table -->\n", tmp_path)


def test_an_output_block_is_the_named_file_in_a_code_fence_and_a_missing_file_is_named(tmp_path):
    (tmp_path / "out.txt").write_text("OMQ 0.66\n(commit abc)\n")
    text = "# R\n<!-- output: out.txt -->\n```\nOMQ 0.1\n```\n<!-- end output -->\nafter\n"
    fresh = render(text, tmp_path)
    assert fresh == "# R\n<!-- output: out.txt -->\n```\nOMQ 0.66\n(commit abc)\n```\n<!-- end output -->\nafter\n"
    assert render(fresh, tmp_path) == fresh
    with pytest.raises(InputError, match="gone.txt"):
        render("<!-- output: gone.txt -->\n<!-- end output -->\n", tmp_path)



def test_the_headline_takes_the_active_path_rows_and_the_default_registration_with_their_commits():
    import pandas as pd

    from semmap.detection import DETECTORS
    from semmap.reports import headline_table

    detectors = dict.fromkeys((d for d in DETECTORS if d != "none"), 0.5)
    omq = pd.DataFrame([{"poses": "ground truth", "path": "active", "scenes": "miniroom:1-5", **detectors,
                         "commit": "aaa"},
                        {"poses": "ground truth", "path": "explore", "scenes": "miniroom:1-5", **detectors,
                         "commit": "bbb"},
                        {"poses": "fgr_icp", "path": "active", "scenes": "miniroom:1-5", **detectors, "commit": "aaa"}])
    default = pd.DataFrame([{"registration": "gt", "detector": "oracle", "omq_miniroom": 0.9, "omq_house": 0.8,
                             "commit": "ccc"},
                            {"registration": "online", "detector": "oracle", "omq_miniroom": 0.7, "omq_house": 0.4,
                             "commit": "ccc"}])
    learned = pd.DataFrame([{"registration": "gt", "detector": "lift2d", "omq_miniroom": 0.2, "omq_house": 0.1,
                             "commit": "ddd"}])
    table = headline_table(omq, default, learned)
    assert list(table["poses"]) == ["ground truth", "estimated (`online`)", "estimated (`online`)",
                                    "estimated (`fgr_icp`)"]
    assert list(table["commit"]) == ["aaa, ddd", "ccc", "ccc", "aaa"]
    assert table.loc[1, "oracle"] == 0.7 and table.loc[2, "oracle"] == 0.4 and pd.isna(table.loc[1, "bev"])
    assert table.loc[0, "lift2d (learned segmenter)"] == 0.2 and pd.isna(table.loc[3, "lift2d (learned segmenter)"])
    assert list(table.columns) == ["poses", "scenes", "oracle", "lift2d (degraded renderer masks)",
                                   "lift2d (learned segmenter)", "geometric", "bev", "votenet", "ensemble", "commit"]
    assert "lift2d (learned segmenter)" not in headline_table(omq, default).columns


def test_a_measurement_names_its_commit_and_marks_code_changes_but_not_results(tmp_path):
    import subprocess

    from semmap.reports import checkout_commit

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "reports").mkdir()
    (tmp_path / "code.py").write_text("a = 1\n")
    (tmp_path / "reports" / "table.csv").write_text("x\n1\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "first")
    clean = checkout_commit(tmp_path)
    assert "+" not in clean and len(clean) >= 7
    (tmp_path / "reports" / "table.csv").write_text("x\n2\n")
    assert checkout_commit(tmp_path) == clean
    (tmp_path / "code.py").write_text("a = 2\n")
    assert checkout_commit(tmp_path) == clean + "+changes"
