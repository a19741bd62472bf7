"""``bha bench``: the production kernel against the in-repo baseline, side by side, same data.

The benchmark case is Table 1/2 in air, f = 1 Hz, law ``bending``, N = 256 realizations from
rest at the centre, T = 20 s, dt = 1e-4 s. Both kernels run in the same process on the same
parameters and phase sequences, alternately, ``repeats`` times; the figures are medians.
Compilation (or loading numba's cache) is timed separately as warm-up and excluded.

core-ns per step per realization = wall time x threads used / (N x steps).
"""

from __future__ import annotations

import math
import resource
import statistics
import time
from dataclasses import asdict, dataclass

import numba
import numpy as np

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.solver import summarize
from pipeline.sampling import replicate_phases

from .baseline_kernel import run_baseline

#: quantities compared between the kernels (stable over the benchmark horizon, see
#: tests/test_bench.py for the tolerance)
COMPARED = ("r_max", "x_max", "y_max", "v_max")


@dataclass
class BenchResult:
    realizations: int
    t_end: float
    dt: float
    steps: int
    law: str
    threads: int
    repeats: int
    production_warmup_s: float
    baseline_warmup_s: float
    production_wall_s: float
    baseline_wall_s: float
    production_core_ns: float
    baseline_core_ns: float
    speedup: float
    production_realizations_per_s: float
    baseline_realizations_per_s: float
    max_relative_difference: float
    peak_rss_mb: float
    scipy_realizations: int = 0
    scipy_core_ns: float | None = None
    scipy_speedup: float | None = None


def _core_ns(wall: float, threads: int, n: int, steps: int) -> float:
    return wall * threads / (n * steps) * 1e9


def run_bench(realizations: int = 256, t_end: float = 20.0, dt: float = 1e-4, law: str = "bending",
              repeats: int = 3, threads: int | None = None, scipy_realizations: int = 0,
              seed: int = 2024) -> BenchResult:
    """Time both kernels on the benchmark case; see the module docstring."""
    params = load_params(overrides={"model.restoring_law": law})
    settings = RunSettings(t_end=t_end, dt=dt)
    threads = numba.config.NUMBA_NUM_THREADS if threads is None else threads
    phases = replicate_phases(seed, "benchmark", realizations, t_end, params.excitation_collision_frequency,
                              kind="bench")
    members = [params] * realizations

    warm = RunSettings(t_end=10 * dt, dt=dt)
    start = time.perf_counter()
    simulate_ensemble(params, phases[:1], warm, threads=threads)
    production_warmup = time.perf_counter() - start
    start = time.perf_counter()
    run_baseline(members[:1], phases[:1], warm)
    baseline_warmup = time.perf_counter() - start

    production_times, baseline_times = [], []
    numba.set_num_threads(threads)
    for _ in range(repeats):
        start = time.perf_counter()
        production = simulate_ensemble(members, phases, settings, threads=threads).quantities
        production_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        baseline = summarize(run_baseline(members, phases, settings), members, settings)
        baseline_times.append(time.perf_counter() - start)

    difference = max(
        float(np.max(np.abs(production[c].to_numpy() - baseline[c].to_numpy()) / np.maximum(np.abs(baseline[c].to_numpy()), 1e-300)))
        for c in COMPARED
    )
    steps = settings.n_steps
    production_wall = statistics.median(production_times)
    baseline_wall = statistics.median(baseline_times)
    result = BenchResult(
        realizations=realizations, t_end=t_end, dt=dt, steps=steps, law=law, threads=threads,
        repeats=repeats, production_warmup_s=production_warmup, baseline_warmup_s=baseline_warmup,
        production_wall_s=production_wall, baseline_wall_s=baseline_wall,
        production_core_ns=_core_ns(production_wall, threads, realizations, steps),
        baseline_core_ns=_core_ns(baseline_wall, threads, realizations, steps),
        speedup=baseline_wall / production_wall,
        production_realizations_per_s=realizations / production_wall,
        baseline_realizations_per_s=realizations / baseline_wall,
        max_relative_difference=difference,
        peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    )
    if scipy_realizations:
        from .scipy_reference import solve_with_scipy

        start = time.perf_counter()
        for i in range(scipy_realizations):
            solve_with_scipy(params, phases[i], t_end)
        wall = (time.perf_counter() - start) / scipy_realizations  # one realization, one core
        result.scipy_realizations = scipy_realizations
        result.scipy_core_ns = wall / steps * 1e9
        result.scipy_speedup = result.scipy_core_ns / result.production_core_ns
    return result


def format_table(result: BenchResult) -> str:
    """The human-readable report of ``bha bench``."""
    r = result
    lines = [
        f"benchmark case: air, f = 1 Hz, law {r.law}, N = {r.realizations}, T = {r.t_end:g} s, "
        f"dt = {r.dt:g} s ({r.steps} steps), {r.threads} threads, median of {r.repeats}",
        f"warm-up (compilation or cache load, excluded): production {r.production_warmup_s:.2f} s, "
        f"baseline {r.baseline_warmup_s:.2f} s",
        "",
        f"{'kernel':<12}{'wall (s)':>10}{'core-ns/step/realization':>27}{'realizations/s':>17}",
        f"{'production':<12}{r.production_wall_s:>10.3f}{r.production_core_ns:>27.2f}{r.production_realizations_per_s:>17.1f}",
        f"{'baseline':<12}{r.baseline_wall_s:>10.3f}{r.baseline_core_ns:>27.2f}{r.baseline_realizations_per_s:>17.1f}",
    ]
    if r.scipy_core_ns is not None:
        lines.append(f"{'scipy RK45':<12}{'':>10}{r.scipy_core_ns:>27.0f}{1e9 / (r.scipy_core_ns * r.steps):>17.3f}"
                     f"   ({r.scipy_realizations} realizations, one core, rtol 1e-8)")
    lines += [
        "",
        f"speedup over the baseline: {r.speedup:.1f}x" + (f"; over scipy: {r.scipy_speedup:.0f}x" if r.scipy_speedup else ""),
        f"largest relative difference in {', '.join(COMPARED)}: {r.max_relative_difference:.1e}",
        f"peak resident memory of the process: {r.peak_rss_mb:.0f} MB",
    ]
    return "\n".join(lines)


def as_json(result: BenchResult) -> dict:
    data = asdict(result)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in data.items()}
