"""The pandas lines of the design-review guide do what its text says they do: each line is read
from the page and run on a verdicts table laid out as the analysis writes it (every candidate x
case x event of the shipped review), so a query that matches more rows than it promises fails
here, as the one that selected by ``rpm == 45`` did (the mud case runs at 45 rpm too)."""

from __future__ import annotations

import itertools
import re

import pandas as pd

from tests.helpers import REPO

GUIDE = (REPO / "docs" / "guide" / "design-review.md").read_text(encoding="utf-8")

#: The shipped review's cases: (name, rpm, medium).
CASES = (("operating-point", 45.0, "air"), ("rpm-48", 48.0, "air"), ("mud", 45.0, "mud"))
CANDIDATES = ("paper-bha", "stabilizer-309", "stabilizer-310", "span-19")


def verdicts() -> pd.DataFrame:
    """A verdicts table of the review's layout: one row per candidate, case and event."""
    rows = [{"candidate": candidate, "case": case, "rpm": rpm, "weight_on_bit": 20000.0, "medium": medium,
             "event": event, "rate_per_hour": 1.0, "rate_low": 0.5, "rate_high": 2.0, "ratio": 1.0,
             "ratio_low": 0.5, "ratio_high": 2.0, "verdict": "indistinguishable"}
            for candidate, (case, rpm, medium), event in itertools.product(CANDIDATES, CASES,
                                                                          ("contact", "backward_whirl"))]
    return pd.DataFrame(rows)


def verdict_query(text: str) -> str:
    """The guide's query of verdicts.parquet (the string inside ``.query(...)``)."""
    (query,) = re.findall(r'verdicts\.parquet"\)\.query\("([^"]+)"\)', text)
    return query


def test_the_guides_verdict_line_returns_the_one_row_it_promises():
    assert "the 309 mm stabilizer's contact verdict at the operating point (one\n   row)" in GUIDE
    chosen = verdicts().query(verdict_query(GUIDE))
    assert len(chosen) == 1
    assert chosen.iloc[0][["candidate", "case", "event"]].tolist() == ["stabilizer-309", "operating-point", "contact"]


def test_the_former_line_is_refused_by_the_same_check():
    former = ('pd.read_parquet("data/my-review/analysis/verdicts.parquet").query("candidate == \'stabilizer-309\' '
              'and rpm == 45 and event == \'contact\'")')
    assert len(verdicts().query(verdict_query(former))) == 2  # the operating point and the mud case
