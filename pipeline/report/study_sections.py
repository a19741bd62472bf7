"""The sections of a study's report: summary, probabilities, distributions, sensitivity,
convergence, failed members and trajectories. Each function takes the analysis tables (and, for
the pictures of members, the results and trajectories) and returns what its part of the template
needs; it formats and draws, and every number it shows comes from a table of
:mod:`pipeline.analysis.study_tables`. Words and units come from :mod:`pipeline.reference.vocabulary`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import pandas as pd

from ..analysis.sobol import outside_unit_interval
from ..reference.quantities import in_kN, in_mm
from ..reference.vocabulary import DASH, EVENTS, QUANTITIES, STATUS_MEANINGS, Status, parameter, quantity
from . import study_figures as sf
from ..analysis.summary import scenario_labels
from ..reference.vocabulary import format_probability
from .cells import HtmlTable, embed_figure, is_missing, labelled, num, seconds, table, yes_no
from .figures import DEFAULT_WINDOW, trajectory_panels

MAX_TRAJECTORIES = 6
#: In a reproduction report, whose sweeps, maps and claims already fill ~2 MB: the first four
#: recorded members (air, both laws, f = 0.2 and 1 Hz in configs/reproduction.yaml), so that
#: the report stays under 3 MB; every recorded member is in data/<name>/trajectories.
MAX_REPRODUCTION_TRAJECTORIES = 4
MAX_FAILED_LISTED = 50

#: The columns of a failed member's state at its failure, each with its factor to the unit shown.
#: Both kernels freeze a member at the state that failed and fold that state in (a penetration is
#: a contact), so for a penetration r_max is the failing state's radius and the peak forces are
#: those of its depth: the integration's numbers where it left the physics, not a collar's.
FAILING_STATE_COLUMNS: dict[str, float] = {"r_max": 1e3, "v_max": 1.0, "peak_contact_force": 1e-6}
FAILED_MEMBER_HEADERS = {"failure_time": "failure time (s)", "r_max": "r at failure (mm)",
                         "v_max": "largest speed (m/s)", "peak_contact_force": "force at failure (MN)"}
FAILING_STATE_NOTE = (
    "The last three columns are the state each penetration failed at: the member is frozen there, and the "
    "results keep it in r_max, v_max and the peak contact forces. That state is where the integration left "
    "the physics (the paper law's force is singular at r = s_0, and one step can throw a member metres per "
    "second faster and centimetres past the wall), so its radius, speed and Hertz force are not those of a "
    "collar. Every statistic in this report uses the ok members only; a query of the results should keep "
    "the rows whose status is ok the same way.")

Tables = Mapping[str, pd.DataFrame]


def settings_of(tables: Tables) -> dict[str, Any]:
    """The one row of the analysis' ``settings`` table as a dict (empty when missing)."""
    frame = table(tables, "settings")
    return {} if frame is None else frame.iloc[0].to_dict()


def shown_scenarios(tables: Tables) -> list[str]:
    """The scenarios the per-scenario sections show, in the study's order (the analysis decides)."""
    frame = table(tables, "scenarios")
    if frame is None:
        return []
    shown = frame[frame["shown"].astype(bool)] if "shown" in frame else frame
    return [str(s) for s in shown["scenario"]]


def scenario_members(results: pd.DataFrame) -> pd.DataFrame:
    """The members of the scenarios (``kind == 'scenario'``), not of the sensitivity design."""
    if "kind" not in results or results.empty:
        return results
    return results[results["kind"].astype(str) == "scenario"]


def _label(tables: Tables, name) -> dict[str, str] | str:
    """A scenario's cell: its short label, the full name on hover."""
    return labelled(_labels(tables).get(str(name), str(name)), str(name))


_LABELS_OF: list = [None, {}]  # the last scenarios table labelled, and its labels (labelling a table is slow: done once)


def _labels(tables: Tables) -> dict[str, str]:
    scenarios = table(tables, "scenarios")
    if scenarios is None or _LABELS_OF[0] is not scenarios:
        _LABELS_OF[:] = [scenarios, scenario_labels(scenarios)]
    return dict(_LABELS_OF[1])  # a copy: the caller may change it


def _parameter_cell(key: str, suffix: str = "") -> dict[str, str] | str:
    """A parameter's cell: its name (``collar length L``), the dotted key on hover."""
    return labelled(parameter(str(key)).label + suffix, str(key))


