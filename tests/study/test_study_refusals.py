"""Bad study files and BHA inputs are refused at load, before anything runs: strict types (a
boolean is not a number, a float is not an integer), hostile YAML (unsafe tags, alias bombs,
huge or deep files, duplicate keys), values outside their physics, degenerate sections, paths
that leave the project or are not files. Each is refused with exit status 2 and one line of
bounded length naming the file, the key as the user wrote it, and the rule; random YAML never
gives a traceback, and the memory bombs stay bounded in a real process.

:func:`variant` is a helper of refusal tests elsewhere too (:func:`tests.helpers.refused` runs them)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from pipeline.cli.commands import main
from pipeline.model.params import ConfigError, load_params
from pipeline.study.load import load_study
from tests.helpers import MAX_MESSAGE, REPO, one_line_error, refused, write_study

STUDY = "configs/study-tiny.yaml"
def variant(edit, text=None, name="variant") -> str:
    """``configs/<name>.yaml`` in the current project: the tiny study changed by ``edit`` (a
    function of the parsed file, through :func:`tests.helpers.write_study`, which names the study
    ``name``), or the raw ``text``."""
    if text is None:
        return write_study(Path.cwd(), name=name, edit=edit)
    path = f"configs/{name}.yaml"
    Path(path).write_text(text)
    return path


def set_in(keys, value):
    def edit(tree):
        node = tree
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = value
    return edit


# ---- one edit of the tiny study each: the key the message names, the phrases of its rule -------
BOOLEAN = "must be a number, not a boolean"
BAD_STUDIES = [
    # unknown and misspelt keys
    (set_in(["simulaton"], {}), "simulaton", "unknown key"),
    (set_in(["simulation", "t_ned"], 3.0), "simulation.t_ned", "did you mean 't_end'"),
    (set_in(["sensitivity", "parameters", "collar.lenght"], {"distribution": "uniform", "low": 12, "high": 20}),
     "sensitivity.parameters.collar.lenght", "did you mean 'collar.length'"),
    (set_in(["scenarios", "cases", "x"], {"set": {"operation.rmp": 50}}), "scenarios.cases.x.set.operation.rmp",
     "did you mean 'operation.rpm'"),
    (set_in(["analysis", "sobol_quantities"], ["r_maks"]), "analysis.sobol_quantities", "did you mean 'r_max'"),
    (set_in(["sweeps", "s"], {"role": "rpm_critcal", "axis": {"parameter": "operation.rpm", "values": [40.0, 50.0]}}),
     "sweeps.s", "did you mean 'rpm_critical'"),
    # strict types: a boolean is not a number, a float is not an integer, a word is not a number
    (set_in(["scenarios", "cases", "air-50rpm", "set", "operation.rpm"], True),
     "scenarios.cases.air-50rpm.set.operation.rpm", BOOLEAN),
    (set_in(["scenarios", "replicates"], True), "scenarios.replicates", BOOLEAN),
    (set_in(["seed"], True), "seed", BOOLEAN),
    (set_in(["sensitivity", "parameters", "operation.rpm", "low"], False), "sensitivity.parameters.operation.rpm.low",
     BOOLEAN),
    (set_in(["scenarios", "replicates"], 12.0), "scenarios.replicates", "must be an integer"),
    (set_in(["simulation", "record_every"], 50.5), "simulation.record_every", "must be an integer"),
    (set_in(["simulation", "t_end"], "long"), "simulation.t_end", "valid number"),
    # numbers outside their range
    (set_in(["simulation", "dt"], float("nan")), "simulation.dt", "finite"),
    (set_in(["simulation", "t_end"], float("inf")), "simulation.t_end", "finite"),
    (set_in(["simulation", "dt"], -1e-4), "simulation.dt", "greater than 0"),
    (set_in(["simulation", "dt"], 1e-3), "simulation.dt", "use dt <="),
    (set_in(["simulation", "burn_in"], 5.0), "simulation.burn_in", "smaller than t_end"),
    (lambda t: t["simulation"].update(t_end=1.0, burn_in=0.99996), "simulation.burn_in", "rotation"),
    (set_in(["scenarios", "replicates"], 0), "scenarios.replicates", "greater than or equal to 1"),
    (set_in(["analysis", "confidence"], 1.5), "analysis.confidence", "less than 1"),
    (set_in(["execution", "chunk_size"], 0), "execution.chunk_size", "greater than or equal to 1"),
    (set_in(["seed"], -3), "seed", "greater than or equal to 0"),
    # the Sobol design: its size and its distributions
    (set_in(["sensitivity", "n"], 12), "sensitivity.n", "power of two"),
    (set_in(["sensitivity", "n"], 2), "sensitivity.n", "greater than or equal to 8"),
    (set_in(["sensitivity", "replicates"], 1), "sensitivity.replicates", "greater than or equal to 2"),
    (set_in(["sensitivity", "parameters", "operation.rpm"], {"distribution": "uniform", "low": 70, "high": 35}),
     "sensitivity.parameters.operation.rpm", "inverted bounds"),
    (set_in(["sensitivity", "parameters", "operation.rpm"], {"distribution": "gaussian", "low": 35, "high": 70}),
     "sensitivity.parameters.operation.rpm.distribution", "input should be"),
    (set_in(["sensitivity", "parameters", "operation.rpm"], {"distribution": "loguniform", "low": 0, "high": 70}),
     "sensitivity.parameters.operation.rpm", "low > 0"),
    (set_in(["sensitivity", "parameters", "operation.rpm"],
            {"distribution": "truncnormal", "mean": 90, "sd": 5, "low": 35, "high": 70}),
     "sensitivity.parameters.operation.rpm", "mean"),
    # values outside the physics of the BHA
    (set_in(["scenarios", "cases", "air-50rpm", "set", "operation.rpm"], 0.0),
     "scenarios.cases.air-50rpm.set.operation.rpm", "greater than 0"),
    (set_in(["scenarios", "cases", "mud-45rpm", "set"], {"contact.friction_coefficient": 2.0}),
     "scenarios.cases.mud-45rpm.set.contact.friction_coefficient", "less than or equal to 1"),
    (set_in(["scenarios", "cases", "heavy"], {"set": {"operation.weight_on_bit": 7e5}}),
     "scenarios.cases.heavy.set.operation.weight_on_bit", "Euler load"),
    (set_in(["scenarios", "cases", "x", "medium"], "oil"), "scenarios.cases.x.medium", "unknown medium"),
    # Omega max_step / 2 must stay at most 0.5 (the kernel's rotation series): at 5 ms that is
    # Omega <= 200 rad/s, 1910 rpm; a Sobol range up to 3000 rpm is refused at load, not in simulate
    (set_in(["sensitivity", "parameters", "operation.rpm", "high"], 3000.0), "simulation.max_step",
     ("3000 rpm", "at most 0.00318 s")),
    # sweeps: the restoring law is no axis, roles fit their axis and are given once
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "model.restoring_law", "values": [1.0]}}),
     "sweeps.s.axis.parameter", "laws"),
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": [40.0]},
                                     "set": {"model.restoring_law": "paper"}}),
     "sweeps.s.set.model.restoring_law", "laws"),
    (set_in(["sweeps", "s"], {"role": "rpm_critical", "axis": {"parameter": "collar.length", "values": [12.0, 20.0]}}),
     "sweeps.s", "role 'rpm_critical' reproduces a study of operation.rpm, but the axis sweeps collar.length"),
    (lambda tree: tree["sweeps"].update({
        "a": {"role": "rotation_speed", "axis": {"parameter": "operation.rpm", "values": [40.0]}},
        "b": {"role": "rotation_speed", "axis": {"parameter": "operation.rpm", "values": [50.0]}}}),
     "<study>", "role 'rotation_speed' is given to both sweeps.a and sweeps.b"),
    # empty or degenerate sections
    (lambda t: t.update(audit={"cases": {}}), "audit.cases", "at least 1 item"),
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": []}}), "sweeps.s.axis",
     "at least 1 item"),
    (lambda t: t["sensitivity"].update(parameters={}), "sensitivity.parameters", "at least 1 item"),
    (lambda t: t["analysis"].update(sobol_quantities=[]), "analysis.sobol_quantities", "at least 1 item"),
    (lambda t: t["analysis"].update(sobol_quantities=["r_max", "r_max"]), "analysis.sobol_quantities",
     "must be distinct"),
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": [40.0]}, "laws": []}),
     "sweeps.s.laws", "at least 1 item"),
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": [40.0]},
                                     "media": ["air", "air"]}), "sweeps.s.media", "must be distinct"),
    (lambda t: t.update(grids={"g": {"x": {"parameter": "operation.rpm", "values": [40.0, 50.0]},
                                      "y": {"parameter": "operation.weight_on_bit", "values": [2e4]},
                                      "laws": ["paper", "paper"]}}), "grids.g.laws", "must be distinct"),
    (lambda t: t.update(audit={"cases": {"b": {"medium": "air"}}, "dt_factors": [1.0, 1.0]}), "audit.dt_factors",
     "must be distinct"),
    # paths that leave the project
    (set_in(["bha"], "../outside.yaml"), "bha", "inside configs/"),
    (set_in(["bha"], "/etc/passwd"), "bha", "inside configs/"),
    (set_in(["bha"], "configs/bha.yaml\0"), "bha", "null"),
    (set_in(["name"], "../escape"), "name", "should match pattern"),
]


def _rules(rule) -> tuple[str, ...]:
    return rule if isinstance(rule, tuple) else (rule,)


@pytest.mark.parametrize("edit, key, rule", BAD_STUDIES, ids=[f"{k}:{'/'.join(_rules(r))}" for _, k, r in BAD_STUDIES])
def test_a_bad_study_is_refused_before_anything_runs(project, capsys, edit, key, rule):
    path = variant(edit)
    refused(capsys, ["sample", "--study", path], path, key, *_rules(rule))
    assert not Path("data").exists()  # nothing ran


def test_a_physically_impossible_sample_names_the_sample(project, capsys):
    """A Sobol sample outside the physical range is refused by the core's own validation."""
    path = variant(set_in(["sensitivity", "parameters", "stabilizer.diameter"],
                          {"distribution": "uniform", "low": 0.305, "high": 0.3125}))
    refused(capsys, ["sample", "--study", path], "stabilizer.diameter", "sensitivity.parameters: sample",
            "borehole.diameter")


