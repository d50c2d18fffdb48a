"""Regenerate every table and output block in ``reports/``, ``docs/`` and the README (``make reports``).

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

from semmap.reports import MARKDOWN_FILES, MARKDOWN_ROOTS, render


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only name the files whose blocks are stale")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    stale = []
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