def _event_rank(event: str) -> int:
    keys = list(EVENTS)
    return keys.index(event) if event in keys else len(keys)


def _kinds_text(failures: pd.DataFrame) -> str:
    """``; 24 scenario members, 80 sensitivity-design members`` when there is a Sobol design."""
    if failures is None or "scenario" not in failures:
        return ""
    sensitivity = int(failures.loc[failures["scenario"].astype(str) == "sensitivity", "n"].sum())
    scenario = int(failures["n"].sum()) - sensitivity
    if not (sensitivity and scenario):
        return ""
    return f"; {scenario} scenario members, {sensitivity} sensitivity-design members"


def _rest(tables: Tables) -> str:
    """Which sections show the scenarios the per-scenario sections leave out."""
    envelope = table(tables, "envelope")
    if envelope is not None and "rpm_limit" in envelope:
        return "the design review's envelope"
    return "the reproduction sections"


def _scenarios_text(tables: Tables, scenarios: list[str]) -> str:
    """``3: air-f1, air-f5, mud-f1``, or for a study with many: how many, and which are shown."""
    frame = table(tables, "scenarios")
    total = 0 if frame is None else len(frame)
    if not total:
        return DASH
    labels = scenario_labels(frame)
    shown = ", ".join(labels.get(s, s) for s in scenarios)
    if len(scenarios) == total:
        return f"{total}: {shown}"
    return f"{total} (the per-scenario sections show {len(scenarios)}: {shown}; {_rest(tables)} the rest)"


def _scenarios_named(tables: Tables, scenarios: list[str]) -> str:
    labels = scenario_labels(table(tables, "scenarios"))
    return ", ".join(labels.get(s, s) for s in scenarios) if scenarios else "none"


def _stepping_text(settings: Mapping[str, Any]) -> str:
    """How the steps were chosen, after dt in the configuration table ("" for fixed steps or an
    analysis from before adaptive stepping)."""
    if settings.get("stepping") != "adaptive":
        return " (fixed steps)" if settings.get("stepping") == "fixed" else ""
    return f" near the wall; adaptive steps up to {num(settings.get('max_step'))} s off it"


