"""docs/guide/python.md's examples run as doctests, in a copy of the finished tiny project: each
``>>>`` line with its expected output, as a reader would type them into a notebook."""

from __future__ import annotations

import doctest

from tests.helpers import REPO

PAGE = REPO / "docs" / "guide" / "python.md"


def run_page(text: str) -> doctest.TestResults:
    """Run every example of ``text`` (a Markdown page) in one namespace, in the current directory."""
    test = doctest.DocTestParser().get_doctest(text, {}, PAGE.name, str(PAGE), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    return runner.summarize(verbose=False)


def test_the_python_guide_runs_as_written(tiny_copy):
    results = run_page(PAGE.read_text(encoding="utf-8"))
    assert results.attempted >= 20 and results.failed == 0


def test_an_example_whose_output_is_wrong_fails(tiny_copy):
    assert run_page(">>> 1 + 1\n3\n").failed == 1
