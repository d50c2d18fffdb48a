"""Generated parts of the Markdown reports and the README (``experiments/make_reports.py``).

A table block is rewritten from the CSV it names, an output block from the text file it names (a command's
output as a run printed it, kept beside its provenance), a config block from the schema of the root config it
names (every field, its value as the command composes it with no overrides, and its ``#:`` comment)::

    <!-- table: registration/bench.csv -->         <!-- output: demo/make_demo.txt -->
    | ... generated ... |                          ```
    <!-- end table -->                             ... the file's text ...
                                                   ```
                                                   <!-- end output -->
    <!-- config: config -->
    | ... generated ... |
    <!-- end config -->
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import re
import subprocess
from pathlib import Path

import pandas as pd

from semmap.config import compose_config, documented_fields
from semmap.detection import DETECTORS
from semmap.errors import InputError
from semmap.tables import markdown

#: The folders (relative to the repository) whose Markdown files hold generated blocks, and the single files.
MARKDOWN_ROOTS = ("reports", "docs")
MARKDOWN_FILES = ("README.md",)
_TABLE = re.compile(r"(<!-- table: (?P<csv>[^ ]+?)(?: digits=(?P<digits>\d+))? -->\n)(?P<body>.*?)(<!-- end table -->)",
                    re.DOTALL)
_CONFIG = re.compile(r"(<!-- config: (?P<name>[a-z_]+) -->\n)(?P<body>.*?)(<!-- end config -->)", re.DOTALL)
#: The root configs (``conf/<name>.yaml``) a config block can document, and their schemas (``module:class``).
CONFIG_SCHEMAS = {"config": "semmap.pipeline:PipelineConfig", "render": "semmap.sources.synthetic.generate:RenderJob"}
_OUTPUT = re.compile(r"(<!-- output: (?P<file>[^ ]+?) -->\n)(?P<body>.*?)(<!-- end output -->)", re.DOTALL)


def checkout_commit(root: Path) -> str:
    """The commit checked out at ``root`` (short hash), marked ``+changes`` when tracked files outside
    ``reports/`` differ from it: the provenance a measurement's table carries (results being written into
    ``reports/`` do not change the code that measures)."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True).stdout.strip()

    changed = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!reports")
    return git("rev-parse", "--short", "HEAD") + ("+changes" if changed else "")


def render(text: str, folder: Path) -> str:
    """``text`` with every table and output block regenerated from the file it names (relative to ``folder``)."""
    return render_configs(render_outputs(render_tables(text, folder), folder))


def render_outputs(text: str, folder: Path) -> str:
    """``text`` with every marked output block replaced by the text file it names, in a code fence."""

    def output(match: re.Match) -> str:
        path = folder / match["file"]
        try:
            body = path.read_text()
        except OSError as err:
            raise InputError(f"cannot read the output block's file: {err}", path=path) from None
        return f"{match[1]}```\n{body.rstrip()}\n```\n{match[4]}"

    return _OUTPUT.sub(output, text)


def render_tables(text: str, folder: Path) -> str:
    """``text`` with every marked table replaced by its CSV (resolved against ``folder``) as Markdown."""

    def table(match: re.Match) -> str:
        path = folder / match["csv"]
        try:
            frame = pd.read_csv(path)
        except (OSError, pd.errors.ParserError) as err:
            raise InputError(f"cannot read the table's CSV: {err}", path=path) from None
        digits = int(match["digits"]) if match["digits"] else 4
        return f"{match[1]}{markdown(_integers(frame), digits=digits)}\n{match[5]}"

    return _TABLE.sub(table, text)


def _integers(frame: pd.DataFrame) -> pd.DataFrame:
    """Float columns that hold only whole numbers (counts read back with blanks) shown as integers."""
    out = frame.copy()
    for name in out.columns:
        column = out[name]
        if column.dtype.kind == "f" and column.notna().any() and (column.dropna() % 1 == 0).all():
            out[name] = column.astype("Int64")
    return out


def render_configs(text: str) -> str:
    """``text`` with every marked config block replaced by that root config's field reference."""

    def block(match: re.Match) -> str:
        if match["name"] not in CONFIG_SCHEMAS:
            raise InputError(f"no root config {match['name']!r} to document; known: {sorted(CONFIG_SCHEMAS)}",
                             field="config")
        return f"{match[1]}{config_reference(match['name'])}\n{match[4]}"

    return _CONFIG.sub(block, text)


