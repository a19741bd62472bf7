"""Bad flags of every subcommand are refused before anything runs: ``bha trajectory`` (its output,
its steps, --set, --phi, --initial), ``bha plot-trajectory``, ``bha bench``, ``bha simulate``,
misspelt options, NUMBA_NUM_THREADS that numba refuses, Ctrl-C during the imports. Each exits with
status 2 and one line of bounded length naming the flag as the user wrote it and the rule; random
flag values at every subcommand never give a traceback."""

from __future__ import annotations

import builtins
import os
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from pipeline.cli import entry
from pipeline.cli.commands import main
from pipeline.model.params import parse_override
from tests.helpers import command, one_line_error
from tests.helpers import MAX_MESSAGE, refused

STUDY = "configs/study-tiny.yaml"


def trajectory(*extra, out="data/t.parquet"):
    return ["trajectory", "--t-end", "1", "--dt", "1e-4", "--out", out, *extra]


# ---- bha trajectory ---------------------------------------------------------------------------
@pytest.mark.parametrize("extra, needles", [
    (["--dt", "1e-300"], ("steps",)),
    (["--dt", "0"], ("dt",)),
    # the largest dt that resolves a 1 m/s Hertz impact at the defaults is about 2.3e-4 s
    (["--dt", "1e-3"], ("--dt", "use dt <= 0.000229 s")),
    (["--t-end", "1e5", "--every", "1", "--dt", "1e-4"], ("GiB",)),
    (["--every", "0"], ("--every",)),
    (["--t-end", "nan"], ("--t-end",)),
    (["--seed", "-1"], ("--seed",)),
    (["--seed", str(2**70)], ("--seed",)),
    (["--burn-in", "0.9999"], ("rotation",)),
    (["--medium", "MUD"], ("medium",)),
    (["--initial", "0,0,0"], ("--initial",)),
    (["--set", "collar.length"], ("KEY=VALUE",)),
    (["--set", "operation.rpm=true"], ("--set", "operation.rpm", "number")),
    (["--set", "initial.y=0.05"], ("initial.y",)),  # the initial key named is the one set
    (["--set", "operation.rpm=0"], ("operation.rpm", "greater than 0")),
    (["--set", "contact.friction_coefficient=1.5"], ("contact.friction_coefficient", "less than or equal to 1")),
], ids=lambda value: " ".join(value) if isinstance(value, list) else None)
def test_trajectory_flags_are_checked_before_the_run(project, capsys, extra, needles):
    argv = ["trajectory", "--out", "data/t.parquet", "--t-end", "1", "--dt", "1e-4"]
    for flag, value in zip(extra[::2], extra[1::2]):
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    start = time.perf_counter()
    refused(capsys, argv, *needles)
    assert time.perf_counter() - start < 5


@pytest.mark.parametrize("out, needle", [("../outside-t.parquet", "inside data/"), ("data/x.csv", ".parquet"),
                                         ("/proc/x.parquet", "inside data/"), ("data", "is a folder")])
def test_trajectory_output_is_checked_before_the_run(project, capsys, out, needle):
    Path("data").mkdir()
    start = time.perf_counter()
    refused(capsys, trajectory(out=out), "--out", needle)
    assert time.perf_counter() - start < 5  # refused before, not after, the run
    assert not Path("../outside-t.parquet").exists()


def test_an_initial_state_outside_the_wall_is_refused_like_set(project, capsys):
    set_message = refused(capsys, trajectory("--set", "initial.x=1"), "initial.x", "c_0")
    flag_message = refused(capsys, trajectory("--initial", "1,0,0,0"), "--initial", "c_0")
    # the same rule in the same words, each naming where the value came from
    assert set_message.split(": ", 3)[-1] == flag_message.split(": ", 3)[-1]
    assert "--set" in set_message and "--initial" in flag_message


def test_phi_errors_say_command_line_once(project, capsys):
    message = refused(capsys, trajectory("--phi", "0.5,9"), "--phi")
    assert message.count("command line") <= 1 and message.count("--phi") == 1


def test_set_reads_1e6_as_a_number():
    assert parse_override("operation.weight_on_bit=2e4") == ("operation.weight_on_bit", 2e4)
    assert parse_override("collar.length=1e6") == ("collar.length", 1e6)
    assert parse_override("model.restoring_law=paper") == ("model.restoring_law", "paper")


def test_set_1e6_gets_the_physics_message_not_a_number_message(project, capsys):
    (project / "data").mkdir()
    assert main(trajectory("--set", "operation.weight_on_bit=1e9")) == 2
    err = one_line_error(capsys)
    assert "operation.weight_on_bit" in err and "not a valid number" not in err, err


def test_console_script_runs_as_module(project):
    """``python -m pipeline``: the real entry point, a real process, a real exit status."""
    bad = subprocess.run([*command("bha"), "trajectory", "--set", "collar.inner_diameter=0.5",
                          "--t-end", "1", "--dt", "1e-3", "--out", "data/t.parquet"],
                         capture_output=True, text=True)
    assert bad.returncode == 2
    assert "collar.inner_diameter" in bad.stderr and "Traceback" not in bad.stderr


