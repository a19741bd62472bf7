"""``bha trajectory --study FILE --realization N``: one member of a study, replayed exactly as the
simulate stage ran it (:func:`pipeline.execution.replay.replay_members`' rules), with its
trajectory recorded and compared with the stored result.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from ..model.params import ConfigError, load_params
from ..reference.vocabulary import Status
from ..store import display_path
from .output import check_recording, output_path, print_summary


def replay_command(args: argparse.Namespace) -> int:
    """``bha trajectory --study FILE --realization N``: one row of the study's design, exactly as
    the simulate stage ran it (the row's BHA, medium, step, stepping and seed; the study's horizon
    and burn-in), with its trajectory recorded; compared with the stored result when there is one."""
    from ..model.solver import simulate_ensemble
    from ..study.sampling import DESIGN_COLUMNS, build_design, phases_from_seed
    from ..store import StudyStore, write_trajectory_file
    from ..study.load import load_study
    from ..execution.worker import member_params, run_settings, simulation_at
    from ..store.result_schema import ResultShape
    from ..study.load import check_design_memory

    given = [flag for flag, value in (("--config", args.config), ("--set", args.overrides), ("--phi", args.phi),
                                      ("--seed", args.seed), ("--initial", args.initial), ("--t-end", args.t_end),
                                      ("--dt", args.dt), ("--burn-in", args.burn_in), ("--stepping", args.stepping),
                                      ("--max-step", args.max_step)) if value is not None and value != []]
    if args.medium != "air":
        given.append("--medium")
    if given:
        raise ConfigError(given[0], f"{given[0]} cannot change a replayed member: the study file fixes its BHA, "
                          "phases, horizon, step and stepping (drop it, or run bha trajectory without --study)",
                          "command line")
    if args.realization is None:
        raise ConfigError("--realization", "which row of the design to replay: --realization N (the design's "
                          "realization column)", "command line")
    study = load_study(args.study)
    base = load_params(study.bha_path)
    store = StudyStore(study, args.study)
    if store.layout.design_path.exists():  # the design as drawn; a study changed since is refused as by every stage
        design, _ = store.design.read()
    else:  # never sampled: drawn here, after the memory check bha sample makes
        check_design_memory(study, args.study)
        design = build_design(study, base, source=str(args.study))
    if not 0 <= args.realization < len(design):
        raise ConfigError("--realization", f"{args.realization} is not a row of the design: it has realizations "
                          f"0 to {len(design) - 1}", "command line")
    row = design.iloc[args.realization]
    parameter_columns = [c for c in design.columns if c not in DESIGN_COLUMNS]
    params = member_params(base, row, parameter_columns)
    simulation = study.model_dump(mode="json")["simulation"]
    stored = store.results.stored_row(args.realization)
    # as simulate ran it: to the horizon its part holds (a rate member's may be longer than t_end),
    # an envelope member with rates_only stopping at its first contact after the burn-in
    horizon = _horizon(study, row, stored)
    at = simulation_at(simulation, horizon, ResultShape.of(study).reported_sub_windows)
    settings = run_settings(at, float(row["dt"]), str(row["stepping"]), study.retire_at().get(str(row["group"]), "never"))
    if args.every is not None:
        settings = dataclasses.replace(settings, record_every=args.every)
    check_recording(settings.n_records, settings.record_every)  # before anything runs, as plain bha trajectory
    default = Path("data") / study.name / "replays" / f"realization-{args.realization}.parquet"
    out = output_path(args.out or default, "--out", ("data",), (".parquet",))
    phases = phases_from_seed(int(row["seed"]), settings.t_end, params.excitation_collision_frequency)
    result = simulate_ensemble(params, [phases], settings, record=[0])
    summary = result.quantities.iloc[0].to_dict()
    source = {"seed": int(row["seed"]), "study": display_path(args.study), "realization": int(args.realization)}
    write_trajectory_file(out, result.trajectories[0], params, settings, summary, source)
    where = ", ".join(f"{k} {row[k]}" for k in ("scenario", "candidate", "replicate") if str(row[k]) != "")
    print(f"realization {args.realization} of {study.name} ({where}): wrote {display_path(out)} "
          f"({len(result.trajectories[0])} rows, every {settings.record_every} steps)")
    if stored is None:
        print("no stored result of this realization to compare with (not simulated yet, or not needed by the "
              "study's sequential rules)")
    else:
        different = [k for k, v in summary.items() if k in stored and not _same(stored[k], v)]
        print("identical to the stored result in every column" if not different else
              f"differs from the stored result in {', '.join(different)}: the store was made by other code "
              "(bha simulate recomputes it)")
    print_summary(summary, params)
    return 0 if summary["status"] == Status.OK.value else 1


def _horizon(study, row, stored: dict | None) -> float:
    """The horizon a member runs to: the one its stored part holds; else the first a rate member's
    rule reads (``simulation.rate_horizon``), or ``simulation.t_end``."""
    if stored is not None and np.isfinite(float(stored.get("horizon", np.nan))):
        return float(stored["horizon"])
    if str(row["group"]) in study.rate_groups():
        return float(study.simulation.rate_horizon)
    return float(study.simulation.t_end)


def _same(a, b) -> bool:
    try:
        return bool(a == b or (np.isnan(a) and np.isnan(b)))
    except TypeError:
        return str(a) == str(b)