def test_yaml_on_is_a_boolean_not_a_number(project, capsys):
    text = Path(STUDY).read_text().replace("air-50rpm: {medium: air, set: {operation.rpm: 50.0}}",
                                           "air-50rpm: {medium: air, set: {operation.rpm: on}}")
    refused(capsys, ["sample", "--study", variant(None, text)], "operation.rpm", "got True")


def test_duplicate_yaml_keys_are_refused_with_both_lines(project, capsys):
    text = Path(STUDY).read_text().replace("  t_end: 3.0\n", "  t_end: 3.0\n  t_end: 2.0\n")
    message = refused(capsys, ["sample", "--study", variant(None, text)], "configs/variant.yaml", "t_end", "duplicate")
    first = next(i for i, line in enumerate(text.splitlines(), 1) if "t_end: 3.0" in line)
    assert f"lines {first} and {first + 1}" in message


def test_a_candidate_name_with_a_trailing_newline_is_refused(project, capsys):
    def trailing_newline(tree):
        designs = tree["candidates"]["designs"]
        designs["stabilizer-310\n"] = designs.pop("stabilizer-310")

    review = write_study(project, "study-tiny-review.yaml", edit=trailing_newline)
    assert main(["sample", "--study", review]) == 2
    assert "a candidate name must be letters" in one_line_error(capsys)


