"""One process that times the kernels of whichever ``pipeline`` package is first on its path.

``bha bench --against REV`` starts this script twice, once on the current tree and once on an
export of revision REV, and sends each the same commands in alternating rounds, so that the two
codes are timed side by side on the same machine under the same load. It uses only the API that
every revision since the adaptive kernel has (``load_params``, ``RunSettings``,
``simulate_ensemble``, ``replicate_phases``), so the driver of today can time the code of then.

Protocol: one JSON object per line on stdin, one per line on stdout.

- ``{"case": {...}}`` sets the benchmark case (realizations, t_end, dt, law, rpm, seed);
- ``{"warm": "fixed"}`` runs a 10-step ensemble and answers its wall time (the first call
  compiles the kernel or loads it from numba's cache);
- ``{"run": "adaptive", "threads": 1}`` answers the wall time, the process's CPU time (which on
  a virtual machine leaves out the time the host gave to others) and the force evaluations.
"""

from __future__ import annotations

import json
import sys
import time


def main() -> int:
    from pipeline.model import RunSettings, load_params, simulate_ensemble
    try:
        from pipeline.study.sampling import replicate_phases
    except ImportError:  # a revision from before the package was regrouped into cli/, execution/, study/ ...
        from pipeline.sampling import replicate_phases

    case = None
    for line in sys.stdin:
        command = json.loads(line)
        if "case" in command:
            case = dict(command["case"])
            params = load_params(overrides={"model.restoring_law": case["law"], "operation.rpm": case["rpm"]})
            phases = replicate_phases(case["seed"], "benchmark", case["realizations"], case["t_end"],
                                      params.excitation_collision_frequency, kind="bench")
            answer = {"ok": True}
        elif "warm" in command:
            start = time.perf_counter()
            simulate_ensemble(params, phases[:1], RunSettings(t_end=10 * case["dt"], dt=case["dt"],
                                                              stepping=command["warm"]), threads=1)
            answer = {"wall_s": time.perf_counter() - start}
        else:
            settings = RunSettings(t_end=case["t_end"], dt=case["dt"], stepping=command["run"])
            start, cpu_start = time.perf_counter(), time.process_time()
            result = simulate_ensemble([params] * case["realizations"], phases, settings, threads=command["threads"])
            wall = time.perf_counter() - start
            cpu = time.process_time() - cpu_start
            steps = result.steps
            answer = {"wall_s": wall, "cpu_s": cpu, "steps": int(steps.steps.sum() + steps.rejected_steps.sum()),
                      "fine_steps": int(steps.fine_steps.sum()), "accepted_steps": int(steps.steps.sum())}
        print(json.dumps(answer), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
