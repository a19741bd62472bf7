"""Checks that keep the docs true to the project: what README.md and docs/**/*.md (the pages) tell
a reader to look up or to type must exist, and a measured figure is stated in one place only.

- **Section references**: every "section N" / "section N.M" names a numbered heading
  (``## 5. ...``, ``### 5.1 ...``) of the page it points into; code and config comments that
  point into the docs ("docs/model.md section 7") are held to the same rule.
- **bha command lines**: every ``bha ...`` line shown (in fences and in inline code) parses with
  the command's own parser, and a study file it names under configs/ exists.
- **dvc command lines**: every ``dvc ...`` line shown names stages of dvc.yaml, files of the
  repository or outputs dvc.yaml declares, and ``-S file:key=value`` a key of that file.
- **Measured figures**: a wall-clock duration, throughput or test count stated as a measurement
  appears in one file only, so a new measurement is written once and cannot leave stale copies.

Each check is a pure function of a page's text (tested on constructed bad and good pages below),
then run over the real pages; each real scan also asserts that it found a plausible number of
items, so a broken pattern cannot pass by finding nothing. Same-page ``#anchor`` links are
checked by tests/test_docs_links.py.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import pytest
import yaml

from tests.helpers import REPO

#: The pages: the README and the docs. CHANGELOG.md is history: it is held to the checks of what
#: exists (sections, commands) but not to the figure check, where old measurements belong.
PAGES = sorted([REPO / "README.md", *(REPO / "docs").rglob("*.md")])
HISTORY = REPO / "CHANGELOG.md"
#: Code and configuration whose comments point into the docs. This file is left out: its
#: constructed bad pages hold references that must not resolve.
CODE_FILES = sorted(p for p in [*(REPO / "pipeline").rglob("*.py"), *(REPO / "tests").rglob("*.py"),
                                *(REPO / "configs").glob("*.yaml")] if p != Path(__file__).resolve())


def _rel(path: Path) -> str:
    return str(path.relative_to(REPO))


def _read(path: Path) -> str:
    return path.read_text(encoding="utf-8")


# ---- reading a page ---------------------------------------------------------------------------
FENCE = re.compile(r"^\s*(```|~~~)")
LIST_ITEM = re.compile(r"^\s*(?:[-*+]|\d+\.)\s")


@dataclass(frozen=True)
class Block:
    """A piece of a page's prose: a paragraph, list item, heading or table row, with its line
    breaks, and the line number of its first line."""
    line: int
    text: str

    def line_at(self, offset: int) -> int:
        """The page's line number of the character at ``offset`` of the block."""
        return self.line + self.text.count("\n", 0, offset)

    @property
    def flat(self) -> str:
        """The text with its line breaks as spaces (offsets unchanged)."""
        return self.text.replace("\n", " ")


def fence_lines(text: str) -> list[tuple[int, str]]:
    """The lines inside the page's fences (``` or ~~~), each (line number, line)."""
    lines, fence = [], False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fence = not fence
        elif fence:
            lines.append((number, line))
    return lines


def blocks(text: str) -> list[Block]:
    """The page's prose outside fences, as blocks: a blank line or a fence ends a block, a list
    item starts one, and a heading or table row is a block of its own."""
    found, current, start, fence = [], [], 0, False

    def close():
        if current:
            found.append(Block(start, "\n".join(current)))
            current.clear()

    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            close()
            fence = not fence
            continue
        if fence or not line.strip():
            close()
            continue
        single = line.lstrip().startswith(("#", "|"))
        if single or LIST_ITEM.match(line):
            close()
        if not current:
            start = number
        current.append(line)
        if single:
            close()
    close()
    return found


CODE_SPAN = re.compile(r"(?<!`)(`+)(?!`)(.+?)(?<!`)\1(?!`)", re.S)


def code_spans(block: Block) -> list[tuple[int, str]]:
    """The block's inline code spans (any number of backticks, across line breaks), each
    (line number, content with its line breaks as spaces)."""
    return [(block.line_at(m.start()), " ".join(m.group(2).split())) for m in CODE_SPAN.finditer(block.text)]


ABBREVIATIONS = {"eq", "eqs", "fig", "figs", "e.g", "i.e", "cf", "vs", "no", "approx", "ref", "resp", "etc"}
SENTENCE_END = re.compile(r"[.!?](?=\s+[A-Z\[`*(])")


def sentences(block: Block) -> list[tuple[int, str]]:
    """The block's sentences, each (offset in the block, text). A full stop after an
    abbreviation (eq., Fig., e.g.) ends none."""
    flat = block.flat

    def ends_sentence(m: re.Match) -> bool:
        word = re.search(r"([\w.]+)$", flat[:m.start()])
        return word is None or word.group(1).lower() not in ABBREVIATIONS
    bounds = [0, *(m.start() + 1 for m in SENTENCE_END.finditer(flat) if ends_sentence(m)), len(flat)]
    return [(a, flat[a:b]) for a, b in zip(bounds, bounds[1:]) if flat[a:b].strip()]


def pieces(text: str, fences: bool = True) -> list[tuple[Block, int, str, str]]:
    """The pieces of a page a reference or figure is read in: each prose sentence, each cell of a
    table's body with its column's header, and (``fences``) each fence line: (block, offset in
    the block, text, header)."""
    pieces = [(Block(line, text), 0, text, "") for line, text in fence_lines(text)] if fences else []
    header, last_row = [], -2
    for block in blocks(text):
        if not block.flat.lstrip().startswith("|"):
            pieces += [(block, start, sentence, "") for start, sentence in sentences(block)]
            continue
        cells = [c.strip() for c in block.flat.strip().strip("|").split("|")]
        first_row, last_row = block.line != last_row + 1, block.line
        if first_row:
            header = cells
        elif not all(re.fullmatch(r":?-+:?", c) for c in cells):
            pieces += [(block, block.flat.find(c), c, header[i] if i < len(header) else "")
                       for i, c in enumerate(cells)]
    return pieces


def _clause(sentence: str, start: int, end: int) -> str:
    """The clause around a figure: from the nearest , or ; before it to the nearest , ; ( ) after
    it, leaving out a parenthesis before it ("compiles the kernel once (numba keeps it): about
    20 s") and reaching out of one it stands in ("compile the kernels (about 20 s each)")."""
    parts, i = [], start
    while True:
        j = max(sentence.rfind(c, 0, i) for c in ",;()")
        parts.append(sentence[j + 1:i])
        if j < 0 or sentence[j] in ",;":
            break
        i = sentence.rfind("(", 0, j) if sentence[j] == ")" else j
        if i < 0:
            break
    rights = [k for k in (sentence.find(c, end) for c in ",;()") if k >= 0]
    return "".join(reversed(parts)) + sentence[start:min(rights) if rights else len(sentence)]


