"""``bha bench``: the production kernels (fixed and adaptive stepping) against the in-repo
baseline, at one thread and at all threads, side by side on the same data.

The benchmark case is Table 1/2 in air, f = 1 Hz, law ``bending``, N = 256 realizations from
rest at the centre, T = 20 s, dt = 1e-4 s (``--rpm 55`` gives the contact-heavy case: collars
rolling on the wall). Every configuration runs in the same process on the same parameters and
phase sequences, one after the other in each of ``repeats`` rounds; the figures are medians.
Compilation (or loading numba's cache) is timed separately as warm-up and excluded.

- realizations/s: N / wall time;
- force evaluations per simulated second: 4 RK4 stages x steps (accepted and rejected) / T,
  per realization: 4e4 for fixed dt = 1e-4 s, far fewer for adaptive stepping off the wall;
- core-ns per force evaluation: wall time x threads / all force evaluations: the cost of the
  arithmetic, whatever the number of steps.
"""

from __future__ import annotations

import io
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba
import numpy as np

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.solver import numba_threads, summarize
from pipeline.study.sampling import replicate_phases

from .baseline_kernel import run_baseline

#: quantities compared between the kernels (stable over the benchmark horizon, see
#: tests/test_bench.py for the tolerance)
COMPARED = ("r_max", "x_max", "y_max", "v_max")

#: Relative agreement of adaptive with fixed stepping in the compared quantities that the bench
#: reports (not a gate: tests/model/test_adaptive.py holds the audit)
KERNELS = ("fixed", "adaptive", "baseline")


@dataclass
class KernelTiming:
    kernel: str  # fixed, adaptive or baseline
    threads: int
    wall_s: float  # median over the repeats
    realizations_per_s: float
    force_evaluations_per_simulated_s: float  # per realization
    core_ns_per_force_evaluation: float
    fine_step_share: float  # share of steps at dt (1 for fixed and baseline)


@dataclass
class BenchResult:
    realizations: int
    t_end: float
    dt: float
    steps: int
    law: str
    rpm: float
    threads: int  # all threads
    repeats: int
    timings: list[KernelTiming] = field(default_factory=list)
    warmup_s: dict = field(default_factory=dict)
    max_relative_difference: float = math.nan  # fixed against baseline, COMPARED
    adaptive_max_relative_difference: float = math.nan  # adaptive against fixed, COMPARED
    adaptive_same_contact_outcome: float = math.nan  # share of members with the same contacted
    peak_rss_mb: float = math.nan
    scipy_realizations: int = 0
    scipy_core_ns: float | None = None
    #: the machine's own scaling, for comparison: the fixed kernel at one thread in ``threads``
    #: processes side by side (all-process over single-process realizations per second)
    process_scaling: float | None = None

    def timing(self, kernel: str, threads: int) -> KernelTiming:
        return next(t for t in self.timings if t.kernel == kernel and t.threads == threads)

    def ratio(self, kernel: str, other: str, threads: int) -> float:
        """Realizations per second of ``kernel`` over ``other``, both at ``threads``."""
        return self.timing(kernel, threads).realizations_per_s / self.timing(other, threads).realizations_per_s

    def scaling(self, kernel: str) -> float:
        """All-thread over single-thread realizations per second of ``kernel``."""
        return self.timing(kernel, self.threads).realizations_per_s / self.timing(kernel, 1).realizations_per_s


def _timed_fixed_run(args) -> float:
    """In a fresh process: the fixed kernel at one thread on ``realizations`` members; wall s."""
    realizations, t_end, dt, law, rpm, seed = args
    params = load_params(overrides={"model.restoring_law": law, "operation.rpm": rpm})
    phases = replicate_phases(seed, "benchmark", realizations, t_end, params.excitation_collision_frequency,
                              kind="bench")
    simulate_ensemble(params, phases[:1], RunSettings(t_end=10 * dt, dt=dt), threads=1)  # warm-up
    start = time.perf_counter()
    simulate_ensemble([params] * realizations, phases, RunSettings(t_end=t_end, dt=dt), threads=1)
    return time.perf_counter() - start