def summary_section(study: Mapping[str, Any], tables: Tables, scenarios: list[str]) -> dict[str, Any]:
    settings = settings_of(tables)
    failures = table(tables, "failures")
    n_total = int(failures["n"].sum()) if failures is not None else 0
    n_ok = int(failures["ok"].sum()) if failures is not None else 0
    t_end, dt, burn = settings.get("t_end"), settings.get("dt"), settings.get("burn_in")
    burn_text = f"{num(burn)} s" + (" (the default, min(20 s, T/2))" if settings.get("burn_in_is_default") else "")
    facts: list[tuple[str, str]] = [
        ("study", str(study.get("name", "unnamed study"))),
        ("seed", num(study.get("seed"))),
        ("simulated time T", f"{num(t_end)} s" if not is_missing(t_end) else DASH),
        ("time step dt", (f"{num(dt)} s" if not is_missing(dt) else DASH) + _stepping_text(settings)),
        ("burn-in t_burn", burn_text if not is_missing(burn) else DASH),
        ("realizations", f"{n_total} ({n_ok} ok, {n_total - n_ok} failed)" + _kinds_text(failures)),
        ("scenarios", _scenarios_text(tables, scenarios)),
    ]
    run = table(tables, "run")
    if run is not None:
        row = run.iloc[0]
        text = seconds(row.get("wall_seconds")) + " wall"
        if not is_missing(row.get("kernel_seconds")):
            text += f", {seconds(row.get('kernel_seconds'))} in the kernel"
        parts = [f"{num(row.get(key))} {word}" for key, word in (("realizations", "realizations"),
                                                                 ("chunks", "parts"), ("workers", "workers"))
                 if not is_missing(row.get(key))]
        facts.append(("run time", text + (" (" + ", ".join(parts) + ")" if parts else "")))
    provenance = study.get("provenance") or {}
    if provenance:
        facts.append(("made from", f"design {provenance.get('design_hash', DASH)}, results "
                      f"{provenance.get('results_hash', DASH)}, analysis {provenance.get('analysis_digest', DASH)}"))

    n_sensitivity = int(failures.loc[failures["scenario"].astype(str) == "sensitivity", "n"].sum()) \
        if failures is not None else 0
    n_scenario = n_total - n_sensitivity
    every = table(tables, "scenarios")
    n_scenarios = len(every) if every is not None else len(scenarios)
    if n_scenarios > len(scenarios):  # a reproduction study: the per-scenario sections show some
        n_shown = int(failures.loc[failures["scenario"].astype(str).isin(scenarios), "n"].sum()) \
            if failures is not None else 0
        scenario_text = (f"{n_scenario} members of {n_scenarios} scenarios (the per-scenario sections show "
                         f"{len(scenarios)} of them, {n_shown} members: {_scenarios_named(tables, scenarios)}; "
                         f"{_rest(tables)} the rest)")
    else:
        scenario_text = (f"{n_scenario} members of {len(scenarios)} scenario{'s' if len(scenarios) != 1 else ''} "
                         f"({_scenarios_named(tables, scenarios)})")
    paragraph = (
        f"This report covers the Monte Carlo study \u201c{study.get('name', 'unnamed study')}\u201d: "
        f"{n_total} realizations of the lateral vibration of a drill collar between two stabilizers "
        f"in a vertical well, with the stabilizer-wall contact phase angle redrawn at random at every "
        f"collision: {scenario_text}"
        + (f" and {n_sensitivity} members of the sensitivity design" if n_sensitivity else "")
        + f". Each realization was integrated with RK4 over {num(t_end)} s, "
        + (f"with adaptive steps: dt = {num(dt)} s near the wall, up to {num(settings.get('max_step'))} s off it, "
           f"every step ending on the phase switches ("
           + ("this study's numerics audit compares it with fixed steps). " if table(tables, "audit") is not None
              else "the reproduction study's time-step audit, configs/reproduction.yaml, compares it with fixed "
                   "steps). ")
           if settings.get("stepping") == "adaptive" else f"at a fixed step dt = {num(dt)} s. ")
        + f"Wall contact is reported in two variants: over the whole run [0, T], which includes the start-up "
        f"transient (started from rest, the first beat can reach nearly twice the steady orbit), and after a "
        f"burn-in of {num(burn)} s, over [t_burn, T]. Claims about steady behaviour use the after-burn-in "
        f"variant, {EVENTS['contact_after_burn_in'].short}; the backward whirl that matters for drilling is the "
        f"one in wall contact, {EVENTS['backward_whirl_in_contact'].short}. Probabilities carry "
        f"{num(100 * settings.get('confidence', 0.95))} % Wilson intervals."
    )
    if n_total - n_ok:
        paragraph += (f" {n_total - n_ok} realization{'s' if n_total - n_ok != 1 else ''} did not finish with "
                      f"status ok; see Failed members. A member that failed by penetrating the wall counts as "
                      f"a contact in P(contact) (and after burn-in when it failed then); every other "
                      f"probability and every quantile leaves failed members out.")
    return {"facts": facts, "paragraph": paragraph}


def probabilities_section(tables: Tables, scenarios: list[str]) -> dict[str, Any]:
    probabilities = table(tables, "probabilities")
    section: dict[str, Any] = {"available": probabilities is not None, "table": None, "figure": None}
    if probabilities is None:
        return section
    frame = probabilities[probabilities["scenario"].astype(str).isin(scenarios)].copy()
    frame["_scenario_rank"] = frame["scenario"].astype(str).map({s: i for i, s in enumerate(scenarios)})
    frame["_event_rank"] = frame["event"].astype(str).map(_event_rank)
    frame = frame.sort_values(["_scenario_rank", "_event_rank"], kind="stable")
    out = HtmlTable(["scenario", "event", "estimate [95 % Wilson interval]", "successes", "n", "failed",
                     "half-width", "meets target"],
                    [False, False, True, True, True, True, True, False], flag=7)
    for _, row in frame.iterrows():
        event = str(row["event"])
        meets = row.get("meets_target")
        out.add([_label(tables, row["scenario"]), EVENTS[event].label if event in EVENTS else event,
                 format_probability(row["estimate"], row["ci_low"], row["ci_high"]),
                 num(row.get("successes")), num(row.get("trials")), num(row.get("n_failed")),
                 num(row.get("half_width"), 2), yes_no(meets)],
                "" if is_missing(meets) or bool(meets) else "miss")
    section["table"] = out
    if frame["event"].isin(sf.FIGURE_EVENTS).any():
        section["figure"] = embed_figure(
            lambda: sf.probability_intervals(frame, scenarios=scenarios, labels=_labels(tables)),
            f"{EVENTS['contact_after_burn_in'].short} and {EVENTS['backward_whirl_in_contact'].short} per scenario: "
            f"the dots are the estimates, the bars their 95 % Wilson intervals.",
            _probability_alt(frame, tables))
    return section


