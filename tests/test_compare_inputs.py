"""``bha compare`` of ambiguous names and malformed kept files.

What these protect: a name that is both a tag and a branch, or a ref and a DVC experiment, is
refused by name (git alone would pick one silently), while the full names and a plain unambiguous
name still work; a metrics.json that is valid JSON but not an object, not UTF-8, or nested very
deep is exit 2 naming the file and the revision (never "internal error"); a plot CSV without the
columns its figure needs is a note on the page, and the rest is compared; two compares at once
into one page both finish with a whole page.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest

from pipeline.cli.commands import main
from tests.test_compare import _git, history  # noqa: F401


def _err(capsys) -> str:
    return capsys.readouterr().err


def test_a_name_of_a_tag_and_a_branch_is_refused(history, capsys):  # noqa: F811
    _git("tag", "twin", "HEAD~1")
    _git("branch", "twin", "HEAD")
    assert main(["compare", "twin"]) == 2
    err = _err(capsys)
    assert "'twin' is ambiguous" in err and "refs/tags/twin" in err and "refs/heads/twin" in err, err
    assert main(["compare", "refs/tags/twin", "refs/heads/twin", "--out", "reports/twins.html"]) == 0


def test_a_name_of_a_ref_and_an_experiment_is_refused(history, capsys):  # noqa: F811
    _git("branch", "tame-kite", "HEAD~1")  # the experiment's name is tame-kite too
    assert main(["compare", "tame-kite"]) == 2
    err = _err(capsys)
    assert "ambiguous" in err and "refs/exps/ab/cdef0123/tame-kite" in err and "refs/heads/tame-kite" in err, err


def test_an_unambiguous_experiment_name_still_resolves(history, capsys):  # noqa: F811
    assert main(["compare", "tame-kite", "--out", "reports/one.html"]) == 0


@pytest.mark.parametrize("content, needle", [
    (b"[1, 2, 3]", "holds a JSON list, not the object of metrics bha writes"),
    (b"\"a text\"", "holds a JSON str"),
    (b"{\"a\": \"\xff\xfe\"}", "is not UTF-8 text"),
    (b"{\"a\": " + b"[" * 100000 + b"]" * 100000 + b"}", "nests too deep"),
    (b"{\"a\": " * 5000 + b"1" + b"}" * 5000, "nests too deep"),
])
def test_a_malformed_metrics_file_is_named_with_its_revision(history, capsys, content, needle):  # noqa: F811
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
def test_a_plot_without_its_columns_is_a_note_on_the_page(history, capsys, content, needle):  # noqa: F811
    path = Path("data/review/plots/rate_ratio.csv")
    path.write_bytes(content.encode("latin-1") if content.startswith("\xff") else content.encode())
    assert main(["compare", "HEAD", "workspace", "--out", "reports/notes.html"]) == 0
    page = Path("reports/notes.html").read_text()
    assert "data/review/plots/rate_ratio.csv at workspace" in page and needle in page, needle
    assert "rate_curve" in page  # the other plot is still drawn


def test_two_compares_into_one_page_both_write_a_whole_page(history, capsys):  # noqa: F811
    codes = []

    def run(names):
        codes.append(main(["compare", *names, "--out", "reports/same.html"]))

    threads = [threading.Thread(target=run, args=(names,)) for names in (["HEAD"], ["HEAD~1", "workspace"])]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert codes == [0, 0]
    page = Path("reports/same.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and page.endswith("</html>")
    assert not [p for p in Path("reports").iterdir() if p.name != "same.html"], "no temporary file is left"
    assert json.loads(Path("data/review/metrics.json").read_text())