def config_reference(name: str) -> str:
    """Every field of root config ``name``: one table per top-level group, keys dotted, values as composed."""
    module, _, cls = CONFIG_SCHEMAS[name].partition(":")
    config = compose_config(name, [], getattr(importlib.import_module(module), cls))
    groups: dict[str, list[str]] = {}
    top = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    for doc in documented_fields(config):
        group = doc.key.split(".")[0] if "." in doc.key else ""
        cells = [f"`{doc.key}`", f"`{_yaml(doc.value)}`", doc.type, doc.doc]
        groups.setdefault(group, []).append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    parts = []
    for group, rows in groups.items():
        title = (f"**`{group}.*`**: {_first_line(type(top[group]).__doc__)}" if group
                 else "**Top-level fields**")
        parts.append(f"{title}\n\n| key | value | type | what |\n|---|---|---|---|\n" + "\n".join(rows) + "\n")
    return "\n".join(parts)


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().split("\n\n")[0].replace("\n", " ").replace("    ", " ")


def _yaml(value) -> str:
    """A value as it is written in an override (``true``, ``[1.5]``, ``""``)."""
    if isinstance(value, tuple):
        value = list(value)
    return json.dumps(value) if isinstance(value, (str, bool, list, type(None))) else repr(value)


#: The poses' row names in the README's headline table.
_POSES = {"ground truth": "ground truth", "gt": "ground truth", "online": "estimated (`online`)",
          "fgr_icp": "estimated (`fgr_icp`)"}


#: The headline's column of ``lift2d`` with the learned segmenter's masks.
LEARNED = "lift2d (learned segmenter)"


def headline_table(omq: pd.DataFrame, default_registration: pd.DataFrame,
                   learned: pd.DataFrame | None = None) -> pd.DataFrame:
    """The README's results: mean OMQ per detector on the minirooms and the houses (active path), under ground-truth
    and estimated poses, each row with the commits it was measured at.

    ``omq`` is ``reports/detectors/omq.csv`` (every detector, ground truth and ``fgr_icp``), ``default_registration``
    ``reports/detectors/default_registration.csv`` (the oracle and lift2d under ``online``, the default), and
    ``learned`` ``reports/segmenter/lift2d_twins.csv`` (lift2d with the learned segmenter's masks, by
    registration), its column beside the degraded renderer's. The columns are the registered detectors ``omq``
    measured, in the registry's order.
    """
    detectors = [d for d in DETECTORS if d in omq.columns]
    rows = []
    for _, row in omq[omq["path"] == "active"].iterrows():
        rows.append({"poses": _POSES[row["poses"]], "scenes": row["scenes"],
                     **{d: row[d] for d in detectors}, "commit": row["commit"]})
    online = default_registration[default_registration["registration"] == "online"]
    for scenes, column in (("miniroom:1-5", "omq_miniroom"), ("house:1-5", "omq_house")):
        by_detector = dict(zip(online["detector"], online[column]))
        rows.append({"poses": _POSES["online"], "scenes": scenes, **{d: by_detector.get(d) for d in detectors},
                     "commit": ", ".join(sorted(set(online["commit"])))})
    for row in rows if learned is not None else []:
        match = learned[learned["registration"].map(_POSES) == row["poses"]]
        if len(match):   # a row without one is left empty
            row[LEARNED] = float(match["omq_miniroom" if row["scenes"].startswith("miniroom") else "omq_house"].iloc[0])
            row["commit"] = ", ".join(sorted({*str(row["commit"]).split(", "), *map(str, match["commit"])}))
    order = {name: i for i, name in enumerate(dict.fromkeys(_POSES.values()))}
    table = pd.DataFrame(rows)
    if LEARNED in table.columns:
        columns = list(table.columns)
        columns.remove(LEARNED)
        columns.insert(columns.index("lift2d") + 1, LEARNED)
        table = table[columns]
    return (table.sort_values("poses", key=lambda c: c.map(order), kind="stable")
            .rename(columns={"lift2d": "lift2d (degraded renderer masks)"}).reset_index(drop=True))