def _probability_alt(frame: pd.DataFrame, tables) -> str:
    """The figure's result in words: the range of P(contact after burn-in) over the scenarios."""
    rows = frame[frame["event"] == "contact_after_burn_in"]
    if rows.empty:
        return "probabilities of backward whirl in contact per scenario"
    low, high = rows.loc[rows["estimate"].idxmin()], rows.loc[rows["estimate"].idxmax()]
    return (f"P(contact after burn-in) per scenario, from {low['estimate']:.3g} ({_label(tables, low['scenario'])}) "
            f"to {high['estimate']:.3g} ({_label(tables, high['scenario'])}), with backward whirl in contact beside it")


def distributions_section(tables: Tables, results: pd.DataFrame, scenarios: list[str]) -> dict[str, Any]:
    clearance = settings_of(tables).get("collar_clearance")
    section: dict[str, Any] = {"figure": None, "table": None, "n_excluded": 0}
    members = scenario_members(results)
    members = members[members["scenario"].astype(str).isin(scenarios)] if "scenario" in members else members
    if not members.empty and clearance is not None:
        section["n_excluded"] = int((members["status"].astype(str) != Status.OK.value).sum())
        section["figure"] = embed_figure(
            lambda: sf.quantity_distributions(members, clearance, scenarios=scenarios, labels=_labels(tables)),
            f"Distributions per scenario over the scenario members with status ok (the sensitivity design, "
            f"which spans the parameter ranges, is not shown here): boxes span the quartiles with the "
            f"median, whiskers 1.5 interquartile ranges, dots are members (at most {sf._STRIP_POINTS} per "
            f"scenario). {QUANTITIES['r_max'].axis_label()} with the collar-wall clearance "
            f"c\u2080 = {in_mm(clearance):.1f} mm in red (right of it: wall contact); "
            f"{QUANTITIES['v_max'].label}; {QUANTITIES['contact_time_fraction'].label} over [0, T]; "
            f"{QUANTITIES['mean_whirl_speed'].label} over the analysis window in rad/s and rpm (negative: "
            f"backward whirl); {QUANTITIES['peak_contact_force_after_burn_in'].label} (kN, eq. 22) and "
            f"{QUANTITIES['impact_count_after_burn_in'].label}.",
            "box plots of r_max, v_max, contact time fraction, mean whirl speed, peak contact force and impact "
            "count per scenario", fmt="png")
    quantiles = table(tables, "quantiles")
    if quantiles is not None:
        out = HtmlTable(["scenario", "quantity", "unit", "n", "mean", "5 %", "25 %", "median", "75 %", "95 %"],
                        [False, False, False] + [True] * 7)
        for _, row in quantiles[quantiles["scenario"].astype(str).isin(scenarios)].iterrows():
            q = quantity(str(row["quantity"]))
            values = [row.get(c) for c in ("mean", "q05", "q25", "q50", "q75", "q95")]
            out.add([_label(tables, row["scenario"]), q.symbol, q.shown_unit, num(row.get("n"))]
                    + [num(None if is_missing(v) else float(v) * q.scale) for v in values])
        section["table"] = out
    return section


