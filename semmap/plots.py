"""Figures of run tables: metrics against a swept parameter, per-class qualities, trajectory overlays.

Figures are drawn on ``matplotlib.figure.Figure`` objects, which render with Agg and never touch pyplot, so
no window opens, no backend is switched for the caller and no figure outlives its function. Each function
writes one PNG (atomically: a reader never sees half an image) and returns its path. ``plot_sweep`` looks at a
collected table and draws whichever of these apply.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from semmap.errors import InputError
from semmap.io.files import atomic_write
from semmap.io.tum import read_tum_trajectory
from semmap.tables import OVERRIDES_ATTR, collect_runs

log = logging.getLogger(__name__)

#: Axis labels of the metrics plotted against swept parameters.
LABELS = {"omq": "OMQ", "ate_rmse_m": "ATE RMSE (m)", "avg_pairwise": "avg pairwise quality"}

TRAJECTORY_EST = "trajectory_est.txt"
TRAJECTORY_GT = "trajectory_gt.txt"
PER_CLASS = "per_class.csv"


def plot_metric_vs(df: pd.DataFrame, x: str, ys: Sequence[str] = ("omq", "ate_rmse_m"), *, path: str | Path,
                   hue: str | None = None) -> Path:
    """``ys`` against the swept column ``x`` (one subplot per y, one line per value of ``hue``); ``ok`` jobs only.

    Jobs that share ``x`` (and ``hue``) but differ in something else are averaged into one point, so each line
    reads left to right. A y the table lacks, or has no value of, is left out; ValueError if none is left.
    """
    ok = df[df["status"] == "ok"]
    ys = [y for y in ys if y in ok and ok[y].notna().any()]
    if not ys:
        raise ValueError(f"no ok job has any of the metrics to plot against {x}")
    groups = ok.groupby(hue, dropna=False, sort=True) if hue else [(None, ok)]
    fig = Figure(figsize=(5 * len(ys), 3.8), layout="constrained")
    for ax, y in zip(fig.subplots(1, len(ys), squeeze=False)[0], ys):
        for value, group in groups:
            line = group.assign(**{x: _as_float(group[x]), y: _as_float(group[y])}).groupby(x)[y].mean().dropna()
            ax.plot(line.index, line.to_numpy(), marker="o", label=None if hue is None else f"{hue}={value}")
        ax.set(xlabel=x, ylabel=LABELS.get(y, y), title=f"{LABELS.get(y, y)} vs {x}")
        ax.grid(alpha=0.3)
        if hue:
            ax.legend(fontsize="small")
    return _save(fig, path)


def plot_per_class(per_class: pd.DataFrame, path: str | Path) -> Path:
    """Horizontal bars of each class's ``avg_pairwise`` and ``omq`` (a run's ``per_class.csv``), A to Z downwards.

    Rows of several environments are labelled ``class (environment)``; a class with no match has no bar.
    """
    table = per_class.sort_values([c for c in ("class", "environment") if c in per_class])
    labels = table["class"].astype(str)
    if "environment" in table and table["environment"].nunique() > 1:
        labels = labels + " (" + table["environment"].astype(str) + ")"
    metrics = [m for m in ("avg_pairwise", "omq") if m in table]
    if not metrics:
        raise ValueError("per-class table has neither avg_pairwise nor omq")
    height = 0.8 / len(metrics)
    rows = range(len(table))
    fig = Figure(figsize=(6, 1.5 + 0.3 * len(table) * len(metrics)), layout="constrained")
    ax = fig.subplots()
    for i, metric in enumerate(metrics):
        ax.barh([r + (i - (len(metrics) - 1) / 2) * height for r in rows], _as_float(table[metric]).fillna(0.0),
                height=height, label=metric)
    ax.set_yticks(list(rows), labels.tolist())
    ax.invert_yaxis()
    ax.set(xlabel="quality", xlim=(0, 1), title="Per-class quality")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize="small", loc="lower right")
    return _save(fig, path)


def plot_trajectories(runs: dict[str, Path], path: str | Path) -> Path:
    """Top-down (x, y) overlay of each job's ``trajectory_est.txt``, labelled by its key, over the ground truth.

    The ground truth is the ``trajectory_gt.txt`` of the first job that has one (every job of a sweep follows
    the same path). A job without a readable estimate is skipped with a warning; ValueError if none is left.
    """
    truth = next((Path(d) / TRAJECTORY_GT for d in runs.values() if (Path(d) / TRAJECTORY_GT).exists()), None)
    fig = Figure(figsize=(6, 6), layout="constrained")
    ax = fig.subplots()
    if truth is not None:
        gt = _positions(truth, "ground truth")
        if gt is not None:
            ax.plot(gt[:, 0], gt[:, 1], label="ground truth", color="black", linestyle="--", linewidth=2, zorder=3)
    drawn = 0
    for label, folder in runs.items():
        xy = _positions(Path(folder) / TRAJECTORY_EST, label)
        if xy is not None:
            ax.plot(xy[:, 0], xy[:, 1], label=label, linewidth=1.2)
            drawn += 1
    if not drawn:
        raise ValueError("no job has a readable trajectory_est.txt")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="Trajectories, top view", aspect="equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


def plot_sweep(root: str | Path, out_dir: str | Path, table: pd.DataFrame | None = None) -> list[Path]:
    """Every figure that applies to the runs under ``root`` (``table``: their ``collect_runs``, if already made).

    - ``<y>_vs_<x>.png`` for each override ``x`` that is numeric with more than one value among ``ok`` jobs:
      OMQ and ATE against it (``<y>`` the first of them the jobs have), one line per value of another varying
      override (a categorical one first) if there is one;
    - ``trajectories.png`` when the ``ok`` jobs differ in ``registration``, each labelled by its varying overrides;
    - ``per_class.png`` for a single run with a ``per_class.csv``.
    Returns the paths written (none when nothing applies).
    """
    root, out_dir = Path(root), Path(out_dir)
    table = collect_runs(root) if table is None else table
    ok = table[table["status"] == "ok"]
    overrides = [c for c in table.attrs.get(OVERRIDES_ATTR, []) if c in table]
    varying = [c for c in overrides if ok[c].nunique() > 1]
    numeric = [c for c in varying if _is_numeric(ok[c])]
    written = []
    for x in numeric:
        ys = [y for y in ("omq", "ate_rmse_m") if y in ok and ok[y].notna().any()]
        if not ys:
            continue
        hues = sorted((c for c in varying if c != x), key=lambda c: c in numeric)
        written.append(plot_metric_vs(table, x, ys, path=out_dir / f"{ys[0]}_vs_{x}.png",
                                      hue=hues[0] if hues else None))
    if "registration" in ok and ok["registration"].nunique() > 1:
        try:
            written.append(plot_trajectories(_run_labels(root, ok, overrides), out_dir / "trajectories.png"))
        except ValueError as err:
            log.warning("no trajectory plot: %s", err)
    if len(table) == 1 and (_job_dir(root, table.iloc[0]) / PER_CLASS).exists():
        csv = _job_dir(root, table.iloc[0]) / PER_CLASS
        try:
            written.append(plot_per_class(pd.read_csv(csv), out_dir / "per_class.png"))
        except (OSError, ValueError, KeyError, pd.errors.ParserError) as err:
            log.warning("no per-class plot: %s: %s", csv, err)
    return written


def _run_labels(root: Path, table: pd.DataFrame, overrides: list[str]) -> dict[str, Path]:
    """``{label: job folder}``, each job labelled by the overrides that vary (``registration=icp, ...``), or by
    its ``job`` name where those do not tell the jobs apart."""
    varying = [c for c in overrides if table[c].nunique() > 1]
    labels = [", ".join(f"{c}={row[c]}" for c in varying) for _, row in table.iterrows()]
    if not varying or len(set(labels)) < len(labels):
        labels = table["job"].tolist()
    return {label: _job_dir(root, row) for label, (_, row) in zip(labels, table.iterrows())}


def _positions(path: Path, label: str) -> np.ndarray | None:
    """The (N, 2) top-down positions of a TUM trajectory file, or None (with a warning) if it cannot be read."""
    try:
        return read_tum_trajectory(path).positions[:, :2]
    except InputError as err:
        log.warning("trajectory plot: skipping %s: %s", label, err)
        return None


def _job_dir(root: Path, row: pd.Series) -> Path:
    """The folder of a table row (``job`` is relative to ``root``, or ``root``'s own name for a single run)."""
    return root if (root / ".hydra").is_dir() else root / row["job"]


def _is_numeric(column: pd.Series) -> bool:
    """Numbers that can sit on an axis (not booleans, which pandas also counts as numeric)."""
    return pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column)


def _as_float(column: pd.Series) -> pd.Series:
    """``column`` as float64 with NaN for missing values (nullable ``Int64`` cells are ``pd.NA``)."""
    return pd.to_numeric(column, errors="coerce").astype("float64")


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