# ---- b. section references --------------------------------------------------------------------
SECTION = re.compile(r"\b[Ss]ection (\d+(?:\.\d+)*)\b")
PAGE_NAME = re.compile(r"(?<![\w/.-])((?:[\w.-]+/)*[\w-]+\.md)\b")
LINK = re.compile(r"\[([^\]]*)\]\(([^)\s]+)\)")
#: "the paper" as the publication (not law `paper`): the paper's own sections are not this project's.
THE_PAPER = re.compile(r"\b(?:the|a|this) paper\b|\bpaper's\b|\bpaper section\b", re.I)
NUMBERED_HEADING = re.compile(r"^#{1,6}\s+(\d+(?:\.\d+)*)\.?\s")


@dataclass(frozen=True)
class SectionRef:
    """A "section N" of a page or file: where it is, the number, and the page it points into
    (None: the paper's own section, not a page's)."""
    line: int
    number: str
    target: Path | None


def numbered_sections(text: str) -> set[str]:
    """The numbers of a page's numbered headings (``## 5. Title`` gives 5, ``### 5.1 Title`` 5.1)."""
    fenced = {n for n, _ in fence_lines(text)}
    return {m.group(1) for n, line in enumerate(text.splitlines(), 1)
            if n not in fenced and (m := NUMBERED_HEADING.match(line))}


def resolve_page(name: str, page: Path) -> Path:
    """The page a name like ``docs/model.md`` or ``model.md`` means, seen from ``page``: relative
    to the page's folder, else to the repository root, else the one page of that file name."""
    for base in (page.parent, REPO):
        if (base / name).exists():
            return (base / name).resolve()
    same_name = [p for p in [*PAGES, HISTORY] if p.name == Path(name).name]
    return same_name[0] if len(same_name) == 1 else (REPO / name)


def _referent(sentence: str, start: int, end: int, page: Path) -> Path | None | str:
    """The page the reference at ``sentence[start:end]`` points into: a page named right after or
    right before it ("section 4 of model.md", "model.md section 4"), the paper ("of the paper"),
    else the nearest of a page name and "the paper" earlier in its clause, else the nearest page
    name earlier in its sentence; "" when none is named."""
    before, after = sentence[:start], sentence[end:]
    if m := re.match(r"\s*(?:of|in)\s+(?:the\s+)?(?:page\s+)?`?" + PAGE_NAME.pattern, after):
        return resolve_page(m.group(1), page)
    if re.match(r"\s*(?:of|in)\s+the\s+paper\b", after):
        return None
    clause = _clause(sentence, start, end)
    clause_before = clause[:clause.rfind(sentence[start:end])]
    mentions = [(m.end(), resolve_page(m.group(1), page)) for m in PAGE_NAME.finditer(clause_before)]
    mentions += [(m.end(), None) for m in THE_PAPER.finditer(clause_before)]
    if not mentions:
        mentions = [(m.end(), resolve_page(m.group(1), page)) for m in PAGE_NAME.finditer(before)]
    return max(mentions, key=lambda m: m[0])[1] if mentions else ""


def section_references(text: str, page: Path) -> list[SectionRef]:
    """Every "section N" of a page's prose and the page it points into.

    Rules, in order: a reference inside a link's text points into the link's target page
    (``[section 4](model.md#4-...)``); one followed by "of/in <page>.md" into that page, one
    followed by "of the paper" into the paper; otherwise the nearest of a page name and "the
    paper" earlier in its clause decides ("the paper's mud preset (section 3.1.2)"), else the
    nearest page name earlier in its sentence, else, in a table cell, its column's header (a page
    name or "paper"). A reference whose sentence names no page points into the page itself,
    except on docs/paper.md, whose bare sections are the paper's own (it summarizes the paper
    section by section). "sections 3-5" (plural) names no one heading and is not checked.
    """
    refs = []
    for block, start, piece, header in pieces(text, fences=False):
        for link in LINK.finditer(piece):
            label, target = link.groups()
            if re.match(r"^[a-z]+:", target) or not target.split("#")[0].endswith(".md"):
                continue
            goal = resolve_page(target.split("#")[0], page)
            refs += [SectionRef(block.line_at(start + link.start()), m.group(1), goal) for m in SECTION.finditer(label)]
            masked = SECTION.sub(lambda m: " " * len(m.group(0)), label)
            piece = piece[:link.start()] + (" " + masked).ljust(len(link.group(0))) + piece[link.end():]
        for m in SECTION.finditer(piece):
            goal = _referent(piece, m.start(), m.end(), page)
            if goal == "" and header:
                goal = resolve_page(h.group(1), page) if (h := PAGE_NAME.search(header)) else \
                    None if re.fullmatch(r"\W*(?:the )?paper\W*", header, re.I) else ""
            if goal == "":
                goal = None if page.name == "paper.md" else page
            refs.append(SectionRef(block.line_at(start + m.start()), m.group(1), goal))
    return refs


CODE_REF = re.compile(r"docs/((?:[\w-]+/)*[\w-]+\.md),?(?:\s|#:?)+section (\d+(?:\.\d+)*)\b"
                      r"|\bsection (\d+(?:\.\d+)*)\s+of\s+(?:#:?\s*)?docs/((?:[\w-]+/)*[\w-]+\.md)")


def code_section_references(text: str) -> list[SectionRef]:
    """Every "docs/<page>.md section N" (or "section N of docs/<page>.md") of a code or config
    file, across a line break and its comment marker (``#``, ``#:``). A bare "section N" in code
    is the paper's or the code's own and is not checked."""
    refs = []
    for m in CODE_REF.finditer(text):
        name, number = (m.group(1), m.group(2)) if m.group(1) else (m.group(4), m.group(3))
        refs.append(SectionRef(text.count("\n", 0, m.start()) + 1, number, REPO / "docs" / name))
    return refs


def unknown_sections(refs: list[SectionRef], read=_read) -> list[str]:
    """The references that name no numbered heading of their page (``read`` gives a page's text)."""
    problems = []
    for ref in refs:
        if ref.target is None:
            continue
        if not ref.target.exists():
            problems.append(f"{ref.line}: section {ref.number} of {_rel(ref.target)}, which does not exist")
            continue
        numbers = numbered_sections(read(ref.target))
        if ref.number not in numbers:
            listed = ", ".join(sorted(numbers, key=lambda n: tuple(map(int, n.split("."))))) or "none"
            problems.append(f"{ref.line}: section {ref.number} of {_rel(ref.target)}, which has no heading "
                            f"numbered {ref.number} (it has {listed})")
    return problems


# ---- shell lines: fences and inline code ------------------------------------------------------
PROMPT = re.compile(r"^\s*(?:[\w.@-]*\$|>)\s+")