def sensitivity_section(tables: Tables) -> dict[str, Any]:
    sobol = table(tables, "sobol")
    section: dict[str, Any] = {"available": sobol is not None, "figure": None, "constant": [], "undefined": [],
                               "shares": None, "numbers": None, "design": "", "outside": 0}
    if sobol is None:
        return section
    drawable, constant, undefined = sf.split_sobol(sobol)
    section["constant"] = constant
    section["undefined"] = undefined
    n_base = sobol["n_base"].dropna() if "n_base" in sobol else pd.Series(dtype=float)
    replicates = sobol["replicates"].dropna() if "replicates" in sobol else pd.Series(dtype=float)
    if len(n_base) or len(replicates):
        section["design"] = (f"base sample N = {num(n_base.iloc[0]) if len(n_base) else DASH}, "
                             f"R = {num(replicates.iloc[0]) if len(replicates) else DASH} replicates "
                             f"(collision sequences) per parameter point")
    if not drawable.empty:
        section["figure"] = embed_figure(
            lambda: sf.sobol_indices(sobol),
            "First-order (S1) and total (ST) Sobol indices of the replicate mean E[Y | X] per parameter, "
            "one panel per quantity, with their confidence half-widths as error bars. The aleatory share "
            "E[Var(Y | X)] / Var(Y) in each title is the part of the variance that comes from the random "
            "collision sequence rather than from the parameters. A hatched bar is an estimate outside "
            "[0, 1]: sampling noise at this base sample, not an index; one beyond the axis ends in an "
            "arrow with its value.",
            "bar charts of first-order and total Sobol indices per quantity")
        shares = HtmlTable(["quantity", "aleatory share E[Var(Y|X)]/Var(Y)", "largest ST", "status"],
                           [False, True, False, False])
        numbers = HtmlTable(["quantity", "parameter", "S1", "S1 conf", "ST", "ST conf", "note"],
                            [False, False, True, True, True, True, False], flag=6)
        for name, rows in drawable.groupby("quantity", sort=False):
            share = rows["aleatory_share"].dropna() if "aleatory_share" in rows else pd.Series(dtype=float)
            top = rows.loc[rows["ST"].astype(float).idxmax()] if rows["ST"].notna().any() else None
            status = ", ".join(sorted({str(s) for s in rows["status"].dropna()})) if "status" in rows else DASH
            shares.add([labelled(quantity(name).label, name), num(share.iloc[0], 3) if len(share) else DASH,
                        _parameter_cell(top["parameter"], f" ({num(top['ST'], 3)})") if top is not None else DASH,
                        status])
            for _, row in rows.iterrows():
                outside = outside_unit_interval(row.get("S1")) or outside_unit_interval(row.get("ST"))
                numbers.add([labelled(quantity(name).label, name), _parameter_cell(row["parameter"]),
                             num(row.get("S1"), 3), num(row.get("S1_conf"), 2), num(row.get("ST"), 3),
                             num(row.get("ST_conf"), 2), "outside [0, 1]: not resolved" if outside else ""],
                            "miss" if outside else "")
        n_outside = int(sum(outside_unit_interval(v) for v in pd.concat([drawable["S1"], drawable["ST"]])))
        section["outside"] = n_outside
        section["shares"] = shares
        section["numbers"] = numbers
    return section


def convergence_section(tables: Tables, scenarios: list[str]) -> dict[str, Any]:
    convergence = table(tables, "convergence_probability")
    convergence_sobol = table(tables, "convergence_sobol")
    targets = table(tables, "targets")
    if targets is not None:  # the probability targets of the scenarios shown, and every Sobol target
        targets = targets[(targets["scenario"].astype(str) == "") | targets["scenario"].astype(str).isin(scenarios)]
    if convergence is not None:
        convergence = convergence[convergence["scenario"].astype(str).isin(scenarios)]
    section: dict[str, Any] = {"figure": None, "table": None, "verdict": "", "all_met": True}
    if convergence is not None and len(convergence):
        section["figure"] = embed_figure(
            lambda: sf.convergence_half_widths(convergence, targets, convergence_sobol, labels=_labels(tables)),
            "Half-width of the 95 % intervals against the number of realizations, log-log"
            + (" (a: probabilities, b: total Sobol indices)" if convergence_sobol is not None else "")
            + ". Red dashed: the precision target; dotted: the Monte Carlo rate n^-1/2. An estimate is "
              "resolved to its target when its line ends below the red one.",
            "half-width of the confidence intervals against sample size on log-log axes")
    if targets is not None and len(targets):
        out = HtmlTable(["estimate", "value", "half-width", "target", "met", "needed size", "statement"],
                        [False, True, True, True, False, True, False], flag=4)
        missed = 0
        for _, row in targets.iterrows():
            meets = row.get("meets_target")
            if not is_missing(meets) and not bool(meets):
                missed += 1
            out.add([row.get("estimate"), num(row.get("value"), 3), num(row.get("half_width"), 2),
                     num(row.get("target"), 2), yes_no(meets), num(row.get("needed_size")), row.get("statement", "")],
                    "" if is_missing(meets) or bool(meets) else "miss")
        section["table"] = out
        total = len(targets)
        section["all_met"] = missed == 0
        section["verdict"] = (f"All {total} estimates meet their precision targets." if missed == 0 else
                              f"{missed} of {total} estimates {'does' if missed == 1 else 'do'} not meet "
                              f"{'its' if missed == 1 else 'their'} precision target yet (marked in red): more "
                              f"realizations are needed before they support a claim.")
    return section


