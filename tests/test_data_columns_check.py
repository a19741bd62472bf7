"""The check that a change moved no number (``python -m benchmarks.data_columns``): it passes on
two equal stores whatever their file bytes, lists a new column while still comparing the shared
ones, and refuses a changed value, a lost part, a lost column and a changed type."""

import shutil

import pyarrow as pa
import pyarrow.parquet as pq

from benchmarks.data_columns import compare_study, main


def study(root, name="s"):
    folder = root / name
    (folder / "results").mkdir(parents=True)
    pq.write_table(pa.table({"realization": [0, 1], "seed": [7, 8]}), folder / "design.parquet")
    for first in (0, 2):
        table = pa.table({"realization": [first, first + 1], "r_max": [0.01 * first, 0.02]})
        pq.write_table(table.replace_schema_metadata({"bha": '{"kernel": "old"}'}), folder / "results" / f"part-{first}.parquet")
    return folder


def test_equal_columns_pass_though_the_files_record_another_fingerprint(tmp_path):
    before, after = study(tmp_path / "before"), study(tmp_path / "after")
    part = after / "results" / "part-0.parquet"
    pq.write_table(pq.read_table(part).replace_schema_metadata({"bha": '{"kernel": "new"}'}), part)
    assert part.read_bytes() != (before / "results" / "part-0.parquet").read_bytes()
    assert compare_study(before, after) == ([], 6, set())
    assert main([str(tmp_path / "before"), str(tmp_path / "after")]) == 0


def test_a_new_column_is_listed_and_the_shared_ones_still_compared(tmp_path):
    before, after = study(tmp_path / "before"), study(tmp_path / "after")
    part = after / "results" / "part-0.parquet"
    pq.write_table(pq.read_table(part).append_column("retired_time", pa.array([None, None], pa.float64())), part)
    assert compare_study(before, after) == ([], 6, {"retired_time"})
    pq.write_table(pa.table({"realization": [0, 1], "r_max": [0.5, 0.02], "retired_time": [1.0, 2.0]}), part)
    problems, _, _ = compare_study(before, after)
    assert problems == ["results/part-0.parquet: column r_max differs"]


def test_a_changed_value_a_lost_part_a_lost_column_and_a_new_type_are_refused(tmp_path):
    before = study(tmp_path / "before")
    cases = {
        "value": lambda f: pq.write_table(pa.table({"realization": [0, 1], "r_max": [0.0, 0.02 + 1e-17]}),
                                          f / "results" / "part-0.parquet"),
        "part": lambda f: (f / "results" / "part-2.parquet").unlink(),
        "column": lambda f: pq.write_table(pa.table({"realization": [0, 1]}), f / "design.parquet"),
        "type": lambda f: pq.write_table(pa.table({"realization": [0, 1], "seed": [7.0, 8.0]}), f / "design.parquet"),
    }
    for what, change in cases.items():
        after = tmp_path / what
        shutil.copytree(before, after)
        change(after)
        problems, _, _ = compare_study(before, after)
        assert problems, what
    data_before, data_after = tmp_path / "data-before", tmp_path / "data-after"
    shutil.copytree(before, data_before / "s")
    shutil.copytree(tmp_path / "value", data_after / "s")
    assert main([str(data_before), str(data_after)]) == 1
