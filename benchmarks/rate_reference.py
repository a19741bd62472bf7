"""Rates per hour against an independent long-run reference, and what a rate to +-20 % costs
against the window probability.

For the paper's BHA in air (20 kN, f = 1 Hz) at several speeds, and the design review's 309 mm
stabilizer at 45 rpm, the onset rate of wall contact
(how often a collar that has not touched since the start-up first touches, per hour):

- **the automatic burn-in's way**, as configs/design-review.yaml ran it before its rates were read
  by the settled rule (pipeline/analysis/rates/settled.py, whose own measurement is
  ``python -m benchmarks.rate_power``): ``members // 4`` runs of 600 s with 12 sub-windows whose
  members retire at their first contact after the burn-in (``envelope.rates_only``), the rate after
  the automatic burn-in by :func:`pipeline.analysis.rates.tables.scenario_rates`; beside it the
  review's way before that, runs of 120 s with 6 sub-windows (``members // 2``);
- **the references**: ``members // 4`` runs of 600 s, the rate after 120 s, and ``members // 4``
  runs of 1,200 s, the rate after 300 s, each on its own collision sequences and run to T (no
  retirement), computed without the sub-window or hazard code from the kernel's whole-run
  ``first_contact_time`` in plain numpy; beside them P(first contact within t of the 20 s
  start-up) and -ln(1 - P) / t at several t (equal for a constant hazard).

With ``--cost``, then the cost: member-hours and wall time until the 45 rpm onset rate's exact 95 %
interval is within +-20 % with runs of 600 and 300 s, against the cost of the window probability
to +-0.02 (the design review's former precision target).

Run: ``python -m benchmarks.rate_reference [members] [--cost]`` (default 2048).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import pandas as pd
from scipy import stats

from pipeline.analysis.rates.tables import scenario_rates
from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.params import with_overrides
from pipeline.study.sampling import replicate_phases

SPEEDS = (44.0, 45.0, 46.0, 47.0)  # rpm: below the band where most collars touch at once (48 rpm)
#: The design review's 309 mm candidate at the operating point: its hazard climbs for 100 s.
CANDIDATE = ("stabilizer-309 at 45 rpm", 45.0, {"stabilizer.diameter": 0.309})


class _Study:
    """The study keys :func:`scenario_rates` reads: burn-in auto, 12 sub-windows, 1 h exposure."""

    def __init__(self, t_end: float, sub_windows: int, retire_at: str = "never"):
        self._retire_at = retire_at
        self.simulation = type("Simulation", (), {"t_end": t_end, "dt": 1e-4, "window_start": None,
                                                  "stepping": "adaptive", "max_step": 5e-3,
                                                  "sub_windows": sub_windows})()
        self.operation = type("Operation", (), {"exposure": 1.0})()

    def retire_at(self) -> dict[str, str]:
        """As ``Study.retire_at``: the benchmark's members are one group, ``envelope``."""
        return {"envelope": self._retire_at} if self._retire_at != "never" else {}


def _run(params, name: str, members: int, t_end: float, burn_in: float, sub_windows: int, seed: int = 22,
         retire_at: str = "never"):
    phases = replicate_phases(seed, name, members, t_end, params.excitation_collision_frequency)
    settings = RunSettings(t_end=t_end, dt=1e-4, burn_in=burn_in, stepping="adaptive", sub_windows=sub_windows,
                           retire_at=retire_at)
    start = time.perf_counter()
    table = simulate_ensemble(params, phases, settings, threads=2).quantities
    return table, time.perf_counter() - start


def reference_rate(table, start: float, t_end: float) -> tuple[float, float, float, int, float]:
    """(rate per hour, low, high, onsets, member-hours) of the first wall contact after
    ``start`` among the members that have not touched by then, from the kernel's whole-run
    ``first_contact_time``: plain numpy, none of the sub-window or hazard code."""
    first = table["first_contact_time"].to_numpy(dtype=float)
    ok = (table["status"].astype(str) == "ok").to_numpy()
    free = ~(first < start)
    happened = free & np.isfinite(first)
    at_risk = np.where(happened, first, t_end)[free & (ok | happened)] - start
    hours = float(at_risk.sum()) / 3600.0
    events = int(happened.sum())
    alpha = 0.05
    low = stats.chi2.ppf(alpha / 2, 2 * events) / (2 * hours) if events else 0.0
    high = stats.chi2.ppf(1 - alpha / 2, 2 * events + 2) / (2 * hours)
    return events / hours, low, high, events, hours


def survival_rates(table, start: float, horizons) -> list[tuple[float, float]]:
    """(P(first contact within t after ``start`` | free at start), -ln(1 - P) / t per hour) for t
    in ``horizons`` (s): the issue's reading of a window probability; equal rates mean a
    constant hazard."""
    first = table["first_contact_time"].to_numpy(dtype=float)
    free = ~(first < start)
    since = first[free] - start
    out = []
    for t in horizons:
        p = float(np.mean(since <= t))
        out.append((p, -math.log(max(1.0 - p, 1e-12)) / t * 3600.0))
    return out