def shell_lines(text: str) -> list[tuple[int, str, bool]]:
    """The lines of a page that may be commands: every fence line (prompts ``$ ``, ``host$ ``,
    ``> `` dropped, backslash continuations joined) and every inline code span, each
    (line number, text, whether it is an inline span)."""
    lines, pending, first = [], "", 0
    for number, line in fence_lines(text):
        if not pending:
            first, line = number, PROMPT.sub("", line)
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        lines.append((first, pending + line, False))
        pending = ""
    if pending:
        lines.append((first, pending, False))
    for block in blocks(text):
        lines += [(number, span, True) for number, span in code_spans(block)]
    return lines


def simple_commands(line: str) -> list[str]:
    """A shell line split into its simple commands at ``&&``, ``||``, ``;`` and `` | `` outside
    quotes and ``[...]`` (a synopsis's ``air|mud`` and ``[A | B]`` are alternatives, not pipes),
    a comment (`` #...``) dropped."""
    parts, current, quote, depth, i = [], "", "", 0, 0
    while i < len(line):
        c = line[i]
        if quote:
            quote = "" if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == "[":
            depth += 1
        elif c == "]":
            depth = max(depth - 1, 0)
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            break
        elif depth == 0 and line.startswith(("&&", "||"), i):
            parts.append(current)
            current, i = "", i + 2
            continue
        elif depth == 0 and (c == ";" or (c == "|" and line[i - 1:i].isspace() and line[i + 1:i + 2].isspace())):
            parts.append(current)
            current, i = "", i + 1
            continue
        current += c
        i += 1
    return [p.strip() for p in [*parts, current] if p.strip()]


WRAPPERS = {"time", "env", "nohup", "exec", "sudo", "/usr/bin/time"}


def program_words(command: str) -> tuple[str, list[str]] | None:
    """The program a simple command runs (``bha`` for ``bha`` and ``python -m pipeline``, ``dvc``
    for ``dvc`` and ``python -m dvc``) and its arguments, past ``VAR=value`` assignments and
    ``time``; None for another program or a line shlex cannot split."""
    try:
        words = shlex.split(command)
    except ValueError:
        return None
    while words and (re.match(r"^[A-Za-z_]\w*=", words[0]) or words[0] in WRAPPERS):
        words = words[1:]
        while words and words[0].startswith("-"):  # the wrapper's own options: /usr/bin/time -v
            words = words[1:]
    if words and words[0] in ("bha", "dvc"):
        return words[0], words[1:]
    if len(words) >= 3 and Path(words[0]).name.startswith("python") and words[1] == "-m" \
            and words[2] in ("pipeline", "dvc"):
        return ("bha" if words[2] == "pipeline" else "dvc"), words[3:]
    return None


def commands_of(text: str, program: str) -> list[tuple[int, list[str], bool]]:
    """Every simple command of the page that runs ``program``: (line number, its arguments,
    whether it was an inline span)."""
    found = []
    for number, line, span in shell_lines(text):
        for command in simple_commands(line):
            run = program_words(command)
            if run and run[0] == program:
                found.append((number, run[1], span))
    return found


# ---- c. bha command lines ---------------------------------------------------------------------
PLACEHOLDER = re.compile(r"[\[\]|]|<[^>]*>|\.\.\.|\b[A-Z][A-Z0-9_]*\b")


@lru_cache(maxsize=1)
def _bha_parser():
    from pipeline.cli.commands import build_parser

    return build_parser()


