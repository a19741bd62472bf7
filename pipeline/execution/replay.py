"""One member of a study replayed exactly as the simulate stage ran it, with its trajectory
recorded: the analyze stage's worst members and ``bha trajectory --study FILE --realization N``
(:mod:`pipeline.cli.replay`).

The member is row N of the design that :func:`pipeline.study.sampling.build_design` draws from the study
file (the function the sample stage uses), so a replay needs no data; its BHA is the worker's
(:func:`pipeline.execution.worker.member_params`: base BHA, medium preset, the row's own values), its kernel
settings the worker's (:func:`pipeline.execution.worker.run_settings` at the row's step and stepping).
"""

from __future__ import annotations

import pandas as pd

from ..model.params import load_params

def replay_members(study, design: pd.DataFrame, realizations, base=None) -> pd.DataFrame:
    """The recorded trajectories of ``realizations`` (rows of ``design``), each replayed as the
    simulate stage ran it: one long table ``realization, scenario, replicate, t, x, y, ...`` as the
    store's trajectory files have it."""
    from ..model.solver import simulate_ensemble
    from ..study.sampling import DESIGN_COLUMNS, phases_from_seed
    from .worker import member_params, run_settings

    base = base if base is not None else load_params(study.bha_path)
    parameter_columns = [c for c in design.columns if c not in DESIGN_COLUMNS]
    simulation = study.model_dump(mode="json")["simulation"]
    indexed = design.set_index("realization", drop=False)
    frames = []
    for realization in realizations:
        row = indexed.loc[int(realization)]
        params = member_params(base, row, parameter_columns)
        settings = run_settings(simulation, float(row["dt"]), str(row["stepping"]))
        phases = phases_from_seed(int(row["seed"]), settings.t_end, params.excitation_collision_frequency)
        frame = simulate_ensemble(params, [phases], settings, record=[0]).trajectories[0].copy()
        for column in ("replicate", "scenario", "realization"):
            frame.insert(0, column, row[column])
        frames.append(frame)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