def process_scaling(realizations: int, t_end: float, dt: float, law: str, rpm: float, seed: int,
                    processes: int) -> float:
    """How far the machine lets independent processes scale: ``processes`` single-thread runs
    side by side against one alone, in realizations per second (1.0 for one process)."""
    import multiprocessing

    if processes < 2:
        return 1.0
    context = multiprocessing.get_context("spawn")
    args = (realizations, t_end, dt, law, rpm, seed)
    with context.Pool(processes) as pool:
        alone = pool.apply(_timed_fixed_run, (args,))
        together = pool.map(_timed_fixed_run, [args] * processes, chunksize=1)
    return processes * alone / max(together)


def _relative_difference(a, b) -> float:
    return max(float(np.max(np.abs(a[c].to_numpy() - b[c].to_numpy()) / np.maximum(np.abs(b[c].to_numpy()), 1e-300)))
               for c in COMPARED)


def run_bench(realizations: int = 256, t_end: float = 20.0, dt: float = 1e-4, law: str = "bending",
              repeats: int = 3, threads: int | None = None, scipy_realizations: int = 0,
              seed: int = 2024, rpm: float = 45.0, processes: bool = True) -> BenchResult:
    """Time every kernel at one thread and at ``threads`` (default all); see the module docstring."""
    params = load_params(overrides={"model.restoring_law": law, "operation.rpm": rpm})
    threads = numba.config.NUMBA_NUM_THREADS if threads is None else threads
    thread_counts = sorted({1, threads})
    phases = replicate_phases(seed, "benchmark", realizations, t_end, params.excitation_collision_frequency,
                              kind="bench")
    members = [params] * realizations
    settings = {"fixed": RunSettings(t_end=t_end, dt=dt), "adaptive": RunSettings(t_end=t_end, dt=dt, stepping="adaptive")}
    settings["baseline"] = settings["fixed"]

    def run(kernel: str, n_threads: int):
        if kernel == "baseline":
            with numba_threads(n_threads):
                return summarize(run_baseline(members, phases, settings[kernel]), members, settings[kernel]), None
        result = simulate_ensemble(members, phases, settings[kernel], threads=n_threads)
        return result.quantities, result.steps

    warmup = {}
    for kernel in KERNELS:
        start = time.perf_counter()
        if kernel == "baseline":
            run_baseline(members[:1], phases[:1], RunSettings(t_end=10 * dt, dt=dt))
        else:
            simulate_ensemble(params, phases[:1], RunSettings(t_end=10 * dt, dt=dt, stepping=settings[kernel].stepping))
        warmup[kernel] = time.perf_counter() - start

    times: dict[tuple[str, int], list[float]] = {(k, n): [] for k in KERNELS for n in thread_counts}
    outputs = {}
    for _ in range(repeats):  # alternate: every configuration once per round
        for key in times:
            start = time.perf_counter()
            outputs[key] = run(*key)
            times[key].append(time.perf_counter() - start)

    steps = settings["fixed"].n_steps
    result = BenchResult(realizations=realizations, t_end=t_end, dt=dt, steps=steps, law=law, rpm=rpm,
                         threads=threads, repeats=repeats, warmup_s=warmup)
    for (kernel, n_threads), walls in times.items():
        wall = statistics.median(walls)
        step_table = outputs[(kernel, n_threads)][1]
        if step_table is None:
            total_steps, fine = realizations * steps, 1.0
        else:
            total_steps = int(step_table.steps.sum() + step_table.rejected_steps.sum())
            fine = float(step_table.fine_steps.sum() / max(step_table.steps.sum(), 1))
        evaluations = 4 * total_steps
        result.timings.append(KernelTiming(
            kernel=kernel, threads=n_threads, wall_s=wall, realizations_per_s=realizations / wall,
            force_evaluations_per_simulated_s=evaluations / realizations / t_end,
            core_ns_per_force_evaluation=wall * n_threads / evaluations * 1e9, fine_step_share=fine))
    fixed = outputs[("fixed", threads)][0]
    free = outputs[("adaptive", threads)][0]
    result.max_relative_difference = _relative_difference(fixed, outputs[("baseline", threads)][0])
    result.adaptive_max_relative_difference = _relative_difference(free, fixed)
    result.adaptive_same_contact_outcome = float((free.contacted == fixed.contacted).mean())
    result.peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    if processes and threads > 1:
        result.process_scaling = process_scaling(max(realizations // threads, 1), t_end, dt, law, rpm, seed, threads)
    if scipy_realizations:
        from pipeline.bench.scipy_reference import solve_with_scipy

        start = time.perf_counter()
        for i in range(scipy_realizations):
            solve_with_scipy(params, phases[i], t_end)
        wall = (time.perf_counter() - start) / scipy_realizations  # one realization, one core
        result.scipy_realizations = scipy_realizations
        result.scipy_core_ns = wall / steps * 1e9
    return result


def format_table(result: BenchResult) -> str:
    """The human-readable report of ``bha bench``."""
    r = result
    lines = [
        f"case: air, f = 1 Hz, {r.rpm:g} rpm, law {r.law}, N = {r.realizations}, T = {r.t_end:g} s, dt = {r.dt:g} s "
        f"({r.steps} fixed steps), median of {r.repeats} alternating rounds",
        "warm-up (compilation or cache load, excluded): "
        + ", ".join(f"{k} {v:.2f} s" for k, v in r.warmup_s.items()),
        "",
        f"{'kernel':<10}{'threads':>8}{'wall (s)':>10}{'realizations/s':>16}{'force evals/sim. s':>20}"
        f"{'core-ns/force eval':>20}{'fine steps':>12}",
    ]
    for t in r.timings:
        lines.append(f"{t.kernel:<10}{t.threads:>8}{t.wall_s:>10.3f}{t.realizations_per_s:>16.1f}"
                     f"{t.force_evaluations_per_simulated_s:>20.4g}{t.core_ns_per_force_evaluation:>20.2f}"
                     f"{t.fine_step_share:>11.1%}")
    lines.append("")
    for n in sorted({1, r.threads}):
        lines.append(f"at {n} thread{'s' if n > 1 else ''}: adaptive / fixed {r.ratio('adaptive', 'fixed', n):.1f}x, "
                     f"fixed / baseline {r.ratio('fixed', 'baseline', n):.1f}x realizations per second")
    if r.threads > 1:
        lines.append(f"{r.threads} threads / 1 thread: " + ", ".join(f"{k} {r.scaling(k):.2f}x" for k in KERNELS)
                     + " (production: one serial kernel per thread on its own members)")
    if r.process_scaling is not None:
        lines.append(f"the machine itself: {r.threads} single-thread processes side by side / one alone "
                     f"{r.process_scaling:.2f}x (fixed kernel): threads cannot scale further than this")
    if r.scipy_core_ns is not None:
        lines.append(f"scipy solve_ivp RK45 (rtol 1e-8): {r.scipy_core_ns:.0f} core-ns per fixed step of dt, "
                     f"{r.scipy_realizations} realizations on one core")
    lines += [
        f"largest relative difference in {', '.join(COMPARED)}: fixed vs baseline {r.max_relative_difference:.1e}, "
        f"adaptive vs fixed {r.adaptive_max_relative_difference:.1e}; same contact outcome "
        f"{r.adaptive_same_contact_outcome:.1%} of members",
        f"peak resident memory of the process: {r.peak_rss_mb:.0f} MB",
    ]
    return "\n".join(lines)


def as_json(result: BenchResult) -> dict:
    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list):
            return [clean(v) for v in value]
        return value

    data = clean(asdict(result))
    data["speedup_adaptive_over_fixed"] = {str(n): result.ratio("adaptive", "fixed", n) for n in sorted({1, result.threads})}
    data["thread_scaling"] = {k: result.scaling(k) for k in KERNELS}
    return data


# ---- the current code against an earlier revision (``bha bench --against REV``) ----

REPO_ROOT = Path(__file__).resolve().parents[2]

#: what an exported revision needs to run: the package, the default configuration it reads and
#: the benchmark driver's imports
EXPORTED_PATHS = ("pipeline", "configs", "benchmarks")


def export_revision(revision: str, target: Path) -> str:
    """Write the tree of git ``revision`` (its :data:`EXPORTED_PATHS`) into ``target``; return
    the revision's short hash. Raises ValueError naming the revision when git cannot find it."""
    try:
        short = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "--short", f"{revision}^{{commit}}"],
                               check=True, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError) as error:
        raise ValueError(f"{revision!r} is not a revision of the repository at {REPO_ROOT}") from error
    listed = subprocess.run(["git", "-C", str(REPO_ROOT), "ls-tree", "--name-only", short],
                            check=True, capture_output=True, text=True).stdout.split()
    present = [path for path in EXPORTED_PATHS if path in listed]  # an early revision lacks benchmarks/
    if "pipeline" not in present:
        raise ValueError(f"{revision!r} holds no pipeline/ package to time")
    archive = subprocess.run(["git", "-C", str(REPO_ROOT), "archive", short, *present],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(target, filter="data")
    return short


class _Driver:
    """A :mod:`pipeline.bench.revision_driver` process on the code at ``tree``, with an empty numba
    cache of its own, so that its first call of each kernel is a cold compilation."""

    def __init__(self, tree: Path, cache_dir: Path, label: str):
        env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(cache_dir)}
        self.label = label
        # stderr to a file, not a pipe: a chatty driver can never block on a full pipe
        self.errors = open(cache_dir.parent / f"driver-{cache_dir.name}.err", "w+")
        self.process = subprocess.Popen([sys.executable, str(Path(__file__).with_name("revision_driver.py"))],
                                        cwd=tree, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=self.errors, text=True)

    def ask(self, command: dict) -> dict:
        """Send one command and return the answer; ValueError naming the code's last error line
        when the driver stopped (a revision whose API the driver does not know, a failed run)."""
        try:
            self.process.stdin.write(json.dumps(command) + "\n")
            self.process.stdin.flush()
            line = self.process.stdout.readline()
        except BrokenPipeError:
            line = ""
        if not line:
            self.process.wait()
            self.errors.seek(0)
            errors = [e for e in self.errors.read().splitlines() if e.strip()]
            raise ValueError(f"the code of {self.label} could not be timed: "
                             + (errors[-1].strip() if errors else f"exit {self.process.returncode}"))
        return json.loads(line)

    def close(self) -> None:
        try:
            self.process.stdin.close()
        except BrokenPipeError:
            pass
        self.process.wait()
        self.errors.close()


