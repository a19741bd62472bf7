"""The ``bha`` command: thin. It parses arguments, calls the library, sets exit codes.

Exit status: 0 success, 2 bad input (a configuration or argument error, one message on stderr
naming the file, the key and the rule), 1 a run that failed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from .model.params import ConfigError, load_params, parse_override
from .store import StoreError, display_path
from .vocabulary import Status

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, like a configuration error."""

    def error(self, message: str) -> None:  # noqa: D102
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"bha: error: {message}\n")


def _positive_int(text: str) -> int:
    """argparse type of a count: a positive integer (no booleans, no floats, no zero)."""
    try:
        value = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _floats(text: str, count: int | None, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise ConfigError(what, f"must be comma-separated numbers, got {text!r}", "command line") from None
    if count is not None and len(values) != count:
        raise ConfigError(what, f"needs exactly {count} comma-separated numbers, got {len(values)}", "command line")
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(what, f"must be finite numbers, got {text!r}", "command line")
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
    from .store import write_trajectory_file
    from .model.solver import RunSettings, simulate_ensemble
    from .sampling import phases_from_seed, validate_phase_sequence

    from .model.params import largest_contact_time_step

    params = _load_from_args(args)
    try:
        settings = RunSettings(t_end=args.t_end, dt=args.dt, burn_in=args.burn_in, record_every=args.every)
    except ValueError as exc:
        raise ConfigError("--t-end/--dt/--every/--burn-in", str(exc), "command line") from None
    largest = largest_contact_time_step(params)
    if args.dt > largest:
        raise ConfigError("--dt", f"{args.dt:g} s cannot resolve the Hertz contact of an impact at 1 m/s: "
                          f"use dt <= {largest:.3g} s", "command line")
    if args.phi is not None:
        try:
            phases = validate_phase_sequence(_floats(args.phi, None, "--phi"))
        except ValueError as exc:
            raise ConfigError("--phi", str(exc), "command line") from None
        phase_source = {"phi": phases.tolist()}
    else:
        seed = 0 if args.seed is None else args.seed
        if seed < 0:
            raise ConfigError("--seed", "must be a non-negative integer", "command line")
        phases = phases_from_seed(seed, settings.t_end, params.excitation_collision_frequency)
        phase_source = {"seed": seed}
    initial = None
    if args.initial is not None:
        initial = np.array([_floats(args.initial, 4, "--initial")])
    result = simulate_ensemble(params, [phases], settings, record=[0], initial_state=initial)
    summary = result.quantities.iloc[0].to_dict()
    write_trajectory_file(args.out, result.trajectories[0], params, settings, summary, phase_source)
    print(f"wrote {args.out} ({len(result.trajectories[0])} rows, every {settings.record_every} steps)")
    _print_summary(summary, params)
    return 0 if summary["status"] == Status.OK.value else 1


def _print_summary(summary: dict, params) -> None:
    """The realization's quantities, each with its SI unit (the vocabulary's)."""
    from .vocabulary import QUANTITIES

    width = max(len(k) for k in summary)
    for key, value in summary.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        unit = QUANTITIES[key].unit if key in QUANTITIES else ""
        unit = "" if unit in ("-", "bool", "count") else unit
        print(f"  {key:<{width}}  {text} {unit}".rstrip())
    print(f"  {'c_0 (collar-wall clearance)':<{width}}  {params.derived.collar_clearance:.6g} m")
    print(f"  {'rolling whirl speed':<{width}}  {params.derived.rolling_whirl_speed:.6g} rad/s")


def _cmd_plot_trajectory(args: argparse.Namespace) -> int:
    from .store import read_trajectory_file
    from .report.figures import trajectory_panels

    frame, meta = read_trajectory_file(args.trajectory)
    params = meta["params"]
    title = args.title or (
        f"rpm {params['operation.rpm']:g}, f = "
        f"{params['excitation.collision_frequency']:g} Hz, rho_c = {params['fluid.density']:g} kg/m^3, "
        f"law {params['model.restoring_law']}"
    )
    fig = trajectory_panels(frame, meta["derived"]["collar_clearance"], title)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _load_study(args: argparse.Namespace):
    from .study import load_study

    return load_study(args.study)


def _cmd_sample(args: argparse.Namespace) -> int:
    from .stages.sample import run_sample

    store, design = run_sample(_load_study(args), args.study)
    counts = design.groupby("kind").size().to_dict()
    print(f"wrote {display_path(store.design_path)}: {len(design)} realizations "
          f"({', '.join(f'{v} {k}' for k, v in counts.items())})")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .stages.simulate import run_simulate

    run = run_simulate(_load_study(args), args.study, scheduler=args.scheduler, workers=args.workers,
                       chunk_size=args.chunk_size, progress=not args.no_progress)
    print(f"simulated {run['realizations_run']} of {run['realizations']} realizations in {run['wall_seconds']:.1f} s "
          f"({run['chunks_run']} chunks; kernel {run['kernel_seconds']:.1f} core-s); the results hold all of them")
    return 0


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .stages.analyze import StudyFailed, run_analyze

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
    from .stages.report import run_report

    path = run_report(_load_study(args), args.study)
    print(f"wrote {display_path(path)}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from benchmarks.harness import as_json, format_table, run_bench

    if args.realizations < 1 or args.t_end <= 0 or args.dt <= 0 or args.dt > args.t_end or args.repeats < 1:
        raise ConfigError("--realizations/--t-end/--dt/--repeats", "must be positive, with dt <= t-end", "command line")
    result = run_bench(realizations=args.realizations, t_end=args.t_end, dt=args.dt, law=args.law,
                       repeats=args.repeats, threads=args.threads, scipy_realizations=args.scipy)
    print(json.dumps(as_json(result)) if args.json else format_table(result))
    return 0


# ------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bha", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("trajectory", help="simulate one realization and write its trajectory (Parquet)")
    _add_config_arguments(p)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--phi", default=None, help="explicit phase angles P0,P1,... (rad); value k holds on [k/f, (k+1)/f), the last to the end")
    group.add_argument("--seed", type=int, default=None,
                       help="realization seed of the random phase sequence (default 0); the seed column of a "
                            "study's design replays that member")
    p.add_argument("--initial", default=None, metavar="X,Y,VX,VY", help="initial state, m and m/s (default: the config's initial.*)")
    p.add_argument("--t-end", type=float, required=True, help="horizon T, s")
    p.add_argument("--dt", type=float, required=True, help="RK4 step, s")
    p.add_argument("--every", type=int, default=10, help="record every K steps (default 10)")
    p.add_argument("--burn-in", type=float, default=None, help="start of the analysis window, s (default min(20, T/2))")
    p.add_argument("--out", type=Path, required=True, help="output Parquet file")
    p.set_defaults(func=_cmd_trajectory)

    p = sub.add_parser("plot-trajectory", help="draw a trajectory as the paper's Fig. 4 panels")
    p.add_argument("trajectory", type=Path, help="Parquet file written by bha trajectory")
    p.add_argument("--out", type=Path, required=True, help="output image (PNG, SVG, PDF)")
    p.add_argument("--title", default=None)
    p.add_argument("--dpi", type=int, default=110)
    p.set_defaults(func=_cmd_plot_trajectory)

    p = sub.add_parser("sample", help="draw the study design: one row per realization (Parquet)")
    p.add_argument("--study", type=Path, default=Path("configs/study.yaml"), help="study file (default configs/study.yaml)")
    p.set_defaults(func=_cmd_sample)

    p = sub.add_parser("simulate", help="simulate the design in chunks through dask (resumes)")
    p.add_argument("--study", type=Path, default=Path("configs/study.yaml"))
    p.add_argument("--scheduler", default=None,
                   help="dask scheduler address (tcp://host:8786), 'threads' or 'synchronous'; default a LocalCluster on all cores")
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

    p = sub.add_parser("bench", help="time the production kernel against the baseline kernel")
    p.add_argument("--realizations", type=int, default=256)
    p.add_argument("--t-end", type=float, default=20.0, help="horizon, s (default 20)")
    p.add_argument("--dt", type=float, default=1e-4, help="step, s (default 1e-4)")
    p.add_argument("--law", choices=["bending", "paper"], default="bending")
    p.add_argument("--repeats", type=int, default=3, help="timed runs of each kernel; medians are reported")
    p.add_argument("--threads", type=int, default=None, help="numba threads (default all cores)")
    p.add_argument("--scipy", type=int, default=0, metavar="K", help="also time K realizations with scipy solve_ivp (RK45)")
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
    except (ConfigError, StoreError) as exc:
        print(f"bha: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FileNotFoundError as exc:
        print(f"bha: error: {exc.filename}: no such file", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
