"""Are the files a study reads dependencies of the DVC stages that run it?

What this is for: DVC reruns a stage only when one of its ``deps`` changes. A study's BHA file
(``bha:``) and its candidates' BHA files are inputs of every stage (each validates them on load,
sample builds the design from them), so a file missing from a stage's deps can be edited without
``dvc status`` noticing, and the report keeps the old numbers. :func:`undeclared_inputs` reads
the project's ``dvc.yaml`` (its templating resolved by DVC's own code, :func:`dvc_stages`: the
variables of ``vars`` and ``params.yaml``, ``foreach`` and ``matrix``), finds the stages whose
command runs this study file, and names every BHA file of the study that is not among their deps. The stage commands refuse such a study
(:func:`check_dvc_deps`), and so they refuse a study file that lacks a key a stage lists among its
params (:func:`missing_params`): DVC would stop at that stage after the earlier ones ran. Outside
a DVC project (no dvc.yaml), or for a study no stage runs, there is nothing to check. DVC is
imported only when a stage command checks its study (``bha --help`` does not load it), and
reading the stages writes nothing into the project.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import os
import re
import shlex
from pathlib import Path

from ..model.params import ConfigError
from ..store.files import file_problem

#: The most bytes of a dvc.yaml read (the project's is a few kB; a study file may be 1 MiB).
MAX_DVC_YAML_BYTES = 1 << 20


class _ReadOnlyProject:
    """What DVC's templating (:class:`dvc.parsing.DataResolver`) reads of a ``dvc.repo.Repo``: the
    file system the vars files are read from and the project's config (its ``parsing`` section).

    Not a ``Repo`` itself because opening one writes: it creates ``.dvc/tmp`` (and ``btime`` in
    it) and a site cache folder of the project outside it, and may add lines to ``.dvc/.gitignore``.
    This check runs inside every stage command and must leave the project as it found it, so it
    reads the config as ``Repo`` does (``.dvc/config``, ``.dvc/config.local``, the user's and the
    system's) and nothing else."""

    def __init__(self, root: Path):
        from dvc.config import Config
        from dvc.fs import LocalFileSystem

        self.fs = LocalFileSystem()
        dvc_dir = next((str(d / ".dvc") for d in (root, *root.parents) if (d / ".dvc").is_dir()), None)
        self.config = Config(dvc_dir)  # reads only


def _vars_files(tree: dict, wdir: Path) -> list[Path]:
    """The files DVC reads variables from for this ``dvc.yaml``: its default ``params.yaml`` and
    every file named in a ``vars`` list (the file's or a stage's, ``file.yaml:key,...`` as a path)."""
    files = [wdir / "params.yaml"]
    stages = [s.get("do", s) for s in (tree.get("stages") or {}).values() if isinstance(s, dict)]
    for definition in [tree, *(s for s in stages if isinstance(s, dict))]:
        stage_wdir = definition.get("wdir") if definition is not tree else None
        base = wdir / stage_wdir if isinstance(stage_wdir, str) and "${" not in stage_wdir else wdir
        entries = definition.get("vars")
        files += [base / e.partition(":")[0] for e in (entries if isinstance(entries, list) else []) if isinstance(e, str)]
    return files


@contextlib.contextmanager
def _dvc_quiet():
    """DVC's log silenced: its warnings while resolving (a variable named ``item`` that a
    ``foreach`` overrides) are ``dvc repro``'s to print; a stage command's output is bha's own."""
    log = logging.getLogger("dvc")
    level = log.level
    log.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        log.setLevel(level)


def dvc_stages(path: Path) -> dict[str, dict]:
    """{stage name (``simulate@quick``): its definition as DVC resolves it} of a ``dvc.yaml``.

    DVC's own code reads the file (its YAML parser and the schema ``dvc repro`` checks) and
    resolves its templating (:class:`dvc.parsing.DataResolver`: ``foreach``, ``matrix``, ``vars``,
    the variables of ``params.yaml``, ``${item.*}``, ``${key}``, the ``parsing`` config). An
    unreadable file, one DVC refuses, or a stage DVC cannot resolve (an undefined variable) has no
    stages: DVC refuses it on its own. Nothing is written (:class:`_ReadOnlyProject`)."""
    if file_problem(path, MAX_DVC_YAML_BYTES) is not None:  # a pipe or a device: DVC refuses it on its own
        return {}
    from dvc.exceptions import DvcException
    from dvc.parsing import DataResolver
    from dvc.schema import COMPILED_MULTI_STAGE_SCHEMA
    from dvc.utils import strictyaml

    path = Path(path).absolute()
    try:
        tree, _ = strictyaml.load(str(path), COMPILED_MULTI_STAGE_SCHEMA)
    except (OSError, DvcException):
        return {}
    if not isinstance(tree, dict):
        return {}  # an empty file
    for file in _vars_files(tree, path.parent):  # DVC would open a named pipe there and wait for ever
        if file.exists() and file_problem(file, MAX_DVC_YAML_BYTES) is not None:
            return {}
    with _dvc_quiet():
        try:
            resolver = DataResolver(_ReadOnlyProject(path.parent), str(path.parent), tree)
        except DvcException:  # a vars file DVC cannot load, a broken config
            return {}
        stages: dict[str, dict] = {}
        for group, definition in resolver.definitions.items():
            try:  # stage by stage, as ``dvc repro <stage>`` resolves only the stage it runs
                names = definition.get_generated_names() if hasattr(definition, "get_generated_names") else [group]
                resolved = {}
                for name in names:
                    resolved.update(resolver.resolve_one(name))
            except DvcException:
                continue
            stages.update(resolved)
    return stages


def _dep_paths(stage: dict) -> list[str]:
    deps = stage.get("deps") or []
    return [next(iter(d)) if isinstance(d, dict) else str(d) for d in deps]


#: The shell's operators between simple commands of a stage's ``cmd`` (``a && b``, ``a; b``).
_SHELL_OPERATORS = {"&&", "||", ";", "|", "&", ";;", "(", ")"}
_ENV_ASSIGNMENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*=.*")


class _Unresolved(Exception):
    """A stage command that names the study file in a form this check does not read."""


def _simple_commands(line: str) -> list[list[str]]:
    """The words of each simple command of a shell line (split at ``&&``, ``||``, ``;``, ``|``)."""
    lexer = shlex.shlex(line, posix=True, punctuation_chars=True)
    lexer.whitespace_split = True
    commands, words = [], []
    for token in lexer:
        if token in _SHELL_OPERATORS:
            commands.append(words)
            words = []
        else:
            words.append(token)
    return [*commands, words]


def _bha_arguments(words: list[str]) -> list[str] | None:
    """The arguments after the program of a ``bha`` command line (``bha ...``, ``.../bha ...``,
    ``python -m pipeline ...``, after any ``VAR=value``), or None for another program."""
    while words and _ENV_ASSIGNMENT.fullmatch(words[0]):
        words = words[1:]
    if words and Path(words[0]).name == "bha":
        return words[1:]
    if len(words) >= 3 and re.fullmatch(r"python(\d+(\.\d+)?)?", Path(words[0]).name) and words[1:3] == ["-m", "pipeline"]:
        return words[3:]
    return None


def _study_parser() -> argparse.ArgumentParser:
    """What a stage command's arguments say to this check: the bha command and its ``--study``, read
    by argparse as the command line reads them (``--study FILE``, ``--study=FILE``, an
    abbreviation such as ``--stud``); every other argument is the command's own."""
    parser = argparse.ArgumentParser(prog="bha", add_help=False, exit_on_error=False)
    parser.add_argument("command")
    parser.add_argument("--study")
    return parser


def _mentions(words: list[str], study_file: str) -> bool:
    return any(study_file in word or os.path.normpath(word.rpartition("=")[2]) == study_file for word in words)


def _invocations(stage: dict, study_file: str) -> list[tuple[str, str]]:
    """(bha command, study file as the project sees it) of every bha command line of a stage,
    its arguments read by argparse (:func:`_study_parser`). A command line that names ``study_file`` but does not parse,
    or names it through another program (a script, ``make``), raises :class:`_Unresolved`."""
    parser = _study_parser()
    wdir = str(stage.get("wdir") or ".")
    commands = stage.get("cmd") or []
    found = []
    for line in commands if isinstance(commands, list) else [commands]:
        try:
            simple = _simple_commands(str(line))
        except ValueError:
            if study_file not in str(line):
                continue
            raise _Unresolved(f"runs {str(line)!r}, which names {study_file} but is not a shell line this check "
                              "can split") from None
        for words in simple:
            arguments = _bha_arguments(words)
            if arguments is None:
                if _mentions(words, study_file):
                    raise _Unresolved(f"runs {' '.join(words)!r}, which names {study_file} through another program "
                                      "than bha")
                continue
            try:
                with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                    parsed, _ = parser.parse_known_args(arguments)
            except (SystemExit, argparse.ArgumentError):
                if not _mentions(words, study_file):
                    continue
                raise _Unresolved(f"runs {' '.join(words)!r}, which names {study_file} but does not parse as a bha "
                                  "command line") from None
            study = getattr(parsed, "study", None)
            if study is not None:
                found.append((parsed.command, os.path.normpath(os.path.join(wdir, str(study)))))
    return found


def _stages_running(dvc_yaml: Path, study_file: str, command: str | None,
                    stages: dict[str, dict] | None = None) -> list[tuple[str, dict]]:
    """(name, stage) of every stage of ``dvc_yaml`` (``stages``: as :func:`dvc_stages` resolved
    them, resolved here when None) that runs ``bha <command> --study <study_file>`` (any bha
    command when None); ConfigError naming the stage whose command names the study file in a form
    this check cannot read (DVC's deps of such a stage could not be checked)."""
    running = []
    for name, stage in (dvc_stages(dvc_yaml) if stages is None else stages).items():
        try:
            invocations = _invocations(stage, study_file)
        except _Unresolved as exc:
            raise ConfigError("dvc.yaml", f"stage {name} {exc}: write its command as `bha <command> --study "
                              f"{study_file}` (or `python -m pipeline ...`), so that bha can check the stage's deps "
                              "and params against the study", str(dvc_yaml)) from None
        if any(study == study_file and command in (None, ran) for ran, study in invocations):
            running.append((name, stage))
    return running


def study_inputs(study) -> dict[str, Path]:
    """{key in the study file: path} of every BHA file the study reads."""
    inputs = {"bha": study.bha_path}
    if study.candidates is not None:
        for name, design in study.candidates.designs.items():
            if design.bha is not None:
                inputs[f"candidates.designs.{name}.bha"] = study.candidate_bha_path(name)
    return inputs


def _project_study(study_file, root: Path) -> tuple[Path, str] | None:
    """(``root/dvc.yaml``, the study file relative to ``root``), or None outside a DVC project or
    for a study file outside it."""
    dvc_yaml = root / "dvc.yaml"
    if not dvc_yaml.is_file():
        return None
    try:
        return dvc_yaml, Path(study_file).resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return None


def undeclared_inputs(study, study_file, root: Path, command: str | None = None, *,
                      stages: dict[str, dict] | None = None) -> list[tuple[str, str, str]]:
    """(key, file, stage) for every BHA file of ``study`` that a stage of ``root/dvc.yaml`` running
    ``bha <command>`` (any, when None) on ``study_file`` does not list among its deps (a folder dep
    that holds it counts). ``stages``: those of ``root/dvc.yaml`` as :func:`dvc_stages` resolved
    them (resolved here when None)."""
    found = _project_study(study_file, root)
    if found is None:
        return []
    dvc_yaml, relative = found
    missing = []
    for name, stage in _stages_running(dvc_yaml, relative, command, stages):
        deps = [d.rstrip("/") for d in _dep_paths(stage)]
        for key, path in study_inputs(study).items():
            try:
                file = path.resolve().relative_to(root.resolve()).as_posix()
            except ValueError:
                continue
            if not any(file == d or file.startswith(d + "/") for d in deps):
                missing.append((key, file, name))
    return missing


def _listed_params(stage: dict, study_file: str) -> list[str]:
    """The keys of ``study_file`` a stage lists among its ``params`` (``- FILE: [keys]``)."""
    keys = []
    for entry in stage.get("params") or []:
        if isinstance(entry, dict):
            for file, names in entry.items():
                if Path(str(file)).as_posix() == study_file and isinstance(names, list):
                    keys += [str(name) for name in names]
    return keys


def _has_key(tree, dotted: str) -> bool:
    node = tree
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def missing_params(study_file, root: Path, *, stages: dict[str, dict] | None = None) -> list[tuple[str, str]]:
    """(key, stage) for every key that a stage of ``root/dvc.yaml`` running ``study_file`` lists in
    its params and the study file does not have: DVC stops at that stage ("Parameters ... are
    missing"), after the earlier stages ran, although bha gives the section its defaults.
    ``stages``: as for :func:`undeclared_inputs`."""
    found = _project_study(study_file, root)
    if found is None:
        return []
    dvc_yaml, relative = found
    running = _stages_running(dvc_yaml, relative, None, stages)
    if not running:
        return []
    from ..model.config_input import read_yaml_mapping

    tree = read_yaml_mapping(study_file)
    return [(key, name) for name, stage in running for key in _listed_params(stage, relative)
            if not _has_key(tree, key)]


def check_dvc_deps(study, study_file, root: Path, command: str | None = None) -> None:
    """Refuse (:class:`ConfigError`, naming the key, the file and the stage) a study that reads a
    BHA file that the DVC stage of ``bha <command>`` (every stage, when None) does not depend on."""
    found = _project_study(study_file, root)
    if found is None:
        return
    stages = dvc_stages(found[0])  # once: both checks read the same stages
    missing = undeclared_inputs(study, study_file, root, command, stages=stages)
    if missing:
        key, file, stage = missing[0]
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise ConfigError(key, f"{file} is read by this study but is not a dependency of {stage} in dvc.yaml, so "
                          f"`dvc repro` would not rerun it when {file} changes; add it to that stage's deps{more}",
                          str(study_file))
    absent = missing_params(study_file, root, stages=stages)  # every stage of the study: DVC would stop at a later one
    if absent:
        key, stage = absent[0]
        others = sorted({k for k, _ in absent[1:]})
        more = f" (and {len(absent) - 1} more: {', '.join(others)})" if len(absent) > 1 else ""
        raise ConfigError(key, f"is listed in the params of {stage} in dvc.yaml, but this study file does not have "
                          f"it: `dvc repro` would stop there with \"Parameters are missing\" after the earlier stages "
                          f"ran; write the section (`{key.split('.')[0]}: {{}}` keeps bha's defaults) or drop it from "
                          f"that stage's params{more}", str(study_file))
