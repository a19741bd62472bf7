"""Fingerprints of the kernels' raw outputs: a SHA-256 per case over every array a run returns.

A change to the kernels that must not change a number (a refactoring, another inlining choice,
another way to dispatch) is checked by running this before and after and comparing the lines:

    python -m benchmarks.kernel_fingerprint > before.txt   # on the old code
    python -m benchmarks.kernel_fingerprint | diff before.txt -

The cases cover both kernels, both ways of computing r cos(alpha) (the series for small friction
angles, the square root otherwise, and a block that mixes them), members on and off the wall
(45 and 55 rpm in air, 45 rpm in mud), the paper's stiffness law, recorded trajectories, failed
members and a continued run.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np
import pandas as pd

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.continuation import continue_ensemble
from pipeline.study.sampling import replicate_phases

#: realizations per case: two blocks of 32 lanes, the second one partly padded
MEMBERS = 40


def _digest(result) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(pd.util.hash_pandas_object(result.quantities).to_numpy()).tobytes())
    h.update(np.ascontiguousarray(result.final_state).tobytes())
    h.update(np.ascontiguousarray(pd.util.hash_pandas_object(result.steps).to_numpy()).tobytes())
    for i in sorted(result.trajectories):
        h.update(np.ascontiguousarray(pd.util.hash_pandas_object(result.trajectories[i]).to_numpy()).tobytes())
    if result.state is not None:
        h.update(np.ascontiguousarray(result.state.lanes).tobytes())
        h.update(np.ascontiguousarray(result.state.segments).tobytes())
    return h.hexdigest()[:24]


def _members(overrides: dict, betas=None) -> list:
    if betas is None:
        return [load_params(overrides=overrides)] * MEMBERS
    return [load_params(overrides={**overrides, "contact.friction_angle_deg": b}) for b in betas]


def cases():
    """(name, members, phases, settings, extra keyword arguments) of every fingerprinted run."""
    air45 = {"operation.rpm": 45.0}
    air55 = {"operation.rpm": 55.0}
    paper = {"operation.rpm": 50.0, "model.restoring_law": "paper"}
    mud = {"operation.rpm": 45.0, "fluid.density": 1500.0}
    mixed = [0.5 if i % 3 else 5.0 for i in range(MEMBERS)]  # series and square-root lanes in one block
    wide = [5.0] * MEMBERS  # every lane beyond the series' range
    f = load_params().excitation_collision_frequency
    t_end = 6.0
    phases = replicate_phases(7, "fingerprint", MEMBERS, 2 * t_end, f, kind="bench")
    runs = []
    for stepping in ("fixed", "adaptive"):
        s = RunSettings(t_end=t_end, dt=1e-4, stepping=stepping, burn_in=1.0, sub_windows=3)
        for name, members in (("air45", _members(air45)), ("air55", _members(air55)),
                              ("paper50", _members(paper)), ("mud45", _members(mud)),
                              ("mixed-beta", _members(air55, mixed)), ("wide-beta", _members(air55, wide))):
            runs.append((f"{stepping}/{name}", members, phases, s, {"record": (0, 33)}))
        runs.append((f"{stepping}/kept", _members(air55), phases, s, {"keep_state": True}))
        shallow = RunSettings(t_end=t_end, dt=1e-4, stepping=stepping, max_penetration=2e-6)  # some members fail
        runs.append((f"{stepping}/failing", _members(air55), phases, shallow, {"record": (1,)}))
    return runs


def main() -> int:
    for name, members, phases, settings, extra in cases():
        result = simulate_ensemble(members, phases, settings, threads=1, **extra)
        print(f"{name:<26}{_digest(result)}", flush=True)
        if extra.get("keep_state"):
            longer = continue_ensemble(result.state, phases, t_end=2 * settings.t_end, threads=1)
            print(f"{name + '+continued':<26}{_digest(longer)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
