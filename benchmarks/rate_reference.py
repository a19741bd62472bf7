"""Rates per hour against an independent long-run reference, and what a rate to +-20 % costs
against the window probability (issue 22).

For the paper's BHA in air (20 kN, f = 1 Hz) at several speeds:

- **the study's way**: ``members`` runs of 60 s with 12 sub-windows, the first-contact hazard
  after the automatic burn-in by :func:`pipeline.analysis.rates.scenario_rates`;
- **the reference**: ``members // 4`` runs of 600 s, and the hazard computed without the
  sub-window machinery, from the kernel's own ``first_contact_time_after_burn_in`` after a
  120 s start-up: events over member-time at risk, plain numpy, with the survival
  -ln(1 - P(first contact within t)) / t at several t beside it (a constant hazard makes them
  equal);
- **the window probability** P(contact within the 40 s after a 20 s start-up) of the 60 s runs,
  the number the design review read before, and its P(within 1 h) if it were read as a rate.

Then the cost: member-hours and wall time until the 45 rpm rate's exact 95 % interval is within
+-20 % (relative half-width <= 0.2) with 600 s runs, against 60 s runs, and against the cost of the
window probability to +-0.02 (the design review's precision target).

Run: ``python -m benchmarks.rate_reference [members]`` (default 2048; a few minutes on 2 cores).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import pandas as pd
from scipy import stats

from pipeline.analysis.rates import scenario_rates
from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.params import with_overrides
from pipeline.sampling import replicate_phases

SPEEDS = (44.0, 45.0, 46.0, 47.0)  # rpm: below the band where most collars touch at once (48 rpm)


class _Study:
    """The study keys :func:`scenario_rates` reads: burn-in auto, 12 sub-windows, 1 h exposure."""

    def __init__(self, t_end: float, sub_windows: int):
        self.simulation = type("Simulation", (), {"t_end": t_end, "dt": 1e-4, "window_start": None,
                                                  "stepping": "adaptive", "max_step": 5e-3,
                                                  "sub_windows": sub_windows})()
        self.operation = type("Operation", (), {"exposure": 1.0})()


def _run(params, name: str, members: int, t_end: float, burn_in: float, sub_windows: int, seed: int = 22):
    phases = replicate_phases(seed, name, members, t_end, params.excitation_collision_frequency)
    settings = RunSettings(t_end=t_end, dt=1e-4, burn_in=burn_in, stepping="adaptive", sub_windows=sub_windows)
    start = time.perf_counter()
    table = simulate_ensemble(params, phases, settings, threads=2).quantities
    return table, time.perf_counter() - start


def reference_rate(table, burn_in: float, t_end: float) -> tuple[float, float, float, int, float]:
    """(rate per hour, low, high, events, member-hours) of the first contact after ``burn_in``
    from the kernel's window columns: each member at risk from burn_in to its first contact or T."""
    first = table["first_contact_time_after_burn_in"].to_numpy(dtype=float)
    ok = (table["status"].astype(str) == "ok").to_numpy()
    happened = np.isfinite(first) & ok
    at_risk = np.where(happened, first, t_end) - burn_in
    hours = float(at_risk[ok | happened].sum()) / 3600.0
    events = int(happened.sum())
    alpha = 0.05
    low = stats.chi2.ppf(alpha / 2, 2 * events) / (2 * hours) if events else 0.0
    high = stats.chi2.ppf(1 - alpha / 2, 2 * events + 2) / (2 * hours)
    return events / hours, low, high, events, hours


def survival_rates(table, burn_in: float, horizons) -> list[float]:
    """-ln(1 - P(first contact within t of the burn-in)) / t per hour, at each t in ``horizons`` (s)."""
    first = table["first_contact_time_after_burn_in"].to_numpy(dtype=float) - burn_in
    return [-math.log(max(1.0 - float(np.mean(first <= t)), 1e-12)) / t * 3600.0 for t in horizons]


