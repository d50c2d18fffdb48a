"""Regenerate every table and output block in ``reports/``, ``docs/`` and the README (``make reports``).

First the README's headline table (``reports/headline.csv``) is assembled from the detector reports' CSVs.

A table is written between a marker naming its CSV (relative to the Markdown file) and an end marker, an output
block from the text file it names (``semmap.reports``)::

    <!-- table: registration/bench.csv -->
    | ... generated ... |
    <!-- end table -->

``--check`` changes nothing and exits 1 naming each file whose blocks differ from their sources (the test suite
runs it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from semmap.reports import MARKDOWN_FILES, MARKDOWN_ROOTS, headline_table, render

#: The README's headline results, assembled from the detector reports' CSVs (``semmap.reports.headline_table``).
HEADLINE = "reports/headline.csv"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only name the files whose blocks are stale")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    stale = []
    reports = root / "reports" / "detectors"
    headline = headline_table(pd.read_csv(reports / "omq.csv"), pd.read_csv(reports / "default_registration.csv"),
                              pd.read_csv(root / "reports" / "segmenter" / "lift2d_twins.csv"))
    fresh_csv = headline.to_csv(index=False)
    if not (root / HEADLINE).exists() or (root / HEADLINE).read_text() != fresh_csv:
        stale.append(Path(HEADLINE))
        if not args.check:
            (root / HEADLINE).write_text(fresh_csv)
    paths = [path for folder in MARKDOWN_ROOTS for path in sorted((root / folder).rglob("*.md"))]
    for path in [*paths, *(root / name for name in MARKDOWN_FILES)]:
        text = path.read_text()
        fresh = render(text, path.parent)
        if fresh != text:
            stale.append(path.relative_to(root))
            if not args.check:
                path.write_text(fresh)
    for path in stale:
        sys.stdout.write(f"{'stale' if args.check else 'regenerated'}: {path}\n")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