def compare_revisions(revision: str, realizations: int = 256, t_end: float = 20.0, dt: float = 1e-4,
                      law: str = "bending", rpm: float = 45.0, repeats: int = 3, threads: int = 1,
                      seed: int = 2024) -> dict:
    """The current code and ``revision`` side by side: per code, the cold compilation of each
    kernel (an empty numba cache, one process at a time, so neither slows the other) and the
    median wall time of each kernel at 1 and ``threads`` threads over ``repeats`` alternating
    rounds (current, previous, current, ...), with core-ns per force evaluation."""
    case = {"realizations": realizations, "t_end": t_end, "dt": dt, "law": law, "rpm": rpm, "seed": seed}
    thread_counts = sorted({1, threads})
    with tempfile.TemporaryDirectory(prefix="bha-bench-") as scratch:
        scratch = Path(scratch)
        short = export_revision(revision, scratch / "previous")
        trees = {"current": REPO_ROOT, "previous": scratch / "previous"}
        labels = {"current": "this checkout", "previous": f"revision {short}"}
        drivers = {name: _Driver(tree, scratch / f"numba-cache-{name}", labels[name])
                   for name, tree in trees.items()}
        try:
            for driver in drivers.values():
                driver.ask({"case": case})
            cold = {name: {} for name in trees}
            for kernel in ("fixed", "adaptive"):
                for name, driver in drivers.items():
                    cold[name][kernel] = driver.ask({"warm": kernel})["wall_s"]
            walls = {(name, kernel, n): [] for name in trees for kernel in ("fixed", "adaptive") for n in thread_counts}
            steps = {}
            for _ in range(repeats):
                for (name, kernel, n), times in walls.items():
                    answer = drivers[name].ask({"run": kernel, "threads": n})
                    times.append(answer["wall_s"])
                    steps[(name, kernel)] = answer
        finally:
            for driver in drivers.values():
                driver.close()
    result = {"revision": short, "case": case, "repeats": repeats}
    for name in trees:
        rows = []
        for kernel in ("fixed", "adaptive"):
            evaluations = 4 * steps[(name, kernel)]["steps"]
            for n in thread_counts:
                wall = statistics.median(walls[(name, kernel, n)])
                rows.append({"kernel": kernel, "threads": n, "wall_s": wall, "realizations_per_s": realizations / wall,
                             "core_ns_per_force_evaluation": wall * n / evaluations * 1e9})
        single = {row["kernel"]: row["core_ns_per_force_evaluation"] for row in rows if row["threads"] == 1}
        result[name] = {"cold_compile_s": cold[name], "cold_compile_total_s": sum(cold[name].values()),
                        "timings": rows,
                        # the cost of an adaptive step over a fixed one per force evaluation, one thread:
                        # at a contact-heavy rpm (55) the performance target is at most 1.2
                        "adaptive_over_fixed_core_ns": single["adaptive"] / single["fixed"]}
    result["cold_compile_ratio"] = {k: result["previous"]["cold_compile_s"][k] / result["current"]["cold_compile_s"][k]
                                    for k in ("fixed", "adaptive")}
    result["wall_ratio_current_over_previous"] = {
        f"{row['kernel']}@{row['threads']}": row["wall_s"] / old["wall_s"]
        for row, old in zip(result["current"]["timings"], result["previous"]["timings"])}
    return result


