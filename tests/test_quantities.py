"""The one registry of the results' quantities and sub-window families
(``pipeline/reference/quantities.py``) and the BHA keys of the data dictionary: the kernel writes
exactly the registry's columns, in order, with its dtype kinds; the model's own sub-window names
are the registry's; the vocabulary's unit spellings come from the stored units; and each check
that guards the registry or the dictionary refuses what it should."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.model.params import config_keys, load_params
from pipeline.model.solver import SUB_WINDOW_COLUMNS, RunSettings, simulate_ensemble
from pipeline.reference import data_dictionary, quantities
from pipeline.reference.quantities import QUANTITIES, SUB_WINDOW_FAMILIES, Quantity, SubWindowFamily
from pipeline.reference.vocabulary import QUANTITIES as SHOWN
from pipeline.store.result_schema import expected_columns


def _kind(series: pd.Series) -> str:
    return "category" if isinstance(series.dtype, pd.CategoricalDtype) else series.dtype.kind


@pytest.mark.parametrize("stepping", ["fixed", "adaptive"])
def test_the_kernel_writes_the_registrys_columns_in_order_with_its_kinds(stepping):
    settings = RunSettings(t_end=0.2, dt=1e-4, stepping=stepping, sub_windows=4)
    table = simulate_ensemble(load_params(), [np.array([0.3, 1.0])] * 2, settings, threads=1).quantities
    registry = [(q.name, q.kind) for q in QUANTITIES] + [
        (f"sw{k:02d}_{f.name}", f.kind) for k in range(4) for f in SUB_WINDOW_FAMILIES]
    assert [(name, _kind(table[name])) for name in table.columns] == registry
    assert list(table.columns) == expected_columns([], 4)  # the results schema asks for the same


def test_the_registrys_sub_window_families_are_the_models():
    # the model does not import the registry (a wording change must not change the code
    # fingerprint), so it names the families itself
    assert tuple(f.name for f in SUB_WINDOW_FAMILIES) == SUB_WINDOW_COLUMNS


def test_the_vocabulary_spells_the_stored_units_as_the_report_reads_them():
    assert {n for n, q in SHOWN.items() if q.unit == "count"} == {"impact_count", "impact_count_after_burn_in"}
    assert {n for n, q in SHOWN.items() if q.unit == "bool"} == {
        "contacted", "contacted_after_burn_in", "backward_whirl", "rolling"}
    assert {n for n, q in SHOWN.items() if q.unit == "-"} == {
        "contact_time_fraction", "contact_time_fraction_after_burn_in"}
    assert SHOWN["r_max"].unit == "m" and SHOWN["r_max"].shown_unit == "mm" and SHOWN["status"].unit == ""
    assert list(SHOWN) == [q.name for q in QUANTITIES]


def _quantity(**changes) -> Quantity:
    fields = dict(name="q", unit="m", kind="f", meaning="A length.", symbol="q", label="q", definition="q")
    return Quantity(**{**fields, **changes})


def test_a_registry_entry_with_an_unknown_kind_or_a_display_spelling_is_refused():
    _quantity()  # the entry itself is fine
    with pytest.raises(ValueError, match="unknown dtype kind 'u'"):
        _quantity(kind="u")
    with pytest.raises(ValueError, match="display spelling"):
        _quantity(unit="-")
    with pytest.raises(ValueError, match="display spelling"):
        _quantity(unit="count", kind="i")
    with pytest.raises(ValueError, match="has no unit"):
        _quantity(unit="1", kind="b")
    with pytest.raises(ValueError, match="unknown dtype kind"):
        SubWindowFamily("f", "1", "d", "Share of sub-window {k}.")
    with pytest.raises(ValueError, match=r"\{k\}"):
        SubWindowFamily("f", "1", "f", "Share of a sub-window.")


def test_a_name_given_twice_is_refused():
    assert quantities.checked((_quantity(name="a"), _quantity(name="b")))
    with pytest.raises(ValueError, match=r"given twice: \['a'\]"):
        quantities.checked((_quantity(name="a"), _quantity(name="b"), _quantity(name="a")))


def test_the_data_dictionary_describes_exactly_the_bha_schemas_keys():
    assert list(data_dictionary.BHA_KEYS) == config_keys()
    assert data_dictionary.TABLES["designs"].columns[3:] == data_dictionary.BHA_KEYS
    meanings = {key: data_dictionary.COLUMNS[key] for key in config_keys()}
    assert list(data_dictionary.described_keys(config_keys(), meanings)) == config_keys()
    with pytest.raises(ValueError, match=r"without a meaning: \['initial.vy'\]"):
        data_dictionary.described_keys(config_keys(), {k: v for k, v in meanings.items() if k != "initial.vy"})
    with pytest.raises(ValueError, match=r"meanings of no BHA key: \['collar.colour'\]"):
        data_dictionary.described_keys(config_keys(), {**meanings, "collar.colour": meanings["collar.length"]})


def test_the_sobol_quantities_are_numeric_results_columns_and_a_word_is_refused():
    from pipeline.reference.quantities import SOBOL_QUANTITIES, sobol_quantities
    from pipeline.study.schema import SOBOL_QUANTITIES as SCHEMA_SOBOL

    assert SCHEMA_SOBOL is SOBOL_QUANTITIES  # the study schema takes the registry's list
    assert {"r_max", "contacted_after_burn_in", "impact_count"} <= set(SOBOL_QUANTITIES)
    with pytest.raises(ValueError, match="status"):
        sobol_quantities(("r_max", "status"))  # a category has no replicate mean
    with pytest.raises(ValueError, match="r_maximum"):
        sobol_quantities(("r_maximum",))  # not a results column
