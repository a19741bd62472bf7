"""Stored reference values of the tiny study, and how far another machine may move them.

On one machine with one package set (constraints.txt) every output is bit-identical run after
run; that is what the committed dvc.lock records. On another machine with the same package set,
numba compiles the kernel for that CPU and numpy and the C library choose their own vector code,
so a number may differ in its last bits. :data:`RELATIVE_TOLERANCE` is how far the tiny study's
per-realization quantities may then move: a one-ulp change of an input moves them by at most
about 1e-12 relative over the tiny study's 3 s (measured in tests/test_reproducibility.py), so
1e-9 leaves three orders of magnitude for rounding differences and still catches any change of
the physics, the draws or the stepping.

Regenerate the stored values (only after a change that is meant to move the numbers, and say so):

    python -m tests.reference_values
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from tests.helpers import TEST_DATA, data_columns, read_results, run_stages, write_study

#: The tiny study's per-realization results (every data column), as regenerated above.
REFERENCE = TEST_DATA / "tiny-reference.csv"

#: How far a floating-point quantity may move on another machine, relative (see above).
RELATIVE_TOLERANCE = 1e-9


def tiny_results(study_file: str = "configs/study-tiny.yaml") -> pd.DataFrame:
    """The data columns of the tiny study's results in the project of the current directory,
    sorted by realization."""
    return data_columns(read_results(study_file))


def load_reference() -> pd.DataFrame:
    return pd.read_csv(REFERENCE, keep_default_na=False, na_values=["NaN"])  # "" stays an empty text


def differences(results: pd.DataFrame, reference: pd.DataFrame,
                relative_tolerance: float = RELATIVE_TOLERANCE) -> list[str]:
    """What in ``results`` disagrees with ``reference``, one line per column: floating-point
    columns within ``relative_tolerance`` (NaN only where the reference has NaN), every other
    column exactly (compared as text, which is how the reference stores it). Empty when they agree."""
    found = []
    missing, extra = set(reference.columns) - set(results.columns), set(results.columns) - set(reference.columns)
    if missing or extra:
        found.append(f"columns: missing {sorted(missing)}, not in the reference {sorted(extra)}")
    if len(results) != len(reference):
        return found + [f"rows: {len(results)} against {len(reference)} in the reference"]
    for column in [c for c in reference.columns if c in results.columns]:
        mine, theirs = results[column].reset_index(drop=True), reference[column]
        if pd.api.types.is_float_dtype(mine.dtype):
            a, b = mine.to_numpy(float), theirs.to_numpy(float)
            agree = np.isclose(a, b, rtol=relative_tolerance, atol=0.0, equal_nan=True)
            if not agree.all():
                row = int(np.flatnonzero(~agree)[0])
                found.append(f"{column}: {int((~agree).sum())} values differ, first at row {row}: "
                             f"{a[row]!r} against {b[row]!r}")
        else:
            text = mine.astype(str).to_numpy()
            stored = theirs.astype(str).to_numpy()
            if not np.array_equal(text, stored):
                row = int(np.flatnonzero(text != stored)[0])
                found.append(f"{column}: differs at row {row}: {text[row]!r} against {stored[row]!r}")
    return found


def regenerate() -> Path:
    """Run the tiny study (sample, simulate) in a scratch project and store its results."""
    here = Path.cwd()
    with tempfile.TemporaryDirectory() as scratch:
        try:
            os.chdir(scratch)
            run_stages(write_study(Path(scratch)), "sample", "simulate")
            frame = tiny_results()
        finally:
            os.chdir(here)
    frame.to_csv(REFERENCE, index=False, na_rep="NaN")  # floats as their shortest round-trip text
    return REFERENCE


if __name__ == "__main__":
    print(f"wrote {regenerate()}")