def study_rate(params, name: str, members: int, t_end: float, sub_windows: int = 12,
               retire_at: str = "never") -> tuple[str, float]:
    """The study's way: ``t_end`` s runs, ``sub_windows`` sub-windows, burn-in auto; (text, rate)."""
    table, wall = _run(params, name, members, t_end, min(20.0, t_end / 2), sub_windows, retire_at=retire_at)
    table["group"] = "envelope"
    rates, _, _ = scenario_rates(_Study(t_end, sub_windows, retire_at), table, 0.95)
    contact = next(r for r in rates if r["event"] == "contact")
    if not contact["stationary"]:
        return f"not stationary ({wall:.0f} s)", math.nan
    return (f"{contact['rate_per_hour']:.3g} [{contact['ci_low']:.3g}, {contact['ci_high']:.3g}] "
            f"from {contact['burn_in_s']:.0f} s ({wall:.0f} s)"), contact["rate_per_hour"]


def members_for_precision(params, t_end: float, start: float, batch: int, limit: int, relative: float = 0.2):
    """Run batches of ``t_end`` s members until the onset rate after ``start`` has a relative
    half-width of at most ``relative``; (members, member-hours simulated, wall s, rate, low, high)."""
    tables, wall, members = [], 0.0, 0
    while members < limit:
        table, seconds = _run(params, f"precision-{t_end:g}-{members}", batch, t_end, 20.0, 1, seed=23)
        tables.append(table)
        wall += seconds
        members += batch
        rate, low, high, events, _ = reference_rate(pd.concat(tables), start, t_end)
        if events and (high - low) / 2 <= relative * rate:
            break
    return members, members * t_end / 3600.0, wall, rate, low, high


def main(members: int = 2048, cost: bool = False) -> None:
    base = load_params("configs/bha.yaml")
    horizons = (40.0, 100.0, 200.0, 400.0, 580.0)
    print("onset rate of wall contact per hour [95 %]")
    for label, rpm, overrides in [(f"{rpm:g} rpm", rpm, {}) for rpm in SPEEDS] + [CANDIDATE]:
        params = with_overrides(base, {"operation.rpm": rpm, **overrides}, source="rate reference")
        review_text, _ = study_rate(params, f"review-{rpm:g}", members // 4, 600.0, 12, retire_at="contact")
        former_text, _ = study_rate(params, f"former-{rpm:g}", members // 2, 120.0, 6)
        long, long_wall = _run(params, f"long-{rpm:g}", members // 4, 600.0, 20.0, 1)
        rate, low, high, events, hours = reference_rate(long, 120.0, 600.0)
        longer, longer_wall = _run(params, f"longer-{rpm:g}", members // 4, 1200.0, 20.0, 1, seed=25)
        rate2, low2, high2, events2, hours2 = reference_rate(longer, 300.0, 1200.0)
        survival = survival_rates(longer, 20.0, horizons)
        print(f"{label}: study (600 s, 12 sub-windows, rates_only, as configs/design-review.yaml): {review_text}; "
              f"former (120 s, 6 sub-windows): {former_text}; reference 600 s runs after 120 s: {rate:.3g} "
              f"[{low:.3g}, {high:.3g}] ({events} onsets, {hours:.1f} member-hours, {long_wall:.0f} s); "
              f"reference 1200 s runs after 300 s: {rate2:.3g} [{low2:.3g}, {high2:.3g}] ({events2} onsets, "
              f"{hours2:.1f} member-hours, {longer_wall:.0f} s)", flush=True)
        print("   P(first contact within t of the start-up), -ln(1 - P)/t per hour (1200 s runs): "
              + "; ".join(f"t = {t:g} s: {p:.2f}, {r:.3g}" for t, (p, r) in zip(horizons, survival)), flush=True)
    if not cost:
        return

    print("\ncost at 45 rpm: members until the onset rate's 95 % interval is within +-20 %")
    params = with_overrides(base, {"operation.rpm": 45.0}, source="rate reference")
    for t_end, start, batch in ((600.0, 120.0, 64), (300.0, 100.0, 128)):
        n, member_hours, wall, rate, low, high = members_for_precision(params, t_end, start, batch, 32768)
        print(f"  runs of {t_end:4g} s, rate after {start:g} s: {n} members, {member_hours:.1f} member-hours simulated, "
              f"wall {wall:.1f} s, rate {rate:.3g} [{low:.3g}, {high:.3g}] per hour")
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
    arguments = [a for a in sys.argv[1:] if a != "--cost"]
    main(int(arguments[0]) if arguments else 2048, cost="--cost" in sys.argv[1:])
