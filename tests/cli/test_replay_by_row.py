"""``bha trajectory --study FILE --realization N``: one row replayed as the simulate stage ran it.

What these protect: a design too large for the memory is refused in seconds, as ``bha sample``
refuses it, instead of being built to replay one row; a study changed since ``bha sample`` is
refused with the words every stage uses, not "the store was made by other code"; and a replayed
envelope member of ``envelope.rates_only`` retires at its onset as the stored one did, so the
replay agrees with the stored result in every column; a rate member replays to the horizon its
part holds (not ``t_end``), to the same columns; a recording too large for memory is refused at
once with its size, as plain ``bha trajectory`` refuses it.
"""

from __future__ import annotations

from pathlib import Path

import pipeline.study.load as size
from pipeline.cli.commands import main
from tests.helpers import edit_study, one_line_error, run_stages, write_study

STUDY = "configs/study-tiny.yaml"


def test_a_design_too_large_for_the_memory_is_refused_before_it_is_built(project, capsys, monkeypatch):
    edit_study(STUDY, lambda t: t["sensitivity"].update(n=2 ** 21))  # 20,971,544 realizations
    monkeypatch.setattr(size, "available_memory", lambda: 24 * 2 ** 30)
    capsys.readouterr()
    assert main(["trajectory", "--study", STUDY, "--realization", "0"]) == 2
    err = one_line_error(capsys)
    assert "sensitivity.n" in err and "GiB this machine has available" in err, err


def test_a_study_changed_since_sampling_is_refused_as_every_stage_refuses_it(project, capsys):
    run_stages(STUDY, "sample", "simulate")
    edit_study(STUDY, lambda t: t.update(seed=t["seed"] + 1))
    capsys.readouterr()
    assert main(["trajectory", "--study", STUDY, "--realization", "0"]) == 2
    err = one_line_error(capsys)
    assert "changed since `bha sample`" in err and "seed" in err, err
    assert "made by other code" not in err


def test_a_retired_envelope_member_replays_to_its_stored_result(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)

    def edit(tree):
        tree["scenarios"]["cases"] = {}
        tree["envelope"].update(target={"event": "contact", "rate_per_hour": 60.0}, rates_only=True,
                                rpm={"low": 52.0, "high": 56.0, "resolution": 4.0})

    study = write_study(Path.cwd(), "study-tiny-review.yaml", name="retiring", edit=edit)
    run_stages(study, "sample", "simulate")
    import pandas as pd

    results = pd.read_parquet("data/retiring/results")
    retired = results[results["retired_time"].notna()]
    assert len(retired), "the test needs a member that retired"
    row = int(retired["realization"].iloc[0])
    capsys.readouterr()
    main(["trajectory", "--study", study, "--realization", str(row)])
    out = capsys.readouterr().out
    assert "identical to the stored result in every column" in out, out


def test_a_recording_too_large_is_refused_at_once_with_its_size(project, capsys):
    edit_study(STUDY, lambda t: t["simulation"].update(t_end=100_000.0, sub_windows=4))  # 10^9 steps of 1e-4 s
    capsys.readouterr()
    assert main(["trajectory", "--study", STUDY, "--realization", "0", "--every", "1"]) == 2
    err = one_line_error(capsys)
    assert "--every" in err and "GiB" in err and "more than 2 GiB" in err, err


def test_a_rate_member_replays_to_the_horizon_its_part_holds(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    study = write_study(Path.cwd(), "study-tiny-rates.yaml")
    run_stages(study, "sample", "simulate")
    import pandas as pd

    results = pd.read_parquet("data/tiny-rates/results")
    longest = results[results["horizon"] == results["horizon"].max()]
    assert longest["horizon"].iloc[0] > 8.0, "the test needs a member run past t_end"
    row = int(longest["realization"].iloc[0])
    capsys.readouterr()
    main(["trajectory", "--study", study, "--realization", str(row)])
    out = capsys.readouterr().out
    assert "identical to the stored result in every column" in out, out