# ---- hostile YAML ---------------------------------------------------------------------------------
def alias_bomb() -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\nname: bomb\nseed: 1\nscenarios: {cases: {x: {set: {operation.rpm: *a9}}}}\n"


@pytest.mark.parametrize("text, needle", [
    (alias_bomb(), "alias"),
    ("name: big\nseed: 1\nscenarios:\n  cases:\n" + "".join(f"    c{i}: {{}}\n" for i in range(120_000)), "MiB"),
    ("a: " + "[" * 500 + "]" * 500 + "\n", "deep"),
    ("name: !!python/object/apply:os.system ['echo pwned']\nseed: 1\n", "not valid YAML"),  # loaded safely
], ids=["alias bomb", "120,000 cases", "500 deep", "python tag"])
def test_hostile_yaml_is_refused_fast_with_a_short_message(project, capsys, text, needle):
    start = time.perf_counter()
    refused(capsys, ["sample", "--study", variant(None, text)], needle)
    assert time.perf_counter() - start < 5


@pytest.mark.slow  # an address-space limit on a real process
def test_memory_bombs_stay_bounded_in_a_real_process(project):
    """The YAML alias bomb and a huge --t-end with --every 1, in a subprocess whose address space
    is capped at 3 GiB: refused with exit 2 in seconds, not killed for memory."""
    Path("configs/bomb.yaml").write_text(alias_bomb())
    limit = "import resource; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30)); "
    for argv in (["sample", "--study", "configs/bomb.yaml"],
                 ["trajectory", "--t-end", "1e5", "--dt", "1e-4", "--every", "1", "--out", "data/t.parquet"]):
        code = (f"{limit}import sys; from pipeline.cli.commands import main; sys.exit(main({json.dumps(argv)}))")
        start = time.perf_counter()
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                             env={**os.environ, "PYTHONPATH": str(REPO)})
        assert run.returncode == 2, (argv, run.stderr[-2000:])
        assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1, run.stderr
        assert time.perf_counter() - start < 30