# ---- bha plot-trajectory ----------------------------------------------------------------------
def test_plot_trajectory_inputs_and_outputs(project, capsys):
    assert main(trajectory()) == 0
    Path("data/corrupt.parquet").write_bytes(Path("data/t.parquet").read_bytes()[:300])
    refused(capsys, ["plot-trajectory", "data/corrupt.parquet", "--out", "reports/t.png"], "data/corrupt.parquet",
            "unreadable")
    pd.DataFrame({"a": [1, 2]}).to_parquet("data/foreign.parquet")
    refused(capsys, ["plot-trajectory", "data/foreign.parquet", "--out", "reports/x.png"], "not a trajectory")
    refused(capsys, ["plot-trajectory", "data", "--out", "reports/t.png"], "data", "not a regular file")
    refused(capsys, ["plot-trajectory", "data/t.parquet", "--out", "reports/t.xyz"], "--out", ".png")
    refused(capsys, ["plot-trajectory", "data/t.parquet", "--out", "reports/t.png", "--dpi", "0"], "--dpi")
    refused(capsys, ["plot-trajectory", "data/t.parquet", "--out", "/tmp/elsewhere.png"], "--out", "inside")


def test_a_matplotlibrc_in_the_project_does_not_change_the_trajectory_figure(project):
    """matplotlib reads a ``matplotlibrc`` in the current folder at import: the PNG is the same
    bytes with one that sets another font, thick lines and a black background."""
    assert main(trajectory()) == 0

    def plot(out: str) -> bytes:
        done = subprocess.run([*command("bha"), "plot-trajectory", "data/t.parquet", "--out", out],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        return Path(out).read_bytes()

    plain = plot("reports/plain.png")
    Path("matplotlibrc").write_text("font.sans-serif: Liberation Sans, DejaVu Sans\nlines.linewidth: 4\n"
                                    "axes.facecolor: black\nfigure.facecolor: black\n")
    assert plot("reports/configured.png") == plain


@pytest.mark.parametrize("window", ["0", "-1", "nan", "inf", "ten"])
def test_plot_refuses_a_bad_window(project, capsys, window):
    """Refused by argparse before the file is read (it need not exist): exit 2, one line."""
    assert main(["plot-trajectory", "data/t.parquet", "--out", "reports/t.png", "--window", window]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--window" in err
    assert not (project / "reports").exists()


# ---- bha bench and bha simulate: counts and times have ranges ---------------------------------
@pytest.mark.parametrize("argv, flag", [
    (["bench", "--scipy", "-1"], "--scipy"), (["bench", "--threads", "0"], "--threads"),
    (["bench", "--repeats", "0"], "--repeats"), (["bench", "--realizations", "-4"], "--realizations"),
    (["bench", "--t-end", "nan"], "--t-end"), (["bench", "--dt", "inf"], "--dt"),
    (["simulate", "--study", STUDY, "--scheduler-timeout", "0"], "--scheduler-timeout"),
])
def test_counts_and_times_have_ranges(project, capsys, argv, flag):
    refused(capsys, argv, flag)


# ---- misspelt options, the environment, Ctrl-C --------------------------------------------------
def test_a_misspelt_option_points_to_the_help_of_its_parser(project, capsys):
    """The top-level parser pointed to `bha bha --help`."""
    assert main(["analyze", "--bogus"]) == 2
    err = capsys.readouterr().err
    assert "(see bha --help)" in err and "bha bha" not in err
    assert main(["analyze", "--study"]) == 2
    assert "(see bha analyze --help)" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["0", "-2", "many"])
def test_numba_num_threads_that_numba_refuses_is_one_line(project, value):
    done = subprocess.run([*command("bha"), "sample", "--study", "configs/none.yaml"],
                          cwd=project, capture_output=True, text=True, env={**os.environ, "NUMBA_NUM_THREADS": value})
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"bha: error: NUMBA_NUM_THREADS: must be a positive integer (the kernel's thread count), got {value!r}"]


def test_ctrl_c_during_the_imports_is_one_line(monkeypatch, capsys):
    real_import = builtins.__import__

    def interrupted(name, globals=None, locals=None, fromlist=(), level=0):
        if name == "commands" and level == 1:
            raise KeyboardInterrupt
        return real_import(name, globals, locals, fromlist, level)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert entry.run() == 130
    assert capsys.readouterr().err.strip() == "bha: interrupted while starting; nothing was run"


# ---- everything at once: random flags at every subcommand ----------------------------------------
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


@pytest.fixture(scope="module")
def compiled_kernels(tmp_path_factory):
    """Every kernel ``bha bench`` and ``bha trajectory`` run, compiled before the examples are timed:
    on a cold numba cache the first ``bha bench`` compiles for about 37 s on 2 cores (measured with
    ``NUMBA_CACHE_DIR=$(mktemp -d) bha bench --t-end 0.01``), which is numba's compiler, not a hang."""
    folder = tmp_path_factory.mktemp("compiled")
    (folder / "data").mkdir()
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(folder)
        assert main(["bench", "--t-end", "0.01", "--repeats", "1"]) == 0
        assert main(["trajectory", "--t-end", "0.01", "--dt", "1e-4", "--out", "data/t.parquet"]) == 0


@pytest.mark.slow  # 300 examples, some of them valid short runs: about 20 s
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_flags_never_give_a_traceback(compiled_kernels, project, capsys, data):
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
    assert time.perf_counter() - start < 30, argv  # a hang, not a slow run: a valid one takes seconds