def members_for_precision(params, t_end: float, burn_in: float, batch: int, limit: int, relative: float = 0.2):
    """Run batches of ``t_end`` s members until the reference rate's relative half-width is at most
    ``relative``; (members, member-hours simulated, wall s, rate, low, high)."""
    tables, wall, members = [], 0.0, 0
    while members < limit:
        table, seconds = _run(params, f"precision-{t_end:g}-{members}", batch, t_end, burn_in, 1, seed=23)
        tables.append(table)
        wall += seconds
        members += batch
        rate, low, high, events, _ = reference_rate(pd.concat(tables), burn_in, t_end)
        if events and (high - low) / 2 <= relative * rate:
            break
    return members, members * t_end / 3600.0, wall, rate, low, high


def main(members: int = 2048) -> None:
    base = load_params("configs/bha.yaml")
    print(f"{'rpm':>4s} | {'study 60 s: rate/h [95 %]':>27s} burn-in | {'reference 600 s: rate/h [95 %]':>30s} "
          f"| -ln S(t)/t at 100/200/400 s | P(40 s window) -> P(1 h) if read as a rate")
    for rpm in SPEEDS:
        params = with_overrides(base, {"operation.rpm": rpm}, source="rate reference")
        short, short_wall = _run(params, f"short-{rpm:g}", members, 60.0, 20.0, 12)
        rates, _, _ = scenario_rates(_Study(60.0, 12), short, 0.95)
        contact = next(r for r in rates if r["event"] == "contact")
        long, long_wall = _run(params, f"long-{rpm:g}", members // 4, 600.0, 120.0, 1)
        rate, low, high, events, hours = reference_rate(long, 120.0, 600.0)
        survival = survival_rates(long, 120.0, (100.0, 200.0, 400.0))
        window = float(short["contacted_after_burn_in"].mean())
        as_rate = -math.log(max(1 - window, 1e-12)) / 40.0 * 3600.0
        study_text = (f"{contact['rate_per_hour']:.3g} [{contact['ci_low']:.3g}, {contact['ci_high']:.3g}]"
                      if contact["stationary"] else "not stationary")
        print(f"{rpm:4g} | {study_text:>27s} {contact['burn_in_s']:5.0f} s | "
              f"{rate:.3g} [{low:.3g}, {high:.3g}] ({events} of {members // 4}) | "
              f"{' / '.join(f'{s:.3g}' for s in survival)} | {window:.3f} -> {-math.expm1(-as_rate):.3f}"
              f"   (wall {short_wall:.1f} s + {long_wall:.1f} s)", flush=True)

    print("\ncost at 45 rpm: members until the rate's 95 % interval is within +-20 %")
    params = with_overrides(base, {"operation.rpm": 45.0}, source="rate reference")
    for t_end, batch in ((600.0, 64), (60.0, 512)):
        n, member_hours, wall, rate, low, high = members_for_precision(params, t_end, 20.0, batch, 32768)
        print(f"  runs of {t_end:4g} s: {n} members, {member_hours:.1f} member-hours simulated, wall {wall:.1f} s, "
              f"rate {rate:.3g} [{low:.3g}, {high:.3g}] per hour")
    # the window probability to +-0.02 (Wilson), as the design review sampled it
    table, wall = _run(params, "window-45", 4096, 60.0, 20.0, 1, seed=24)
    outcomes = table["contacted_after_burn_in"].to_numpy()
    for n in range(256, 4097, 256):
        ci = stats.binomtest(int(outcomes[:n].sum()), n).proportion_ci(0.95, method="wilson")
        if (ci.high - ci.low) / 2 <= 0.02:
            break
    print(f"  window probability to +-0.02: {n} members of 60 s, {n * 60 / 3600:.1f} member-hours, "
          f"wall {wall * n / 4096:.1f} s (of {wall:.1f} s for 4096), P = {outcomes[:n].mean():.3f} "
          f"[{ci.low:.3f}, {ci.high:.3f}] within 40 s only")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2048)
