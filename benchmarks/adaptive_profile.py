"""What lane compaction could at best give the adaptive kernel on the wall:
``python -m benchmarks.adaptive_profile``.

The performance target was an adaptive step in contact at most 1.2x a fixed step per force evaluation,
perhaps by running the members that are on the wall together, as the fixed kernel runs its block
("lane compaction"). Such a block would spare its members two things: the step choice (on the
wall the step is ``dt`` whatever the reach) and idle lanes. It could not spare them the rest of
what a member on its own clock carries in every loop: its own step, time, next event, forcing
rotation, rejection flag and contact time. This command measures that floor on the benchmark
case of ``bha bench`` (one thread), side by side in alternating rounds:

- **fixed**: the fixed kernel;
- **adaptive**: the adaptive kernel as it is;
- **adaptive, every step dt**: a copy of ``pipeline/`` whose adaptive kernel takes ``dt`` on every
  step (the step choice's reach is then dead code, which the compiler drops) with every member
  taking the same number of steps, so no lane idles before the last one. Per force evaluation, it
  is what a perfectly compacted wall block would cost: its ratio to **fixed** bounds what
  compaction can reach.

Beside it, the **lanes left idle** at the end of the queue, in one kernel call of N members:
:func:`lane_iterations` replays the queue from each member's step count (accepted and rejected),
which gives the kernel's block iterations exactly (checked against a counter in the kernel when
this was written: 154,677 of 154,677 at N = 256). A study's task is one such call.
"""

from __future__ import annotations

import argparse
import heapq
import json
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

from pipeline.bench.harness import REPO_ROOT, _Driver

KERNEL_SOURCE = Path("pipeline") / "model" / "kernel" / "adaptive.py"

#: The adaptive kernel's choice of a fine step, and what the variant puts in its place: every
#: step ``dt`` (then shortened to an event as any step).
FINE_CHOICE = "            fine = (not (h > dt)) | (L[A_FORCE_FINE, j] > 0.0)"
EVERY_STEP_FINE = "            fine = True"


def every_step_fine(source: str) -> str:
    """The adaptive kernel's ``source`` with every step ``dt``; ValueError when the choice is not
    in it exactly once (the kernel changed: update :data:`FINE_CHOICE`)."""
    if source.count(FINE_CHOICE) != 1:
        raise ValueError(f"{KERNEL_SOURCE} holds {source.count(FINE_CHOICE)} copies of {FINE_CHOICE.strip()!r}, not one")
    return source.replace(FINE_CHOICE, EVERY_STEP_FINE)


def lane_iterations(attempts: np.ndarray, width: int) -> int:
    """Block iterations the adaptive kernel's queue takes for members with ``attempts`` steps each
    (accepted plus rejected), in order, on ``width`` lanes.

    Lanes take members 0, 1, ... in lane order; a member loaded after iteration k takes its first
    step in iteration k + 1; lanes that finish in the same iteration take the next members in
    lane order; a member with no step (failed at t = 0) is skipped at once."""
    members = iter(int(a) for a in attempts)
    finishing: list[tuple[int, int]] = []  # (the iteration its member finishes in, lane)

    def load(lane: int, now: int) -> None:
        for steps in members:
            if steps > 0:
                heapq.heappush(finishing, (now + steps, lane))
                return

    for lane in range(width):
        load(lane, 0)
    last = 0
    while finishing:
        last, lane = heapq.heappop(finishing)
        load(lane, last)
    return last


def lane_utilization(attempts: np.ndarray, width: int) -> float:
    """Share of the block's lane-steps that step a member (1 when no lane ever idles)."""
    iterations = lane_iterations(attempts, width)
    return float(np.sum(attempts)) / (iterations * width) if iterations else 1.0


def _case(realizations: int, t_end: float, rpm: float, seed: int):
    from pipeline.model import RunSettings, load_params
    from pipeline.study.sampling import replicate_phases

    params = load_params(overrides={"model.restoring_law": "bending", "operation.rpm": rpm})
    phases = replicate_phases(seed, "benchmark", realizations, t_end, params.excitation_collision_frequency,
                              kind="bench")
    return params, phases, RunSettings(t_end=t_end, dt=1e-4, stepping="adaptive")


def utilization_by_size(sizes, t_end: float, rpm: float, seed: int) -> dict[int, float]:
    """Lane utilization of one kernel call on the first ``n`` members of the case, per ``n``."""
    from pipeline.model import simulate_ensemble
    from pipeline.model.kernel import BLOCK_WIDTH

    params, phases, settings = _case(max(sizes), t_end, rpm, seed)
    result = simulate_ensemble([params] * max(sizes), phases, settings, threads=1)
    attempts = (result.steps.steps + result.steps.rejected_steps).to_numpy().astype(np.int64)
    return {n: lane_utilization(attempts[:n], BLOCK_WIDTH) for n in sizes}


