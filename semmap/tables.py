"""Scores and run directories as pandas tables, and tables as Markdown: the one place that decides how numbers
are shown.

``collect_runs`` turns what ``semmap run`` leaves behind (one run directory, or a Hydra sweep of job
directories) into one row per job: its status, the overrides that made it, and its flattened metrics. A broken
job becomes a ``failed`` row that names the broken file, never an exception, so one bad job cannot hide a sweep.
"""

from __future__ import annotations

import json
import logging
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException

from semmap.errors import InputError
from semmap.io.files import atomic_write_text
from semmap.types import Scores

log = logging.getLogger(__name__)

#: Digits shown for qualities in printed tables (the files keep full precision).
DIGITS = 4

#: Files of a job directory that ``collect_runs`` reads (names as ``semmap run`` writes them).
METRICS_FILE = "metrics.json"
FAILURE_FILE = "failure.json"
OVERRIDES_FILE = ".hydra/overrides.yaml"

#: Key of ``DataFrame.attrs`` under which ``collect_runs`` lists the override columns (in first-seen order).
OVERRIDES_ATTR = "override_columns"

#: Metric columns ``summary_columns`` shows, in this order, where the table has them.
SUMMARY_METRICS = ("omq", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality", "tp", "fp", "fn",
                   "ate_rmse_m", "frames_per_s")

_JOB_NUMBER = re.compile(r"^(\d+)(?:_|$)")


def scores_table(scores: Sequence[Scores], names: Sequence[str] | None = None, mean: Scores | None = None
                 ) -> pd.DataFrame:
    """One row per scored map (environment, source name, the official five, counts), plus a mean row."""
    rows = [{"source": n, **s.summary()} for s, n in zip(scores, names or [""] * len(scores))]
    if mean is not None:
        rows.append({"source": "", **mean.summary()})
    return pd.DataFrame(rows)


def markdown(df: pd.DataFrame, digits: int = DIGITS) -> str:
    """A GitHub-flavoured Markdown table of ``df`` (floats rounded to ``digits``, missing values blank)."""
    shown = df.astype(object).where(df.notna(), None)
    return shown.to_markdown(index=False, floatfmt=f".{digits}f", missingval="")


