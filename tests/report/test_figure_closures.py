"""The report's figures are made after their section is built (pipeline.report.cells:
``embed_figure`` queues ``make``, and the figures are made and drawn together on every core at
the end of the page). A ``make`` that reads a name its function rebinds after the call would
draw the later value: the time-step audit's figure did, with the table frame built below it.
This reads every ``embed_figure`` call of the report's modules and asserts that no lambda
handed to it reads such a name (a loop's variables are bound as default arguments)."""

from __future__ import annotations

import ast

import pytest

from tests.helpers import REPO

REPORT = REPO / "pipeline" / "report"


def _assigned_lines(function: ast.FunctionDef) -> dict[str, list[int]]:
    """Every plain name the function binds, with the lines it binds it on (assignments, loop
    targets, augmented and annotated assignments)."""
    lines: dict[str, list[int]] = {}
    for node in ast.walk(function):
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign, ast.For)):
            targets = [node.target]
        else:
            continue
        for target in targets:
            for name in ast.walk(target):
                if isinstance(name, ast.Name):
                    lines.setdefault(name.id, []).append(node.lineno)
    return lines


def _late_reads(source: str) -> list[str]:
    """``line: name`` for each name an ``embed_figure`` lambda reads that its function rebinds
    after the call, or that a loop around the call rebinds (without a default argument)."""
    found = []
    for function in ast.walk(ast.parse(source)):
        if not isinstance(function, ast.FunctionDef):
            continue
        assigned = _assigned_lines(function)
        loops = [node for node in ast.walk(function) if isinstance(node, (ast.For, ast.While))]
        for call in ast.walk(function):
            if not (isinstance(call, ast.Call) and getattr(call.func, "id", None) == "embed_figure" and call.args):
                continue
            make = call.args[0]
            assert isinstance(make, ast.Lambda), f"line {call.lineno}: embed_figure takes a lambda here"
            bound = {a.arg for a in make.args.args}
            read = {n.id for n in ast.walk(make.body) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
            inside = [loop for loop in loops if loop.lineno < call.lineno <= loop.end_lineno]
            for name in sorted(read - bound):
                lines = assigned.get(name, [])
                later = any(line > call.end_lineno for line in lines)
                in_loop = any(loop.lineno <= line <= loop.end_lineno for loop in inside for line in lines)
                if later or in_loop:
                    found.append(f"{call.lineno}: {name}")
    return found


@pytest.mark.parametrize("module", sorted(p.name for p in REPORT.glob("*.py")))
def test_no_figure_reads_a_name_rebound_after_it_is_queued(module):
    assert _late_reads((REPORT / module).read_text(encoding="utf-8")) == []


def test_the_check_finds_a_late_read():
    """The check itself, on the two shapes it must refuse and the two it must let through."""
    late = ("def section(audit):\n"
            "    frame = audit\n"
            "    figure = embed_figure(lambda: draw(frame), 'c', 'a')\n"
            "    frame = other\n")
    looped = ("def section(rows):\n"
              "    for row in rows:\n"
              "        embed_figure(lambda: draw(row), 'c', 'a')\n")
    bound = ("def section(rows):\n"
             "    for row in rows:\n"
             "        embed_figure(lambda row=row: draw(row), 'c', 'a')\n")
    earlier = ("def section(audit):\n"
               "    frame = audit\n"
               "    frame = frame.copy()\n"
               "    embed_figure(lambda: draw(frame), 'c', 'a')\n")
    assert _late_reads(late) == ["3: frame"]
    assert _late_reads(looped) == ["3: row"]
    assert _late_reads(bound) == [] and _late_reads(earlier) == []