def failures_section(tables: Tables, results: pd.DataFrame) -> dict[str, Any]:
    failures = table(tables, "failures")
    n_total = int(failures["n"].sum()) if failures is not None else 0
    n_failed = n_total - (int(failures["ok"].sum()) if failures is not None else 0)
    section: dict[str, Any] = {"n_failed": n_failed, "n_total": n_total, "table": None, "members": None,
                               "members_truncated": 0, "members_note": ""}
    if n_failed == 0:
        section["sentence"] = (
            f"All {n_total} realizations finished with status ok: no member diverged to a non-finite state or "
            f"went deeper than the physical bound into the wall, so every estimate above is over the complete "
            f"sample.")
        return section
    meanings = "; ".join(f"{status.value}: {STATUS_MEANINGS[status]}" for status in (Status.NON_FINITE,
                                                                                       Status.PENETRATION))
    section["sentence"] = (
        f"{n_failed} of {n_total} realizations did not finish with status ok ({meanings}). They are counted in "
        f"the column failed of the probabilities table and left out of the distribution plots.")
    out = HtmlTable(["scenario", "n", "ok", "non-finite", "penetration", "failed fraction"],
                    [False, True, True, True, True, True], flag=5)
    for _, row in failures.iterrows():
        failed = not is_missing(row.get("failed_fraction")) and float(row.get("failed_fraction")) > 0
        out.add([_label(tables, row["scenario"]), num(row.get("n")), num(row.get("ok")), num(row.get("non_finite")),
                 num(row.get("penetration")), num(row.get("failed_fraction"), 3)], "miss" if failed else "")
    section["table"] = out
    bad = results[results["status"].astype(str) != Status.OK.value] if "status" in results else results.iloc[0:0]
    numeric = ("sample_index", "replicate", "failure_time", *FAILING_STATE_COLUMNS)
    columns = [c for c in ("scenario", "kind", "sample_index", "replicate", "status", "failure_time",
                           *FAILING_STATE_COLUMNS) if c in bad]
    members = HtmlTable([FAILED_MEMBER_HEADERS.get(c, c.replace("_", " ")) for c in columns],
                        [c in numeric for c in columns])
    for _, row in bad.head(MAX_FAILED_LISTED).iterrows():
        members.add([DASH if c == "sample_index" and not is_missing(row[c]) and row[c] < 0 else
                     DASH if c in FAILING_STATE_COLUMNS and str(row["status"]) != Status.PENETRATION.value else
                     num(row[c] * FAILING_STATE_COLUMNS[c], 4) if c in FAILING_STATE_COLUMNS else
                     num(row[c], 6) if c in numeric else
                     _label(tables, row[c]) if c == "scenario" else
                     (DASH if is_missing(row[c]) else row[c]) for c in columns])
    members.collapse_above = 0  # the list of failed members is folded: the counts above say enough
    section["members"] = members
    section["members_note"] = FAILING_STATE_NOTE if any(c in bad for c in FAILING_STATE_COLUMNS) else ""
    section["members_truncated"] = max(0, len(bad) - MAX_FAILED_LISTED)
    return section


def select_trajectories(trajectories: pd.DataFrame, limit: int = MAX_TRAJECTORIES) -> list:
    """Realization ids to draw: one per scenario first (in order of appearance), then the others,
    at most ``limit``."""
    if trajectories is None or trajectories.empty:
        return []
    firsts = trajectories.drop_duplicates("realization")[["realization", "scenario"]]
    chosen = list(firsts.drop_duplicates("scenario")["realization"])
    chosen += [r for r in firsts["realization"] if r not in chosen]
    return chosen[:limit]