def _subparsers(parser) -> dict:
    return next(a.choices for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")


def parse_error(arguments: list[str]) -> str | None:
    """The CLI's one-line refusal of ``bha <arguments>``, or None when its parser accepts them
    (``--help``, which exits 0, is accepted)."""
    out = io.StringIO()
    try:
        with contextlib.redirect_stderr(out), contextlib.redirect_stdout(io.StringIO()):
            _bha_parser().parse_args(arguments)
    except SystemExit as exc:
        return None if exc.code in (0, None) else (out.getvalue().strip() or f"exit {exc.code}")
    return None


def unknown_flags(arguments: list[str]) -> str | None:
    """For a synopsis or a mention of a command: None when its command exists and every ``--flag``
    it names is one of that command's options; else what is wrong."""
    words = [w for w in (t.strip("[]") for t in arguments) if w and w != "|"]
    parser = _bha_parser()
    commands = _subparsers(parser)
    name = next((w for w in words if not w.startswith("-")), None)
    sub = commands.get(name)
    if name is not None and sub is None:
        return f"no command {name!r}"
    for word in words:
        flag = word.split("=")[0]
        if flag.startswith("-") and flag not in (sub or parser)._option_string_actions:
            return f"bha {name or ''} has no option {flag}".replace("  ", " ")
    return None


def _study_files(arguments: list[str]) -> list[str]:
    """The concrete study files under configs/ that ``--study X`` (or ``--study=X``) names."""
    values = [b for a, b in zip(arguments, arguments[1:]) if a.strip("[") == "--study"]
    values += [a.split("=", 1)[1] for a in arguments if a.startswith("--study=")]
    return [v.strip("[]") for v in values if v.startswith("configs/") and not PLACEHOLDER.search(v.strip("[]"))]


@dataclass
class Tally:
    """What a command scan did: lines fully parsed, checked by names only, skipped."""
    parsed: int = 0
    names: int = 0
    skipped: int = 0


def bha_problems(text: str, made: dict[str, str] | None = None) -> tuple[list[str], Tally]:
    """The ``bha`` command lines of a page that its parser refuses, and how many were checked.

    Rule: a concrete line must parse with ``build_parser()`` as written. A line with a
    placeholder (``<name>``, an upper-case word like FILE or N, ``...``, ``[...]``, ``a|b``), and an
    inline mention that names only a command and its flags (``bha trajectory --study``), is
    checked by names only: its command exists and each flag is an option of that command (a
    placeholder cannot be parsed as a value: ``--seed <seed>`` is no integer). A line whose
    command itself is a placeholder (``bha ...``) is skipped and counted. A concrete ``--study
    configs/X.yaml`` must exist, or be a file the page tells the reader to make (``made``).
    """
    made = made if made is not None else made_files(text)
    problems, tally = [], Tally()
    for number, arguments, span in commands_of(text, "bha"):
        shown = shlex.join(["bha", *arguments])
        first = next((a for a in arguments if not a.startswith("-")), None)
        if not arguments or (first is not None and PLACEHOLDER.search(first)):
            tally.skipped += 1
            continue
        mention = span and all(a.startswith("-") for a in arguments[1:])
        if mention or any(PLACEHOLDER.search(a) for a in arguments):
            tally.names += 1
            error = unknown_flags(arguments)
        else:
            tally.parsed += 1
            error = parse_error(arguments)
        if error:
            problems.append(f"{number}: {shown}: {error}")
        for study in _study_files(arguments):
            if not (REPO / study).is_file() and study not in made:
                problems.append(f"{number}: {shown}: no study file {study}")
    return problems, tally


COPY = re.compile(r"\b[Cc]opy\s+`?([\w./-]+)`?\s+to\s+`?([\w./-]+)`?|\bcp\s+(?:-\w+\s+)*([\w./-]+)\s+([\w./-]+)")


def made_files(text: str) -> dict[str, str]:
    """The files a page tells the reader to make by copying ("Copy `A` to `B`", ``cp A B``):
    each new file and the file it copies."""
    flat = " ".join(text.split())
    return {m.group(2) or m.group(4): m.group(1) or m.group(3) for m in COPY.finditer(flat)}


# ---- d. dvc command lines ---------------------------------------------------------------------
#: dvc options that take a value, by what the value is: params to set, targets (paths), or
#: something unchecked (a regex, a name, a new folder, a number).
SET_PARAM = {"-S", "--set-param"}
TARGETS = {"--targets"}
OPAQUE = {"--drop", "--keep", "-o", "--out", "--precision", "--sort-by", "--sort-order", "-n", "--num",
          "--name", "--rev", "-m", "--message", "-j", "--jobs", "-t", "--template", "-x", "-y",
          "--x-label", "--y-label", "--title", "--param-deps", "--remote", "-r"}
#: dvc commands whose positional arguments are stages (or dvc.yaml:stage, or paths).
STAGE_COMMANDS = {("repro",), ("exp", "run"), ("status",), ("checkout",), ("commit",), ("push",), ("pull",), ("fetch",)}
GROUPS = {"exp", "metrics", "plots", "params", "stage", "remote", "cache", "queue", "data", "experiments"}
GENERATED = ("data/", "reports/")
PATH_SUFFIXES = (".csv", ".json", ".yaml", ".yml", ".parquet", ".html")


def _path_like(word: str) -> bool:
    return "/" in word or word.endswith(PATH_SUFFIXES)


def _templated(value, key: str, item) -> object:
    """``value`` with ``${key}``, ``${item}`` and ``${item.a.b}`` filled in for one foreach item."""
    if isinstance(value, str):
        def fill(m):
            if m.group(1) == "key":
                return str(key)
            node = item
            for part in m.group(1).split(".")[1:]:
                node = node[part]
            return str(node)
        return re.sub(r"\$\{\s*(key|item(?:\.[\w-]+)*)\s*\}", fill, value)
    if isinstance(value, list):
        return [_templated(v, key, item) for v in value]
    if isinstance(value, dict):
        return {_templated(k, key, item): _templated(v, key, item) for k, v in value.items()}
    return value


def _foreach_items(foreach, variables: dict, extra: dict) -> dict:
    """The items of a foreach, by key: a dict's keys, a list's values (scalars) or indices; a
    ``${name}`` taken from the vars, with the items ``extra[name]`` adds."""
    if isinstance(foreach, str) and (m := re.fullmatch(r"\$\{\s*([\w.-]+)\s*\}", foreach)):
        name, node = m.group(1), variables
        for part in name.split("."):
            node = node[part]
        foreach = {**node, **extra.get(name, {})} if isinstance(node, dict) else node
    if isinstance(foreach, dict):
        return dict(foreach)
    return {(str(v) if not isinstance(v, (dict, list)) else str(i)): v for i, v in enumerate(foreach)}


def _paths_of(entries) -> set[str]:
    """The paths of a list of outs/metrics/plots entries (a string or a one-key mapping)."""
    paths = set()
    for entry in entries or []:
        paths |= {entry} if isinstance(entry, str) else set(entry)
    return paths


def dvc_declarations(spec: dict, extra: dict | None = None) -> tuple[set[str], set[str]]:
    """The stages (``name``, ``name@key``) and declared outputs (outs, metrics, plots, the
    top-level metrics and plots' files) of a parsed dvc.yaml, foreach templates filled in for
    every item; ``extra`` adds items to a ``vars`` entry (a study a page tells the reader to add)."""
    extra = extra or {}
    variables = {}
    for entry in spec.get("vars") or []:
        if isinstance(entry, dict):
            variables.update(entry)
    stages, outputs = set(), set()
    for name, stage in (spec.get("stages") or {}).items():
        stages.add(name)
        if "foreach" in stage:
            bodies = [(f"{name}@{key}", _templated(stage["do"], key, item))
                      for key, item in _foreach_items(stage["foreach"], variables, extra).items()]
        else:
            bodies = [(name, stage)]
        for stage_name, body in bodies:
            stages.add(stage_name)
            for field in ("outs", "metrics", "plots"):
                outputs |= _paths_of(body.get(field))
    outputs |= _paths_of(spec.get("metrics"))
    for plot in spec.get("plots") or []:
        for title, body in ({plot: None} if isinstance(plot, str) else plot).items():
            outputs |= {title} if _path_like(title) else set()
            for axis in ("x", "y"):
                value = (body or {}).get(axis) if isinstance(body, dict) else None
                outputs |= set(value) if isinstance(value, dict) else set()
    return stages, outputs


def _has_key(node, parts: list[str]) -> bool:
    """Whether the dotted key ``parts`` names a value in ``node``; a mapping key may itself hold
    dots (``set: {stabilizer.diameter: ...}``), a list takes an index."""
    if not parts:
        return True
    if isinstance(node, list):
        return parts[0].isdigit() and int(parts[0]) < len(node) and _has_key(node[int(parts[0])], parts[1:])
    if not isinstance(node, dict):
        return False
    return any(".".join(parts[:i]) in node and _has_key(node[".".join(parts[:i])], parts[i:])
               for i in range(len(parts), 0, -1))


def set_param_error(value: str, made: dict[str, str]) -> str | None:
    """What is wrong with ``-S file:key=value`` (``key=value`` sets params.yaml): the file must
    exist (a file the page makes stands for the file it copies) and hold the dotted key."""
    target = value.split("=", 1)[0]
    file, key = target.rsplit(":", 1) if ":" in target else ("params.yaml", target)
    source = made.get(file, file)
    if not (REPO / source).is_file():
        return f"no params file {file}"
    if not _has_key(yaml.safe_load(_read(REPO / source)), key.split(".")):
        return f"{source} has no key {key}"
    return None


def _path_error(word: str, outputs: set[str], made: dict[str, str]) -> str | None:
    """A path a dvc line names must exist, or (under data/ and reports/, which a clean clone lacks)
    be an output dvc.yaml declares or lie inside a declared output folder."""
    path = word.rstrip("/")
    if path in made:
        return None
    if path.startswith(GENERATED):
        declared = path in outputs or any(path.startswith(o.rstrip("/") + "/") for o in outputs)
        return None if declared else f"{path} is no output of dvc.yaml"
    return None if (REPO / path).exists() else f"no file {path}"


def _dvc_arguments(arguments: list[str]) -> tuple[tuple[str, ...], list[tuple[str, str]]]:
    """A dvc command's subcommand and its arguments, each (role, value): ``set`` (-S), ``target``
    (--targets), ``opaque`` (another option's value) or ``positional``."""
    size = 2 if arguments and arguments[0] in GROUPS else 1
    sub, rest = tuple(arguments[:size]), arguments[size:]
    found, role = [], None
    for word in rest:
        option, _, attached = word.partition("=") if word.startswith("--") else (word, "", "")
        if word.startswith("-") and len(word) > 1:
            role = "set" if option in SET_PARAM else "target" if option in TARGETS else \
                "opaque" if option in OPAQUE else None
            if attached and role:
                found.append((role, attached))
                role = "target" if role == "target" else None
            continue
        found.append((role or "positional", word))
        role = "target" if role == "target" else None
    return sub, found


def dvc_problems(text: str, spec: dict) -> tuple[list[str], int]:
    """The ``dvc`` command lines of a page that name what does not exist, and how many lines were
    checked.

    Rule: a positional argument of ``dvc repro``, ``dvc exp run``, ``dvc status`` and the other
    :data:`STAGE_COMMANDS` is a stage of dvc.yaml (``name``, ``name@key``, or ``dvc.yaml:name``)
    unless it looks like a path; a path-looking argument (with a ``/``
    or ending in .csv/.json/.yaml/.parquet/.html) of any dvc line, ``--targets`` included, exists
    (see :func:`_path_error`); ``-S file:key=value`` names a key of that file. An argument with a
    placeholder (``report@<key>``) is not checked. A page that tells the reader to make a file
    (:func:`made_files`) or to add a study under a dvc.yaml ``vars`` entry (:func:`added_items`)
    may name them.
    """
    made, extra = made_files(text), added_items(text)
    stages, outputs = dvc_declarations(spec, extra)
    problems, lines = [], 0
    for number, arguments, _ in commands_of(text, "dvc"):
        lines += 1
        sub, found = _dvc_arguments(arguments)
        for role, word in found:
            if PLACEHOLDER.search(word) or role == "opaque":
                continue
            error = None
            if role == "set":
                error = set_param_error(word, made)
            elif role == "positional" and sub in STAGE_COMMANDS and ":" in word:
                file, stage = word.rsplit(":", 1)
                error = _path_error(file, outputs, made) or (None if stage in stages else f"no stage {stage}")
            elif role == "positional" and sub in STAGE_COMMANDS and not _path_like(word):
                error = None if word in stages else f"no stage {word} in dvc.yaml"
            elif _path_like(word):
                error = _path_error(word, outputs, made)
            if error:
                problems.append(f"{number}: dvc {' '.join(arguments)}: {error}")
    return problems, lines


ADDED = re.compile(r"[Aa]dd\s+`([\w-]+):\s*(\{[^`]*\})`\s+under\s+`([\w-]+):`")


def added_items(text: str) -> dict[str, dict]:
    """The items a page tells the reader to add to a dvc.yaml ``vars`` entry ("Add `key: {...}`
    under `studies:`"), by the entry's name."""
    added: dict[str, dict] = {}
    for key, value, name in ADDED.findall(" ".join(text.split())):
        added.setdefault(name, {})[key] = yaml.safe_load(value)
    return added


@lru_cache(maxsize=1)
def _dvc_spec() -> dict:
    return yaml.safe_load(_read(REPO / "dvc.yaml"))


# ---- e. measured figures ----------------------------------------------------------------------
NUMBER = r"\d[\d,]*(?:\.\d+)?"
FIGURE = re.compile(
    rf"(?<![\w.,^+/-])(?:(?P<min>\d+) min (?P<sec>\d+(?:\.\d+)?) s"
    rf"|(?P<low>{NUMBER})-(?P<high>{NUMBER}) ?(?P<range_unit>s|ms|min|minutes)"
    rf"|(?P<num>{NUMBER}) ?(?P<unit>s|ms|min|minutes|core-s|realizations/s|passed))(?![\w/-])")
#: Figures that are measurements wherever they stand: CPU time, throughput, test counts.
ALWAYS = {"core-s", "realizations/s", "passed"}
#: A sentence about time taken (a table cell: its column's header).
TIMING = re.compile(r"\b(?:took|takes?|taking|ran|runs? in|finish(?:es|ed)? in|compil\w*|wall|elapsed"
                    r"|run time|timed?|times|starts in|quiet|fresh clone|machine|measured)\b", re.I)
#: What right before or right after a duration marks it as measured: "took 9 min", "in 259 s",
#: "about 20 s", "`time dvc repro` 31.5 s", ": **24 min 29 s**", "analyze 14 s", "the study's
#: 14 s"; "509 s wall",
#: "31 s on a quiet machine", "1.1 s each alone", "287.9 s after, against 200.9 s before".
CUE_BEFORE = re.compile(r"(?:\b(?:took|takes?|taking|ran|runs?|in|about|compil\w*|elapsed|starts|against"
                        r"|sample|simulate|analyze|report)|'s|[:~`*])\W*$", re.I)
CUE_AFTER = re.compile(r"^[ *]*(?:wall|on (?:a |this |the |two |\d+ )?(?:quiet|\d-core|cores?|machine)"
                       r"|in a fresh clone|for all|of it compil|each\b|alone|per kernel|after\b|before\b"
                       r"|while\b|left\b)", re.I)
#: What makes a duration a setting: a word right before it (T = 120 s, runs of 600 s, over 30 s,
#: at 1600 s, to 3200 s, burn-in 20 s, default 10 s, steps of about 2 ms) or right after
#: (a 600 s horizon, 100 s sub-windows, 600 s runs).
SETTING_BEFORE = re.compile(r"(?:=|\b(?:of|over|at|to|from|until|after|every|within|default|horizons?|dt"
                            r"|beyond|past|by|burn-in|between|lasted|least|most|up to))\s+(?:about\s+)?$", re.I)
SETTING_AFTER = re.compile(r"^\s*(?:horizons?|runs?|members?|windows?|sub-windows?|burn-in|into|steps?"
                           r"|of drilling|of simulated)\b", re.I)
COMPILE = re.compile(r"(?<!after the first )(?<!after its )(?<!after the )compil", re.I)
#: What a run time is of: a study, all of them, or the tests. Two run times of different
#: subjects are different figures.
SUBJECTS = {"quick": r"\bquick\b", "full": r"\bfull stud|@full\b|`full`", "reproduction": r"\breproduction\b",
            "design-review": r"\bdesign[- ]review", "rare-events": r"\brare[- ]events?\b",
            "all studies": r"\bfive\b|\ball (?:the )?studies\b", "tests": r"\bpytest\b|\btests?\b|\.ci/run"}


@dataclass(frozen=True)
class Figure:
    """A measured figure: where, its text, its kind of context (compile, run, or its unit for a
    throughput or test count), the subjects of its sentence, its value(s) in seconds (or its
    unit) and half a unit of its last digit."""
    where: str
    text: str
    kind: str
    subjects: frozenset
    values: tuple[float, ...]
    half: float
    sentence: str


def _value(m: re.Match) -> tuple[str, tuple[float, ...], float]:
    """(unit, values in base units, half a unit of the last digit) of a FIGURE match; durations in s."""
    def number(text, scale=1.0):
        return float(text.replace(",", "")) * scale

    def half(text, scale=1.0):
        return 0.5 * scale * 10.0 ** -(len(text.split(".")[1]) if "." in text else 0)
    scales = {"s": 1.0, "ms": 1e-3, "min": 60.0, "minutes": 60.0}
    if m.group("min"):
        return "s", (number(m.group("min"), 60) + number(m.group("sec")),), half(m.group("sec"))
    if m.group("low"):
        f = scales[m.group("range_unit")]
        return "s", (number(m.group("low"), f), number(m.group("high"), f)), half(m.group("high"), f)
    unit = m.group("unit")
    f = scales.get(unit, 1.0)
    return ("s" if unit in scales else unit), (number(m.group("num"), f),), half(m.group("num"), f)


def _subjects(text: str) -> frozenset:
    """The :data:`SUBJECTS` a text speaks of."""
    return frozenset(name for name, pattern in SUBJECTS.items() if re.search(pattern, text, re.I))


def _measured(m: re.Match, sentence: str, header: str, unit: str) -> bool:
    """Whether a figure states a measurement (the rule of :func:`measured_figures`)."""
    if unit in ALWAYS:
        return True
    before, after = sentence[:m.start()], sentence[m.end():]
    if SETTING_BEFORE.search(before) or SETTING_AFTER.search(after):
        return False
    if header:
        return bool(TIMING.search(header))
    return bool(TIMING.search(sentence) and (CUE_BEFORE.search(before[-40:]) or CUE_AFTER.search(after[:40])))


def measured_figures(text: str, where: str) -> list[Figure]:
    """The measured figures of a page's text (prose sentences, fence lines, table cells).

    Rule: CPU time (``374 core-s``), throughput (``155 realizations/s``) and test counts
    (``1,058 passed``) are always measurements. A duration (``31 s``, ``4.5 min``, ``9 min 5 s``,
    ``15-20 s``) is one when it is no setting (:data:`SETTING_BEFORE`, :data:`SETTING_AFTER`:
    ``T = 120 s``, ``runs of 600 s``, ``a 1600 s horizon``) and either its table column's header
    speaks of time taken (:data:`TIMING`: "run time", "wall", "time") or its sentence does and a
    word right around it marks it (:data:`CUE_BEFORE`, :data:`CUE_AFTER`: "took 9 min", "in
    259 s", "about 20 s", "509 s wall", "31 s on a quiet machine"). Its kind is ``compile`` when its
    clause speaks of compiling (not "after the first compilation"), else ``run``; its subjects
    (:data:`SUBJECTS`) are those of its sentence's part between semicolons, else of its
    sentence (a table cell's: its row).
    """
    found = []
    for block, start, piece, header in pieces(text):
        for m in FIGURE.finditer(piece):
            unit, values, half = _value(m)
            if not _measured(m, piece, header, unit):
                continue
            subjects = _subjects(block.flat) if header else \
                _subjects(piece[piece.rfind(";", 0, m.start()) + 1:].split(";")[0]) or _subjects(piece)
            kind = unit if unit in ("passed", "realizations/s") else \
                "compile" if COMPILE.search(_clause(piece, m.start(), m.end())) else f"run {unit}"
            found.append(Figure(f"{where}:{block.line_at(start + m.start())}", m.group(0), kind,
                                subjects if kind.startswith("run") else frozenset(), values, half, piece))
    return found


def _same(a: Figure, b: Figure) -> bool:
    """Two figures state the same value: the same kind, subjects in common (or none on either
    side), and equal to the coarser one's last digit (31 s and 31.5 s are the same figure, 30 s
    and 31 s are not); a single figure that is one end of a range (20 s, 15-20 s) is the range's."""
    if a.kind != b.kind or (a.subjects or b.subjects) and not a.subjects & b.subjects:
        return False
    if len(a.values) != len(b.values):
        ends, (value,) = sorted((a.values, b.values), key=len, reverse=True)
        return any(abs(end - value) <= min(a.half, b.half) * (1 + 1e-9) for end in ends)
    tolerance = max(a.half, b.half) * (1 + 1e-9)
    return all(abs(x - y) <= tolerance for x, y in zip(a.values, b.values))


#: Figures that match by number but state different measurements, each with its reason:
#: (the figure as written, a word of its sentence, why it is not a repeat). Keep it short.
ALLOWED: tuple[tuple[str, str, str], ...] = (
    ("0.3 s", "window probability", "rates.md: the wall time of a window-probability run, not the "
                                    "start-up time of `bha --help` (performance.md)"),
)


def repeated_figures(texts: dict[str, str], allowed=ALLOWED) -> list[str]:
    """The measured figures (:func:`measured_figures`) stated in more than one of ``texts`` (file
    name -> text), each with every place it is stated; a figure of ``allowed`` is left out."""
    figures = [f for where, text in texts.items() for f in measured_figures(text, where)
               if not any(f.text == text_ and word in f.sentence for text_, word, _ in allowed)]
    groups: list[list[Figure]] = []
    for figure in figures:
        group = next((g for g in groups if any(_same(figure, other) for other in g)), None)
        if group is None:
            groups.append([figure])
        else:
            group.append(figure)
    problems = []
    for group in groups:
        if len({f.where.rsplit(":", 1)[0] for f in group}) > 1:
            subjects = sorted(set().union(*(f.subjects for f in group)))
            about = f"{group[0].kind}{', ' + ', '.join(subjects) if subjects else ''}"
            problems.append(f"{group[0].text} ({about}) stated in "
                            + ", ".join(f"{f.where} ({f.text})" for f in group))
    return problems


# ---- the real pages ---------------------------------------------------------------------------
def _pages(*extra: Path):
    return pytest.mark.parametrize("page", [*PAGES, *extra], ids=_rel)


@_pages(HISTORY)
def test_section_references_name_numbered_headings(page):
    assert unknown_sections(section_references(_read(page), page)) == []


def test_code_section_references_name_numbered_headings():
    problems = [f"{_rel(path)}:{p}" for path in CODE_FILES
                for p in unknown_sections(code_section_references(_read(path)))]
    assert problems == []


@_pages(HISTORY)
def test_bha_command_lines_parse(page):
    assert bha_problems(_read(page))[0] == []


@_pages(HISTORY)
def test_dvc_command_lines_name_what_exists(page):
    assert dvc_problems(_read(page), _dvc_spec())[0] == []


def test_each_measured_figure_is_stated_once():
    assert repeated_figures({_rel(p): _read(p) for p in PAGES}) == []


def test_every_real_scan_finds_a_plausible_number_of_items():
    """A broken pattern that finds nothing must not pass: each scan of the real pages finds
    about what they hold."""
    texts = {p: _read(p) for p in [*PAGES, HISTORY]}
    sections = sum(len(section_references(t, p)) for p, t in texts.items())
    code_sections = sum(len(code_section_references(_read(p))) for p in CODE_FILES)
    tallies = [bha_problems(t)[1] for t in texts.values()]
    dvc_lines = sum(dvc_problems(t, _dvc_spec())[1] for t in texts.values())
    figures = sum(len(measured_figures(_read(p), _rel(p))) for p in PAGES)
    assert sections >= 30, sections
    assert code_sections >= 20, code_sections
    assert sum(t.parsed for t in tallies) >= 10 and sum(t.names for t in tallies) >= 10, tallies
    assert dvc_lines >= 10, dvc_lines
    assert figures >= 20, figures
    stages, outputs = dvc_declarations(_dvc_spec())
    assert {"report@quick", "simulate@design-review"} <= stages and "data/quick/metrics.json" in outputs


# ---- every check refuses a constructed bad page -----------------------------------------------
MODEL = "# Model\n## 1. Conventions\n## 5. Steps\n### 5.1 Adaptive stepping\n"


def _fake_read(path: Path) -> str:
    return MODEL if path.name == "model.md" else _read(path)


@pytest.mark.parametrize("text, problems", [
    ("As docs/model.md section 5.1 says.", 0),
    ("See section 4 of model.md, and docs/model.md section 1.", 1),
    ("The steps (docs/model.md section 6) are short.", 1),
    ("See [the steps](model.md#5-steps) and [model.md section 5.2](model.md#52).", 1),
    ("The mud preset (section 3.1.2 of the paper) and the paper's section 9.", 0),
    ("Model.md is long. Section 7 of this page does not exist.", 1),
    ("| quantity | value |\n|---|---|\n| r | docs/model.md section 5 |\n| v | docs/model.md section 8 |", 1),
    ("```\ndocs/model.md section 9 in a fence is not prose\n```", 0),
])
def test_a_section_reference_to_a_missing_heading_is_refused(text, problems):
    refs = section_references(text, REPO / "docs" / "guide" / "rates.md")
    assert refs or problems == 0
    assert len(unknown_sections(refs, read=_fake_read)) == problems


def test_a_bare_section_reference_points_into_its_own_page():
    page = REPO / "docs" / "model.md"
    refs = section_references(MODEL + "\nAs section 5 shows, and section 2 does not.\n", page)
    assert [(r.number, r.target) for r in refs] == [("5", page), ("2", page)]
    assert len(unknown_sections(refs, read=lambda p: MODEL + "\nAs section 5 shows.")) == 1
    assert section_references("The paper's model (section 2).", REPO / "docs" / "paper.md")[0].target is None
    assert section_references("Its section 2.", REPO / "docs" / "paper.md")[0].target is None


def test_a_code_comment_pointing_at_a_missing_section_is_refused():
    code = ("#: Restoring laws (docs/model.md section 5).\nx = 1\n"
            "# the kernel of docs/model.md\n# section 6, see also section 4 of docs/model.md\n")
    refs = code_section_references(code)
    assert [(r.line, r.number) for r in refs] == [(1, "5"), (3, "6"), (4, "4")]
    assert unknown_sections(refs, read=_fake_read) == [
        "3: section 6 of docs/model.md, which has no heading numbered 6 (it has 1, 5, 5.1)",
        "4: section 4 of docs/model.md, which has no heading numbered 4 (it has 1, 5, 5.1)"]


def test_numbered_headings_are_read_with_and_without_a_full_stop():
    assert numbered_sections(MODEL + "## Other\n```\n## 9. fenced\n```\n") == {"1", "5", "5.1"}


@pytest.mark.parametrize("text, problems, tally", [
    ("```\nbha simulate --study configs/study-quick.yaml --workers 2\n```", 0, (1, 0, 0)),
    ("```\nbha simulate --study configs/study-quick.yaml --wokers 2\n```", 1, (1, 0, 0)),
    ("```\nbha bench --rpm 500\n```", 1, (1, 0, 0)),
    ("```\nbha frobnicate\n```", 1, (1, 0, 0)),
    ("```\n$ bha analyze \\\n    --study configs/nowhere.yaml   # a comment\n```", 1, (1, 0, 0)),
    ("Run `X=1 bha sample --study configs/study.yaml && bha report --study configs/study.yaml`.", 0, (2, 0, 0)),
    ("Run `cd /tmp; time bha plot-trajectory --out reports/t.png`.", 1, (1, 0, 0)),
    ("Run `python -m pipeline simulate --workers 2 --no-progess`.", 1, (1, 0, 0)),
    ("```\nbha --help\nbha bench --help\n```", 0, (2, 0, 0)),
    ("```\nbha trajectory [--medium air|mud] [--phi P0,P1,... | --seed N] --out data/FILE.parquet\n```", 0, (0, 1, 0)),
    ("```\nbha trajectory [--medium air|mud] [--colour N]\n```", 1, (0, 1, 0)),
    ("so `bha trajectory --seed <seed>` replays it; `bha trajectory --study` and `bha --help`", 0, (0, 3, 0)),
    ("`bha trajectory --study --realization` and `bha report --no-progress`", 1, (0, 2, 0)),
    ("so `bha trajectory --sead <seed>` replays it", 1, (0, 1, 0)),
    ("`bha ...`, `VAR=1 bha ...` and `a && bha <command>`", 0, (0, 0, 3)),
    ("`bha sample --study configs/mine.yaml`", 1, (1, 0, 0)),
    ("Copy `configs/study.yaml` to `configs/mine.yaml`, then `bha sample --study configs/mine.yaml`", 0, (1, 0, 0)),
])
def test_a_bha_line_the_parser_refuses_is_refused(text, problems, tally):
    found, counted = bha_problems(text)
    assert len(found) == problems, found
    assert (counted.parsed, counted.names, counted.skipped) == tally


def test_simple_commands_split_at_operators_outside_quotes_and_brackets():
    assert simple_commands("a && b --x 'p|q;r' | c; d || e # f && g") == ["a", "b --x 'p|q;r'", "c", "d", "e"]
    assert simple_commands("bha x [--a A | --b B] --m air|mud") == ["bha x [--a A | --b B] --m air|mud"]


SPEC = {
    "vars": [{"studies": {"quick": {"study": "configs/study-quick.yaml"}, "full": {"study": "configs/study.yaml"}}}],
    "stages": {
        "report": {"foreach": "${studies}", "do": {"cmd": "bha report --study ${item.study}",
                                                   "outs": ["reports/${key}.html"],
                                                   "metrics": [{"data/${key}/metrics.json": {"cache": False}}]}},
        "tidy": {"foreach": ["a", "b"], "do": {"cmd": "true", "outs": [{"data/tidy-${item}": {"persist": True}}]}},
        "lint": {"cmd": "true"},
    },
    "plots": [{"a title": {"y": {"data/quick/plots/sobol.csv": "label"}}}, "data/full/plots/x.csv"],
}


@pytest.mark.parametrize("line, problems", [
    ("dvc repro report@quick tidy@b lint", 0),
    ("dvc repro report@slow", 1),
    ("dvc exp run -S configs/study-quick.yaml:simulation.t_end=60 report@quick", 0),
    ("dvc exp run -S 'configs/study-quick.yaml:simulation.no_such_key=60' report@quick", 1),
    ("dvc exp run --queue -S configs/nowhere.yaml:seed=1,2 report@quick", 1),
    ("dvc metrics diff --all --targets data/quick/metrics.json data/full/metrics.json", 0),
    ("dvc metrics diff --targets data/slow/metrics.json", 1),
    ("dvc plots diff main workspace --targets data/quick/plots/sobol.csv -o dvc_plots", 0),
    ("dvc plots show data/quick/plots/nowhere.csv", 1),
    ("dvc status data/tidy-a/part.parquet reports/full.html", 0),
    ("dvc exp show --drop 'data/quick/(analysis|results)|reports/none.html' --md", 0),
    ("dvc repro report@<key> && dvc exp show --only-changed", 0),
    ("time dvc repro dvc.yaml:report@full pipeline/nowhere.py", 1),
])
def test_a_dvc_line_naming_what_does_not_exist_is_refused(line, problems):
    found, lines = dvc_problems(f"```\n{line}\n```", SPEC)
    assert len(found) == problems, found
    assert lines == len(simple_commands(line))


def test_a_dvc_line_may_name_a_study_the_page_adds():
    page = ("1. Copy `configs/study.yaml` to `configs/my.yaml`.\n"
            "2. Add `my: {study: configs/my.yaml}` under `studies:` of dvc.yaml.\n"
            "3. `dvc repro report@my`, `dvc exp run -S configs/my.yaml:seed=3 report@my` and "
            "`dvc metrics show data/my/metrics.json`; not `dvc repro report@theirs` nor "
            "`dvc exp run -S configs/my.yaml:no.such.key=1`.")
    found, lines = dvc_problems(page, SPEC)
    assert lines == 5 and len(found) == 2, found
    assert added_items(page) == {"studies": {"my": {"study": "configs/my.yaml"}}}


def test_dvc_declarations_fill_in_every_foreach_item():
    stages, outputs = dvc_declarations(SPEC)
    assert stages == {"report", "report@quick", "report@full", "tidy", "tidy@a", "tidy@b", "lint"}
    assert outputs == {"reports/quick.html", "reports/full.html", "data/quick/metrics.json",
                       "data/full/metrics.json", "data/tidy-a", "data/tidy-b", "data/quick/plots/sobol.csv",
                       "data/full/plots/x.csv"}


def test_a_dotted_key_is_found_through_keys_that_hold_dots():
    node = {"candidates": {"designs": {"s-309": {"set": {"stabilizer.diameter": 0.309}}}}, "list": [{"a": 1}]}
    assert _has_key(node, "candidates.designs.s-309.set.stabilizer.diameter".split("."))
    assert _has_key(node, ["list", "0", "a"])
    assert not _has_key(node, "candidates.designs.s-309.set.stabilizer.length".split("."))


@pytest.mark.parametrize("pages, repeated", [
    # the same compile time in two files, once rounded: refused
    ({"a.md": "A fresh clone takes 31 s, about 20 s of it compiling the kernel.",
      "b.md": "The first tests compile the kernels they call (about 20 s each)."}, 1),
    ({"a.md": "`time dvc repro report@quick` 31.5 s on a quiet machine.",
      "b.md": "The quick study runs in 31 s on a quiet machine."}, 1),
    # the same figure twice in one file is that file's business
    ({"a.md": "It took 5 min 23 s. Again: it took 5 min 23 s."}, 0),
    # the same test count in a table and in prose
    ({"a.md": "| tier | time |\n|---|---|\n| default | 5 min 23 s (1,058 passed) |",
      "b.md": "The default tier: 1,058 passed."}, 1),
    # a table column headed "run time" holds measurements
    ({"a.md": "| study | run time |\n|---|---|\n| quick | 30 s |", "b.md": "The quick study took 30 s."}, 1),
    # settings repeated across files are not measurements
    ({"a.md": "The run took 9 min over a 600 s horizon with T = 120 s and burn-in 20 s.",
      "b.md": "Runs of 600 s took 4 min; T = 120 s, dt = 1e-4 s, burn-in 20 s; this took a while."}, 0),
    # different figures, and the same number in another kind of context
    ({"a.md": "It took 30 s.", "b.md": "It took 31 s; compiling took 30 s."}, 0),
    # the same number for two studies is two figures; for one study, one
    ({"a.md": "The quick study took 5 min.", "b.md": "The full study took 5 min."}, 0),
    ({"a.md": "The quick study took 5 min.", "b.md": "`dvc repro report@quick` took 5 min."}, 1),
    # a figure at the end of a range is the range's; one inside it is not
    ({"a.md": "Compiling takes about 15-20 s per kernel.", "b.md": "It compiles in 20 s."}, 1),
    ({"a.md": "Compiling takes about 15-20 s per kernel.", "b.md": "It compiles in 17 s."}, 0),
    ({"a.md": "- the reproduction study's 14 s of table work (measured piece by piece);",
      "b.md": "Run time of the reproduction study: sample 2 s, analyze 14 s, report 15 s."}, 1),
])
def test_a_measured_figure_stated_in_two_files_is_refused(pages, repeated):
    assert len(repeated_figures(pages)) == repeated, repeated_figures(pages)


def test_an_allowed_figure_is_left_out():
    pages = {"a.md": "`bha --help` starts in 0.3 s.", "b.md": "The window probability: 0.3 s wall."}
    assert len(repeated_figures(pages, allowed=())) == 1
    assert repeated_figures(pages, allowed=(("0.3 s", "window probability", "two different runs"),)) == []


def test_measured_figures_are_told_from_settings():
    text = ("Run time in a fresh clone: **24 min 29 s**; 20,832 realizations of 120 s at dt = 1e-4 s "
            "(kernel 374 core-s), 155 realizations/s. The default of `--scheduler-timeout` is 10 s.")
    assert [f.text for f in measured_figures(text, "a.md")] == ["24 min 29 s", "374 core-s", "155 realizations/s"]
    assert [f.kind for f in measured_figures("It ran in 12 s, about 3 s of it compiling.", "a.md")] == \
        ["run s", "compile"]
