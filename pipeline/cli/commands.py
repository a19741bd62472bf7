"""The ``bha`` command: thin. It parses and validates every flag, calls a stage, sets exit codes.

Exit status: 0 success, 2 bad input (a configuration, file or argument error: one line on stderr
naming the file or flag, the key and the rule, before anything runs), 1 a run that failed (a
diverged member, a failed study), 130 interrupted. An unexpected error is reported in one line
too (``BHA_TRACEBACK=1`` shows its traceback).

The module is long because it is the whole command line: every command's flags, their checks
and the one-line messages of a bad flag live in this one parser, each command a short function.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Sequence

from ..execution.cluster import ClusterError
from ..model.config_input import one_line
from ..model.params import DEFAULT_MAX_STEP, ConfigError, load_params, parse_override, short_repr
from ..store import StoreError, display_path
from ..store.atomic import atomic_path
from .output import check_recording, output_path, print_summary as _print_summary
from ..reference.vocabulary import Status

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

#: Most RK4 steps one ``bha trajectory`` or ``bha bench`` member may take: 10^9 steps is
#: 10^5 s at dt = 1e-4 s, some minutes of one core; a larger count is a mistyped --dt or --t-end.
MAX_STEPS = 10**9

#: Image formats ``bha plot-trajectory`` writes, by file suffix.
IMAGE_SUFFIXES = (".png", ".svg", ".pdf")

#: The largest realization seed: the seed of a Generator is a 64-bit unsigned integer.
MAX_SEED = 2**64 - 1


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, like a configuration error."""

    def error(self, message: str) -> None:
        # prog is "bha" or "bha <command>": the help to see is that parser's
        self.exit(EXIT_BAD_INPUT, f"bha: error: {one_line(message, 300)} (see {self.prog} --help)\n")


def _number(text: str, kind: str, low: float | None = None, high: float | None = None, strict_low: bool = False):
    """argparse type: a finite number (``kind`` float) or an integer (``kind`` int) in range."""
    try:
        value = int(text, 10) if kind == "int" else float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be {'an integer' if kind == 'int' else 'a number'}, got "
                                         f"{short_repr(text)}") from None
    if kind == "float" and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {short_repr(text)}")
    if low is not None and (value <= low if strict_low else value < low):
        raise argparse.ArgumentTypeError(f"must be {'>' if strict_low else '>='} {low:g}, got {short_repr(text)}")
    if high is not None and value > high:
        raise argparse.ArgumentTypeError(f"must be <= {high:g}, got {short_repr(text)}")
    return value


def _positive_int(text: str) -> int:
    """argparse type of a count: a positive integer (no booleans, no floats, no zero)."""
    try:
        return _number(text, "int", low=1)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {short_repr(text)}") from None


def _nonnegative_int(text: str) -> int:
    try:
        return _number(text, "int", low=0)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {short_repr(text)}") from None


def _positive_float(text: str) -> float:
    return _number(text, "float", low=0.0, strict_low=True)


def _nonnegative_float(text: str) -> float:
    return _number(text, "float", low=0.0)


def _seed(text: str) -> int:
    return _number(text, "int", low=0, high=MAX_SEED)


def _dpi(text: str) -> int:
    # 10 dpi draws nothing legible, 1200 dpi is a print shop's resolution: beyond it a figure of
    # the panels' size is hundreds of megabytes
    return _number(text, "int", low=10, high=1200)


def _threads(text: str) -> int:
    import numba

    return _number(text, "int", low=1, high=numba.config.NUMBA_NUM_THREADS)


def _rpm(text: str) -> float:
    """argparse type of a rotation speed for ``bha bench``: 1 to 300 rpm (the adaptive kernel's
    long step needs Omega max_step / 2 <= 0.5, i.e. under 1900 rpm; 300 is beyond any drilling)."""
    return _number(text, "float", low=1.0, high=300.0)


