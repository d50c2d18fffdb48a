"""Every notebook runs top to bottom on the package (on small configs), and is committed paired and without outputs."""

from __future__ import annotations

import json
from pathlib import Path

import jupytext
import nbclient
import pytest

pytestmark = pytest.mark.slow   # end to end: make test runs it, make test-fast does not

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.py"))


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_paired_and_stripped(path):
    ipynb = path.with_suffix(".ipynb")
    assert ipynb.exists(), f"{ipynb.name} missing: run jupytext --sync {path}"
    paired = json.loads(ipynb.read_text())
    assert not any(c.get("outputs") for c in paired["cells"]), f"{ipynb.name} has outputs"
    sources = ["".join(c["source"]) for c in paired["cells"]]
    assert sources == [c["source"] for c in jupytext.read(path).cells], f"{ipynb.name} is out of sync with {path.name}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("SEMMAP_NOTEBOOK_QUICK", "1")  # the notebooks run on a few small frames
    nb = jupytext.read(path)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
