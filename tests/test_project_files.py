"""What a scientific Python project ships: a licence, a citation file that cites this software and
the paper it implements (as docs/paper.md names it), and the contributing notes the README links."""

from __future__ import annotations

import re
import tomllib

import yaml

from tests.helpers import REPO

#: The keys the Citation File Format 1.2.0 requires of a file, and of its preferred citation.
REQUIRED = ("cff-version", "message", "title", "authors")
REQUIRED_REFERENCE = ("type", "title", "authors")


def citation_problems(text: str) -> list[str]:
    """What a CITATION.cff lacks: the format's required keys, this package's version and licence,
    and a preferred citation of the paper docs/paper.md cites."""
    citation = yaml.safe_load(text) or {}
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    problems = [f"no {key}" for key in REQUIRED if not citation.get(key)]
    if citation.get("cff-version") != "1.2.0":
        problems.append("cff-version is not 1.2.0")
    if str(citation.get("version")) != project["version"]:
        problems.append(f"version {citation.get('version')} is not the package's {project['version']}")
    if citation.get("license") != project["license"]:
        problems.append("license differs from pyproject.toml's")
    paper = citation.get("preferred-citation") or {}
    problems += [f"no preferred-citation {key}" for key in REQUIRED_REFERENCE if not paper.get(key)]
    title = re.search(r'"([^"]+)"', (REPO / "docs" / "paper.md").read_text(encoding="utf-8")).group(1)
    if " ".join(str(paper.get("title", "")).split()) != " ".join(title.split()):
        problems.append("the preferred citation is not the paper docs/paper.md cites")
    return problems


def test_the_citation_file_cites_this_software_and_its_paper():
    assert citation_problems((REPO / "CITATION.cff").read_text(encoding="utf-8")) == []


def test_a_citation_file_without_authors_or_of_another_paper_is_refused():
    text = (REPO / "CITATION.cff").read_text(encoding="utf-8")
    assert "no authors" in citation_problems(re.sub(r"(?ms)^authors:\n(  - .*?\n)+", "", text, count=1))
    other = text.replace("Vibration-collision mechanism", "Stick-slip mechanism")
    assert citation_problems(other) == ["the preferred citation is not the paper docs/paper.md cites"]


def test_the_licence_is_the_one_pyproject_declares():
    licence = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["license"] == "MIT"
    assert licence.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in licence
