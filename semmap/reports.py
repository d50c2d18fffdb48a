"""Generated parts of the Markdown reports and the README (``experiments/make_reports.py``).

A table block is rewritten from the CSV it names, an output block from the text file it names (a command's
output as a run printed it, kept beside its provenance)::

    <!-- table: registration/bench.csv -->         <!-- output: demo/make_demo.txt -->
    | ... generated ... |                          ```
    <!-- end table -->                             ... the file's text ...
                                                   ```
                                                   <!-- end output -->
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from semmap.errors import InputError
from semmap.tables import markdown

#: The folders (relative to the repository) whose Markdown files hold generated blocks, and the single files.
MARKDOWN_ROOTS = ("reports", "docs")
MARKDOWN_FILES = ("README.md",)
_TABLE = re.compile(r"(<!-- table: (?P<csv>[^ ]+?)(?: digits=(?P<digits>\d+))? -->\n)(?P<body>.*?)(<!-- end table -->)",
                    re.DOTALL)
_OUTPUT = re.compile(r"(<!-- output: (?P<file>[^ ]+?) -->\n)(?P<body>.*?)(<!-- end output -->)", re.DOTALL)


def render(text: str, folder: Path) -> str:
    """``text`` with every table and output block regenerated from the file it names (relative to ``folder``)."""
    return render_outputs(render_tables(text, folder), folder)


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