def format_comparison(result: dict) -> str:
    """The human-readable side-by-side of :func:`compare_revisions`."""
    c = result["case"]
    lines = [f"current code against {result['revision']}: air, {c['rpm']:g} rpm, law {c['law']}, "
             f"N = {c['realizations']}, T = {c['t_end']:g} s, dt = {c['dt']:g} s, median of {result['repeats']} "
             "alternating rounds",
             f"{'':<10}{'cold compile fixed':>20}{'adaptive':>10}"]
    for name in ("previous", "current"):
        cold = result[name]["cold_compile_s"]
        lines.append(f"{name:<10}{cold['fixed']:>18.1f} s{cold['adaptive']:>8.1f} s")
    lines.append("adaptive / fixed core-ns per force evaluation (1 thread): "
                 + ", ".join(f"{name} {result[name]['adaptive_over_fixed_core_ns']:.2f}" for name in ("previous", "current")))
    lines.append("")
    lines.append(f"{'kernel':<10}{'threads':>8}{'previous wall':>15}{'current wall':>14}{'ratio':>8}"
                 f"{'previous core-ns':>18}{'current core-ns':>17}")
    for old, new in zip(result["previous"]["timings"], result["current"]["timings"]):
        lines.append(f"{new['kernel']:<10}{new['threads']:>8}{old['wall_s']:>13.3f} s{new['wall_s']:>12.3f} s"
                     f"{new['wall_s'] / old['wall_s']:>8.2f}{old['core_ns_per_force_evaluation']:>18.2f}"
                     f"{new['core_ns_per_force_evaluation']:>17.2f}")
    return "\n".join(lines)



