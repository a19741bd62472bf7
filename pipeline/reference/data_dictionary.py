"""The data dictionary: every table the pipeline writes, every column in it, its unit and meaning.

What it is for: one place that says what a column of ``data/<study>/`` holds, so that the data
documentation is generated, never written by hand (``python -m pipeline.reference.data_docs > docs/data.md``
regenerates ``docs/data.md``), and the store can put each column's unit into the Parquet field
metadata. It is long because it is the whole vocabulary, 35 tables and some 330 column names, in
one file that both the documentation and the store read. Pure data and two lookups (:func:`column`,
:func:`unit`); nothing is read or computed at import beyond assembling the dicts below. The results'
quantities and sub-window families come from :mod:`pipeline.reference.quantities`, the BHA keys from
``pipeline.model.params.config_keys()``; only their meanings are written here, and the module
refuses a key without a meaning or a meaning without a key.

- :data:`TABLES`: table name -> :class:`Table` (what one row is, what the table answers, its
  columns in file order). Where a table lives: ``design`` is ``data/<study>/design.parquet``,
  ``results`` ``data/<study>/results/part-*.parquet``, ``trajectories``
  ``data/<study>/trajectories/trajectories-*.parquet``, every other one
  ``data/<study>/analysis/<name>.parquet``, written only by the studies that produce it.
- :data:`COLUMNS`: column name -> :class:`Column`, the meaning the name has everywhere.
- :data:`TABLE_COLUMNS`: (table, column) -> :class:`Column`, only where a name means something
  else in that table (``ci_low`` is a Wilson bound in ``probabilities``, a rate in ``rates``).

Units: stored values are SI (m, not mm; N, not kN; s) or the unit a BHA key names (rpm, Hz,
deg). ``"1"`` marks a dimensionless number (a probability, share, ratio, Sobol index, c.o.v., a
count of events, impacts or levels), ``""`` text, identifiers, booleans and counts of members,
pairs or realizations, and :data:`BY_ROW` a number whose unit depends on the row (a quantile of
the row's ``quantity``, the value of the row's swept ``parameter``): its meaning names the column
that decides it.

The definitions follow the code that builds each table (``pipeline/analysis/*.py``,
``pipeline/study/sampling.py``, ``pipeline/model/solver.py``) and ``docs/model.md`` sections 7-11.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..model.params import MEDIUM_PRESETS, config_keys
from . import quantities


@dataclass(frozen=True)
class Column:
    unit: str  # SI unit as text ("m", "1/h", "rpm", ...); "1" dimensionless; "" text, ids, booleans, member counts
    meaning: str  # one short sentence, plain words, units not repeated


@dataclass(frozen=True)
class Table:
    row: str  # what one row is, e.g. "scenario x event"
    meaning: str  # one or two sentences: what the table answers
    columns: tuple[str, ...]  # every column of the table, in the order the files have them


#: The unit of a column whose unit depends on the row; its meaning says which column decides it.
BY_ROW = "by row"

#: Sub-window columns ``swNN_<family>`` described for NN = 00 .. SUB_WINDOWS - 1: the most any
#: study's t_end has (``simulation.sub_windows``; a study's rate members have more, up to their longest
#: horizon, 64 in the design review). :func:`column` also
#: answers for a higher NN, which a study with more sub-windows writes.
SUB_WINDOWS = 12


def _merge(*parts: dict) -> dict:
    """One dict of several, refusing a key given twice (a name has one meaning in COLUMNS)."""
    out: dict = {}
    for part in parts:
        twice = sorted(set(out) & set(part))
        if twice:
            raise ValueError(f"data dictionary: columns described twice: {twice}")
        out.update(part)
    return out


# --------------------------------------------------------------------------------------------
# Identity of a scenario (pipeline.analysis.identity adds these columns to the analysis tables)
# --------------------------------------------------------------------------------------------
#: The identity columns every analysis table that names a scenario gets, in the order they follow
#: ``scenario`` (:mod:`pipeline.analysis.identity` adds them).
IDENTITY_COLUMNS = ("candidate", "case", "rpm", "weight_on_bit", "medium", "window_s")

#: Tables that count their own window (rates start at each scenario's own burn-in): they get
#: every identity column but ``window_s``.
OWN_WINDOW_TABLES = frozenset({"rates", "stationary_shares", "rate_survival", "rate_comparison", "verdicts"})

_IDENTITY = {
    "scenario": Column("", "The scenario's name ('<candidate>/<case>' for a candidate's case; 'sensitivity' for "
                           "the Sobol design)."),
    "candidate": Column("", "The candidate design ('' in a study without candidates)."),
    "case": Column("", "The case: the scenario's name without its candidate prefix ('envelope' for a point of the "
                       "envelope's rpm lattice, 'sensitivity' for the Sobol design)."),
    "rpm": Column("rpm", "Rotation speed of the scenario's members (operation.rpm; NaN where the Sobol design "
                         "varies it)."),
    "weight_on_bit": Column("N", "Weight on bit of the scenario's members (operation.weight_on_bit; NaN where the "
                                 "Sobol design varies it)."),
    "medium": Column("", "Circulation medium: air, or mud (its preset sets "
                         + " and ".join(f"{key} {value:g}" for key, value in MEDIUM_PRESETS["mud"].items()) + ")."),
    "window_s": Column("s", "Length T - t_burn of the analysis window after the burn-in, the window the window "
                            "probabilities count in."),
    "event": Column("", "The event: contact, contact_after_burn_in, backward_whirl, backward_whirl_in_contact or "
                        "rolling (pipeline.reference.vocabulary.EVENTS)."),
    "quantity": Column("", "The per-realization quantity the row is about (a results column)."),
    "baseline": Column("", "The baseline design the candidate is compared with (candidates.baseline)."),
    "law": Column("", "Restoring law of the stabilizers: bending (k = K_b) or paper (eq. 13 literally)."),
}

# --------------------------------------------------------------------------------------------
# The design (data/<study>/design.parquet) and what results and trajectories add to it
# --------------------------------------------------------------------------------------------
_DESIGN = {
    "realization": Column("", "The member's number in the study's design (0, 1, ...): its identity in every file."),
    "kind": Column("", "What drew the row: scenario, sensitivity (the Sobol design), envelope (a point of the "
                       "envelope's rpm lattice) or rate (a case's rate member)."),
    "group": Column("", "The sweep, grid or audit that generated the scenario ('' for a named case; "
                        "'sensitivity', 'envelope', 'rates' for a case's rate members)."),
    "sample_index": Column("", "The Sobol design point (-1 for scenario rows)."),
    "replicate": Column("", "The member's replicate number in its scenario or Sobol point; replicate k of every "
                            "candidate sees the same collision sequence."),
    "seed": Column("", "The realization's seed (64-bit unsigned): numpy.random.default_rng(seed) draws its "
                       "collision sequence."),
    "dt": Column("s", "Time step of the integration (the step within reach of the wall with adaptive stepping)."),
    "stepping": Column("", "How the steps are chosen: adaptive or fixed."),
    "record": Column("", "Whether the member's trajectory is recorded under trajectories/."),
    "sequence": Column("", "The sequential unit of the row ('' when every replicate runs; precision/<scenario>, "
                           "rates/<scenario> or envelope/<candidate>/wob=<N>, which run only as far as their rule "
                           "asks)."),
    "design_hash": Column("", "Digest of the design rows, simulation settings and base BHA the part was computed "
                              "from."),
}

#: The BHA keys in schema order (``pipeline.model.params.config_keys()``).
BHA_KEYS = tuple(config_keys())


def described_keys(keys, meanings: dict) -> dict:
    """``meanings`` in the order of ``keys``; ValueError for a key without a meaning or a meaning
    without a key (the BHA schema and this dictionary must name the same keys)."""
    without_meaning = [key for key in keys if key not in meanings]
    without_key = [key for key in meanings if key not in keys]
    if without_meaning or without_key:
        raise ValueError(f"data dictionary: BHA keys without a meaning: {without_meaning}; "
                         f"meanings of no BHA key: {without_key}")
    return {key: meanings[key] for key in keys}


_BHA_MEANINGS = {
    "collar.youngs_modulus": Column("Pa", "Young's modulus E of the collar."),
    "collar.density": Column("kg/m^3", "Density rho_a of the collar steel."),
    "collar.length": Column("m", "Span L of the collar between the two stabilizers."),
    "collar.outer_diameter": Column("m", "Outer diameter D_o of the collar."),
    "collar.inner_diameter": Column("m", "Inner diameter D_i of the collar."),
    "collar.eccentricity": Column("m", "Offset e of the collar's mass centre from its axis."),
    "stabilizer.diameter": Column("m", "Gauge diameter D_s of the stabilizers."),
    "borehole.diameter": Column("m", "Diameter D_h of the borehole."),
    "operation.weight_on_bit": Column("N", "Weight on bit P: the axial force in the span."),
    "operation.rpm": Column("rpm", "Rotation speed Omega of the string."),
    "fluid.density": Column("kg/m^3", "Density rho_c of the circulation medium (air 50, mud 1500)."),
    "fluid.drag_coefficient": Column("1", "Fluid damping (drag) coefficient C_d of Table 2, eqs. 26-27."),
    "contact.hertz_coefficient": Column("N/m^1.5", "Hertz contact coefficient k_h of eq. 22."),
    "contact.friction_coefficient": Column("1", "Coulomb friction coefficient mu_h between collar and wall, eq. 23."),
    "contact.friction_angle_deg": Column("deg", "Friction angle beta between stabilizer and wall, eqs. 18-19."),
    "excitation.collision_frequency": Column("Hz", "Collision frequency f: the contact phase angle is redrawn "
                                                   "every 1/f seconds."),
    "model.restoring_law": Column("", "Restoring law: bending (k = K_b) or paper (eq. 13 literally)."),
    "initial.x": Column("m", "Initial x of the collar centre."),
    "initial.y": Column("m", "Initial y of the collar centre."),
    "initial.vx": Column("m/s", "Initial x velocity of the collar centre."),
    "initial.vy": Column("m/s", "Initial y velocity of the collar centre."),
}
_BHA = described_keys(BHA_KEYS, _BHA_MEANINGS)

#: The per-realization quantities (:mod:`pipeline.reference.quantities`), in results order.
_QUANTITIES = {entry.name: Column(entry.unit, entry.meaning) for entry in quantities.QUANTITIES}

#: The kernel's sub-window families ``swNN_<family>`` (:mod:`pipeline.reference.quantities`).
_FAMILIES = {family.name: family for family in quantities.SUB_WINDOW_FAMILIES}


def _sub_window_name(k: int, family: str) -> str:
    return f"sw{k:02d}_{family}"


def _sub_window_entry(k: int, family: str) -> Column:
    entry = _FAMILIES[family]
    return Column(entry.unit, entry.meaning.format(k=k))


_SUB_WINDOW_COLUMNS = tuple(_sub_window_name(k, family) for k in range(SUB_WINDOWS) for family in _FAMILIES)
_SUB_WINDOWS = {_sub_window_name(k, family): _sub_window_entry(k, family)
                for k in range(SUB_WINDOWS) for family in _FAMILIES}

_TRAJECTORY = {
    "t": Column("s", "Time since the start of the run, t = 0."),
    "x": Column("m", "x of the collar centre."),
    "y": Column("m", "y of the collar centre."),
    "vx": Column("m/s", "x velocity of the collar centre."),
    "vy": Column("m/s", "y velocity of the collar centre."),
    "r": Column("m", "Radial displacement |(x, y)| of the collar centre."),
    "theta": Column("rad", "Whirl angle of the collar centre, unwrapped."),
    "whirl_speed": Column("rad/s", "Whirl rate (vx y - vy x) / r^2."),
    "phi": Column("rad", "Stabilizer contact phase angle in force during the step that ends at t."),
}

# --------------------------------------------------------------------------------------------
# Analysis tables: columns shared by several, then table by table
# --------------------------------------------------------------------------------------------
_PROBABILITY = {
    "successes": Column("", "Members counted in which the event happened."),
    "trials": Column("", "Members counted: the ok ones, and for the contact events the penetration failures whose "
                         "window holds the failure."),
    "estimate": Column("1", "The event's probability, successes / trials (NaN without trials)."),
    "ci_low": Column("1", "Lower bound of the probability's Wilson score interval at analysis.confidence."),
    "ci_high": Column("1", "Upper bound of the probability's Wilson score interval at analysis.confidence."),
    "half_width": Column("1", "Half the interval's width, (ci_high - ci_low) / 2."),
    "meets_target": Column("", "Whether the row's precision meets its target."),
    "n_failed": Column("", "Failed members of the scenario (status other than ok)."),
    "failures_counted": Column("", "Failed members the row counts (penetration failures, as contacts)."),
    "confidence": Column("1", "Confidence level of the intervals."),
    "sample_size": Column("", "Members the row rests on: the scenario's first sample_size members by replicate, any "
                              "status."),
    "n": Column("", "Finite values of ok members the row rests on."),
    "mean": Column(BY_ROW, "Mean over those values, in the unit of the row's quantity."),
    "q05": Column(BY_ROW, "5 % quantile over those values, in the unit of the row's quantity."),
    "q25": Column(BY_ROW, "25 % quantile over those values, in the unit of the row's quantity."),
    "q50": Column(BY_ROW, "Median over those values, in the unit of the row's quantity."),
    "q75": Column(BY_ROW, "75 % quantile over those values, in the unit of the row's quantity."),
    "q95": Column(BY_ROW, "95 % quantile over those values, in the unit of the row's quantity."),
    "n_members": Column("", "Ok members the curve rests on."),
    "probability": Column("1", "The subset-simulation estimate of P(event): the mean of its repeats."),
    "ok": Column("", "Members with status ok."),
    "non_finite": Column("", "Members whose state diverged (NaN or infinite)."),
    "penetration": Column("", "Members that went deeper than simulation.max_penetration into the wall."),
    "failed_fraction": Column("1", "Share of the members that failed, (n - ok) / n."),
}

_SOBOL = {
    "parameter": Column("", "The BHA key (dotted name) a sweep or grid varies ('' for a named case)."),
    "S1": Column("1", "First-order Sobol index of the parameter for E[quantity | parameters] (SALib, on replicate "
                      "means)."),
    "S1_conf": Column("1", "Half-width of S1's bootstrap interval (SALib, analysis.bootstrap resamples)."),
    "ST": Column("1", "Total Sobol index of the parameter for E[quantity | parameters] (SALib, on replicate means)."),
    "ST_conf": Column("1", "Half-width of ST's bootstrap interval (SALib, analysis.bootstrap resamples)."),
    "aleatory_share": Column("1", "Share of Var(quantity) due to the collision sequence alone, E[Var(Y | X)] / "
                                  "Var(Y), clipped to [0, 1]."),
    "n_base": Column("", "Base points N of the Sobol design (N (D + 2) design points)."),
}

_SCENARIOS = {
    "role": Column("", "The part of the paper a sweep or grid reproduces (pipeline.reference.paper.Role; '' for a named "
                       "case)."),
    "value": Column(BY_ROW, "Value of the swept key parameter at this scenario, in that key's unit (NaN for a named "
                            "case)."),
    "parameter2": Column("", "The second key of a grid ('' otherwise)."),
    "value2": Column(BY_ROW, "Value of parameter2 at this scenario, in that key's unit (NaN outside a grid)."),
    "seed_name": Column("", "The name the scenario's seeds derive from: scenarios that share it see the same "
                            "collision sequences."),
    "replicates": Column("", "Members the design draws for the scenario (M)."),
    "shown": Column("", "Whether the report's per-scenario sections show the scenario."),
}

_SETTINGS = {
    "study": Column("", "The study's name (data/<study>/)."),
    "t_end": Column("s", "The horizon T of every run."),
    "burn_in": Column("s", "Start t_burn of the analysis window of the *_after_burn_in columns, as the kernel used "
                           "it (each rate's own start is rates.burn_in_s)."),
    "burn_in_is_default": Column("", "Meant to say that the default window start min(20 s, T/2) applies; it tests "
                                     "simulation.burn_in is None, which the schema never gives, so it is false."),
    "max_step": Column("s", "Longest adaptive step off the wall (simulation.max_step)."),
    "target_half_width": Column("1", "Target half-width of a probability's interval (analysis.target_half_width)."),
    "max_failed_fraction": Column("1", "Largest acceptable share of failed members per scenario "
                                       "(analysis.max_failed_fraction)."),
    "collar_clearance": Column("m", "Radial clearance c_0 = (D_h - D_o) / 2 of the collar: r > c_0 is wall "
                                    "contact."),
}

_RATES = {
    "members": Column("", "Members still free of the event at the burn-in (all ok members for 'impact')."),
    "events": Column("1", "Onsets after the burn-in (impacts, for 'impact')."),
    "exposure_hours": Column("h", "Member-hours observed after the burn-in (at risk, for a first event)."),
    "rate_per_hour": Column("1/h", "Onset rate after the burn-in, events / exposure_hours (impacts per member-hour "
                                   "for 'impact'); NaN when not stationary by t_end."),
    "mean_time_to_event_hours": Column("h", "Mean time to the onset, 1 / rate_per_hour."),
    "exposure": Column("h", "Hours of drilling P(event within the exposure) is for (operation.exposure)."),
    "p_exposure": Column("1", "P(event within the exposure) = 1 - exp(-rate x exposure); NaN for impacts and "
                              "rates that are not stationary."),
    "p_exposure_low": Column("1", "P(event within the exposure) at the rate's lower bound."),
    "p_exposure_high": Column("1", "P(event within the exposure) at the rate's upper bound."),
    "burn_in_s": Column("s", "Start of the stationary part the row counts from (a sub-window boundary)."),
    "t_end_s": Column("s", "The horizon T."),
    "sub_windows_tested": Column("1", "Sub-windows after the burn-in that the stationarity check compared."),
    "p_stationary": Column("1", "p-value of the stationarity check after the burn-in."),
    "stationary": Column("", "Whether no check rejected a constant rate after the burn-in at 5 %."),
    "note": Column("", "Why a number is missing, and what to do ('' when there is nothing to say)."),
    "share": Column("", "Which time share: contact_time_share (on the wall) or backward_whirl_time_share (in "
                        "sustained backward whirl)."),
    "survival": Column("1", "Kaplan-Meier survival of the onset after the burn-in: the share of the members free "
                            "of it there that are still free at t."),
    "fitted": Column("1", "The constant-hazard curve exp(-rate (t - burn_in_s)) of the scenario's rate (NaN "
                          "without a rate)."),
    "survival_low": Column("1", "Lower end of the pointwise interval of survival at analysis.confidence "
                                "(Greenwood's variance on the log-log scale, scipy.stats.ecdf)."),
    "survival_high": Column("1", "Upper end of the pointwise interval of survival at analysis.confidence."),
}

_COMPARISON = {
    "rate_candidate": Column("1/h", "The candidate's onset rate (rates.rate_per_hour)."),
    "rate_baseline": Column("1/h", "The baseline's onset rate (rates.rate_per_hour)."),
    "ratio": Column("1", "Rate ratio, candidate over baseline."),
    "events_candidate": Column("1", "The candidate's onsets after its burn-in."),
    "events_baseline": Column("1", "The baseline's onsets after its burn-in."),
    "verdict": Column("", "safer (the whole interval below 0), riskier (above 0), indistinguishable (it holds 0) or "
                          "unknown (a bound is NaN)."),
    "p_candidate": Column("1", "The candidate's share of the complete pairs with the event."),
    "p_baseline": Column("1", "The baseline's share of the complete pairs with the event."),
    "difference": Column("1", "Candidate minus baseline: p_candidate - p_baseline."),
    "independent_ci_low": Column("1", "Lower bound for two independent samples of the same sizes (Newcombe method "
                                      "10 with phi = 0): what the pairing gains."),
    "independent_ci_high": Column("1", "Upper bound for two independent samples of the same sizes (Newcombe method "
                                       "10 with phi = 0)."),
    "n_pairs": Column("", "Replicate pairs compared (both outcomes known; for medians, both members ok)."),
    "discordant_candidate_only": Column("", "Pairs with the event in the candidate only."),
    "discordant_baseline_only": Column("", "Pairs with the event in the baseline only."),
    "median_candidate": Column(BY_ROW, "The candidate's median of the quantity over the pairs, in its unit."),
    "median_baseline": Column(BY_ROW, "The baseline's median of the quantity over the pairs, in its unit."),
}

_PRECISION = {
    "half_width_target": Column("1", "Target Wilson half-width of the listed events (NaN without one)."),
    "max_replicates": Column("", "Most replicates the rule may run (scenarios.precision.max_replicates)."),
    "look": Column("", "1-based position of the stopping look in the schedule batch, 2 batch, ..., max_replicates."),
    "stopped": Column("", "Why the half-width rule stopped: 'half-width met' or 'maximum reached (missed: ...)' ('' "
                          "without the rule)."),
    "achieved_half_width": Column("1", "Largest Wilson half-width of the listed events at the stop."),
    "rate_events": Column("", "The onset events whose rates the relative rule watched, comma-separated ('' without "
                              "the rule)."),
    "relative_half_width_target": Column("1", "Target half-width of a rate's exact interval over the rate (NaN "
                                              "without one)."),
    "achieved_relative_half_width": Column("1", "Largest relative half-width of the listed rates at the stop (inf "
                                                "for a rate of 0)."),
    "rate_stopped": Column("", "Why the relative rule stopped: 'relative half-width met', 'not stationary by t_end "
                               "...' or 'maximum reached ...' ('' without the rule)."),
}

_ENVELOPE = {
    "target_per_hour": Column("1/h", "The envelope's target: the largest acceptable onset rate."),
    "target_probability": Column("1", "A probability target's largest acceptable P(event), in place of "
                                      "target_per_hour."),
    "p_hat": Column("1", "Share of the trials with the event, successes / trials."),
    "classification": Column("", "safe (upper bound at or below the target), unsafe (lower bound above it) or not "
                                 "stationary; undecided at max_replicates, by the estimate."),
    "basis": Column("", "What decided the classification: interval, estimate at max, not stationary by t_end or "
                        "every member before the burn-in."),
    "rpm_from": Column("rpm", "First lattice speed of the interval or band."),
    "rpm_to": Column("rpm", "Last lattice speed of the interval or band."),
    "bound_below": Column("rpm", "The lattice speed just below it, outside it (NaN at the lattice's end)."),
    "bound_above": Column("rpm", "The lattice speed just above it, outside it (NaN at the lattice's end)."),
    "open_below": Column("", "Whether it starts at the lattice's lowest speed, so it may extend below."),
    "open_above": Column("", "Whether it ends at the lattice's highest speed, so it may extend above."),
    "certain": Column("", "Whether every speed of it is decided by its interval, none merely uncertain (always true "
                          "for a safe interval)."),
    "rpm_estimate": Column("rpm", "Largest grid speed such that it and every lower one have P(contact after burn-in) "
                                  "<= target by the estimate."),
    "rpm_conservative": Column("rpm", "The same limit by the Wilson upper bound."),
    "rpm_optimistic": Column("rpm", "The same limit by the Wilson lower bound."),
    "rpm_limit": Column("rpm", "Bisection: the largest lattice speed classified safe below the first one classified "
                               "unsafe."),
    "rpm_low": Column("rpm", "Bisection: the largest evaluated speed confidently safe (Wilson upper bound <= "
                             "target); NaN if none."),
    "rpm_high": Column("rpm", "Bisection: the smallest evaluated speed confidently unsafe (Wilson lower bound > "
                              "target); NaN if none."),
    "realizations": Column("", "Bisection: the replicates its decisions used."),
    "target": Column("1", "The precision aimed for: analysis.target_half_width, or a rare event's target_cov."),
}

_TARGETS_AND_TEXT = {
    "needed_size": Column("", "Size that would meet the target by the 1/sqrt(n) law (the current size when met; NaN "
                              "when undefined)."),
    "statement": Column("", "The judgement in one sentence."),
    "level": Column("", "finding; note (said first: what a run of this size can and cannot tell); or warning "
                        "where a number is not to be trusted as it stands."),
    "text": Column("", "The sentence, as the report's Conclusions box shows it."),
    "claim_id": Column("", "The claim's identifier (pipeline.reference.paper)."),
    "section": Column("", "Where the paper makes the claim (section, figure)."),
    "measured": Column("", "The project's figures for the claim, with intervals, in display units (mm, kN, rpm)."),
    "low": Column(BY_ROW, "Lower bound of the crossing's bootstrap percentile interval (refits to resampled counts) "
                          "in the unit of parameter; NaN where unbounded."),
    "high": Column(BY_ROW, "Upper bound of the crossing's bootstrap percentile interval in the unit of parameter; "
                           "NaN where unbounded."),
    "paper_value": Column(BY_ROW, "The paper's critical value (Figs. 10-11) in the unit of parameter; NaN where it "
                                  "gives none."),
    "change": Column(BY_ROW, "value minus the value at the case's finest fixed dt, in value's unit."),
    "converged": Column("", "Probability: |change| <= max(0.02, its Wilson half-width); median: |change| <= 1 % of "
                            "the finest value."),
}


def _point_statistics() -> dict:
    """The point_summary columns (pipeline/analysis/summary.py): quantiles with a median interval."""
    out = {}
    words = {"x_max": ("m", "largest |x|"), "y_max": ("m", "largest |y|"), "r_max": ("m", "largest displacement r"),
             "v_max": ("m/s", "largest lateral speed")}
    for name, (unit_text, label) in words.items():
        out[f"{name}_q05"] = Column(unit_text, f"5 % quantile of the ok members' {label} ({name}).")
        out[f"{name}_q50"] = Column(unit_text, f"Median of the ok members' {label} ({name}).")
        out[f"{name}_q50_low"] = Column(unit_text, f"Lower bound of the median's distribution-free (order-statistic) "
                                                   f"interval, {name}.")
        out[f"{name}_q50_high"] = Column(unit_text, f"Upper bound of the median's distribution-free interval, {name}.")
        out[f"{name}_q95"] = Column(unit_text, f"95 % quantile of the ok members' {label} ({name}).")
    out["v_max_max"] = Column("m/s", "Largest lateral speed of any ok member.")
    for name, label in (("mean_whirl_speed", "the ok members' mean_whirl_speed"),
                        ("backward_whirl_speed", "mean_whirl_speed of the members with backward whirl in contact")):
        out[f"{name}_q50"] = Column("rad/s", f"Median of {label}.")
        out[f"{name}_q50_low"] = Column("rad/s", f"Lower bound of the median's distribution-free interval, {name}.")
        out[f"{name}_q50_high"] = Column("rad/s", f"Upper bound of the median's distribution-free interval, {name}.")
    out["n_backward_whirl_in_contact"] = Column("", "Members with backward whirl in contact, that "
                                                    "backward_whirl_speed_q50 rests on.")
    return out


_POINTS = _point_statistics()

_RARE = {
    "method": Column("", "The rare-event method: subset (subset simulation, Au and Beck 2001)."),
    "p0": Column("1", "Level probability p0 of subset simulation."),
    "samples_per_level": Column("", "Samples N per level of one repeat."),
    "cov": Column("1", "The estimate's c.o.v.: the larger of within_cov and repeat_cov."),
    "within_cov": Column("1", "C.o.v. from the repeats' own (within-run) c.o.v., sqrt(sum (delta_k p_k)^2) / (R p)."),
    "repeat_cov": Column("1", "C.o.v. from the repeats' spread, s / (sqrt(R) p)."),
    "repeat_spread": Column("1", "C.o.v. of one repeat, s / p, to set beside the c.o.v. each repeat reported."),
    "cov_source": Column("", "Which c.o.v. cov is: repeats or within-run."),
    "repeats": Column("", "Independent repeats R of the estimator."),
    "repeat_min": Column("1", "Smallest estimate of one repeat."),
    "repeat_max": Column("1", "Largest estimate of one repeat."),
    "target_cov": Column("1", "The c.o.v. the estimate must reach (rare_event.target_cov)."),
    "levels": Column("1", "Levels of the deepest repeat."),
    "evaluations": Column("", "Limit-state evaluations (realizations) of all repeats."),
    "evaluations_per_repeat": Column("", "Limit-state evaluations per repeat, on average."),
    "reached": Column("", "Whether every repeat reached the event (otherwise the estimate is a bound)."),
    "bias_note": Column("", "The estimator's bias, in words."),
    "plain_successes": Column("", "The scenario's plain members with the event."),
    "plain_trials": Column("", "The scenario's plain members counted."),
    "plain_probability": Column("1", "The plain Monte Carlo share with the event."),
    "plain_ci_low": Column("1", "Lower bound of the plain share's Wilson interval at analysis.confidence."),
    "plain_ci_high": Column("1", "Upper bound of the plain share's Wilson interval at analysis.confidence."),
    "plain_needed_for_same_cov": Column("", "Plain realizations the same c.o.v. would need, (1 - p) / (p cov^2)."),
    "realizations_ratio": Column("1", "plain_needed_for_same_cov over evaluations (NaN when not reached)."),
    "ideal_realizations_ratio": Column("1", "The same ratio for ideal subset simulation (independent conditional "
                                            "samples): the bound no tuning of the chains can pass."),
    "levels_checked": Column("1", "Levels of all repeats checked against the plain sample."),
    "levels_disagreeing": Column("1", "Checked levels whose interval misses the plain one."),
    "flagged": Column("", "Whether a level disagrees: the estimate is no answer and stays out of the headline."),
    "check_note": Column("", "The level check, in words."),
    "repeat": Column("", "The repeat's number k."),
    "threshold": Column("m", "Threshold b_j on the margin to the wall (c_0 - r_max, or c_0 - r_max_after_burn_in); 0 "
                             "for the last level of a run that reached the event."),
    "conditional_probability": Column("1", "P_j, the estimate of P(margin <= b_j | margin <= b_(j-1))."),
    "acceptance_rate": Column("1", "Share of the level's proposals accepted (NaN for level 0, plain sampling)."),
    "n_samples": Column("", "Samples N of the level, seeds included."),
    "gamma": Column("1", "Chain correlation factor gamma_j of Au and Beck (2001, eq. 29); 0 for level 0."),
    "proposal_spread": Column("1", "sigma of the level's proposal z' = sqrt(1 - sigma^2) z + sigma xi in standard "
                                   "normal space (NaN for level 0)."),
    "delta": Column("1", "The level's own c.o.v. delta_j."),
    "level_ci_low": Column("1", "Lower bound of the level's lognormal interval from its cumulative c.o.v., at the "
                                "Bonferroni-corrected level."),
    "level_ci_high": Column("1", "Upper bound of the level's lognormal interval, at the Bonferroni-corrected level."),
    "plain_below": Column("", "Plain members whose margin is at or below the threshold."),
    "checkable": Column("", "Whether at least 10 plain members lie below the threshold, so the level is checked."),
    "agrees": Column("", "Whether the level's and the plain share's intervals overlap (None where not checkable)."),
}

_NEW = {
    "rate_low": Column("1/h", "Lower bound of the rate's exact Poisson interval (rates.ci_low)."),
    "rate_high": Column("1/h", "Upper bound of the rate's exact Poisson interval (rates.ci_high)."),
    "ratio_low": Column("1", "Lower bound of the rate ratio's exact conditional binomial interval "
                             "(rate_comparison.ci_low); NaN on the baseline's rows."),
    "ratio_high": Column("1", "Upper bound of the rate ratio's exact conditional binomial interval "
                              "(rate_comparison.ci_high); NaN on the baseline's rows."),
    "criterion": Column("", "The results column the member is worst by: peak_contact_force_after_burn_in or "
                            "contact_time_fraction_after_burn_in."),
    "command": Column("", "The command that replays the member exactly: bha trajectory --study FILE --realization N."),
}

#: Every column name, with the meaning it has wherever :data:`TABLE_COLUMNS` does not say otherwise.
COLUMNS: dict[str, Column] = _merge(_IDENTITY, _DESIGN, _BHA, _QUANTITIES, _SUB_WINDOWS, _TRAJECTORY, _PROBABILITY,
                                    _SOBOL, _SCENARIOS, _SETTINGS, _RATES, _COMPARISON, _PRECISION, _ENVELOPE,
                                    _TARGETS_AND_TEXT, _POINTS, _RARE, _NEW)

# --------------------------------------------------------------------------------------------
# Where a name means something else in one table
# --------------------------------------------------------------------------------------------
_ONSET_EVENT = Column("", "The onset event: contact (wall contact) or backward_whirl (sustained backward whirl).")
_CASE_NOT_SCENARIO = Column("", "The case compared (its name without the candidate prefix, despite the column's "
                                "name).")
_SOBOL_PARAMETER = Column("", "The uncertain parameter of the Sobol design (a dotted BHA key).")
_SOBOL_STATUS = Column("", "ok, constant (the replicate means do not vary: S1 = ST = 0) or 'undefined: <reason>'.")
_SOBOL_REPLICATES = Column("", "Largest number of members (any status) of one design point, R.")
_SOBOL_FAILED = Column("", "Failed members of the Sobol design, left out of the replicate means.")

TABLE_COLUMNS: dict[tuple[str, str], Column] = {
    # settings
    ("settings", "seed"): Column("", "The study seed every realization seed derives from."),
    # failures, points: n counts members
    ("failures", "n"): Column("", "Members of the scenario, any status ('sensitivity': the Sobol design)."),
    ("points", "n"): Column("", "Ok members of the scenario."),
    # first_contact
    ("first_contact", "probability"): Column("1", "Kaplan-Meier estimate of P(first contact <= t) over the ok "
                                                  "members, censored at T."),
    ("first_contact", "ci_low"): Column("1", "Lower bound of the curve's pointwise Greenwood interval (scipy "
                                             "ecdf, 'linear')."),
    ("first_contact", "ci_high"): Column("1", "Upper bound of the curve's pointwise Greenwood interval; 1 where "
                                              "undefined."),
    # convergence
    ("convergence_probability", "n_failed"): Column("", "Members of the first sample_size not counted as trials "
                                                        "(failed)."),
    ("convergence_sobol", "sample_size"): Column("", "Base points N' of the Sobol design the indices were "
                                                     "recomputed on."),
    ("convergence_sobol", "parameter"): _SOBOL_PARAMETER,
    ("convergence_sobol", "status"): _SOBOL_STATUS,
    ("convergence_sobol", "replicates"): _SOBOL_REPLICATES,
    ("convergence_sobol", "n_failed"): _SOBOL_FAILED,
    # sobol
    ("sobol", "parameter"): _SOBOL_PARAMETER,
    ("sobol", "status"): _SOBOL_STATUS,
    ("sobol", "replicates"): _SOBOL_REPLICATES,
    ("sobol", "n_failed"): _SOBOL_FAILED,
    # targets
    ("targets", "kind"): Column("", "What the row judges: probability, sobol or rare_event."),
    ("targets", "parameter"): Column("", "The Sobol parameter ('' for other rows)."),
    ("targets", "estimate"): Column("", "The estimate in words, e.g. 'P(contact_after_burn_in) in air-f1'."),
    ("targets", "value"): Column("1", "The probability or total Sobol index judged."),
    ("targets", "sample_size"): Column("", "The size judged: members per scenario M, base points N, or a rare "
                                           "event's evaluations."),
    ("targets", "half_width"): Column("1", "The precision read: Wilson half-width, ST_conf, or a rare event's "
                                           "c.o.v."),
    # stationary_shares
    ("stationary_shares", "members"): Column("", "Ok members the share averages over."),
    ("stationary_shares", "value"): Column("1", "Mean share of the time after the burn-in over the ok members; "
                                                "NaN when not stationary."),
    ("stationary_shares", "ci_low"): Column("1", "Lower bound of the mean share's Student t interval across "
                                                 "members, at least 0."),
    ("stationary_shares", "ci_high"): Column("1", "Upper bound of the mean share's Student t interval across "
                                                  "members, at most 1."),
    # rates and what is copied from them
    ("rates", "event"): Column("", "contact or backward_whirl (onsets: first-event hazards) or impact (a recurrent "
                                   "rate)."),
    ("rates", "ci_low"): Column("1/h", "Lower bound of the rate: exact Poisson (Garwood) for onsets, Student t "
                                       "across members for impacts."),
    ("rates", "ci_high"): Column("1/h", "Upper bound of the rate: exact Poisson (Garwood) for onsets, Student t "
                                        "across members for impacts."),
    ("rate_survival", "event"): _ONSET_EVENT,
    ("rate_comparison", "event"): _ONSET_EVENT,
    ("rate_comparison", "ci_low"): Column("1", "Lower bound of the ratio's exact conditional binomial interval "
                                               "(conservative on common random numbers)."),
    ("rate_comparison", "ci_high"): Column("1", "Upper bound of the ratio's exact conditional binomial interval."),
    ("rate_comparison", "verdict"): Column("", "safer (interval below 1), riskier (above 1), indistinguishable, or "
                                               "unknown (a rate not stationary, or no time at risk)."),
    ("verdicts", "event"): _ONSET_EVENT,
    ("verdicts", "verdict"): Column("", "safer, riskier, indistinguishable, unknown, or baseline on the baseline's "
                                        "own rows."),
    # comparison, comparison_medians, precision: 'scenario' holds the case
    ("comparison", "scenario"): _CASE_NOT_SCENARIO,
    ("comparison", "ci_low"): Column("1", "Lower bound of Newcombe's paired interval of the difference (method 10, "
                                          "continuity-corrected phi)."),
    ("comparison", "ci_high"): Column("1", "Upper bound of Newcombe's paired interval of the difference."),
    ("comparison_medians", "scenario"): _CASE_NOT_SCENARIO,
    ("comparison_medians", "difference"): Column(BY_ROW, "Candidate minus baseline median, in the quantity's unit."),
    ("comparison_medians", "ci_low"): Column(BY_ROW, "Lower bound of the percentile bootstrap interval of the "
                                                     "median difference (pairs resampled); NaN for too few pairs."),
    ("comparison_medians", "ci_high"): Column(BY_ROW, "Upper bound of the percentile bootstrap interval of the "
                                                      "median difference."),
    ("precision", "scenario"): _CASE_NOT_SCENARIO,
    ("precision", "events"): Column("", "The events whose Wilson half-width the stopping rule watched, "
                                        "comma-separated ('' without the rule)."),
    ("precision", "replicates"): Column("", "Full runs of the case: where the Wilson half-width rule stopped, or "
                                            "scenarios.replicates without it."),
    ("precision", "rate_members"): Column("", "Rate members the case's rates read (they stop at their first sustained "
                                              "backward whirl): where the relative rule stopped."),
    ("precision", "rate_max_members"): Column("", "The most rate members the case may take (its max_replicates)."),
    ("precision", "rate_horizon_s"): Column("s", "The horizon the rate members ran to: simulation.rate_horizon, "
                                                 "doubled while a rate had not settled."),
    ("precision", "rate_path"): Column("", "How the rate members' number and horizon came about: each time a rate "
                                           "read 'not settled' (the hazard, the windows compared, the p-value) and "
                                           "what it got then ('' for the plain looks)."),
    # the envelope of a design review
    ("envelope_curve", "replicates"): Column("", "Members the speed's rate read: its final look, or the members its "
                                                 "edge's refinement gave it."),
    ("envelope_curve", "horizon_s"): Column("s", "The horizon the speed's rate was read at: its late half [T/2, T] "
                                                 "(a rate target's; the members may have run further)."),
    ("envelope_curve", "p_settled"): Column("1", "p-value of the check: the late half's onset rate against the "
                                                 "quarter's before, the exact conditional test."),
    ("envelope_curve", "path"): Column("", "How the speed's members and horizon came about when its rate read 'not "
                                           "settled' ('' for the plain looks)."),
    ("envelope_edges", "weight_on_bit"): Column("N", "The weight on bit of the curve."),
    ("envelope_edges", "event"): Column("", "The onset whose rate crosses the target (contact, backward_whirl)."),
    ("envelope_edges", "side"): Column("", "rising (the rate rises through the target as rpm rises: a safe range "
                                           "ends here) or falling (an unsafe band ends here)."),
    ("envelope_edges", "edge_rpm"): Column("rpm", "The speed where the onset rate crosses the target: the "
                                                  "maximum-likelihood crossing of the log-linear Poisson fit."),
    ("envelope_edges", "edge_low"): Column("rpm", "Lower end of the edge's 95 % profile-likelihood interval (a speed "
                                                  "beyond the fitted ones that bounds it, or the lattice's end)."),
    ("envelope_edges", "edge_high"): Column("rpm", "Upper end of the edge's interval."),
    ("envelope_edges", "open_low"): Column("", "The interval reaches the lattice's low end: the crossing may lie "
                                               "below it."),
    ("envelope_edges", "open_high"): Column("", "The interval reaches the lattice's high end."),
    ("envelope_edges", "below"): Column("rpm", "The speed known on the low side of the target (by its interval) "
                                               "next to the crossing."),
    ("envelope_edges", "above"): Column("rpm", "The speed known on the high side of the target next to the crossing."),
    ("envelope_edges", "points"): Column("", "Speeds fitted."),
    ("envelope_edges", "window"): Column("rpm", "The speeds fitted, comma-separated."),
    ("envelope_edges", "members"): Column("", "Members of the fitted speeds, in all."),
    ("envelope_edges", "events"): Column("", "Onsets in their late halves, in all."),
    ("envelope_edges", "exposure_hours"): Column("h", "Member-hours at risk in their late halves, in all."),
    ("envelope_edges", "horizon_s"): Column("s", "The longest horizon a fitted speed's rate was read at."),
    ("envelope_edges", "slope_per_rpm"): Column("1/rpm", "The fitted slope of the log-rate against rpm."),
    ("envelope_edges", "lack_of_fit_p"): Column("1", "p-value of the straight log-rate against the fitted speeds "
                                                     "(deviance, chi-square with speeds - 2 degrees of freedom); NaN "
                                                     "with two speeds."),
    ("envelope_edges", "basis"): Column("", "log-linear (one line through the fitted speeds) or two points (the line "
                                            "did not fit: the two speeds beside the crossing alone)."),
    ("envelope_edges", "status"): Column("", "resolved (within +-envelope.edge_resolution), budget reached (the "
                                             "speeds beside it hold envelope.edge_max_replicates), bounded (the "
                                             "crossing lies next to a speed with no rate to fit: more members cannot "
                                             "narrow it), open (it reaches the lattice's end) or no fit."),
    ("envelope_edges", "consistent"): Column("", "False where the edge lies above the same candidate's and side's "
                                                 "edge at the next lower weight on bit beyond both intervals: more "
                                                 "weight on bit lowers the stiffness, so an edge can stay or move "
                                                 "down, not up."),
    ("envelope_edges", "note"): Column("", "How far the refinement came, what the edge was read from and which "
                                           "speeds were left out and why."),
    ("envelope_bands", "from_low"): Column("rpm", "Lower end of the interval of the edge the range starts at (NaN at "
                                                  "the lattice's end)."),
    ("envelope_bands", "from_high"): Column("rpm", "Upper end of the interval of the edge the range starts at."),
    ("envelope_bands", "to_low"): Column("rpm", "Lower end of the interval of the edge the range ends at (NaN at "
                                                "the lattice's end)."),
    ("envelope_bands", "to_high"): Column("rpm", "Upper end of the interval of the edge the range ends at."),
    ("envelope_bands", "note"): Column("", "The speeds inside the range that are undecided or not settled, with "
                                           "their rates: the range does not break at them."),
    ("envelope_curve", "ci_low"): Column("1/h", "Lower bound of the rate's exact Poisson interval at the "
                                                "look-corrected level 1 - (1 - confidence) / looks."),
    ("envelope_curve", "ci_high"): Column("1/h", "Upper bound of the rate's exact Poisson interval at the "
                                                 "look-corrected level."),
    ("envelope_curve", "event"): Column("", "The envelope's event: an onset event (contact, backward_whirl) for a "
                                            "rate target, an event of EVENTS for a probability target."),
    ("envelope_bands", "event"): Column("", "The envelope's event: an onset event (contact, backward_whirl) for a "
                                            "rate target, an event of EVENTS for a probability target."),
    ("envelope_bands", "kind"): Column("", "safe (an rpm interval known to stay at or below the target) or unsafe "
                                           "(a band not known to)."),
    ("envelope", "target"): Column("1", "The largest acceptable P(contact after burn-in) (of the envelope's event, "
                                        "for a bisection)."),
    ("envelope", "weight_on_bit"): Column("N", "The weight on bit of the grid row (of the curve, for a bisection)."),
    ("envelope_curve", "weight_on_bit"): Column("N", "The weight on bit of the curve."),
    ("envelope_bands", "weight_on_bit"): Column("N", "The weight on bit of the curve."),
    ("envelope_points", "weight_on_bit"): Column("N", "The weight on bit of the search."),
    ("envelope_curve", "rpm"): Column("rpm", "A speed of the envelope's rpm lattice."),
    ("envelope_points", "rpm"): Column("rpm", "An evaluated speed of the envelope's rpm lattice."),
    ("envelope", "note"): Column("", "Why a limit is NaN, or that a limit is the grid's highest rpm."),
    ("envelope_points", "replicates"): Column("", "Replicates at the speed's final look."),
    ("envelope_points", "low"): Column("1", "Lower bound of p_hat's Wilson interval at the look-corrected level."),
    ("envelope_points", "high"): Column("1", "Upper bound of p_hat's Wilson interval at the look-corrected level."),
    ("envelope_points", "classification"): Column("", "safe or unsafe (by the interval, or by the estimate at "
                                                       "max_replicates)."),
    ("envelope_points", "basis"): Column("", "What decided the classification: interval, estimate at max, or no "
                                             "valid trial."),
    # the paper's tables
    ("crossings", "estimate"): Column(BY_ROW, "Swept value (the unit of parameter: rpm or m) at which a logistic "
                                              "fit of P(contact after burn-in) crosses 0.5."),
    ("crossings", "status"): Column("", "ok, never, always, non-monotone, outside sweep or insufficient."),
    ("crossings", "note"): Column("", "Why a number is missing, or which bootstrap refits were left out."),
    ("crossings", "group"): Column("", "The sweeps of the series, comma-separated."),
    ("claims", "statement"): Column("", "The paper's words."),
    ("claims", "verdict"): Column("", "agrees, disagrees, inconclusive or not testable."),
    ("audit", "case"): Column("", "The audit case: the seed name its time steps share (e.g. audit/base)."),
    ("audit", "quantity"): Column("", "The summary column audited: p_<event> (a probability) or <quantity>_q50 (a "
                                      "median)."),
    ("audit", "value"): Column(BY_ROW, "The quantity at this dt and stepping, in its unit (a probability, or the "
                                       "median's quantity)."),
    ("conclusions", "kind"): Column("", "What the sentence speaks about: headline, rates, envelope, precision, "
                                        "failures, sensitivity, paper, audit or scope."),
    # rare events
    ("rare_events", "ci_low"): Column("1", "Lower bound: the wider of the within-run lognormal interval and the "
                                           "repeats' (Student t) one."),
    ("rare_events", "ci_high"): Column("1", "Upper bound: the wider of the within-run lognormal interval and the "
                                            "repeats' (Student t) one."),
    ("rare_event_repeats", "seed"): Column("", "The repeat's seed, as text (64 bits)."),
    ("rare_event_repeats", "probability"): Column("1", "The repeat's own estimate of P(event)."),
    ("rare_event_repeats", "cov"): Column("1", "The repeat's within-run c.o.v. (Au and Beck 2001)."),
    ("rare_event_repeats", "ci_low"): Column("1", "Lower bound of the repeat's 95 % lognormal interval."),
    ("rare_event_repeats", "ci_high"): Column("1", "Upper bound of the repeat's 95 % lognormal interval."),
    ("rare_event_repeats", "levels"): Column("1", "Levels the repeat passed."),
    ("rare_event_repeats", "evaluations"): Column("", "Limit-state evaluations (realizations) of the repeat."),
    ("rare_event_repeats", "reached"): Column("", "Whether the repeat reached the event."),
    ("rare_event_repeats", "levels_checked"): Column("1", "Levels of this repeat checked against the plain sample."),
    ("rare_event_levels", "level"): Column("", "The level's number j (0: plain Monte Carlo)."),
    ("rare_event_levels", "probability"): Column("1", "Cumulative estimate P_j of P(margin <= b_j): the product of "
                                                      "the conditional probabilities so far."),
    ("rare_event_levels", "plain_probability"): Column("1", "Share of the plain members below the threshold."),
    ("rare_event_levels", "plain_ci_low"): Column("1", "Lower bound of that share's Wilson interval at the "
                                                       "Bonferroni-corrected level."),
    ("rare_event_levels", "plain_ci_high"): Column("1", "Upper bound of that share's Wilson interval at the "
                                                        "Bonferroni-corrected level."),
    ("rare_event_levels", "plain_trials"): Column("", "The scenario's plain members with a margin."),
    # the review's new tables
    ("designs", "role"): Column("", "baseline, candidate, or design (a study without candidates)."),
    ("worst_members", "value"): Column(BY_ROW, "The member's value of criterion (N for the force, a share for the "
                                               "time)."),
}

# --------------------------------------------------------------------------------------------
# The tables
# --------------------------------------------------------------------------------------------
_DESIGN_COLUMNS = ("realization", "kind", "scenario", "group", "sample_index", "replicate", "seed", "medium", "dt",
                   "stepping", "record", "candidate", "sequence")
#: The BHA keys some study's design varies (a design holds only the keys it varies).
_DESIGN_KEYS = ("collar.length", "collar.eccentricity", "stabilizer.diameter", "operation.weight_on_bit",
                "operation.rpm", "fluid.density", "contact.friction_coefficient", "excitation.collision_frequency",
                "model.restoring_law")
_SCENARIO_COLUMNS = ("scenario", "group", "role", "medium", "law", "parameter", "value", "parameter2", "value2",
                     "dt", "stepping", "seed_name", "replicates")
_SOBOL_COLUMNS = ("S1", "S1_conf", "ST", "ST_conf", "status", "aleatory_share")

TABLES: dict[str, Table] = {
    "design": Table(
        "realization",
        "Every member the study may run: its identity, seed and step, then every BHA key the study varies (dotted "
        "names, SI). Each study holds only the keys it varies; the columns are their union.",
        _DESIGN_COLUMNS + _DESIGN_KEYS),
    "results": Table(
        "realization",
        "What the kernel computed for each member: the design columns, the per-realization quantities, status, and "
        "the sub-window columns swNN_*: sub-window k is [k T/K, (k + 1) T/K], K = simulation.sub_windows over [0, t_end]; "
        "a study with rate members has the columns of its longest rate horizon in sub-windows of the same length "
        "(64 in the design review: 6400 s in 100 s sub-windows), and a member's sub-windows after its horizon were "
        "not observed. Sustained backward whirl: from 2 s into a backward run that touched the wall.",
        _DESIGN_COLUMNS + _DESIGN_KEYS + tuple(_QUANTITIES) + _SUB_WINDOW_COLUMNS + ("design_hash",)),
    "trajectories": Table(
        "recorded state of a recorded member",
        "The recorded members' states, one row every simulation.record_every steps (a replay, "
        "replays/realization-N.parquet, has the columns from t on).",
        ("realization", "scenario", "replicate", *_TRAJECTORY)),
    "settings": Table(
        "study",
        "The settings the report quotes: horizon, step, the burn-in actually used, the collar clearance.",
        ("study", "seed", "t_end", "dt", "burn_in", "burn_in_is_default", "stepping", "max_step", "confidence",
         "target_half_width", "max_failed_fraction", "collar_clearance")),
    "scenarios": Table(
        "scenario",
        "How each scenario was generated (medium, law, swept keys, step, seed name, members) and whether the report "
        "shows it.",
        _SCENARIO_COLUMNS + ("shown",)),
    "failures": Table(
        "scenario (and the Sobol design, as 'sensitivity')",
        "How many members failed, and how.",
        ("scenario", "n", "ok", "non_finite", "penetration", "failed_fraction")),
    "probabilities": Table(
        "scenario x event",
        "The probability of each event in each scenario's window, with its Wilson interval: the study's one "
        "probability table.",
        ("scenario", "event", "successes", "trials", "estimate", "ci_low", "ci_high", "half_width", "meets_target",
         "n_failed", "failures_counted")),
    "quantiles": Table(
        "scenario x quantity",
        "Mean and quantiles of each continuous quantity over the ok members, in the quantity's SI unit.",
        ("scenario", "quantity", "n", "mean", "q05", "q25", "q50", "q75", "q95", "n_failed")),
    "convergence_probability": Table(
        "scenario x headline event x sample size",
        "How the estimate and its Wilson interval narrow as members are added (the first 8, 16, ... members).",
        ("scenario", "event", "sample_size", "estimate", "ci_low", "ci_high", "half_width", "trials", "n_failed",
         "confidence")),
    "first_contact": Table(
        "scenario x time",
        "The probability of having touched the wall by time t (Kaplan-Meier, censored at T), at t = 0, at every "
        "first-contact time and at T: whether T was long enough.",
        ("scenario", "t", "probability", "ci_low", "ci_high", "n_members", "n_failed")),
    "targets": Table(
        "headline estimate",
        "Whether each headline estimate (headline probabilities, Sobol total indices, rare events) meets its "
        "precision target, and what size would.",
        ("kind", "scenario", "event", "quantity", "parameter", "estimate", "value", "sample_size", "half_width",
         "target", "meets_target", "needed_size", "statement")),
    "conclusions": Table(
        "sentence",
        "The report's Conclusions box, written from the other tables.",
        ("kind", "level", "text")),
    "sobol": Table(
        "quantity x parameter",
        "Sobol indices of the parameter-driven part of each quantity, with bootstrap half-widths and the aleatory "
        "share (studies with a Sobol design: quick, full).",
        ("quantity", "parameter") + _SOBOL_COLUMNS + ("n_base", "replicates", "n_failed")),
    "convergence_sobol": Table(
        "quantity x parameter x base points",
        "The Sobol indices recomputed on the first N' base points: how they settle with N.",
        ("quantity", "parameter", "sample_size", "ST", "ST_conf", "S1", "S1_conf", "status", "aleatory_share",
         "replicates", "n_failed", "confidence")),
    "rates": Table(
        "scenario x event",
        "Onset rates per hour of drilling after a checked burn-in (contact, sustained backward whirl) and the "
        "stationary impact rate, with the mean time to onset and P(event within operation.exposure hours).",
        ("scenario", "candidate", "case", "rpm", "weight_on_bit", "medium", "event", "members", "events",
         "exposure_hours", "rate_per_hour", "ci_low", "ci_high", "mean_time_to_event_hours", "exposure",
         "p_exposure", "p_exposure_low", "p_exposure_high", "burn_in_s", "t_end_s", "sub_windows_tested",
         "p_stationary", "stationary", "note")),
    "stationary_shares": Table(
        "scenario x share",
        "The time shares on the wall and in sustained backward whirl after their own burn-in, with a Student t "
        "interval across members (NaN where not stationary).",
        ("scenario", "candidate", "case", "rpm", "weight_on_bit", "medium", "share", "members", "value", "ci_low",
         "ci_high", "burn_in_s", "p_stationary", "stationary", "note")),
    "rate_survival": Table(
        "scenario x onset event x survival step",
        "Kaplan-Meier survival of the onsets after the burn-in beside the constant-hazard curve of the rate: whether "
        "the hazard is constant, with its pointwise band, for every case and envelope point (an onset whose members "
        "retired at another one has none).",
        ("scenario", "candidate", "case", "rpm", "weight_on_bit", "event", "t", "survival", "survival_low",
         "survival_high", "fitted", "burn_in_s")),
    "points": Table(
        "scenario",
        "Per generated scenario of the reproduction study: the scenario columns, member counts and quantiles of the "
        "displacements, speeds and whirl speeds, medians with distribution-free intervals.",
        _SCENARIO_COLUMNS + ("n", "n_failed", *_POINTS)),
    "crossings": Table(
        "critical-value sweep x medium x law",
        "Where P(contact after burn-in) crosses 0.5 along the rpm and length sweeps (logistic fit, bootstrap "
        "interval), against the paper's critical values.",
        ("role", "group", "medium", "law", "parameter", "estimate", "low", "high", "status", "paper_value", "note")),
    "envelope": Table(
        "weight on bit",
        "Reproduction study: the largest grid rpm at each weight on bit keeping P(contact after burn-in) <= target, "
        "by the estimate and either Wilson bound. A design review with envelope.method: bisection writes candidate, "
        "weight_on_bit, rpm_limit, rpm_low, rpm_high, target, event, realizations, note instead (none on disk).",
        ("weight_on_bit", "rpm_estimate", "rpm_conservative", "rpm_optimistic", "target", "note")),
    "audit": Table(
        "audit case x law x stepping x dt x quantity",
        "The time-step audit: how each reported quantity moves from the finest fixed dt (common random numbers), "
        "and whether it has converged.",
        ("case", "law", "medium", "stepping", "dt", "quantity", "value", "change", "converged")),
    "claims": Table(
        "claim x law",
        "Each claim of the paper's sections 3-5, the project's figures for it and a verdict from the intervals.",
        ("claim_id", "section", "statement", "law", "measured", "verdict")),
    "comparison": Table(
        "candidate x case x event",
        "Each candidate against the baseline on common random numbers: the paired difference of window "
        "probabilities with Newcombe's paired interval, beside the independent-samples one.",
        ("candidate", "baseline", "scenario", "event", "p_candidate", "p_baseline", "difference", "ci_low", "ci_high",
         "independent_ci_low", "independent_ci_high", "n_pairs", "discordant_candidate_only",
         "discordant_baseline_only", "verdict")),
    "comparison_medians": Table(
        "candidate x case x quantity",
        "Each candidate against the baseline: the paired difference of medians with a percentile bootstrap interval "
        "of the pairs.",
        ("candidate", "baseline", "scenario", "quantity", "median_candidate", "median_baseline", "difference",
         "ci_low", "ci_high", "n_pairs", "verdict")),
    "rate_comparison": Table(
        "candidate x case x onset event",
        "Each candidate's onset rate over the baseline's, with the exact conditional binomial interval and a verdict.",
        ("candidate", "baseline", "case", "event", "rate_candidate", "rate_baseline", "ratio", "ci_low", "ci_high",
         "events_candidate", "events_baseline", "verdict", "note")),
    "precision": Table(
        "candidate x case",
        "Where each precision-sampled case stopped and why: the full runs' Wilson half-width rule (events .. "
        "achieved_half_width, empty without it) and the rate members' relative rule at a settled horizon (the "
        "rate_* columns, empty where the case sets no relative_half_width).",
        ("candidate", "scenario", "events", "half_width_target", "replicates", "max_replicates", "look", "stopped",
         "achieved_half_width", "rate_events", "relative_half_width_target", "rate_members", "rate_max_members",
         "rate_horizon_s", "achieved_relative_half_width", "rate_stopped", "rate_path")),
    "envelope_curve": Table(
        "candidate x weight on bit x lattice rpm",
        "The severity curve of the envelope: every lattice speed's settled onset rate, its interval at the first "
        "looks' level and its classification (safe, unsafe, undecided, not settled). With a probability target the "
        "rate columns are trials, successes, p_hat, ci_low, ci_high and target_probability replaces target_per_hour "
        "(the tiny review's in the tests).",
        ("candidate", "weight_on_bit", "event", "target_per_hour", "target_probability", "rpm", "replicates",
         "horizon_s", "trials", "successes", "p_hat", "events", "exposure_hours", "rate_per_hour", "ci_low", "ci_high",
         "burn_in_s", "p_settled", "stationary", "classification", "basis", "path")),
    "envelope_edges": Table(
        "candidate x weight on bit x event x edge",
        "Each speed where a rate target's onset rate crosses the target, with its 95 % interval, read from the "
        "speeds around it by a Poisson regression of their onsets (log-rate linear in rpm, member-hours as offset) "
        "and refined by members added beside it (pipeline/analysis/envelope/edges.py, rate_envelope.py).",
        ("candidate", "weight_on_bit", "event", "target_per_hour", "side", "edge_rpm", "edge_low", "edge_high",
         "open_low", "open_high", "below", "above", "points", "window", "members", "events", "exposure_hours",
         "horizon_s", "slope_per_rpm", "lack_of_fit_p", "basis", "status", "consistent", "note")),
    "envelope_bands": Table(
        "candidate x weight on bit x band",
        "The safe rpm ranges and unsafe bands of each curve. A rate target's run between its edges (rpm_from and "
        "rpm_to the edges' estimates, from_/to_low and _high their intervals) or the lattice's ends; a probability "
        "target's cover lattice speeds, bounded by the speeds beside them (bound_below, bound_above), and "
        "target_probability replaces target_per_hour.",
        ("candidate", "weight_on_bit", "event", "target_per_hour", "target_probability", "kind", "rpm_from", "rpm_to",
         "from_low", "from_high", "to_low", "to_high", "bound_below", "bound_above", "open_below", "open_above",
         "certain", "note")),
    "envelope_points": Table(
        "candidate x weight on bit x evaluated rpm",
        "A bisection envelope's evaluated speeds (envelope.method: bisection only; none on disk).",
        ("candidate", "weight_on_bit", "rpm", "replicates", "trials", "successes", "p_hat", "low", "high",
         "classification", "basis")),
    "rare_events": Table(
        "rare-event scenario",
        "Each subset-simulation estimate pooled over its repeats, its c.o.v. and interval, the plain estimate beside "
        "it, what it cost against plain sampling, and the check of its levels.",
        ("scenario", "event", "method", "p0", "samples_per_level", "probability", "cov", "ci_low", "ci_high",
         "within_cov", "repeat_cov", "repeat_spread", "cov_source", "repeats", "repeat_min", "repeat_max",
         "target_cov", "meets_target", "levels", "evaluations", "evaluations_per_repeat", "reached", "bias_note",
         "plain_successes", "plain_trials", "plain_probability", "plain_ci_low", "plain_ci_high",
         "plain_needed_for_same_cov", "realizations_ratio", "ideal_realizations_ratio", "levels_checked",
         "levels_disagreeing", "flagged", "check_note")),
    "rare_event_repeats": Table(
        "rare-event scenario x repeat",
        "Each independent repeat of subset simulation: its estimate, c.o.v., interval and cost.",
        ("scenario", "repeat", "seed", "probability", "cov", "ci_low", "ci_high", "levels", "evaluations", "reached",
         "levels_checked", "levels_disagreeing")),
    "rare_event_levels": Table(
        "rare-event scenario x repeat x level",
        "Every level of every repeat, checked against the scenario's plain members where at least 10 lie below its "
        "threshold (Bonferroni-corrected over the checkable levels).",
        ("scenario", "repeat", "level", "threshold", "conditional_probability", "acceptance_rate", "n_samples",
         "gamma", "proposal_spread", "delta", "probability", "level_ci_low", "level_ci_high", "plain_below",
         "plain_trials", "plain_probability", "plain_ci_low", "plain_ci_high", "checkable", "agrees")),
    "designs": Table(
        "candidate x medium",
        "What was studied: the BHA each candidate ran in each medium, every key in SI (the baseline, the "
        "candidate's overrides, the medium's preset).",
        ("candidate", "medium", "role", *BHA_KEYS)),
    "verdicts": Table(
        "candidate x case x onset event",
        "The decision of a review: each candidate's onset rate with its interval, the ratio to the baseline's with "
        "its interval, the verdict and P(event within the exposure), copied from rates and rate_comparison.",
        ("candidate", "case", "rpm", "weight_on_bit", "medium", "event", "exposure", "rate_per_hour",
         "rate_low", "rate_high", "ratio", "ratio_low", "ratio_high", "verdict", "p_exposure", "p_exposure_low",
         "p_exposure_high", "members", "events", "note")),
    "worst_members": Table(
        "candidate (scenario without candidates) x criterion",
        "The ok case member with the largest peak wall force and the one longest on the wall after the burn-in, "
        "with the command that replays it.",
        ("candidate", "scenario", "criterion", "realization", "value", "replicate", "seed", "command")),
}

_SUB_WINDOW_PATTERN = re.compile(r"sw(\d{2})_(" + "|".join(_FAMILIES) + r")")


def column(table: str, name: str) -> Column:
    """The unit and meaning of column ``name`` of ``table``: the table's own entry, else the name's.

    A sub-window column of an index above those described (``sw12_impacts`` of a study with 24
    sub-windows) is described like the others. Raises KeyError naming the table and the column
    when either is unknown."""
    if table not in TABLES:
        raise KeyError(f"unknown table {table!r}; known: {sorted(TABLES)}")
    found = TABLE_COLUMNS.get((table, name)) or COLUMNS.get(name)
    if found is not None:
        return found
    match = _SUB_WINDOW_PATTERN.fullmatch(name)
    if match:
        return _sub_window_entry(int(match.group(1)), match.group(2))
    raise KeyError(f"table {table!r} has no described column {name!r}")


def unit(table: str, name: str) -> str:
    """The unit of column ``name`` of ``table`` (see :func:`column`)."""
    return column(table, name).unit


# The worst members' trajectories, replayed by the analyze stage for a review's report: the columns
# and meanings of a recorded trajectory file.
TABLES["worst_trajectories"] = Table(
    "worst member x recorded time",
    "Each candidate's worst member by peak contact force after the burn-in (worst_members), replayed exactly "
    "by the analyze stage and recorded like a trajectory file; only a study with candidates.",
    TABLES["trajectories"].columns)
for _name in TABLES["trajectories"].columns:
    TABLE_COLUMNS[("worst_trajectories", _name)] = column("trajectories", _name)
