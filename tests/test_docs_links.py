"""Every relative Markdown link in README.md, CHANGELOG.md and docs/**/*.md names a file that exists,
and a ``file#anchor`` link a heading of that file (GitHub's slugs). Web links and pure ``#anchor``
links are not checked."""

import re
from pathlib import Path

import pytest
from tests.helpers import REPO

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
PAGES = sorted([REPO / "README.md", REPO / "CHANGELOG.md", *(REPO / "docs").rglob("*.md")])


def _slug(heading: str) -> str:
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    anchors, fence = set(), False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
        elif not fence and re.match(r"^#{1,6} ", line):
            anchors.add(_slug(line.lstrip("#")))
    return anchors


def broken_links(text: str, page: Path) -> list[str]:
    """The relative links in ``text`` (a page at ``page``) that do not resolve."""
    broken, fence = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
            continue
        if fence:
            continue
        for target in LINK.findall(line):
            if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                continue
            path, _, anchor = target.partition("#")
            resolved = (page.parent / path).resolve()
            if not resolved.exists():
                broken.append(target)
            elif anchor and resolved.suffix == ".md" and anchor not in _anchors(resolved):
                broken.append(target)
    return broken


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(page):
    assert broken_links(page.read_text(encoding="utf-8"), page) == []


@pytest.mark.parametrize("text, broken", [
    ("see [the guide](docs/guide/nowhere.md)", ["docs/guide/nowhere.md"]),
    ("see [perf](docs/performance.md#no-such-heading)", ["docs/performance.md#no-such-heading"]),
    ("see [perf](docs/performance.md#first-run) and [web](https://example.org) and [here](#x)", []),
])
def test_a_broken_link_is_refused(text, broken):
    assert broken_links(text, REPO / "README.md") == broken
