"""``bha compare`` of ambiguous names and malformed kept files.

What these protect: a name that is both a tag and a branch, or a ref and a DVC experiment, is
refused by name (git alone would pick one silently), while the full names and a plain unambiguous
name still work; a metrics.json that is valid JSON but not an object, not UTF-8, or nested very
deep is exit 2 naming the file and the revision (never "internal error"); a plot CSV without the
columns its figure needs is a note on the page, and the rest is compared; two compares at once
into one page both finish with a whole page; a branch named ``workspace`` and a revision
expression on an ambiguous name (``twin~0``) are refused like the bare name; a named pipe or a
link to an endless device among the kept files is refused by name, never opened; a plot too large
to draw is named on the page and in the terminal, and the page comes back in seconds; an --out
whose name (with its temporary's) is too long is refused before any revision is read.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.cli.commands import main
from tests.cli.projects import git


def _err(capsys) -> str:
    return capsys.readouterr().err


def test_a_name_of_a_tag_and_a_branch_is_refused(history, capsys):
    git("tag", "twin", "HEAD~1")
    git("branch", "twin", "HEAD")
    assert main(["compare", "twin"]) == 2
    err = _err(capsys)
    assert "'twin' is ambiguous" in err and "refs/tags/twin" in err and "refs/heads/twin" in err, err
    assert main(["compare", "refs/tags/twin", "refs/heads/twin", "--out", "reports/twins.html"]) == 0


def test_a_name_of_a_ref_and_an_experiment_is_refused(history, capsys):
    git("branch", "tame-kite", "HEAD~1")  # the experiment's name is tame-kite too
    assert main(["compare", "tame-kite"]) == 2
    err = _err(capsys)
    assert "ambiguous" in err and "refs/exps/ab/cdef0123/tame-kite" in err and "refs/heads/tame-kite" in err, err


def test_an_unambiguous_experiment_name_still_resolves(history, capsys):
    assert main(["compare", "tame-kite", "--out", "reports/one.html"]) == 0


@pytest.mark.parametrize("content, needle", [
    (b"[1, 2, 3]", "holds a JSON list, not the object of metrics bha writes"),
    (b"\"a text\"", "holds a JSON str"),
    (b"{\"a\": \"\xff\xfe\"}", "is not UTF-8 text"),
    (b"{\"a\": " + b"[" * 100000 + b"]" * 100000 + b"}", "nests too deep"),
    (b"{\"a\": " * 5000 + b"1" + b"}" * 5000, "nests too deep"),
])
def test_a_malformed_metrics_file_is_named_with_its_revision(history, capsys, content, needle):
    Path("data/review/metrics.json").write_bytes(content)
    assert main(["compare", "workspace"]) == 2
    err = _err(capsys)
    assert "data/review/metrics.json at workspace" in err and needle in err, err
    assert "internal error" not in err


@pytest.mark.parametrize("content, needle", [
    ("label,value\nc / op,1\n", "lacks the columns estimate, low, high"),
    ("label,estimate,low,high\nc / op,x,y,z\n", "not numeric"),
    ("\xff\xfe", "is not UTF-8"),
])
def test_a_plot_without_its_columns_is_a_note_on_the_page(history, capsys, content, needle):
    path = Path("data/review/plots/rate_ratio.csv")
    path.write_bytes(content.encode("latin-1") if content.startswith("\xff") else content.encode())
    assert main(["compare", "HEAD", "workspace", "--out", "reports/notes.html"]) == 0
    page = Path("reports/notes.html").read_text()
    assert "data/review/plots/rate_ratio.csv at workspace" in page and needle in page, needle
    assert "rate_curve" in page  # the other plot is still drawn


def test_two_compares_into_one_page_both_write_a_whole_page(history):
    # two commands, as two users start them: two processes (matplotlib, which draws the page's
    # figures, is not thread-safe, so two compares in threads of one process are no user's case)
    runs = [subprocess.Popen([sys.executable, "-m", "pipeline", "compare", *names, "--out", "reports/same.html"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for names in (["HEAD"], ["HEAD~1", "workspace"])]
    finished = [run.communicate(timeout=120) for run in runs]
    assert [run.returncode for run in runs] == [0, 0], [err for _, err in finished]
    page = Path("reports/same.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and page.endswith("</html>")
    assert not [p for p in Path("reports").iterdir() if p.name != "same.html"], "no temporary file is left"
    assert json.loads(Path("data/review/metrics.json").read_text())


@pytest.mark.parametrize("name", ["twin~0", "twin^0", "twin^{commit}", "twin@{0}"])
def test_an_expression_on_an_ambiguous_name_is_refused(history, capsys, name):
    git("tag", "twin", "HEAD~1")
    git("branch", "twin", "HEAD")
    assert main(["compare", name]) == 2
    err = _err(capsys)
    assert f"{name!r} starts from 'twin', which is ambiguous" in err and "refs/tags/twin" in err, err
    assert main(["compare", "refs/tags/twin~0", "--out", "reports/tag.html"]) == 0  # a full name is not


def test_a_branch_named_workspace_is_not_taken_for_the_working_tree(history, capsys):
    git("branch", "workspace", "HEAD~1")
    assert main(["compare", "workspace"]) == 2
    err = _err(capsys)
    assert "'workspace' names the working tree and also refs/heads/workspace" in err, err
    assert main(["compare", "refs/heads/workspace", "--out", "reports/branch.html"]) == 0


def _compare_within(seconds: float, *argv: str) -> subprocess.CompletedProcess:
    """``bha compare`` in a process of its own, killed after ``seconds`` (a hang fails the test)."""
    return subprocess.run([sys.executable, "-m", "pipeline", "compare", *argv], capture_output=True, text=True,
                          timeout=seconds)


@pytest.mark.parametrize("make, words", [
    (lambda path: os.mkfifo(path), "is a named pipe, not a regular file"),
    (lambda path: os.symlink("/dev/zero", path), "is a character device, not a regular file (a link to it)"),
])
@pytest.mark.parametrize("kept", ["data/review/metrics.json", "data/review/plots/rate_ratio.csv"])
def test_a_pipe_or_a_device_among_the_kept_files_is_refused_without_opening_it(history, make, words, kept):
    Path(kept).unlink()
    make(kept)
    done = _compare_within(60, "workspace", "--out", "reports/pipe.html")
    assert done.returncode == 2 and f"{kept} in the workspace {words}" in done.stderr, done.stderr


def test_a_plot_too_large_to_draw_is_named_and_the_page_comes_back_in_seconds(history, capsys):
    rows = "".join(f"c{k} / op,0.3,0.15,0.6,safer\n" for k in range(20_000))
    Path("data/review/plots/rate_ratio.csv").write_text("label,estimate,low,high,verdict\n" + rows)
    start = time.perf_counter()
    assert main(["compare", "HEAD", "workspace", "--out", "reports/large.html"]) == 0
    assert time.perf_counter() - start < 60  # 20,000 intervals drawn took minutes
    out, page = capsys.readouterr().out, Path("reports/large.html").read_text()
    note = "data/review/plots/rate_ratio.csv at workspace has 20,000 rows, more than the 100 a comparison draws"
    assert f"not drawn: {note}" in out and note in page, out


def test_an_interval_plot_at_the_bound_is_drawn(history, capsys):
    from pipeline.cli.compare import MAX_INTERVAL_ROWS

    rows = "".join(f"c{k} / op,0.3,0.15,0.6,safer\n" for k in range(MAX_INTERVAL_ROWS))
    Path("data/review/plots/rate_ratio.csv").write_text("label,estimate,low,high,verdict\n" + rows)
    assert main(["compare", "workspace", "--out", "reports/bound.html"]) == 0
    assert "not drawn" not in capsys.readouterr().out


def test_an_out_name_too_long_for_its_temporary_is_refused_before_any_revision_is_read(history, capsys):
    name = "a" * 245 + ".html"  # 250 bytes: the file fits in 255, its temporary does not
    assert main(["compare", "HEAD", "--out", f"reports/{name}"]) == 2
    err = _err(capsys)
    assert "--out" in err and "has a file name of 250 bytes" in err and "internal error" not in err, err
    assert not Path("reports").exists() or not list(Path("reports").iterdir())
