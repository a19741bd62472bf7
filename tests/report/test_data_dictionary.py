"""The one vocabulary of the data: every table the stages write and every column
in it is in ``pipeline/reference/data_dictionary.py``, the units it gives agree with the units the code
states elsewhere, each analysis file carries them in its Parquet field metadata, and
``docs/data.md`` is exactly what ``python -m pipeline.reference.data_docs`` writes."""

from __future__ import annotations

import pandas as pd
import pyarrow.parquet as pq
import pytest

from pipeline.reference.data_dictionary import TABLES, column
from pipeline.reference.data_docs import markdown, table_columns
from tests.helpers import REPO

STUDIES = ["tiny_report", "review_report", "rare_report", "repro_report"]


def test_docs_data_md_is_the_generated_one():
    committed = (REPO / "docs" / "data.md").read_text(encoding="utf-8")
    assert committed == markdown(), "regenerate: python -m pipeline.reference.data_docs > docs/data.md"


@pytest.mark.parametrize("variant", STUDIES)
def test_every_column_the_stages_write_is_in_the_dictionary_with_its_unit_in_the_file(variant, request):
    rendered = request.getfixturevalue(variant)
    data = rendered.root / "data" / rendered.name
    for path in sorted((data / "analysis").glob("*.parquet")):
        name = path.stem
        assert name in TABLES, f"analysis table {name} is not in pipeline/reference/data_dictionary.py"
        schema = pq.read_schema(path)
        documented = set(table_columns(name))
        for field in schema:
            entry = column(name, field.name)  # KeyError: an undocumented column
            assert field.name in documented, f"{name}.{field.name} is missing from TABLES[{name!r}].columns"
            assert (field.metadata or {}).get(b"unit", b"").decode() == entry.unit, f"{name}.{field.name}"
    for name, path in (("design", data / "design.parquet"), ("results", next((data / "results").glob("*.parquet")))):
        for field in pq.read_schema(path):
            column(name, field.name)


def test_the_dictionary_gives_the_rates_the_units_the_rates_code_states():
    """The rates' units (pipeline.analysis.rates.tables.RATE_COLUMN_UNITS states them in words) are
    the dictionary's."""
    rates = {"rate_per_hour": "1/h", "ci_low": "1/h", "ci_high": "1/h", "mean_time_to_event_hours": "h",
             "exposure": "h", "exposure_hours": "h", "burn_in_s": "s", "t_end_s": "s", "rpm": "rpm",
             "weight_on_bit": "N", "p_exposure": "1"}
    for name, unit in rates.items():
        assert column("rates", name).unit == unit, name


def test_a_notebook_question_is_one_line(review_report):
    """Three questions a reviewer asks of the tables in a notebook (which verdict for one
    candidate at one speed, the median of a quantity, the members that whirled backward), each
    one documented line (docs/guide/design-review.md, "Your own review")."""
    analysis = review_report.root / "data" / review_report.name / "analysis"
    verdicts = pd.read_parquet(analysis / "verdicts.parquet")
    row = verdicts.query("candidate == 'stabilizer-310' and rpm == 55 and event == 'contact'")
    assert len(row) == 1 and {"rate_per_hour", "rate_low", "rate_high", "ratio", "verdict"} <= set(row.columns)
    quantiles = pd.read_parquet(analysis / "quantiles.parquet").query("quantity == 'peak_contact_force_after_burn_in'")
    assert len(quantiles) and quantiles["q50"].notna().all()
    whirled = pd.read_parquet(review_report.root / "data" / review_report.name / "results",
                              filters=[("backward_whirl", "==", True)], columns=["realization", "scenario"])
    results = review_report.results
    assert sorted(whirled["realization"]) == sorted(results.loc[results["backward_whirl"].astype(bool), "realization"])
