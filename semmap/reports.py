"""Tables in the Markdown reports, generated from the CSV files they name (``experiments/make_reports.py``)."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from semmap.errors import InputError
from semmap.tables import markdown

#: The folders (relative to the repository) whose Markdown files hold generated tables.
MARKDOWN_ROOTS = ("reports", "docs")
_TABLE = re.compile(r"(<!-- table: (?P<csv>[^ ]+?)(?: digits=(?P<digits>\d+))? -->\n)(?P<body>.*?)(<!-- end table -->)",
                    re.DOTALL)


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
