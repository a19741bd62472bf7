"""Bad input never reaches a traceback (issue 11): strict types, hostile YAML, every flag, every
file. Each case is refused before anything runs, with exit status 2 and one line of bounded
length naming the file or flag, the key as the user wrote it, and the rule. A hypothesis test
throws random flag values and random YAML at every subcommand."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from pipeline.cli import main

STUDY = "configs/study-tiny.yaml"
#: Every message is one line of at most this many characters.
MAX_MESSAGE = 400


def refused(capsys, argv, *needles, code=2):
    """Run ``bha argv``; it must exit with ``code`` and print one bounded line holding every needle."""
    capsys.readouterr()
    assert main(argv) == code, argv
    captured = capsys.readouterr()
    err = captured.err.strip()
    lines = [line for line in err.splitlines() if not line.startswith("usage:") and line.strip()]
    assert "Traceback" not in captured.err and len(lines) == 1, captured.err
    assert len(lines[0]) <= MAX_MESSAGE, lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def variant(edit, text=None, name="variant") -> str:
    """A variant of the tiny study (``edit`` a function of the parsed dict, or raw ``text``)."""
    path = f"configs/{name}.yaml"
    if text is None:
        tree = yaml.safe_load(Path(STUDY).read_text())
        edit(tree)
        text = yaml.safe_dump(tree, sort_keys=False)
    Path(path).write_text(text)
    return path


def trajectory(*extra, out="data/t.parquet"):
    return ["trajectory", "--t-end", "1", "--dt", "1e-4", "--out", out, *extra]


# ---- silent wrong values ------------------------------------------------------------------
@pytest.mark.parametrize("edit, key", [
    (lambda t: t["scenarios"]["cases"]["air-50rpm"]["set"].update({"operation.rpm": True}),
     "scenarios.cases.air-50rpm.set.operation.rpm"),
    (lambda t: t["scenarios"].update(replicates=True), "scenarios.replicates"),
    (lambda t: t.update(seed=True), "seed"),
    (lambda t: t["scenarios"].update(replicates=12.0), "scenarios.replicates"),
    (lambda t: t["simulation"].update(record_every=50.5), "simulation.record_every"),
    (lambda t: t["sensitivity"]["parameters"]["operation.rpm"].update(low=False), "sensitivity.parameters.operation.rpm.low"),
])
def test_booleans_are_not_numbers_and_floats_are_not_integers(project, capsys, edit, key):
    message = refused(capsys, ["sample", "--study", variant(edit)], "configs/variant.yaml", key)
    assert "number" in message or "integer" in message


def test_yaml_on_is_a_boolean_not_a_number(project, capsys):
    text = Path(STUDY).read_text().replace("air-50rpm: {medium: air, set: {operation.rpm: 50.0}}",
                                           "air-50rpm: {medium: air, set: {operation.rpm: on}}")
    refused(capsys, ["sample", "--study", variant(None, text)], "operation.rpm", "got True")


def test_set_true_is_refused_and_named_as_set(project, capsys):
    refused(capsys, trajectory("--set", "operation.rpm=true"), "--set", "operation.rpm", "number")


def test_duplicate_yaml_keys_are_refused_with_both_lines(project, capsys):
    text = Path(STUDY).read_text().replace("  t_end: 3.0\n", "  t_end: 3.0\n  t_end: 2.0\n")
    message = refused(capsys, ["sample", "--study", variant(None, text)], "configs/variant.yaml", "t_end", "duplicate")
    first = next(i for i, line in enumerate(text.splitlines(), 1) if "t_end: 3.0" in line)
    assert f"lines {first} and {first + 1}" in message


def test_an_analysis_window_shorter_than_a_rotation_is_refused(project, capsys):
    edit = lambda t: t["simulation"].update(t_end=1.0, burn_in=0.99996)  # noqa: E731
    refused(capsys, ["sample", "--study", variant(edit)], "simulation.burn_in", "rotation")


@pytest.mark.parametrize("out, needle", [("../outside-t.parquet", "inside data/"), ("data/x.csv", ".parquet"),
                                         ("/proc/x.parquet", "inside data/"), ("data", "is a folder")])
def test_trajectory_output_is_checked_before_the_run(project, capsys, out, needle):
    Path("data").mkdir()
    start = time.perf_counter()
    refused(capsys, trajectory(out=out), "--out", needle)
    assert time.perf_counter() - start < 5  # refused before, not after, the run
    assert not Path("../outside-t.parquet").exists()


@pytest.mark.parametrize("argv, flag", [
    (["bench", "--scipy", "-1"], "--scipy"), (["bench", "--threads", "0"], "--threads"),
    (["bench", "--repeats", "0"], "--repeats"), (["bench", "--realizations", "-4"], "--realizations"),
    (["bench", "--t-end", "nan"], "--t-end"), (["bench", "--dt", "inf"], "--dt"),
])
def test_bench_flags_have_ranges(project, capsys, argv, flag):
    refused(capsys, argv, flag)


def test_a_sweep_over_the_restoring_law_is_refused(project, capsys):
    edit = lambda t: t["sweeps"].update(s={"axis": {"parameter": "model.restoring_law", "values": [1.0]}})  # noqa: E731
    refused(capsys, ["sample", "--study", variant(edit)], "sweeps.s.axis.parameter", "laws")
    edit = lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": [40.0]},  # noqa: E731
                                           "set": {"model.restoring_law": "paper"}})
    refused(capsys, ["sample", "--study", variant(edit)], "sweeps.s.set.model.restoring_law", "laws")


@pytest.mark.parametrize("edit, key", [
    (lambda t: t["sensitivity"].update(n=2), "sensitivity.n"),
    (lambda t: t["sensitivity"].update(replicates=1), "sensitivity.replicates"),
])
def test_a_sobol_design_too_small_for_its_estimator_is_refused(project, capsys, edit, key):
    refused(capsys, ["sample", "--study", variant(edit)], key)


# ---- tracebacks and hangs -----------------------------------------------------------------
def alias_bomb() -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\nname: bomb\nseed: 1\nscenarios: {cases: {x: {set: {operation.rpm: *a9}}}}\n"


@pytest.mark.parametrize("text, needle", [
    (alias_bomb(), "alias"),
    ("name: big\nseed: 1\nscenarios:\n  cases:\n" + "".join(f"    c{i}: {{}}\n" for i in range(120_000)), "MiB"),
    ("a: " + "[" * 500 + "]" * 500 + "\n", "deep"),
])
def test_hostile_yaml_is_refused_fast_with_a_short_message(project, capsys, text, needle):
    start = time.perf_counter()
    refused(capsys, ["sample", "--study", variant(None, text)], needle)
    assert time.perf_counter() - start < 5


def test_a_device_is_not_a_study_file(project, capsys):
    refused(capsys, ["sample", "--study", "/dev/zero"], "/dev/zero", "regular file")


def test_a_null_byte_in_a_path_is_refused(project, capsys):
    refused(capsys, ["sample", "--study", variant(lambda t: t.update(bha="configs/bha.yaml\0"))], "bha", "null")


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.update(audit={"cases": {}}), "audit.cases"),
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": []}}), "sweeps.s.axis"),
    (lambda t: t["sensitivity"].update(parameters={}), "sensitivity.parameters"),
    (lambda t: t["analysis"].update(sobol_quantities=[]), "analysis.sobol_quantities"),
    (lambda t: t["analysis"].update(sobol_quantities=["r_max", "r_max"]), "analysis.sobol_quantities"),
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": [40.0]}, "laws": []}), "sweeps.s.laws"),
    (lambda t: t["sweeps"].update(s={"axis": {"parameter": "operation.rpm", "values": [40.0]}, "media": ["air", "air"]}),
     "sweeps.s.media"),
    (lambda t: t.update(audit={"cases": {"b": {"medium": "air"}}, "dt_factors": [1.0, 1.0]}), "audit.dt_factors"),
])
def test_empty_or_degenerate_sections_are_refused(project, capsys, edit, key):
    refused(capsys, ["sample", "--study", variant(edit)], "configs/variant.yaml", key)


@pytest.mark.parametrize("extra, needle", [
    (["--dt", "1e-300"], "steps"), (["--t-end", "1e5", "--every", "1", "--dt", "1e-4"], "GiB"),
    (["--every", "0"], "--every"), (["--t-end", "nan"], "--t-end"), (["--seed", "-1"], "--seed"),
    (["--burn-in", "0.9999"], "rotation"), (["--medium", "MUD"], "medium"),
])
def test_trajectory_flags_are_checked_before_the_run(project, capsys, extra, needle):
    argv = ["trajectory", "--out", "data/t.parquet", "--t-end", "1", "--dt", "1e-4"]
    for flag, value in zip(extra[::2], extra[1::2]):
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    start = time.perf_counter()
    refused(capsys, argv, needle)
    assert time.perf_counter() - start < 5


def test_an_initial_state_outside_the_wall_is_refused_like_set(project, capsys):
    set_message = refused(capsys, trajectory("--set", "initial.x=1"), "initial.x", "c_0")
    flag_message = refused(capsys, trajectory("--initial", "1,0,0,0"), "--initial", "c_0")
    # the same rule in the same words, each naming where the value came from
    assert set_message.split(": ", 3)[-1] == flag_message.split(": ", 3)[-1]
    assert "--set" in set_message and "--initial" in flag_message


def test_plot_trajectory_inputs_and_outputs(project, capsys):
    assert main(trajectory()) == 0
    Path("data/corrupt.parquet").write_bytes(Path("data/t.parquet").read_bytes()[:300])
    refused(capsys, ["plot-trajectory", "data/corrupt.parquet", "--out", "reports/t.png"], "data/corrupt.parquet",
            "unreadable")
    refused(capsys, ["plot-trajectory", "data", "--out", "reports/t.png"], "data", "not a file")
    refused(capsys, ["plot-trajectory", "data/t.parquet", "--out", "reports/t.xyz"], "--out", ".png")
    refused(capsys, ["plot-trajectory", "data/t.parquet", "--out", "reports/t.png", "--dpi", "0"], "--dpi")
    refused(capsys, ["plot-trajectory", "data/t.parquet", "--out", "/tmp/elsewhere.png"], "--out", "inside")


def test_an_unknown_scheduler_word_lists_the_allowed_ones(project, capsys):
    assert main(["sample", "--study", STUDY]) == 0
    refused(capsys, ["simulate", "--study", STUDY, "--scheduler", "bogus"], "--scheduler", "threads", "synchronous",
            "tcp://")


def test_an_unreachable_scheduler_is_reported_in_one_line_within_seconds(project, capsys):
    assert main(["sample", "--study", STUDY]) == 0
    start = time.perf_counter()
    refused(capsys, ["simulate", "--study", STUDY, "--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", "2"],
            "--scheduler", "tcp://127.0.0.1:1", "2 s")
    assert time.perf_counter() - start < 15
    assert not list(Path("data/tiny/results").glob("part-*")) if Path("data/tiny/results").exists() else True


# ---- messages that named the wrong thing ----------------------------------------------------
def test_the_initial_key_named_is_the_one_set(project, capsys):
    refused(capsys, trajectory("--set", "initial.y=0.05"), "initial.y")


def test_a_scenario_value_error_names_the_file_and_the_scenario_key(project, capsys):
    edit = lambda t: t["scenarios"]["cases"].update(heavy={"set": {"operation.weight_on_bit": 7e5}})  # noqa: E731
    refused(capsys, ["sample", "--study", variant(edit)], "configs/variant.yaml",
            "scenarios.cases.heavy.set.operation.weight_on_bit", "Euler load")


def test_phi_errors_say_command_line_once(project, capsys):
    message = refused(capsys, trajectory("--phi", "0.5,9"), "--phi")
    assert message.count("command line") <= 1 and message.count("--phi") == 1


# ---- more hostile input the issue did not list ----------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["sample", "--study", "configs"], "regular file"),
    (["sample", "--study", "configs/missing.yaml"], "does not exist"),
    (["trajectory", "--config", "configs", "--t-end", "1", "--dt", "1e-4", "--out", "data/t.parquet"], "regular file"),
    (["trajectory", "--seed", str(2**70), "--t-end", "1", "--dt", "1e-4", "--out", "data/t.parquet"], "--seed"),
    (["simulate", "--study", STUDY, "--scheduler-timeout", "0"], "--scheduler-timeout"),
])
def test_more_hostile_flags(project, capsys, argv, needle):
    refused(capsys, argv, needle)


@pytest.mark.parametrize("name, study_file", [("study-tiny", "configs/study-tiny.yaml"),
                                              ("tiny", "configs/study-tiny.yaml")])
def test_a_study_given_by_its_name_is_refused_with_its_file(project, capsys, name, study_file):
    """`bha analyze --study design-review` said only `design-review: <file>: does not exist`."""
    message = refused(capsys, ["analyze", "--study", name], "does not exist")
    assert f"--study {study_file}" in message


def test_a_misspelt_option_points_to_the_help_of_its_parser(capsys):
    """The top-level parser pointed to `bha bha --help`."""
    assert main(["analyze", "--bogus"]) == 2
    err = capsys.readouterr().err
    assert "(see bha --help)" in err and "bha bha" not in err
    assert main(["analyze", "--study"]) == 2
    assert "(see bha analyze --help)" in capsys.readouterr().err


def test_two_trajectories_to_one_file_at_once_leave_a_valid_file(project):
    """Concurrent writers of the same --out: each writes atomically, the file is one of them."""
    command = [sys.executable, "-m", "pipeline", "trajectory", "--t-end", "2", "--dt", "1e-4", "--out", "data/t.parquet"]
    runs = [subprocess.Popen(command + ["--seed", str(seed)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            for seed in (1, 2)]
    assert [run.wait(timeout=120) for run in runs] == [0, 0]
    frame = pd.read_parquet("data/t.parquet")
    assert len(frame) == 2 / 1e-4 / 10 + 1
    assert not [p for p in Path("data").iterdir() if ".tmp-" in p.name]


def test_an_interrupted_trajectory_leaves_no_partial_file(project):
    # fixed steps over 1,500 s: about 10 s in the kernel here, so the interrupt at 4 s lands
    # mid-run (adaptive steps finish a 400 s run in well under a second); the kernel does not
    # see the signal, Python acts on it when the kernel returns, before anything is written
    command = [sys.executable, "-m", "pipeline", "trajectory", "--t-end", "1500", "--dt", "1e-4", "--every", "1000",
               "--stepping", "fixed", "--out", "data/long.parquet"]
    # SIGINT at its default in the child: a run started in the background (nohup, &) inherits
    # it ignored, and Python then never raises KeyboardInterrupt
    run = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(4)
    run.send_signal(signal.SIGINT)
    run.wait(timeout=180)  # the kernel finishes its call first: ~10 s alone, a minute on a loaded machine
    assert run.returncode == 130
    assert not Path("data/long.parquet").exists()
    assert not [p for p in Path("data").iterdir() if ".tmp-" in p.name] if Path("data").exists() else True


# ---- everything at once: random flags and random YAML at every subcommand ------------------
FLAG_VALUES = st.one_of(st.sampled_from(["0", "-1", "1", "1e-300", "1e300", "nan", "inf", "true", "", "x", "2.5",
                                         "1,2", "../x", "/dev/zero", "data", "data/t.parquet", "reports/t.png",
                                         STUDY, "tcp://127.0.0.1:1", "bogus"]),
                        st.text(max_size=12))
SUBCOMMANDS = {
    "trajectory": ["--config", "--medium", "--set", "--phi", "--seed", "--initial", "--t-end", "--dt", "--every",
                   "--burn-in", "--out"],
    "plot-trajectory": ["--out", "--title", "--dpi"],
    "sample": ["--study"], "simulate": ["--study", "--scheduler", "--workers", "--chunk-size", "--scheduler-timeout"],
    "analyze": ["--study"], "report": ["--study"],
    "bench": ["--realizations", "--t-end", "--dt", "--law", "--repeats", "--threads", "--scipy"],
}


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_flags_never_give_a_traceback(project, capsys, data):
    command = data.draw(st.sampled_from(sorted(SUBCOMMANDS)))
    flags = data.draw(st.lists(st.sampled_from(SUBCOMMANDS[command]), max_size=4, unique=True))
    argv = [command] + (["data/t.parquet"] if command == "plot-trajectory" else [])
    for flag in flags:
        argv += [flag, data.draw(FLAG_VALUES)]
    if command == "simulate" and "--scheduler" not in flags:
        argv += ["--scheduler", "synchronous"]
    if command in ("trajectory", "bench"):  # keep the runs that are valid short
        argv += ["--t-end", "0.01"] if "--t-end" not in flags else []
    capsys.readouterr()
    start = time.perf_counter()
    code = main(argv)
    captured = capsys.readouterr()
    assert code in (0, 1, 2), argv
    assert "Traceback" not in captured.err and "internal error" not in captured.err, (argv, captured.err)
    if code == 2:
        lines = [line for line in captured.err.splitlines() if line.strip() and not line.startswith(("usage:", " "))]
        assert len(lines) == 1 and len(lines[0]) <= MAX_MESSAGE, (argv, captured.err)
    assert time.perf_counter() - start < 30, argv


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
    for text in (yaml.safe_dump(tree), raw):
        Path("configs/fuzz.yaml").write_text(text)
        capsys.readouterr()
        code = main([command, "--study", "configs/fuzz.yaml"] + (["--scheduler", "synchronous"]
                                                                   if command == "simulate" else []))
        captured = capsys.readouterr()
        assert code in (0, 1, 2)
        assert "Traceback" not in captured.err and "internal error" not in captured.err, (text, captured.err)
        if code == 2:
            lines = [line for line in captured.err.splitlines() if line.strip()]
            assert len(lines) == 1 and len(lines[0]) <= MAX_MESSAGE, captured.err


def test_memory_bombs_stay_bounded_in_a_real_process(project):
    """The YAML alias bomb and a huge --t-end with --every 1, in a subprocess whose address space
    is capped at 3 GiB: refused with exit 2 in seconds, not killed for memory."""
    Path("configs/bomb.yaml").write_text(alias_bomb())
    limit = "import resource; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30)); "
    for argv in (["sample", "--study", "configs/bomb.yaml"],
                 ["trajectory", "--t-end", "1e5", "--dt", "1e-4", "--every", "1", "--out", "data/t.parquet"]):
        code = (f"{limit}import sys; from pipeline.cli import main; sys.exit(main({json.dumps(argv)}))")
        start = time.perf_counter()
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                             env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
        assert run.returncode == 2, (argv, run.stderr[-2000:])
        assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1, run.stderr
        assert time.perf_counter() - start < 30