def profile(realizations: int = 256, t_end: float = 20.0, rpm: float = 55.0, rounds: int = 7,
            seed: int = 2024) -> dict:
    """Core-ns per force evaluation (one thread, CPU time, median over ``rounds`` alternating
    rounds) of the fixed kernel, the adaptive kernel and the adaptive kernel with every step
    ``dt``; lane utilization of one kernel call at several sizes."""
    case = {"realizations": realizations, "t_end": t_end, "dt": 1e-4, "law": "bending", "rpm": rpm, "seed": seed}
    source = (REPO_ROOT / KERNEL_SOURCE).read_text()
    trees = {"unchanged": source, "every step dt": every_step_fine(source)}
    with tempfile.TemporaryDirectory(prefix="bha-profile-") as scratch:
        drivers = {}
        try:
            for index, (name, text) in enumerate(trees.items()):
                tree = Path(scratch) / f"tree-{index}"
                for path in ("pipeline", "configs", "benchmarks"):
                    shutil.copytree(REPO_ROOT / path, tree / path, ignore=shutil.ignore_patterns("__pycache__"))
                (tree / KERNEL_SOURCE).write_text(text)
                drivers[name] = _Driver(tree, Path(scratch) / f"numba-cache-{index}", name)
                drivers[name].ask({"case": case})
                drivers[name].ask({"warm": "adaptive"})
            drivers["unchanged"].ask({"warm": "fixed"})
            runs = {"fixed": ("unchanged", "fixed"), "adaptive": ("unchanged", "adaptive"),
                    "adaptive, every step dt": ("every step dt", "adaptive")}
            seconds = {name: [] for name in runs}
            evaluations, fine_shares = {}, {}
            for _ in range(rounds):
                for name, (tree, kernel) in runs.items():
                    answer = drivers[tree].ask({"run": kernel, "threads": 1})
                    seconds[name].append(answer["cpu_s"])
                    evaluations[name] = 4 * answer["steps"]
                    fine_shares[name] = answer["fine_steps"] / answer["accepted_steps"]
        finally:
            for driver in drivers.values():
                driver.close()
    core_ns = {name: statistics.median(times) / evaluations[name] * 1e9 for name, times in seconds.items()}
    utilization = utilization_by_size(sorted({64, 128, realizations, 1024}), t_end, rpm, seed)
    return {"case": case, "rounds": rounds, "core_ns_per_force_evaluation": core_ns,
            "fine_step_share": fine_shares,
            "adaptive_over_fixed": core_ns["adaptive"] / core_ns["fixed"],
            "compaction_bound": core_ns["adaptive, every step dt"] / core_ns["fixed"],
            "lane_utilization": {str(n): u for n, u in utilization.items()}}


def format_profile(result: dict) -> str:
    c = result["case"]
    ns = result["core_ns_per_force_evaluation"]
    lines = [f"air, {c['rpm']:g} rpm, law bending, N = {c['realizations']}, T = {c['t_end']:g} s, dt = 1e-4 s, "
             f"one thread, CPU time, median of {result['rounds']} alternating rounds",
             f"{'':<26}{'core-ns per force evaluation':>30}{'over fixed':>12}{'steps at dt':>13}"]
    for name, cost in ns.items():
        lines.append(f"{name:<26}{cost:>30.2f}{cost / ns['fixed']:>11.2f}x{result['fine_step_share'][name]:>13.0%}")
    lines.append("lane utilization of one kernel call: "
                 + ", ".join(f"{u:.1%} at N = {n}" for n, u in result["lane_utilization"].items()))
    lines.append(f"the most lane compaction could reach on the wall: {result['compaction_bound']:.2f}x fixed "
                 "(every step dt, no idle lane)")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.adaptive_profile", description=__doc__.split("\n")[0])
    parser.add_argument("--realizations", type=int, default=256)
    parser.add_argument("--t-end", type=float, default=20.0)
    parser.add_argument("--rpm", type=float, default=55.0)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.realizations < 1 or args.rounds < 1 or not args.t_end > 0:
        parser.error("--realizations and --rounds must be at least 1 and --t-end positive")
    result = profile(args.realizations, args.t_end, args.rpm, args.rounds)
    print(json.dumps(result, indent=1) if args.json else format_profile(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
