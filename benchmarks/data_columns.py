"""Every data column of every study, before and after a change that must not move a number (a
refactoring, a module moved): the files of two ``data/`` folders compared column by column.

Run: ``python -m benchmarks.data_columns BEFORE/data AFTER/data [study ...]`` (every study of
BEFORE by default), for example with BEFORE a copy of ``data/`` taken before the change and AFTER
the project's ``data/`` after ``dvc repro``. Each study's design, results parts, trajectories and
rare-event files are read with pyarrow and every column compared as Arrow arrays (values, nulls
and type); the file bytes may differ (a part records the code fingerprint that computed it). It
prints one line per folder and exits 1 when a file is missing or a column differs.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.parquet as pq

FOLDERS = ("design.parquet", "results", "trajectories", "rare_events")


def compare_study(before: Path, after: Path) -> tuple[list[str], int, set[str]]:
    """(differences in words, columns compared, columns only after) of one study's folders
    ``before`` and ``after``. A column only after is new, not a moved number: it is listed, and
    the columns both have are compared; a column gone after is a difference."""
    problems, compared, added = [], 0, set()
    for folder in FOLDERS:
        pattern = folder if folder.endswith(".parquet") else f"{folder}/*.parquet"
        old = {p.name: p for p in before.glob(pattern)}
        new = {p.name: p for p in after.glob(pattern)}
        problems += [f"{folder}: {name} only before" for name in sorted(set(old) - set(new))]
        problems += [f"{folder}: {name} only after" for name in sorted(set(new) - set(old))]
        for name in sorted(set(old) & set(new)):
            a, b = pq.read_table(old[name]), pq.read_table(new[name])
            gone = [c for c in a.column_names if c not in b.column_names]
            if gone:
                problems.append(f"{folder}/{name}: columns {gone} gone after")
            added |= {c for c in b.column_names if c not in a.column_names}
            for column in [c for c in a.column_names if c in b.column_names]:
                compared += 1
                x, y = a[column].combine_chunks(), b[column].combine_chunks()
                if x.type != y.type or not x.equals(y):
                    problems.append(f"{folder}/{name}: column {column} differs")
    return problems, compared, added


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    before, after = Path(argv[0]), Path(argv[1])
    studies = argv[2:] or sorted(p.name for p in before.iterdir() if p.is_dir())
    failed, total = False, 0
    for study in studies:
        problems, compared, added = compare_study(before / study, after / study)
        total += compared
        print(f"{study}: {compared} columns compared, {len(problems)} differ"
              + (f"; new columns after: {', '.join(sorted(added))}" if added else ""))
        for problem in problems:
            print(f"  {problem}")
        failed |= bool(problems)
    print(f"{total} columns compared in {len(studies)} studies: {'some differ' if failed else 'every one the same'}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