# ---- paths that are not study files ---------------------------------------------------------------
@pytest.mark.parametrize("argv, needles", [
    (["sample", "--study", "/dev/zero"], ("/dev/zero", "regular file")),
    (["sample", "--study", "configs"], ("regular file",)),
    (["sample", "--study", "configs/missing.yaml"], ("does not exist",)),
    (["trajectory", "--config", "configs", "--t-end", "1", "--dt", "1e-4", "--out", "data/t.parquet"],
     ("regular file",)),
], ids=["a device", "a folder", "a missing file", "a folder as --config"])
def test_a_path_that_is_not_a_file_is_refused(project, capsys, argv, needles):
    refused(capsys, argv, *needles)


@pytest.mark.parametrize("name, study_file", [("study-tiny", "configs/study-tiny.yaml"),
                                              ("tiny", "configs/study-tiny.yaml")])
def test_a_study_given_by_its_name_is_refused_with_its_file(project, capsys, name, study_file):
    """`bha analyze --study design-review` said only `design-review: <file>: does not exist`."""
    message = refused(capsys, ["analyze", "--study", name], "does not exist")
    assert f"--study {study_file}" in message


# ---- random YAML --------------------------------------------------------------------------------
yaml_scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                         st.text(max_size=8))
yaml_trees = st.recursive(yaml_scalars, lambda children: st.one_of(
    st.lists(children, max_size=3),
    st.dictionaries(st.sampled_from(["name", "seed", "simulation", "t_end", "dt", "burn_in", "collar", "length",
                                     "sensitivity", "n", "replicates", "parameters", "scenarios", "cases", "x", "set",
                                     "operation.rpm", "bha", "sweeps", "axis", "values", "audit", "analysis",
                                     "sobol_quantities", "grids", "execution", "chunk_size"]),
                    children, max_size=4)), max_leaves=16)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tree=yaml_trees, raw=st.text(max_size=60), command=st.sampled_from(["sample", "simulate", "analyze", "report"]))
def test_random_yaml_never_gives_a_traceback(project, capsys, tree, raw, command):
    """Random YAML (structured and raw text) either loads or raises ConfigError, as a study and as
    a BHA file; and every stage given it exits 0, 1 or 2, a refusal in one bounded line."""
    for text in (yaml.safe_dump(tree), raw):
        Path("configs/fuzz.yaml").write_text(text)
        for load in (load_study, load_params):
            try:
                load("configs/fuzz.yaml")
            except ConfigError:
                pass
        capsys.readouterr()
        code = main([command, "--study", "configs/fuzz.yaml"] + (["--scheduler", "synchronous"]
                                                                   if command == "simulate" else []))
        captured = capsys.readouterr()
        assert code in (0, 1, 2)
        assert "Traceback" not in captured.err and "internal error" not in captured.err, (text, captured.err)
        if code == 2:
            lines = [line for line in captured.err.splitlines() if line.strip()]
            assert len(lines) == 1 and len(lines[0]) <= MAX_MESSAGE, captured.err