def _scheduler(text: str) -> str:
    from ..study.scheduler import check_scheduler

    try:
        return check_scheduler(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _floats(text: str, count: int | None, what: str) -> list[float]:
    """Comma-separated finite numbers; ValueError with the rule (the caller names the flag)."""
    try:
        values = [float(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise ValueError(f"must be comma-separated numbers, got {short_repr(text)}") from None
    if count is not None and len(values) != count:
        raise ValueError(f"needs exactly {count} comma-separated numbers, got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"must be finite numbers, got {short_repr(text)}")
    return values


def _add_config_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, default=None, help="BHA configuration YAML (default: configs/bha.yaml)")
    parser.add_argument("--medium", default="air", help="medium preset: air (default) or mud")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a dotted config key, e.g. --set operation.rpm=50 (repeatable)")


def _load_from_args(args: argparse.Namespace):
    overrides = dict(parse_override(text) for text in args.overrides)
    return load_params(args.config, medium=args.medium, overrides=overrides)


# ------------------------------------------------------------------------------------------
def _cmd_trajectory(args: argparse.Namespace) -> int:
    from ..model.params import largest_contact_time_step, with_overrides
    from ..model.solver import RunSettings, simulate_ensemble
    from ..study.sampling import phases_from_seed, validate_phase_sequence
    from ..store import write_trajectory_file
    from ..study.load import check_analysis_window

    if args.study is not None:
        from .replay import replay_command

        return replay_command(args)
    if args.realization is not None:
        raise ConfigError("--realization", "replays a row of a study's design: give --study FILE too", "command line")
    for flag, value in (("--t-end", args.t_end), ("--dt", args.dt), ("--out", args.out)):
        if value is None:
            raise ConfigError(flag, f"{flag} is needed (or --study FILE --realization N to replay a study's member)",
                              "command line")
    args.every = 10 if args.every is None else args.every
    out = output_path(args.out, "--out", ("data",), (".parquet",))
    params = _load_from_args(args)
    if args.initial is not None:
        try:
            x, y, vx, vy = _floats(args.initial, 4, "--initial")
        except ValueError as exc:
            raise ConfigError("--initial", str(exc), "command line") from None
        initial = {"initial.x": x, "initial.y": y, "initial.vx": vx, "initial.vy": vy}
        params = with_overrides(params, initial, source="--initial")  # the same rules as --set initial.*
    if args.dt > args.t_end:
        raise ConfigError("--dt", f"{args.dt:g} s is longer than --t-end {args.t_end:g} s", "command line")
    steps = args.t_end / args.dt
    if steps > MAX_STEPS:
        raise ConfigError("--dt", f"--t-end / --dt = {steps:.3g} steps; at most {MAX_STEPS:.0e} (a longer --dt or a "
                          "shorter --t-end)", "command line")
    largest = largest_contact_time_step(params)
    if args.dt > largest:
        raise ConfigError("--dt", f"{args.dt:g} s cannot resolve the Hertz contact of an impact at 1 m/s: "
                          f"use dt <= {largest:.3g} s", "command line")
    check_recording(int(round(steps)) // args.every + 1, args.every)
    try:
        settings = RunSettings(t_end=args.t_end, dt=args.dt, burn_in=args.burn_in, record_every=args.every,
                               stepping=args.stepping or "adaptive",
                               max_step=DEFAULT_MAX_STEP if args.max_step is None else args.max_step)
    except ValueError as exc:
        flag = "--max-step" if "max_step" in str(exc) else "--burn-in"
        raise ConfigError(flag, str(exc), "command line") from None
    # an explicit --burn-in must leave a window of a rotation; with the default, min(20 s, T/2), a
    # short look at a trajectory is allowed (its mean whirl speed then spans less than a turn)
    problem = check_analysis_window(settings.t_end, settings.burn_in_time, params.operation_rpm)
    if problem and args.burn_in is not None:
        raise ConfigError("--burn-in", problem, "command line")
    if args.phi is not None:
        try:
            phases = validate_phase_sequence(_floats(args.phi, None, "--phi"))
        except ValueError as exc:
            raise ConfigError("--phi", str(exc), "command line") from None
        phase_source = {"phi": phases.tolist()}
    else:
        seed = 0 if args.seed is None else args.seed
        phases = phases_from_seed(seed, settings.t_end, params.excitation_collision_frequency)
        phase_source = {"seed": seed}
    result = simulate_ensemble(params, [phases], settings, record=[0])
    summary = result.quantities.iloc[0].to_dict()
    write_trajectory_file(out, result.trajectories[0], params, settings, summary, phase_source)
    print(f"wrote {display_path(out)} ({len(result.trajectories[0])} rows, every {settings.record_every} steps)")
    _print_summary(summary, params)
    return 0 if summary["status"] == Status.OK.value else 1


def _cmd_plot_trajectory(args: argparse.Namespace) -> int:
    from ..report.figures import trajectory_annotations, trajectory_panels
    from ..report.style import matplotlib_defaults
    from ..store import read_trajectory_file

    out = output_path(args.out, "--out", ("reports", "data"), IMAGE_SUFFIXES)
    frame, meta = read_trajectory_file(args.trajectory)
    if len(frame) < 2:  # one sample is no curve: every panel would be empty
        raise ConfigError("trajectory", f"{display_path(args.trajectory)} holds {len(frame)} recorded sample"
                          f"{'' if len(frame) == 1 else 's'}; a figure needs at least 2: record more often "
                          f"(bha trajectory --every) or longer (--t-end)", "command line")
    params = meta.get("params") or {}
    phases = meta.get("phases") or {}
    seed = f"seed {phases['seed']}, " if "seed" in phases else ""
    title = args.title or (
        f"{seed}rpm {params.get('operation.rpm', float('nan')):g}, f = "
        f"{params.get('excitation.collision_frequency', float('nan')):g} Hz, rho_c = "
        f"{params.get('fluid.density', float('nan')):g} kg/m^3, law {params.get('model.restoring_law', '?')}"
    )
    with matplotlib_defaults():  # the figure of the report, whatever a matplotlibrc here says
        fig = trajectory_panels(frame, meta["derived"]["collar_clearance"], one_line(title, 200), window=args.window,
                                **trajectory_annotations(meta))
        with atomic_path(out, fsync=False) as temporary:  # the format named: the temporary's name ends in .tmp-<pid>-<thread>
            fig.savefig(temporary, dpi=args.dpi, format=out.suffix[1:].lower())
    print(f"wrote {display_path(out)}")
    return 0


def _study_file(value):
    """``--study`` as given; a name that is no file but names a study under ``configs/``
    (``--study design-review``) is refused with the file to give instead."""
    from ..model.config_input import ConfigError

    text = str(value)
    path = Path(text)
    if "\0" in text or path.exists() or path.suffix or len(path.parts) != 1:
        return value  # the loader names what is wrong with it
    candidates = [f"configs/{value}.yaml", f"configs/study-{value}.yaml"]
    found = [c for c in candidates if Path(c).is_file()] or (["configs/study.yaml"] if text == "full" else [])
    if found:
        raise ConfigError("<file>", f"does not exist; a study is named by its file: --study {found[0]}", text)
    return value


def _load_study(args: argparse.Namespace):
    """The study of a stage command, refused when DVC would not see an edit of a file it reads."""
    from ..study.load import load_study
    from ..study.paths import project_root
    from .dvc_deps import check_dvc_deps

    study = load_study(_study_file(args.study))
    # the stage this command runs under DVC (bha extend runs three: every stage is checked)
    check_dvc_deps(study, args.study, project_root(), None if args.command == "extend" else args.command)
    return study


def _cmd_sample(args: argparse.Namespace) -> int:
    from ..stages.sample import run_sample

    store, design = run_sample(_load_study(args), args.study)
    counts = design.groupby("kind").size().to_dict()
    print(f"wrote {display_path(store.layout.design_path)}: {len(design)} realizations "
          f"({', '.join(f'{v} {k}' for k, v in counts.items())})")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..stages.simulate import run_simulate

    run = run_simulate(_load_study(args), args.study, scheduler=args.scheduler, workers=args.workers,
                       chunk_size=args.chunk_size, progress=not args.no_progress,
                       scheduler_timeout=args.scheduler_timeout)
    sequential = run["realizations_needed"] < run["realizations"]
    again = run.get("realizations_run_longer", 0)
    print(f"simulated {run['realizations_run'] - again} of {run['realizations_needed']} realizations"
          + (f" (of {run['realizations']} drawn)" if sequential else "")
          + (f" and ran {again} held ones again to a longer horizon" if again else "")
          + f" in {run['wall_seconds']:.1f} s ({run['chunks_run']} chunks"
          + (f" in {run['tasks_run']} tasks" if run.get("tasks_run", run["chunks_run"]) != run["chunks_run"] else "")
          + (f" in {run['rounds']} rounds" if sequential else "")
          + f"; kernel {run['kernel_seconds']:.1f} core-s); the results hold all "
          + ("the sequential rules need" if sequential else "of them")
          + (f"; {run['rare_event_realizations']} more for rare events" if run.get("rare_event_realizations") else ""))
    return 0


def _cmd_analyze(args: argparse.Namespace) -> int:
    from ..stages.analyze import StudyFailed, run_analyze

    study = _load_study(args)
    try:
        tables = run_analyze(study, args.study)
    except StudyFailed as exc:
        print(f"bha: study failed: {exc}", file=sys.stderr)
        return 1
    targets = tables["targets"]
    print(f"wrote data/{study.name}/analysis and data/{study.name}/metrics.json: "
          f"{int(targets.meets_target.sum())} of {len(targets)} estimates meet the target half-width "
          f"{study.analysis.target_half_width}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ..stages.report import run_report

    path = run_report(_load_study(args), args.study)
    print(f"wrote {display_path(path)}")
    return 0


def _cmd_extend(args: argparse.Namespace) -> int:
    from .extend import run_extend
    from ..stages.analyze import StudyFailed, run_analyze
    from ..stages.sample import run_sample
    from ..stages.simulate import run_simulate

    def run_round(study):
        run_sample(study, args.study)
        run_simulate(study, args.study, scheduler=args.scheduler, workers=args.workers, chunk_size=args.chunk_size,
                     progress=not args.no_progress)
        return run_analyze(study, args.study)

    _load_study(args)  # a bad study file is refused before anything runs
    try:
        rounds = run_extend(args.study, args.max_t_end, run_round)
    except StudyFailed as exc:
        print(f"bha: study failed: {exc}", file=sys.stderr)
        return 1
    horizons = " -> ".join(f"{r.t_end:g} s" for r in rounds)
    if rounds[-1].not_stationary:
        print(f"not stationary by {rounds[-1].t_end:g} s after {horizons}: {len(rounds[-1].not_stationary)} rates "
              f"still change; a larger --max-t-end may reach them", file=sys.stderr)
        return 1
    print(f"stationary after {horizons}; {display_path(Path(args.study))} now says t_end = {rounds[-1].t_end:g} s")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare
    from ..study.paths import project_root

    out = output_path(args.out, "--out", ("reports",), (".html",))
    written = compare(project_root(), args.revisions, out, args.studies or None)
    print(f"wrote {display_path(written)}: {len(args.revisions)} revisions side by side")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from pipeline.bench.harness import bench_command

    print(bench_command(args, max_member_steps=MAX_STEPS * 10))
    return 0


# ------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bha", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("trajectory", help="simulate one realization and write its trajectory (Parquet); "
                                          "--study FILE --realization N replays a study's member")
    _add_config_arguments(p)
    p.add_argument("--study", type=Path, default=None,
                   help="replay a row of this study's design exactly (with --realization; the study fixes the "
                        "BHA, phases, horizon and step)")
    p.add_argument("--realization", type=_nonnegative_int, default=None,
                   help="the design's realization number to replay (with --study)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--phi", default=None, help="explicit phase angles P0,P1,... (rad); value k holds on [k/f, (k+1)/f), the last to the end")
    group.add_argument("--seed", type=_seed, default=None,
                       help="realization seed of the random phase sequence (default 0); the seed column of a "
                            "study's design replays that member")
    p.add_argument("--initial", default=None, metavar="X,Y,VX,VY", help="initial state, m and m/s (default: the config's initial.*)")
    p.add_argument("--t-end", type=_positive_float, default=None, help="horizon T, s (needed without --study)")
    p.add_argument("--dt", type=_positive_float, default=None, help="RK4 step, s (needed without --study)")
    p.add_argument("--every", type=_positive_int, default=None,
                   help="record every K x dt seconds (default 10, or the study's record_every; adaptive steps "
                        "are interpolated there)")
    p.add_argument("--burn-in", type=_nonnegative_float, default=None,
                   help="start of the analysis window, s (default min(20, T/2))")
    p.add_argument("--stepping", choices=["adaptive", "fixed"], default=None,  # None: not given (a replay refuses it)
                   help="adaptive (default): dt near the wall, up to --max-step off it; fixed: every step dt")
    p.add_argument("--max-step", type=_positive_float, default=None,
                   help=f"longest adaptive step, s (default {DEFAULT_MAX_STEP:g})")
    p.add_argument("--out", type=Path, default=None,
                   help="output Parquet file, inside data/ (needed without --study; with it, default "
                        "data/<study>/replays/realization-N.parquet)")
    p.set_defaults(func=_cmd_trajectory)

    p = sub.add_parser("plot-trajectory", help="draw a trajectory as the paper's Fig. 4 panels")
    p.add_argument("trajectory", type=Path, help="Parquet file written by bha trajectory")
    p.add_argument("--out", type=Path, required=True, help="output image (.png, .svg, .pdf), inside reports/ or data/")
    p.add_argument("--title", default=None)
    p.add_argument("--dpi", type=_dpi, default=200, help="resolution of a PNG, 10-1200 (default 200)")
    p.add_argument("--window", type=_positive_float, default=10.0, metavar="S",
                   help="seconds at the end of the run the time traces zoom into (default 10; longer than the "
                        "run: all of it)")
    p.set_defaults(func=_cmd_plot_trajectory)

    p = sub.add_parser("sample", help="draw the study design: one row per realization (Parquet)")
    p.add_argument("--study", type=Path, default=Path("configs/study.yaml"), help="study file (default configs/study.yaml)")
    p.set_defaults(func=_cmd_sample)

    p = sub.add_parser("simulate", help="simulate the design in chunks through dask (resumes)")
    p.add_argument("--study", type=Path, default=Path("configs/study.yaml"))
    p.add_argument("--scheduler", type=_scheduler, default=None,
                   help="dask scheduler address (tcp://host:8786), 'threads' or 'synchronous'; default a LocalCluster on all cores")
    p.add_argument("--scheduler-timeout", type=_positive_float, default=10.0, metavar="S",
                   help="seconds to wait for a dask scheduler given by address (default 10)")
    p.add_argument("--workers", type=_positive_int, default=None, help="LocalCluster workers (default one per core)")
    p.add_argument("--chunk-size", type=_positive_int, default=None,
                   help="realizations per chunk of the work still to do (default from the study); finished "
                        "realizations are reused whatever the chunk size")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("analyze", help="probabilities, quantiles, Sobol indices and convergence of a study")
    p.add_argument("--study", type=Path, default=Path("configs/study.yaml"))
    p.set_defaults(func=_cmd_analyze)

    p = sub.add_parser("report", help="render the study's self-contained HTML report")
    p.add_argument("--study", type=Path, default=Path("configs/study.yaml"))
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("extend", help="run the study, doubling simulation.t_end until every rate is stationary")
    p.add_argument("--study", type=Path, default=Path("configs/study.yaml"))
    p.add_argument("--max-t-end", type=_positive_float, required=True, metavar="S",
                   help="the longest horizon to go to, s (the study file is edited up to it)")
    p.add_argument("--scheduler", type=_scheduler, default=None, help="as for bha simulate")
    p.add_argument("--workers", type=_positive_int, default=None, help="as for bha simulate")
    p.add_argument("--chunk-size", type=_positive_int, default=None, help="as for bha simulate")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_extend)

    p = sub.add_parser("compare", help="metrics and curves of commits or DVC experiments side by side, in one "
                                       "offline HTML page")
    p.add_argument("revisions", nargs="+", metavar="REV",
                   help="workspace, a git revision (HEAD, main, a commit) or a DVC experiment's name")
    p.add_argument("--study", dest="studies", action="append", default=[], metavar="NAME",
                   help="compare this study only (repeatable; default: every study the revisions keep)")
    p.add_argument("--out", type=Path, default=Path("reports/compare.html"),
                   help="output page, inside reports/ (default reports/compare.html)")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("bench", help="time the fixed and adaptive kernels against the baseline, 1 and all threads")
    p.add_argument("--realizations", type=_positive_int, default=256)
    p.add_argument("--t-end", type=_positive_float, default=20.0, help="horizon, s (default 20)")
    p.add_argument("--dt", type=_positive_float, default=1e-4, help="step, s (default 1e-4)")
    p.add_argument("--law", choices=["bending", "paper"], default="bending")
    p.add_argument("--repeats", type=_positive_int, default=3, help="timed runs of each kernel; medians are reported")
    p.add_argument("--threads", type=_threads, default=None,
                   help="threads of the all-thread runs (default all cores); one thread is always timed too")
    p.add_argument("--rpm", type=_rpm, default=45.0, help="rotation speed, rpm (default 45; 55 is contact-heavy)")
    p.add_argument("--scipy", type=_nonnegative_int, default=0, metavar="K",
                   help="also time K realizations with scipy solve_ivp (RK45)")
    p.add_argument("--against", metavar="REV", help="instead, time this code and git revision REV side by side: "
                   "cold compilation of each kernel (empty numba caches) and the kernels, in alternating rounds")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad flag (status 2, message printed) or --help (status 0)
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except (ConfigError, StoreError, ClusterError) as exc:
        print(f"bha: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("bha: interrupted: finished files are kept; rerun the command to go on", file=sys.stderr)
        return EXIT_INTERRUPTED
    except MemoryError:
        print("bha: error: out of memory (a smaller study, chunk or recording would fit)", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug, not bad input: one line, the traceback on request
        if os.environ.get("BHA_TRACEBACK"):
            raise
        print(f"bha: internal error: {type(exc).__name__}: {one_line(str(exc), 200)} (rerun with BHA_TRACEBACK=1 "
              "for the traceback, and report it)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
