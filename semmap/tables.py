"""Scores as pandas tables, and tables as Markdown: the one place that decides how numbers are shown."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from semmap.types import Scores

#: Digits shown for qualities in printed tables (the files keep full precision).
DIGITS = 4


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