def _member_markers(results: pd.DataFrame, realization, burn_in) -> dict[str, float | None]:
    """The trajectory figure's markers for one member: the burn-in, its first contact and its
    string speed (the whirl-speed smoothing period and +Omega), from the results row."""
    row = results[results["realization"] == realization] if "realization" in results else results.iloc[0:0]
    row = row.iloc[0] if len(row) else {}

    def value(key):
        v = row.get(key) if len(row) else None
        return None if is_missing(v) else float(v)

    rpm = value("operation.rpm")
    return {"burn_in": None if is_missing(burn_in) else float(burn_in), "first_contact": value("first_contact_time"),
            "rpm": rpm, "omega": None if rpm is None else rpm * 2 * math.pi / 60}


def trajectories_section(tables: Tables, trajectories: pd.DataFrame,
                         results: pd.DataFrame | None = None, limit: int = MAX_TRAJECTORIES) -> dict[str, Any]:
    """The trajectory figures: at most ``limit`` recorded members, one per scenario first."""
    settings = settings_of(tables)
    clearance = settings.get("collar_clearance")
    results = results if results is not None else pd.DataFrame()
    chosen = select_trajectories(trajectories, limit) if clearance is not None else []
    total = int(trajectories["realization"].nunique()) if trajectories is not None and not trajectories.empty else 0
    labels = _labels(tables)
    figures = []
    for realization in chosen:
        frame = trajectories[trajectories["realization"] == realization].sort_values("t")
        scenario = str(frame["scenario"].iloc[0])
        replicate = frame["replicate"].iloc[0] if "replicate" in frame else None
        title = f"{sf.shorten(labels.get(scenario, scenario), 80)}, replicate {num(replicate)} (realization {realization})"
        markers = _member_markers(results, realization, settings.get("burn_in"))
        figures.append(embed_figure(
            lambda frame=frame, title=title, markers=markers: trajectory_panels(frame, clearance, title, **markers),
            f"Realization {realization} ({scenario}, replicate {num(replicate)}), in the style of the paper's "
            f"Fig. 4. Top: r(t) over the whole run with c₀ dashed, the burn-in and the first contact marked "
            f"and the zoom shaded. Over the last {num(DEFAULT_WINDOW)} s (the whole run if shorter): (a) orbit "
            f"of the collar centre with the clearance circle c₀ in red, the whole run in grey; (b) x(t), "
            f"y(t) with ±c₀ dashed; (c) whirl angle and whirl speed (faint; bold: its mean over one "
            f"revolution); (d, e) phase portraits; (f) the stabilizer contact phase angle.",
            f"trajectory panels of realization {realization}", fmt="png"))
    return {"figures": figures, "total": total, "shown": len(chosen), "worst": worst_figures(tables, results)}


def worst_figures(tables: Tables, results: pd.DataFrame) -> list[dict[str, Any]]:
    """Each candidate's worst member (``worst_trajectories``, replayed by the analyze stage), drawn
    like a recorded one, with the command that replays it."""
    worst, frames = table(tables, "worst_members"), table(tables, "worst_trajectories")
    clearance = settings_of(tables).get("collar_clearance")
    if worst is None or frames is None or clearance is None:
        return []
    figures = []
    for row in worst[worst["realization"].isin(frames["realization"].unique())
                     & (worst["criterion"] == "peak_contact_force_after_burn_in")].itertuples():
        frame = frames[frames["realization"] == row.realization].sort_values("t")
        title = f"{row.candidate}: worst member by peak contact force, {in_kN(row.value):.4g} kN (realization {row.realization})"
        markers = _member_markers(results, row.realization, settings_of(tables).get("burn_in"))
        figures.append(embed_figure(
            lambda frame=frame, title=title, markers=markers: trajectory_panels(frame, clearance, title, **markers),
            f"{row.candidate}'s worst member: realization {row.realization} ({row.scenario}, replicate "
            f"{row.replicate}), the largest peak wall force after the burn-in of the design's ok members, "
            f"{in_kN(row.value):.4g} kN. Replayed exactly by `{row.command}`. Panels as in the figures above.",
            f"trajectory of {row.candidate}'s worst member, realization {row.realization}: peak contact force "
            f"{in_kN(row.value):.4g} kN", fmt="png"))
    return figures