def find_runs(root: str | Path) -> list[Path]:
    """The job directories (folders with ``.hydra/``) at or under ``root``, in Hydra job-number order.

    ``root`` itself when it is a job directory; otherwise every job directory below it, at any depth (a sweep
    root holds ``N_overrides`` folders, ``outputs/run`` holds ``scene/method/time`` ones), without looking
    inside job directories. Folders are ordered by their leading job number, then by name, level by level, so
    job 10 comes after job 9. An empty list when there is none; InputError when ``root`` is not a folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError("no such directory" if not root.exists() else "not a directory", path=root)
    if (root / ".hydra").is_dir():
        return [root]
    jobs = []
    for folder, subdirs, _ in os.walk(root):
        if ".hydra" in subdirs:
            jobs.append(Path(folder))
            subdirs.clear()
        else:
            subdirs[:] = [d for d in subdirs if not d.startswith(".")]
    return sorted(jobs, key=lambda job: [_order_key(part) for part in job.relative_to(root).parts])


def _order_key(name: str) -> tuple[int, int, str]:
    """Sort key of one folder name: numbered Hydra jobs first, by number, then the rest by name."""
    match = _JOB_NUMBER.match(name)
    return (0, int(match.group(1)), name) if match else (1, 0, name)


def collect_runs(root: str | Path) -> pd.DataFrame:
    """One row per job directory at or under ``root``: ``job``, ``status``, override columns, metrics, ``error``.

    ``job`` is the job folder relative to ``root`` (``root``'s own name for a single run). ``status`` is ``ok``
    (``metrics.json``; its own ``status`` if it has one), ``failed`` (``failure.json``, which wins over a
    metrics file, or any contract file that cannot be read) or ``incomplete`` (neither file yet). Each
    override ``key=value`` of ``.hydra/overrides.yaml`` gives a column ``key`` (``+``/``++``/``~`` dropped,
    ``group@package`` kept) holding the value as Hydra parses it (``0.02`` a float, ``icp`` a string). Nested
    metrics are flattened to dotted columns (``seconds.source``). Where a metric has an override's name but a
    different value (``scene=random`` ran as ``random_0``) the override keeps the column and the metric goes to
    ``metrics.<key>``. ``error`` reads ``Type: message`` for failed jobs, ``file: reason`` for broken files, on
    one line.

    The override column names are listed in ``df.attrs[OVERRIDES_ATTR]``. InputError when ``root`` is not a
    folder or holds no job directory.
    """
    root = Path(root)
    jobs = find_runs(root)
    if not jobs:
        raise InputError("no run directories (folders with .hydra/) in it", path=root)
    parser = OverridesParser.create()
    rows, override_columns = [], {}
    for job in jobs:
        row, keys = _collect_job(job, parser)
        row["job"] = job.name if job == root else job.relative_to(root).as_posix()
        override_columns.update(dict.fromkeys(keys))
        rows.append(row)
    df = _keep_integers(pd.DataFrame(rows), rows)
    first = ["job", "status", *override_columns]
    last = ["error"] if "error" in df else []
    df = df[first + [c for c in df.columns if c not in first and c not in last] + last]
    df.attrs[OVERRIDES_ATTR] = list(override_columns)
    log.info("collected %d jobs under %s (%d not ok)", len(df), root, int((df["status"] != "ok").sum()))
    return df


def _keep_integers(df: pd.DataFrame, rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Integer columns as nullable ``Int64``: a job without the value would otherwise turn 10 into 10.0."""
    for column in df.columns[df.isna().any()]:
        values = [row[column] for row in rows if row.get(column) is not None]
        if values and all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            df[column] = df[column].astype("Int64")
    return df


def _collect_job(job: Path, parser: OverridesParser) -> tuple[dict[str, Any], list[str]]:
    """The table row of one job directory, and which of its keys are overrides."""
    row: dict[str, Any] = {"status": "incomplete"}
    errors = []
    try:
        overrides = _read_overrides(job / OVERRIDES_FILE, parser)
    except InputError as err:
        overrides, errors = {}, [f"{OVERRIDES_FILE}: {err.message}"]
    row.update(overrides)
    failure, metrics = job / FAILURE_FILE, job / METRICS_FILE
    try:
        if failure.exists():
            doc = _read_json_object(failure)
            row["status"] = "failed"
            errors.append(": ".join(str(doc[k]) for k in ("type", "error") if doc.get(k)) or "failed (no message)")
        elif metrics.exists():
            doc = _read_json_object(metrics)
            row["status"] = str(doc.pop("status", "ok"))
            for key, value in _flatten(doc).items():
                row[f"metrics.{key}" if key in overrides and overrides[key] != value else key] = value
    except InputError as err:
        errors.append(f"{err.path.name}: {err.message}")
    if errors:
        row["status"] = "failed"
        row["error"] = " ".join("; ".join(errors).split())  # one line: a table cell cannot hold a newline
        log.warning("%s: failed: %s", job, row["error"])
    return row, list(overrides)


def _read_overrides(path: Path, parser: OverridesParser) -> dict[str, Any]:
    """``{key: value}`` of a Hydra ``overrides.yaml`` (none if the file is missing); InputError if unreadable."""
    if not path.exists():
        return {}
    try:
        lines = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise InputError(f"cannot read overrides ({err.__class__.__name__}: {err})") from None
    if not isinstance(lines, list) or not all(isinstance(line, str) for line in lines):
        raise InputError("expected a YAML list of key=value strings")
    try:
        parsed = parser.parse_overrides(lines)
    except HydraException as err:
        raise InputError(f"not a Hydra override ({err})") from None
    out = {}
    for override in parsed:
        key = override.key_or_group + (f"@{override.package}" if override.package else "")
        value = override.value()
        out[key] = value if value is None or isinstance(value, (str, int, float, bool)) else \
            override.get_value_element_as_str()
    return out


def _read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``; InputError (with ``path``) if it cannot be read or is not an object."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise InputError(f"invalid JSON ({err})", path=path) from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read file ({err.__class__.__name__}: {err})", path=path) from None
    if not isinstance(doc, dict):
        raise InputError(f"expected a JSON object, got {type(doc).__name__}", path=path)
    return doc


def _flatten(doc: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as dotted keys; lists as JSON text, so that every cell is a scalar."""
    flat: dict[str, Any] = {}
    for key, value in doc.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = json.dumps(value) if isinstance(value, list) else value
    return flat


def summary_columns(df: pd.DataFrame) -> list[str]:
    """The columns worth reading in a printed run table: job, status, overrides, map and trajectory quality,
    speed, error (those ``df`` has, in that order); files keep every column."""
    wanted = ["job", "status", *df.attrs.get(OVERRIDES_ATTR, []), *SUMMARY_METRICS, "error"]
    return [c for c in dict.fromkeys(wanted) if c in df.columns]


def write_table(df: pd.DataFrame, out_dir: str | Path, stem: str = "table") -> tuple[Path, Path]:
    """Write ``df`` as ``stem.csv`` (every column, full precision) and ``stem.md`` (``summary_columns``, rounded)
    into ``out_dir``, each atomically; returns both paths."""
    out_dir = Path(out_dir)
    csv_path = atomic_write_text(out_dir / f"{stem}.csv", df.to_csv(index=False))
    md_path = atomic_write_text(out_dir / f"{stem}.md", markdown(df[summary_columns(df)]) + "\n")
    return csv_path, md_path
