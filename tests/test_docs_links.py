"""Every relative Markdown link in README.md, CHANGELOG.md, CONTRIBUTING.md and docs/**/*.md names a file that exists,
a ``file#anchor`` link a heading of that file and a pure ``#anchor`` link a heading of its own page
(GitHub's slugs: lowercase, punctuation but ``-`` and ``_`` dropped, spaces to ``-``, a repeated
heading's slug suffixed ``-1``, ``-2``, ...). Web links are not checked."""

import re
from collections import Counter
from pathlib import Path

import pytest
from tests.helpers import REPO

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
PAGES = sorted([REPO / "README.md", REPO / "CHANGELOG.md", REPO / "CONTRIBUTING.md", *(REPO / "docs").rglob("*.md")])


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading's text: lowercase, punctuation but - and _ dropped, spaces to -."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors_of(text: str) -> set[str]:
    """The anchors of the headings of a page's text (outside fences); the second heading of a
    slug gets ``<slug>-1``, the third ``<slug>-2``, as on GitHub."""
    anchors, seen, fence = set(), Counter(), False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
        elif not fence and re.match(r"^#{1,6} ", line):
            slug = _slug(line.lstrip("#"))
            anchors.add(slug if seen[slug] == 0 else f"{slug}-{seen[slug]}")
            seen[slug] += 1
    return anchors


def _anchors(path: Path) -> set[str]:
    """The anchors of the headings of the page at ``path``."""
    return _anchors_of(path.read_text(encoding="utf-8"))


def broken_links(text: str, page: Path) -> list[str]:
    """The relative links in ``text`` (a page at ``page``) that do not resolve; a pure ``#anchor``
    link is resolved against the headings of ``text`` itself."""
    broken, fence = [], False
    own_anchors = _anchors_of(text)
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
            continue
        if fence:
            continue
        for target in LINK.findall(line):
            if re.match(r"^[a-z]+:", target):
                continue
            if target.startswith("#"):
                if target[1:] not in own_anchors:
                    broken.append(target)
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
    ("see [perf](docs/performance.md#first-run) and [web](https://example.org)", []),
    # a same-page anchor: refused unless the page has that heading
    ("# Setup\nsee [here](#setup) and [there](#nowhere)", ["#nowhere"]),
    ("## The kernels: `bha bench`\n[k](#the-kernels-bha-bench)", []),
    # a repeated heading: the first is <slug>, the second <slug>-1; there is no third
    ("## Notes\n## Notes\n[a](#notes) [b](#notes-1) [c](#notes-2)", ["#notes-2"]),
    # a heading inside a fence is no heading
    ("```\n# not a heading\n```\n[x](#not-a-heading)", ["#not-a-heading"]),
])
def test_a_broken_link_is_refused(text, broken):
    assert broken_links(text, REPO / "README.md") == broken


def test_a_repeated_heading_gets_numbered_anchors():
    assert _anchors_of("# A b\n## A b\n### A, b!\n") == {"a-b", "a-b-1", "a-b-2"}