def bench_command(args, max_member_steps: float) -> str:
    """What ``bha bench`` prints for its parsed arguments (bad combinations raise ConfigError)."""
    from pipeline.model.config_input import ConfigError

    if args.dt > args.t_end:
        raise ConfigError("--dt", f"{args.dt:g} s is longer than --t-end {args.t_end:g} s", "command line")
    if args.t_end / args.dt * args.realizations > max_member_steps:
        raise ConfigError("--realizations", f"{args.realizations} x {args.t_end / args.dt:.3g} steps is more than "
                          f"{max_member_steps:.0e} member-steps", "command line")
    if args.scipy > args.realizations:
        raise ConfigError("--scipy", f"times at most --realizations ({args.realizations}) members, got {args.scipy}",
                          "command line")
    if args.against is not None:  # this code and an earlier revision side by side
        try:
            result = compare_revisions(args.against, realizations=args.realizations, t_end=args.t_end, dt=args.dt,
                                       law=args.law, rpm=args.rpm, repeats=args.repeats, threads=args.threads or 1)
        except ValueError as error:
            raise ConfigError("--against", str(error), "command line") from None
        return json.dumps(result) if args.json else format_comparison(result)
    result = run_bench(realizations=args.realizations, t_end=args.t_end, dt=args.dt, law=args.law,
                       repeats=args.repeats, threads=args.threads, scipy_realizations=args.scipy, rpm=args.rpm)
    return json.dumps(as_json(result)) if args.json else format_table(result)
