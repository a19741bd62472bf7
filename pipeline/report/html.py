"""The HTML report of a study: one self-contained file a reviewer opens from disk.

Every figure is a PNG embedded as a ``data:`` URI, the CSS is inline, there is no JavaScript and
no link, font or image from the network: the page opens with no server and no network. The page is
a Jinja2 template (``template.html.j2`` next to this module) filled from the analysis tables; the
figures come from :mod:`pipeline.report.study_figures` and :func:`pipeline.report.figures.trajectory_panels`
and each is closed as soon as it is embedded, so memory does not grow with the number of figures.

The paper-reproduction sections (claims, the studies of the paper's Figs. 4-11, regime map and
operating envelope, the time-step and horizon audit; figures from
:mod:`pipeline.report.reproduction_figures`) are added only when one of their tables (``points``,
``claims``, ``crossings``, ``envelope``, ``audit``) is given; without them the report is the same.

Public functions: :func:`render_report` (write the file), :func:`build_context` (what the template
gets), :func:`figure_to_data_uri`, :func:`format_probability`.
"""

from __future__ import annotations

import base64
import io
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import jinja2
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import yaml
from matplotlib.figure import Figure

from . import reproduction_figures as rf
from . import study_figures as sf
from .figures import trajectory_panels

TEMPLATE_NAME = "template.html.j2"
DEFAULT_COLLAR_CLEARANCE = 0.0413  # m, c_0 of Table 1 (MODEL.md section 2)
MAX_TRAJECTORIES = 6
MAX_FAILED_LISTED = 50
FIGURE_DPI = 100
TRAJECTORY_DPI = 80
DASH = "\u2013"  # shown for a missing value

#: display unit and scale of each per-realization quantity in the tables (data stay SI)
QUANTITY_UNITS: dict[str, tuple[str, float]] = {
    "r_max": ("mm", 1e3),
    "x_max": ("mm", 1e3),
    "y_max": ("mm", 1e3),
    "v_max": ("m/s", 1.0),
    "contact_time_fraction": ("-", 1.0),
    "mean_whirl_speed": ("rad/s", 1.0),
}


# ------------------------------------------------------------------------------------------
# formatting
def _is_missing(value: Any) -> bool:
    if value is None:
        return True
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def _num(value: Any, digits: int = 4) -> str:
    """A number for a table cell: whole numbers as integers, others to ``digits`` significant digits."""
    if _is_missing(value):
        return DASH
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    try:
        number = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(number):
        return str(number)
    if number.is_integer() and abs(number) < 1e15:
        return str(int(number))
    return f"{number:.{digits}g}"


def _yes_no(value: Any) -> str:
    if _is_missing(value):
        return DASH
    if isinstance(value, str):
        return value
    return "yes" if bool(value) else "no"


def _probability_digits(low: float, high: float) -> int:
    """Decimals that resolve an interval of this width: 2 for 0.1-wide, 3 for 0.01-wide, ..."""
    width = high - low
    if not (math.isfinite(width) and width > 0):
        return 2
    return int(min(4, max(2, math.ceil(-math.log10(width)) + 1)))


def format_probability(estimate: float, ci_low: float, ci_high: float) -> str:
    """``0.14 [0.09, 0.21]``: the estimate and its 95 % interval, with as many decimals (2 to 4)
    as the interval's width needs."""
    if _is_missing(estimate):
        return DASH
    if _is_missing(ci_low) or _is_missing(ci_high):
        return f"{float(estimate):.2f}"
    digits = _probability_digits(float(ci_low), float(ci_high))
    return f"{float(estimate):.{digits}f} [{float(ci_low):.{digits}f}, {float(ci_high):.{digits}f}]"


def _seconds(value: Any) -> str:
    if _is_missing(value):
        return DASH
    seconds = float(value)
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds:.0f} s ({seconds / 60:.1f} min)"
    return f"{seconds:.0f} s ({seconds / 3600:.2f} h)"


def _plain(value: Any) -> Any:
    """The study as YAML-safe builtins (numpy scalars, tuples, paths converted)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if value is None or isinstance(value, (int, float, str)):
        return value
    return str(value)


@dataclass
class HtmlTable:
    """What the template's table macro draws: headers, which columns are numeric (right-aligned),
    rows of already formatted strings, an optional CSS class per row (``miss``: a target missed or
    a member failed) and the one column (``flag``) that the row class highlights."""

    columns: list[str]
    numeric: list[bool]
    rows: list[list[str]] = field(default_factory=list)
    row_classes: list[str] = field(default_factory=list)
    flag: int | None = None

    def cell_class(self, index: int) -> str:
        return " ".join(c for c in ("num" if self.numeric[index] else "", "flag" if index == self.flag else "") if c)

    def add(self, cells: Sequence[Any], css: str = "") -> None:
        self.rows.append([str(c) for c in cells])
        self.row_classes.append(css)


# ------------------------------------------------------------------------------------------
# figures
def figure_to_data_uri(fig: Figure, dpi: int = FIGURE_DPI) -> str:
    """The figure as a ``data:image/png;base64,...`` URI; the figure is closed afterwards."""
    try:
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    finally:
        plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def _figure(make: Callable[[], Figure], caption: str, alt: str, dpi: int = FIGURE_DPI) -> dict[str, str]:
    return {"uri": figure_to_data_uri(make(), dpi=dpi), "caption": caption, "alt": alt}


# ------------------------------------------------------------------------------------------
# helpers on the inputs
def _table(tables: Mapping[str, pd.DataFrame], name: str) -> pd.DataFrame | None:
    frame = tables.get(name)
    if frame is None or not isinstance(frame, pd.DataFrame) or frame.empty:
        return None
    return frame


def _scenario_members(results: pd.DataFrame) -> pd.DataFrame:
    """The members of the scenarios (``kind == 'scenario'``), not of the sensitivity design; all
    rows when the table has no ``kind`` column or no scenario member."""
    if "kind" not in results or results.empty:
        return results
    members = results[results["kind"].astype(str) == "scenario"]
    return members if len(members) else results


def _scenario_order(tables: Mapping[str, pd.DataFrame], results: pd.DataFrame) -> list[str]:
    order: list[str] = []
    for name in ("probabilities", "quantiles"):
        frame = tables.get(name)
        if isinstance(frame, pd.DataFrame) and "scenario" in frame:
            order += [str(s) for s in frame["scenario"].dropna()]
    if "scenario" in results:
        order += [str(s) for s in _scenario_members(results)["scenario"].dropna()]
    return list(dict.fromkeys(order))


def _event_rank(event: str) -> int:
    keys = list(sf.EVENT_LABELS)
    return keys.index(event) if event in keys else len(keys)


def _failures_table(tables: Mapping[str, pd.DataFrame], results: pd.DataFrame) -> pd.DataFrame:
    """``tables['failures']``, or the same counts from the results when it is missing."""
    frame = _table(tables, "failures")
    if frame is not None:
        return frame
    if results.empty or "status" not in results:
        return pd.DataFrame(columns=["scenario", "n", "ok", "non_finite", "penetration", "failed_fraction"])
    scenario = sf._scenario_labels(results)
    status = results["status"].astype(str)
    grouped = pd.DataFrame({"scenario": scenario, "status": status}).groupby("scenario", sort=False)["status"]
    counts = pd.DataFrame({
        "n": grouped.size(),
        "ok": grouped.apply(lambda s: int((s == "ok").sum())),
        "non_finite": grouped.apply(lambda s: int((s == "non_finite").sum())),
        "penetration": grouped.apply(lambda s: int((s == "penetration").sum())),
    }).reset_index()
    counts["failed_fraction"] = 1.0 - counts["ok"] / counts["n"]
    return counts


def _burn_in_text(simulation: Mapping[str, Any]) -> tuple[str, str]:
    """(value for the summary, phrase for the prose) of the burn-in."""
    burn_in = simulation.get("burn_in")
    t_end = simulation.get("t_end")
    if _is_missing(burn_in):
        if not _is_missing(t_end):
            value = min(20.0, float(t_end) / 2)
            return f"default min(20 s, T/2) = {_num(value)} s", f"{_num(value)} s"
        return "default min(20 s, T/2)", "t_burn = min(20 s, T/2)"
    return f"{_num(burn_in)} s", f"{_num(burn_in)} s"


# ------------------------------------------------------------------------------------------
# sections
def _kinds_text(results: pd.DataFrame) -> str:
    """``; 60 scenario members, 80 sensitivity-design members`` when there is more than one kind."""
    if "kind" not in results or results.empty:
        return ""
    counts = results["kind"].astype(str).value_counts(sort=False)
    if len(counts) < 2:
        return ""
    words = {"scenario": "scenario members", "sensitivity": "sensitivity-design members"}
    return "; " + ", ".join(f"{n} {words.get(kind, kind + ' members')}" for kind, n in counts.items())


def _summary(study: Mapping[str, Any], tables, results: pd.DataFrame, scenarios: list[str]) -> dict[str, Any]:
    simulation = study.get("simulation") or {}
    t_end, dt = simulation.get("t_end"), simulation.get("dt")
    burn_value, burn_phrase = _burn_in_text(simulation)
    n_total = int(len(results))
    n_ok = int((results["status"] == "ok").sum()) if "status" in results else n_total
    facts: list[tuple[str, str]] = [
        ("study", str(study.get("name", "unnamed study"))),
        ("seed", _num(study.get("seed"))),
        ("simulated time T", f"{_num(t_end)} s" if not _is_missing(t_end) else DASH),
        ("time step dt", f"{_num(dt)} s" if not _is_missing(dt) else DASH),
        ("burn-in t_burn", burn_value),
        ("realizations", f"{n_total} ({n_ok} ok, {n_total - n_ok} failed)" + _kinds_text(results)),
        ("scenarios", ", ".join(scenarios) if scenarios else DASH),
    ]
    run = _table(tables, "run")
    if run is not None:
        row = run.iloc[0]
        text = _seconds(row.get("wall_seconds")) + " wall"
        if not _is_missing(row.get("kernel_seconds")):
            text += f", {_seconds(row.get('kernel_seconds'))} in the kernel"
        parts = []
        if not _is_missing(row.get("realizations")):
            parts.append(f"{_num(row.get('realizations'))} realizations")
        if not _is_missing(row.get("chunks")):
            parts.append(f"{_num(row.get('chunks'))} chunks")
        if not _is_missing(row.get("workers")):
            parts.append(f"{_num(row.get('workers'))} workers")
        if parts:
            text += " (" + ", ".join(parts) + ")"
        facts.append(("run time", text))
    provenance = study.get("provenance") or {}
    if provenance:
        facts.append(("made from", f"design {provenance.get('design_hash', DASH)}, results "
                      f"{provenance.get('results_hash', DASH)}, analysis {provenance.get('analysis_digest', DASH)}"))

    headline: list[str] = []
    probabilities = _table(tables, "probabilities")
    if probabilities is not None:
        for scenario in scenarios:
            rows = probabilities[probabilities["scenario"].astype(str) == scenario].set_index("event")
            bits = []
            for event in sf.FIGURE_EVENTS:
                if event in rows.index:
                    r = rows.loc[event]
                    if isinstance(r, pd.DataFrame):
                        r = r.iloc[0]
                    bits.append(f"{sf.SHORT_EVENT_LABELS[event]} = {format_probability(r['estimate'], r['ci_low'], r['ci_high'])}")
            if bits:
                headline.append(f"{scenario}: " + "; ".join(bits))

    n_scenario = int(len(_scenario_members(results)))
    t_text = f"{_num(t_end)} s" if not _is_missing(t_end) else "T"
    dt_text = f"{_num(dt)} s" if not _is_missing(dt) else "a fixed step"
    paragraph = (
        f"This report covers the Monte Carlo study \u201c{study.get('name', 'unnamed study')}\u201d: "
        f"{n_total} realizations of the lateral vibration of a drill collar between two stabilizers "
        f"in a vertical well, with the stabilizer-wall contact phase angle redrawn at random at every "
        f"collision: {n_scenario} members of {len(scenarios)} scenario{'s' if len(scenarios) != 1 else ''} "
        f"({', '.join(scenarios) if scenarios else 'none'})"
        + (f" and {n_total - n_scenario} members of the sensitivity design" if n_total - n_scenario else "")
        + f". Each realization was integrated with fixed-step "
        f"RK4 over {t_text} at dt = {dt_text}. Wall contact is reported in two variants: over the whole run "
        f"[0, T], which includes the start-up transient (started from rest, the first beat can reach nearly "
        f"twice the steady orbit), and after a burn-in of {burn_phrase}, over [t_burn, T]. Claims about steady "
        f"behaviour use the after-burn-in variant, P(contact after burn-in); the backward whirl that matters "
        f"for drilling is the one in wall contact, P(backward whirl in contact). Probabilities carry 95 % "
        f"Wilson intervals."
    )
    if n_total - n_ok:
        paragraph += (f" {n_total - n_ok} realization{'s' if n_total - n_ok != 1 else ''} did not finish with "
                      f"status ok; see Failed members. A member that failed by penetrating the wall counts as "
                      f"a contact in P(contact) (and after burn-in when it failed then); every other "
                      f"probability and every quantile leaves failed members out.")
    return {"facts": facts, "paragraph": paragraph, "headline": headline}


def _probabilities_section(tables, scenarios: list[str]) -> dict[str, Any]:
    probabilities = _table(tables, "probabilities")
    section: dict[str, Any] = {"available": probabilities is not None, "table": None, "figure": None}
    if probabilities is None:
        return section
    frame = probabilities.copy()
    frame["_scenario_rank"] = frame["scenario"].astype(str).map({s: i for i, s in enumerate(scenarios)})
    frame["_event_rank"] = frame["event"].astype(str).map(_event_rank)
    frame = frame.sort_values(["_scenario_rank", "_event_rank"], kind="stable")
    table = HtmlTable(["scenario", "event", "estimate [95 % Wilson interval]", "successes", "n", "failed",
                       "half-width", "meets target"],
                      [False, False, True, True, True, True, True, False], flag=7)
    for _, row in frame.iterrows():
        event = str(row["event"])
        meets = row.get("meets_target")
        table.add([row["scenario"], sf.EVENT_LABELS.get(event, event),
                   format_probability(row["estimate"], row["ci_low"], row["ci_high"]),
                   _num(row.get("successes")), _num(row.get("trials")), _num(row.get("n_failed")),
                   _num(row.get("half_width"), 2), _yes_no(meets)],
                  "" if _is_missing(meets) or bool(meets) else "miss")
    section["table"] = table
    if probabilities["event"].isin(sf.FIGURE_EVENTS).any():
        section["figure"] = _figure(
            lambda: sf.probability_intervals(probabilities, scenarios=scenarios),
            "P(contact after burn-in) and P(backward whirl in contact) per scenario: the dots are the "
            "estimates, the bars their 95 % Wilson intervals.",
            "probabilities of contact after burn-in and of backward whirl in contact per scenario")
    return section


def _distributions_section(tables, results: pd.DataFrame, clearance: float, scenarios: list[str]) -> dict[str, Any]:
    section: dict[str, Any] = {"figure": None, "table": None, "n_excluded": 0}
    members = _scenario_members(results)
    if not members.empty:
        if "status" in members:
            section["n_excluded"] = int((members["status"] != "ok").sum())
        section["figure"] = _figure(
            lambda: sf.quantity_distributions(members, clearance, scenarios=scenarios),
            f"Distributions per scenario over the scenario members with status ok (the sensitivity design, "
            f"which spans the parameter ranges, is not shown here): boxes span the quartiles with the "
            f"median, whiskers 1.5 interquartile ranges, dots are members (at most {sf._STRIP_POINTS} per "
            f"scenario). Maximum displacement r_max in mm with the collar-wall clearance "
            f"c\u2080 = {clearance * 1e3:.1f} mm in red (right of it: wall contact); maximum lateral speed; "
            f"share of the run spent on the wall; mean whirl speed over the analysis window in rad/s and rpm "
            f"(negative: backward whirl).",
            "box plots of r_max, v_max, contact time fraction and mean whirl speed per scenario")
    quantiles = _table(tables, "quantiles")
    if quantiles is not None:
        table = HtmlTable(["scenario", "quantity", "unit", "n", "mean", "5 %", "25 %", "median", "75 %", "95 %"],
                          [False, False, False] + [True] * 7)
        for _, row in quantiles.iterrows():
            unit, scale = QUANTITY_UNITS.get(str(row["quantity"]), ("SI", 1.0))
            values = [row.get(c) for c in ("mean", "q05", "q25", "q50", "q75", "q95")]
            table.add([row["scenario"], row["quantity"], unit, _num(row.get("n"))]
                      + [_num(None if _is_missing(v) else float(v) * scale) for v in values])
        section["table"] = table
    return section


def _sensitivity_section(tables) -> dict[str, Any]:
    sobol = _table(tables, "sobol")
    section: dict[str, Any] = {"available": sobol is not None, "figure": None, "constant": [], "undefined": [],
                               "shares": None, "numbers": None, "design": ""}
    if sobol is None:
        return section
    drawable, constant, undefined = sf.split_sobol(sobol)
    section["constant"] = constant
    section["undefined"] = undefined
    n_base = sobol["n_base"].dropna() if "n_base" in sobol else pd.Series(dtype=float)
    replicates = sobol["replicates"].dropna() if "replicates" in sobol else pd.Series(dtype=float)
    if len(n_base) or len(replicates):
        section["design"] = (f"base sample N = {_num(n_base.iloc[0]) if len(n_base) else DASH}, "
                             f"R = {_num(replicates.iloc[0]) if len(replicates) else DASH} replicates "
                             f"(collision sequences) per parameter point")
    if not drawable.empty:
        section["figure"] = _figure(
            lambda: sf.sobol_indices(sobol),
            "First-order (S1) and total (ST) Sobol indices of the replicate mean E[Y | X] per parameter, "
            "one panel per quantity, with their confidence half-widths as error bars. The aleatory share "
            "E[Var(Y | X)] / Var(Y) in each title is the part of the variance that comes from the random "
            "collision sequence rather than from the parameters.",
            "bar charts of first-order and total Sobol indices per quantity")
        shares = HtmlTable(["quantity", "aleatory share E[Var(Y|X)]/Var(Y)", "largest ST", "status"],
                           [False, True, False, False])
        numbers = HtmlTable(["quantity", "parameter", "S1", "S1 conf", "ST", "ST conf"],
                            [False, False, True, True, True, True])
        for quantity, rows in drawable.groupby("quantity", sort=False):
            share = rows["aleatory_share"].dropna() if "aleatory_share" in rows else pd.Series(dtype=float)
            top = rows.loc[rows["ST"].astype(float).idxmax()] if rows["ST"].notna().any() else None
            status = ", ".join(sorted({str(s) for s in rows["status"].dropna()})) if "status" in rows else DASH
            shares.add([quantity, _num(share.iloc[0], 3) if len(share) else DASH,
                        f"{top['parameter']} ({_num(top['ST'], 3)})" if top is not None else DASH, status])
            for _, row in rows.iterrows():
                numbers.add([quantity, row["parameter"], _num(row.get("S1"), 3), _num(row.get("S1_conf"), 2),
                             _num(row.get("ST"), 3), _num(row.get("ST_conf"), 2)])
        section["shares"] = shares
        section["numbers"] = numbers
    return section


def _convergence_section(tables) -> dict[str, Any]:
    convergence = _table(tables, "convergence_probability")
    convergence_sobol = _table(tables, "convergence_sobol")
    targets = _table(tables, "targets")
    section: dict[str, Any] = {"figure": None, "table": None, "verdict": "", "all_met": True}
    if convergence is not None:
        section["figure"] = _figure(
            lambda: sf.convergence_half_widths(convergence, targets, convergence_sobol),
            "Half-width of the 95 % intervals against the number of realizations, log-log"
            + (" (a: probabilities, b: total Sobol indices)" if convergence_sobol is not None else "")
            + ". Red dashed: the precision target; dotted: the Monte Carlo rate n^-1/2. An estimate is "
              "resolved to its target when its line ends below the red one.",
            "half-width of the confidence intervals against sample size on log-log axes")
    if targets is not None:
        needed = "needed_size" in targets  # optional: the size that would meet the target
        table = HtmlTable(["estimate", "value", "half-width", "target", "met"] + (["needed size"] if needed else [])
                          + ["statement"],
                          [False, True, True, True, False] + ([True] if needed else []) + [False], flag=4)
        missed = 0
        for _, row in targets.iterrows():
            meets = row.get("meets_target")
            if not _is_missing(meets) and not bool(meets):
                missed += 1
            table.add([row.get("estimate"), _num(row.get("value"), 3), _num(row.get("half_width"), 2),
                       _num(row.get("target"), 2), _yes_no(meets)]
                      + ([_num(row.get("needed_size"))] if needed else []) + [row.get("statement", "")],
                      "" if _is_missing(meets) or bool(meets) else "miss")
        section["table"] = table
        total = len(targets)
        section["all_met"] = missed == 0
        section["verdict"] = (f"All {total} estimates meet their precision targets." if missed == 0 else
                              f"{missed} of {total} estimates {'does' if missed == 1 else 'do'} not meet "
                              f"{'its' if missed == 1 else 'their'} precision target yet (marked in red): more realizations are needed before they support a claim.")
    return section


def _failures_section(tables, results: pd.DataFrame) -> dict[str, Any]:
    failures = _failures_table(tables, results)
    n_total = int(pd.to_numeric(failures["n"], errors="coerce").fillna(0).sum()) if len(failures) else len(results)
    n_ok = int(pd.to_numeric(failures["ok"], errors="coerce").fillna(0).sum()) if len(failures) else n_total
    n_failed = n_total - n_ok
    section: dict[str, Any] = {"n_failed": n_failed, "n_total": n_total, "table": None, "members": None,
                               "members_truncated": 0}
    if n_failed == 0:
        section["sentence"] = (
            f"All {n_total} realizations finished with status ok: no member diverged to a non-finite state or "
            f"went deeper than the physical bound into the wall, so every estimate above is over the complete "
            f"sample.")
        return section
    section["sentence"] = (
        f"{n_failed} of {n_total} realizations did not finish with status ok (non_finite: the state diverged; "
        f"penetration: the collar went deeper than the physical bound into the wall). They are counted in the "
        f"column failed of the probabilities table and left out of the distribution plots.")
    table = HtmlTable(["scenario", "n", "ok", "non-finite", "penetration", "failed fraction"],
                      [False, True, True, True, True, True], flag=5)
    for _, row in failures.iterrows():
        failed = not _is_missing(row.get("failed_fraction")) and float(row.get("failed_fraction")) > 0
        table.add([row["scenario"], _num(row.get("n")), _num(row.get("ok")), _num(row.get("non_finite")),
                   _num(row.get("penetration")), _num(row.get("failed_fraction"), 3)], "miss" if failed else "")
    section["table"] = table
    if "status" in results:
        bad = results[results["status"] != "ok"]
        numeric = ("sample_index", "replicate", "failure_time")
        columns = [c for c in ("scenario", "kind", "sample_index", "replicate", "status", "failure_time") if c in bad]
        members = HtmlTable([c.replace("_", " ") + (" (s)" if c == "failure_time" else "") for c in columns],
                            [c in numeric for c in columns])
        for _, row in bad.head(MAX_FAILED_LISTED).iterrows():
            members.add([DASH if c == "sample_index" and not _is_missing(row[c]) and row[c] < 0 else
                         _num(row[c], 6) if c in numeric else
                         (DASH if _is_missing(row[c]) else row[c]) for c in columns])
        section["members"] = members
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


def _trajectories_section(trajectories: pd.DataFrame, clearance: float) -> dict[str, Any]:
    chosen = select_trajectories(trajectories)
    total = int(trajectories["realization"].nunique()) if trajectories is not None and not trajectories.empty else 0
    figures = []
    for realization in chosen:
        frame = trajectories[trajectories["realization"] == realization].sort_values("t")
        scenario = frame["scenario"].iloc[0]
        replicate = frame["replicate"].iloc[0] if "replicate" in frame else None
        title = f"{scenario}, replicate {_num(replicate)} (realization {realization})"
        figures.append(_figure(
            lambda frame=frame, title=title: trajectory_panels(frame, clearance, title),
            f"Realization {realization} ({scenario}, replicate {_num(replicate)}), in the style of the paper's "
            f"Fig. 4: (a) orbit of the collar centre with the clearance circle c\u2080 in red; (b) x(t), y(t) "
            f"with \u00b1c\u2080 dashed; (c) whirl angle and whirl speed; (d, e) phase portraits; (f) the "
            f"stabilizer contact phase angle.",
            f"trajectory panels of realization {realization}", dpi=TRAJECTORY_DPI))
    return {"figures": figures, "total": total, "shown": len(chosen)}


# ------------------------------------------------------------------------------------------
# the paper-reproduction study (rendered only when its tables are given)
REPRODUCTION_TABLES = ("points", "claims", "crossings", "envelope", "audit")
VERDICTS: tuple[str, ...] = ("agrees", "disagrees", "inconclusive", "not testable")
VERDICT_CLASSES = {"agrees": "v-agrees", "disagrees": "v-disagrees", "inconclusive": "v-inconclusive",
                   "not testable": "v-not-testable"}
MAX_HORIZON_SCENARIOS = 8
MONTE_CARLO_NOTE = (
    "Every probability here is a Monte Carlo estimate over random collision sequences (the stabilizer "
    "contact phase angle redrawn at random every 1/f s, eq. 36) with its 95 % Wilson interval, and every "
    "displacement a quantile over those realizations: not the outcome of one trajectory, which is what "
    "each of the paper's figures shows.")

#: the discrete studies: group, anchor, heading, what the paper reports
DISCRETE_STUDIES: tuple[tuple[str, str, str, str], ...] = (
    ("frequency", "repro-frequency", "Collision frequency, air and mud (Figs. 4-5)",
     "The paper (one trajectory per case) finds wall contact and a late backward whirl in air at 0.2, 1 and "
     "5 Hz, the displacement growing with f, and in mud no wall contact, forward whirl and a lateral speed "
     "below 0.2 m/s."),
    ("stabilizer", "repro-stabilizer", "Stabilizer diameter (Fig. 6)",
     "The paper finds the collar on the wall at 306 and 307 mm and inside the clearance at 309 and 310 mm: "
     "the larger the stabilizer, the smaller the lateral vibration."),
    ("rpm", "repro-rpm", "Rotation speed (Fig. 7)",
     "The paper finds no contact at 35 rpm, rare collisions at 40 rpm, growing displacement at 45 rpm and "
     "permanent contact at 50 rpm: increasing the rotation speed promotes the lateral vibration."),
    ("wob", "repro-wob", "Weight on bit (Fig. 8)",
     "The paper finds the orbit inside the clearance at 10 kN, several collisions at 15 kN and the "
     "displacement growing with the weight on bit up to contact at 20 and 25 kN."),
    ("length", "repro-length", "Collar length (Fig. 9)",
     "The paper finds a circular orbit inside the clearance at 12 and 16.5 m, a chaotic orbit growing to "
     "the wall at 21 m and permanent contact at 25.5 m: the longer the collar, the larger the displacement."),
)
SWEEPS: tuple[tuple[str, str, str], ...] = (
    ("rpm_sweep", "rotation speed (Fig. 10)",
     "The paper reads three regions off Fig. 10: the air displacement reaches the clearance at 50.5 rpm "
     "and stays there; the boundary between regions II and III is 67.5 rpm; in mud the displacement stays "
     "far below the clearance at 50.5 rpm."),
    ("length_sweep", "collar length (Fig. 11)",
     "The paper reads three regions off Fig. 11: the air displacement reaches c\u2080 = 41.3 mm at 22.2 m; "
     "the boundary between regions II and III is 23.3 m; in mud it is 24 mm at 22.2 m."),
)


def _laws_of(frame: pd.DataFrame) -> list[str]:
    return [str(v) for v in sf._ordered([str(v) for v in frame["law"].dropna()], rf.LAWS)]


def _law_heading(law: str) -> str:
    return rf.LAW_LABELS.get(law, law)


def _group_points(points: pd.DataFrame | None, group: str) -> pd.DataFrame | None:
    if points is None or "group" not in points:
        return None
    rows = points[points["group"].astype(str) == group]
    return rows if len(rows) else None


def _sample_text(rows: pd.DataFrame) -> str:
    """``M = 400 realizations per point`` (or a range), from the points' ``n``."""
    n = pd.to_numeric(rows["n"], errors="coerce").dropna() if "n" in rows else pd.Series(dtype=float)
    if not len(n):
        return "the realizations of each point"
    low, high = int(n.min()), int(n.max())
    return f"M = {low} realizations per point" if low == high else f"M = {low} to {high} realizations per point"


def _probability_cell(row: Mapping[str, Any], event: str) -> str:
    return format_probability(row.get(f"p_{event}"), row.get(f"p_{event}_low"), row.get(f"p_{event}_high"))


def _quantile_cell(row: Mapping[str, Any], quantity: str, scale: float = 1e3) -> str:
    values = [row.get(f"{quantity}_q{q}") for q in ("50", "05", "95")]
    if _is_missing(values[0]):
        return DASH
    shown = [DASH if _is_missing(v) else f"{float(v) * scale:.3g}" for v in values]
    return f"{shown[0]} [{shown[1]}, {shown[2]}]"


def _points_table(rows: pd.DataFrame) -> HtmlTable:
    """The numbers behind a study figure: one row per scenario."""
    parameter = str(rows["parameter"].dropna().iloc[0]) if rows["parameter"].notna().any() else None
    two = "value2" in rows and rows["value2"].notna().any()
    parameter2 = str(rows["parameter2"].dropna().iloc[0]) if two and rows["parameter2"].notna().any() else None
    table = HtmlTable([rf.parameter_axis_label(parameter)] + ([rf.parameter_axis_label(parameter2)] if two else [])
                      + ["law", "medium", "n", "failed", "P(contact after burn-in)", "P(backward whirl in contact)",
                         "P(backward whirl)", "r_max (mm): median [5 %, 95 %]", "v_max (m/s): median"],
                      [True] + ([True] if two else []) + [False, False, True, True, True, True, True, True, True])
    frame = rows.copy()
    frame["_law"] = frame["law"].astype(str).map(lambda v: rf.LAWS.index(v) if v in rf.LAWS else len(rf.LAWS))
    frame["_medium"] = frame["medium"].astype(str).map(lambda v: rf.MEDIA.index(v) if v in rf.MEDIA else len(rf.MEDIA))
    frame["_value"] = pd.to_numeric(frame["value"], errors="coerce")
    frame["_value2"] = pd.to_numeric(frame["value2"], errors="coerce") if two else 0.0
    for _, row in frame.sort_values(["_law", "_medium", "_value", "_value2"], kind="stable").iterrows():
        failed = row.get("n_failed")
        table.add([rf.format_parameter_value(parameter, row["value"])]
                  + ([rf.format_parameter_value(parameter2, row["value2"])] if two else [])
                  + [row["law"], row["medium"], _num(row.get("n")), _num(failed),
                     _probability_cell(row, "contact_after_burn_in"),
                     _probability_cell(row, "backward_whirl_in_contact"),
                     _probability_cell(row, "backward_whirl"), _quantile_cell(row, "r_max"),
                     _num(row.get("v_max_q50"), 3)],
                  "miss" if not _is_missing(failed) and float(failed) > 0 else "")
    table.flag = 4 + (1 if two else 0)  # the failed column
    return table


def _claims_section(claims: pd.DataFrame | None) -> dict[str, Any]:
    section: dict[str, Any] = {"available": claims is not None, "laws": [], "rows": [], "counts": None}
    if claims is None:
        return section
    frame = claims.copy()
    frame["law"] = frame["law"].astype(str)
    laws = _laws_of(frame)
    section["laws"] = [_law_heading(law) for law in laws]
    for claim_id in sf._ordered(frame["claim_id"].astype(str).tolist()):
        rows = frame[frame["claim_id"].astype(str) == claim_id]
        statements = [str(s) for s in rows["statement"].dropna()] if "statement" in rows else []
        sections = [str(s) for s in rows["section"].dropna()] if "section" in rows else []
        cells = []
        for law in laws:
            mine = rows[rows["law"] == law]
            if mine.empty:
                cells.append({"measured": DASH, "verdict": DASH, "css": "v-none"})
                continue
            row = mine.iloc[0]
            verdict = DASH if _is_missing(row.get("verdict")) else str(row["verdict"]).strip()
            cells.append({"measured": DASH if _is_missing(row.get("measured")) else str(row["measured"]),
                          "verdict": verdict, "css": VERDICT_CLASSES.get(verdict.lower(), "v-none")})
        section["rows"].append({"id": claim_id, "section": sections[0] if sections else DASH,
                                "statement": statements[0] if statements else DASH, "cells": cells})
    words = list(VERDICTS) + sorted({str(v).strip() for v in frame["verdict"].dropna()
                                     if str(v).strip().lower() not in VERDICTS})
    counts = HtmlTable(["law"] + words + ["claims"], [False] + [True] * (len(words) + 1))
    for law in laws:
        verdicts = frame.loc[frame["law"] == law, "verdict"].dropna().astype(str).str.strip()
        lowered = verdicts.str.lower()
        counts.add([_law_heading(law)] + [str(int((lowered == w.lower()).sum())) for w in words]
                   + [str(int((frame["law"] == law).sum()))])
    section["counts"] = counts
    section["words"] = words
    return section


def _discrete_sections(points: pd.DataFrame | None, clearance: float) -> list[dict[str, Any]]:
    sections = []
    for group, anchor, heading, paper in DISCRETE_STUDIES:
        rows = _group_points(points, group)
        section: dict[str, Any] = {"group": group, "anchor": anchor, "heading": heading, "figure": None,
                                   "table": None, "paper": paper}
        if rows is not None:
            parameter = str(rows["parameter"].dropna().iloc[0]) if rows["parameter"].notna().any() else None
            name = rf.parameter_display(parameter)[0]
            media = sf._ordered([str(m) for m in rows["medium"].dropna()], rf.MEDIA)
            section["figure"] = _figure(
                lambda rows=rows: rf.study_bars(rows, group, clearance),
                f"(a) P(contact after burn-in) and (b) P(backward whirl in contact) per {name}, bars with their "
                f"95 % Wilson intervals; (c) median maximum displacement r_max with 5-95 % whiskers against the "
                f"collar-wall clearance c\u2080 = {clearance * 1e3:.1f} mm (red). One bar per restoring law "
                f"(bending and paper)" + (f" and medium ({', '.join(media)}; the second hatched or hollow)"
                                          if len(media) > 1 else f", {media[0] if media else 'one medium'}")
                + f", {_sample_text(rows)}. These are Monte Carlo probabilities over random collision "
                  f"sequences, not the paper's single trajectory per case. {paper}",
                f"bar charts of contact and backward-whirl probabilities and of r_max per {name}, both laws")
            section["table"] = _points_table(rows)
        sections.append(section)
    return sections


def _crossing_table(crossings: pd.DataFrame) -> HtmlTable:
    table = HtmlTable(["sweep", "medium", "law", "P(contact after burn-in) = 0.5 at [95 % interval]",
                       "paper's critical value", "paper value inside the interval", "status"],
                      [False, False, False, True, True, False, False], flag=5)
    frame = crossings.copy()
    rank = {"rpm_sweep": 0, "rpm": 0, "length_sweep": 1, "length": 1}
    frame["_group"] = frame["group"].astype(str).map(lambda g: rank.get(g, 2))
    frame["_medium"] = frame["medium"].astype(str).map(lambda v: rf.MEDIA.index(v) if v in rf.MEDIA else 9)
    frame["_law"] = frame["law"].astype(str).map(lambda v: rf.LAWS.index(v) if v in rf.LAWS else 9)
    for _, row in frame.sort_values(["_group", "_medium", "_law"], kind="stable").iterrows():
        parameter = None if _is_missing(row.get("parameter")) else str(row["parameter"])
        _, unit, scale = rf.parameter_display(parameter)
        estimate, low, high, paper = (row.get(c) for c in ("estimate", "low", "high", "paper_value"))
        suffix = f" {unit}" if unit else ""

        def shown(value: Any) -> str:
            return DASH if _is_missing(value) else f"{float(value) * scale:.4g}"

        if not _is_missing(estimate):
            text = shown(estimate)
            if not (_is_missing(low) and _is_missing(high)):
                text += f" [{shown(low)}, {shown(high)}]"
            text += suffix
        elif not _is_missing(low) and _is_missing(high):  # status 'never': the crossing lies above the range
            text = f"> {shown(low)}{suffix} (P stays below 0.5)"
        elif not _is_missing(high) and _is_missing(low):  # status 'always': below the range
            text = f"< {shown(high)}{suffix} (P stays above 0.5)"
        else:
            text = DASH
        inside = DASH
        if not _is_missing(paper) and not (_is_missing(low) and _is_missing(high)):
            lower = -math.inf if _is_missing(low) else float(low)
            upper = math.inf if _is_missing(high) else float(high)
            inside = "yes" if lower <= float(paper) <= upper else "no"
        group = str(row.get("group"))
        table.add([{"rpm_sweep": "rotation speed", "rpm": "rotation speed", "length_sweep": "collar length",
                    "length": "collar length"}.get(group, group),
                   row.get("medium"), row.get("law"), text,
                   DASH if _is_missing(paper) else (f"{float(paper) * scale:.4g} {unit}".strip()),
                   inside, DASH if _is_missing(row.get("status")) else str(row["status"])],
                  "miss" if inside == "no" else "")
    return table


def _sweeps_section(points: pd.DataFrame | None, crossings: pd.DataFrame | None, clearance: float) -> dict[str, Any]:
    figures = []
    for group, name, paper in SWEEPS:
        rows = _group_points(points, group)
        if rows is None:
            continue
        media = " and ".join(sf._ordered([str(m) for m in rows["medium"].dropna()], rf.MEDIA)) or "each medium"
        figures.append(_figure(
            lambda rows=rows, group=group: rf.sweep_panels(rows, group, crossings, clearance),
            f"Sweep of the {name}, in the style of the paper's figure, one column per restoring law: median "
            f"(line) and 5-95 % band of max|x| and max|y| in {media} against the collar-wall clearance "
            f"c\u2080 = {clearance * 1e3:.1f} mm (red), and P(contact after burn-in) with its 95 % Wilson band, "
            f"the 0.5 level (dashed), the crossing of 0.5 with its interval (diamond) and the paper's critical "
            f"value (dotted); {_sample_text(rows)}. The curves are Monte Carlo quantiles and probabilities over "
            f"random collision sequences, not the paper's single trajectory per point. {paper}",
            f"sweep of max|x|, max|y| and P(contact after burn-in) against the {name}, both laws"))
    return {"figures": figures, "crossings": _crossing_table(crossings) if crossings is not None else None}


def _envelope_table(envelope: pd.DataFrame) -> HtmlTable:
    has_law = "law" in envelope
    table = HtmlTable((["law"] if has_law else []) + ["weight on bit (kN)", "largest rpm, estimate",
                                                      "conservative", "optimistic", "target", "note"],
                      ([False] if has_law else []) + [True, True, True, True, False, False])
    for _, row in envelope.sort_values("weight_on_bit", kind="stable").iterrows():
        wob = row.get("weight_on_bit")
        table.add(([row.get("law")] if has_law else [])
                  + [DASH if _is_missing(wob) else f"{float(wob) / 1e3:.4g}",
                     _num(row.get("rpm_estimate"), 3), _num(row.get("rpm_conservative"), 3),
                     _num(row.get("rpm_optimistic"), 3), _num(row.get("target"), 3),
                     DASH if _is_missing(row.get("note")) else str(row["note"])])
    return table


def _regime_section(points: pd.DataFrame | None, envelope: pd.DataFrame | None) -> dict[str, Any]:
    rows = _group_points(points, "regime")
    section: dict[str, Any] = {"heatmap": None, "envelope_figure": None, "envelope": None,
                               "has_regime": rows is not None}
    if rows is not None:
        section["heatmap"] = _figure(
            lambda: rf.regime_heatmaps(rows, envelope),
            "Regime map over rotation speed (rpm) and weight on bit (kN), one row per restoring law: "
            "P(contact after burn-in), P(backward whirl) over all members and P(backward whirl in contact), each "
            f"cell annotated with its estimate ({_sample_text(rows)}). The white star is the paper's operating "
            "point (45 rpm, 20 kN); the cyan line, where drawn, is the envelope's largest rpm per weight on bit. "
            "Each cell is a Monte Carlo probability over random collision sequences, not the outcome of one "
            "trajectory as in the paper.",
            "heatmaps of contact and backward-whirl probabilities over rpm and weight on bit")
    if envelope is not None:
        section["envelope"] = _envelope_table(envelope)
        section["envelope_figure"] = _figure(
            lambda: rf.envelope_curve(envelope),
            "Operating envelope: the largest rotation speed (rpm) at each weight on bit (kN) for which the "
            "target in the table below holds, as an estimate (line) with the conservative-to-optimistic range "
            "(band; dashed: the conservative limit). Operate below the line. The limit comes from Monte Carlo "
            "probabilities over random collision sequences, so it carries their sampling uncertainty.",
            "largest rotation speed against weight on bit with its conservative and optimistic band")
    return section


def _audit_value(value: Any, scale: float, probability: bool) -> str:
    if _is_missing(value):
        return DASH
    return f"{float(value):.3f}" if probability else f"{float(value) * scale:.4g}"


def _audit_section(audit: pd.DataFrame | None, points: pd.DataFrame | None) -> dict[str, Any]:
    section: dict[str, Any] = {"available": audit is not None, "laws": [], "figure": None, "points": None}
    if audit is not None:
        frame = audit.copy()
        for column in ("law", "case", "quantity"):
            frame[column] = frame[column].astype(str)
        frame["medium"] = frame["medium"].astype(str) if "medium" in frame else ""
        frame["_dt"] = pd.to_numeric(frame["dt"], errors="coerce")
        for law in _laws_of(frame):
            rows = frame[frame["law"] == law]
            dts = sorted(rows["_dt"].dropna().unique(), reverse=True)
            table = HtmlTable(["case", "medium", "quantity", "unit"] + [f"dt = {dt:g} s" for dt in dts] + ["converged"],
                              [False, False, False, False] + [True] * len(dts) + [False], flag=4 + len(dts))
            total = unconverged = 0
            for (case, medium, quantity), part in rows.groupby(["case", "medium", "quantity"], sort=False):
                label, unit, scale = rf.quantity_display(quantity)
                probability = unit == ""
                by_dt = part.drop_duplicates("_dt").set_index("_dt")
                finest_dt = by_dt.index.min()
                cells = []
                for dt in dts:
                    if dt not in by_dt.index:
                        cells.append(DASH)
                        continue
                    r = by_dt.loc[dt]
                    text = _audit_value(r.get("value"), scale, probability)
                    change = r.get("change")
                    if dt != finest_dt and not _is_missing(change):
                        text += (f" ({float(change):+.3f})" if probability else f" ({float(change) * scale:+.3g})")
                    if not _is_missing(r.get("converged")) and not bool(r.get("converged")):
                        text += " ✗"  # this step's value is not within the tolerance of the finest
                    cells.append(text)
                # a quantity has converged when every step agrees with the finest within the tolerance
                flags = [bool(v) for v in part["converged"] if not _is_missing(v)] if "converged" in part else []
                verdict = None if not flags else all(flags)
                total += 1
                if verdict is False:
                    unconverged += 1
                table.add([case, medium, label, unit or "-"] + cells + [_yes_no(verdict)],
                          "miss" if verdict is False else "")
            converged = total - unconverged
            sentence = (f"{_law_heading(law)}: {converged} of {total} quantities converged (every step within the "
                        f"tolerance of the finest)"
                        + (f"; {unconverged} move by more than the tolerance as dt shrinks, so their values are set "
                           f"by the step, not by the model." if unconverged else "."))
            section["laws"].append({"name": _law_heading(law), "table": table, "sentence": sentence,
                                    "good": unconverged == 0})
        paper = [entry for entry in section["laws"] if entry["name"] == _law_heading("paper")]
        if paper:
            section["prediction"] = (
                "MODEL.md section 4 predicts that the paper law does not converge as dt \u2192 0 (its restoring "
                "force K_b r/(r - s\u2080) is singular at r = s\u2080 and each RK4 step over it gives a kick that "
                "depends on where the step lands); " + (
                    "the audit confirms it: the paper law's rows in red do not settle." if not paper[0]["good"] else
                    "in this audit every quantity of the paper law settled, contrary to that prediction."))
        else:
            section["prediction"] = ""
        section["figure"] = _figure(
            lambda: rf.timestep_audit(frame),
            "Time-step audit with common random numbers (the same collision sequences at every dt, so every "
            "change between steps is discretization, not sampling): each quantity against dt on a log axis, one "
            "colour per restoring law, one dash per case; hollow markers: not within the tolerance of the value "
            "at the finest step. A converged quantity is "
            "flat as dt shrinks. The probabilities are Monte Carlo estimates over random collision sequences, "
            "not the paper's single trajectory.",
            "contact probability and median r_max against the time step for both laws")
    rows = _group_points(points, "audit")
    if rows is not None:
        table = HtmlTable(["scenario", "law", "medium", "dt (s)", "n", "P(contact after burn-in)", "P(contact, [0, T])",
                           "r_max (mm): median [5 %, 95 %]"], [False, False, False, True, True, True, True, True])
        frame = rows.assign(_dt=pd.to_numeric(rows["dt"], errors="coerce")).sort_values(
            ["law", "medium", "_dt"], ascending=[True, True, False], kind="stable")
        for _, row in frame.iterrows():
            table.add([row["scenario"], row["law"], row["medium"], _num(row.get("dt")), _num(row.get("n")),
                       _probability_cell(row, "contact_after_burn_in"), _probability_cell(row, "contact"),
                       _quantile_cell(row, "r_max")])
        section["points"] = table
    return section


def _horizon_scenarios(first_contact: pd.DataFrame, points: pd.DataFrame | None) -> tuple[list[str], dict[str, str]]:
    """The scenarios of the horizon figure and their legend labels: the 'frequency' scenarios in air,
    both laws, when the points table has them; else the first scenarios of the curve table."""
    available = set(first_contact["scenario"].astype(str))
    labels: dict[str, str] = {}
    if points is not None and "scenario" in points:
        frame = points[points["scenario"].astype(str).isin(available)].copy()
        candidates = frame[(frame["group"].astype(str) == "frequency") & (frame["medium"].astype(str) == "air")]
        if candidates.empty:
            candidates = frame[frame["group"].astype(str) == "frequency"]
        if candidates.empty:
            candidates = frame[frame["group"].astype(str) != "audit"]
        candidates = candidates.assign(
            _law=candidates["law"].astype(str).map(lambda v: rf.LAWS.index(v) if v in rf.LAWS else 9),
            _value=pd.to_numeric(candidates["value"], errors="coerce")).sort_values(["_law", "_value"], kind="stable")
        for _, row in candidates.head(MAX_HORIZON_SCENARIOS).iterrows():
            parameter = None if _is_missing(row.get("parameter")) else str(row["parameter"])
            name = {"excitation.collision_frequency": "f"}.get(parameter, rf.parameter_display(parameter)[0])
            labels[str(row["scenario"])] = (f"{row['law']}, {row['medium']}, {name} = "
                                            f"{rf.format_parameter_value(parameter, row['value'])}")
        if labels:
            return list(labels), labels
    order = sf._ordered(first_contact["scenario"].astype(str).tolist())[:MAX_HORIZON_SCENARIOS]
    return order, {s: s for s in order}


def _step_value(t: np.ndarray, p: np.ndarray, at: float) -> float:
    """A right-continuous step function's value at ``at``."""
    index = np.searchsorted(t, at, side="right") - 1
    return float(p[index]) if index >= 0 else float("nan")


def _horizon_section(tables, points: pd.DataFrame | None, simulation: Mapping[str, Any]) -> dict[str, Any]:
    first_contact = _table(tables, "first_contact")
    section: dict[str, Any] = {"figure": None, "table": None}
    if first_contact is None or "scenario" not in first_contact:
        return section
    scenarios, labels = _horizon_scenarios(first_contact, points)
    if not scenarios:
        return section
    t_end = simulation.get("t_end")
    t_end = None if _is_missing(t_end) else float(t_end)
    burn = simulation.get("burn_in")
    if _is_missing(burn):  # the default burn-in, min(20 s, T/2)
        burn = None if t_end is None else min(20.0, t_end / 2)
    else:
        burn = float(burn)
    table = HtmlTable(["scenario", "curve", "P(first contact \u2264 T/2)", "P(first contact \u2264 T)",
                       "rise over the last quarter of T", "last first contact (s)"],
                      [False, False, True, True, True, True], flag=4)
    rising = 0
    for scenario in scenarios:
        part = first_contact[first_contact["scenario"].astype(str) == scenario].sort_values("t")
        t = pd.to_numeric(part["t"], errors="coerce").to_numpy(float)
        p = pd.to_numeric(part["probability"], errors="coerce").to_numpy(float)
        horizon_t = t_end if t_end is not None else (float(np.nanmax(t)) if len(t) else float("nan"))
        final, half, late = (_step_value(t, p, horizon_t * k) for k in (1.0, 0.5, 0.75))
        rise = final - late
        steps = t[1:][np.diff(p) > 0] if len(p) > 1 else np.array([])
        last = float(steps.max()) if steps.size else float("nan")
        if np.isfinite(rise) and rise > 0:
            rising += 1
        table.add([scenario, labels.get(scenario, scenario), _num(half, 3), _num(final, 3), _num(rise, 2),
                   _num(last, 4)], "miss" if np.isfinite(rise) and rise > 0 else "")
    section["table"] = table
    section["verdict"] = (
        f"In {rising} of the {len(scenarios)} scenarios drawn the probability of a first contact still rises over "
        f"the last quarter of T (marked in red): there T may be too short to reach every contact that would happen."
        if rising else
        f"In none of the {len(scenarios)} scenarios drawn does the probability of a first contact rise over the last "
        f"quarter of T: a longer horizon would not have found new contacts at this sample size.")
    section["good"] = rising == 0
    section["figure"] = _figure(
        lambda: rf.horizon(first_contact, scenarios, labels, burn, t_end),
        "Horizon check: the empirical probability that a realization has touched the wall by time t, "
        "P(first contact \u2264 t), with its pointwise 95 % interval, censored at T (solid: bending law, dashed: "
        "paper law). A curve that is flat well before T says T was long enough for the contact probability to "
        "settle. The curves are Monte Carlo estimates over random collision sequences, not one trajectory.",
        "probability of a first wall contact by time t for representative scenarios")
    return section


def _reproduction_section(study: Mapping[str, Any], tables, clearance: float) -> dict[str, Any]:
    """The paper-reproduction part of the report; ``enabled`` only when one of its tables is given."""
    present = {name: _table(tables, name) for name in REPRODUCTION_TABLES}
    if all(frame is None for frame in present.values()):
        return {"enabled": False}
    points = present["points"]
    simulation = study.get("simulation") or {}
    return {
        "enabled": True,
        "note": MONTE_CARLO_NOTE,
        "claims": _claims_section(present["claims"]),
        "studies": _discrete_sections(points, clearance),
        "sweeps": _sweeps_section(points, present["crossings"], clearance),
        "regime": _regime_section(points, present["envelope"]),
        "audit": _audit_section(present["audit"], points),
        "horizon": _horizon_section(tables, points, simulation),
    }


# ------------------------------------------------------------------------------------------
#: Per-scenario sections (probabilities, distributions) list at most this many scenarios.
MAX_BASE_SCENARIOS = 16


def build_context(study: Mapping[str, Any], tables: Mapping[str, pd.DataFrame], results: pd.DataFrame,
                  trajectories: pd.DataFrame) -> dict[str, Any]:
    """Everything the template needs, figures already embedded (and closed)."""
    tables = dict(tables or {})
    results = results if results is not None else pd.DataFrame()
    trajectories = trajectories if trajectories is not None else pd.DataFrame()
    clearance = study.get("derived_collar_clearance")
    clearance = DEFAULT_COLLAR_CLEARANCE if _is_missing(clearance) else float(clearance)
    scenarios = _scenario_order(tables, results)
    if len(scenarios) > MAX_BASE_SCENARIOS and _table(tables, "points") is not None:
        # a reproduction study has hundreds of generated scenarios: the per-scenario sections
        # show the collision-frequency study (Figs. 4-5) and the named cases; the reproduction
        # sections below show the rest by study
        points = tables["points"]
        keep = set(points.loc[points["group"].isin(["", "frequency"]), "scenario"].astype(str))
        scenarios = [name for name in scenarios if name in keep][:MAX_BASE_SCENARIOS]
        keep = set(scenarios)
        for name in ("probabilities", "quantiles", "convergence_probability"):
            if _table(tables, name) is not None and "scenario" in tables[name]:
                tables[name] = tables[name][tables[name]["scenario"].astype(str).isin(keep)]
        if _table(tables, "targets") is not None:  # labels read "P(event) <scenario>"
            labels = tables["targets"]["estimate"].astype(str)
            tables["targets"] = tables["targets"][
                ~labels.str.startswith("P(") | labels.map(lambda text: text.rsplit(" ", 1)[-1] in keep)]
        if "scenario" in results:
            results = results[results["scenario"].astype(str).isin(keep) | (results.get("kind") != "scenario")]
    config_yaml = yaml.safe_dump(_plain(study), sort_keys=False, default_flow_style=False, allow_unicode=True)
    return {
        "title": f"BHA vibration-collision study: {study.get('name', 'unnamed study')}",
        "provenance": dict(study.get("provenance") or {}),
        "summary": _summary(study, tables, results, scenarios),
        "config_yaml": config_yaml,
        "clearance_mm": clearance * 1e3,
        "probabilities": _probabilities_section(tables, scenarios),
        "distributions": _distributions_section(tables, results, clearance, scenarios),
        "sensitivity": _sensitivity_section(tables),
        "convergence": _convergence_section(tables),
        "failures": _failures_section(tables, results),
        "trajectories": _trajectories_section(trajectories, clearance),
        "reproduction": _reproduction_section(study, tables, clearance),
    }


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(Path(__file__).parent)),
                              autoescape=True, undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True)


def render_report(study: dict, tables: dict[str, pd.DataFrame], results: pd.DataFrame,
                  trajectories: pd.DataFrame, out_path: str | os.PathLike) -> Path:
    """Write the self-contained HTML report of a study to ``out_path`` and return its path.

    The file is written under a temporary name in the same folder and renamed into place
    (``os.replace``), so a reader never sees half a report.

    Parameters
    ----------
    study : the study configuration as a plain dict; used: ``name``, ``seed``,
        ``simulation.t_end``, ``simulation.dt``, ``simulation.burn_in`` and
        ``derived_collar_clearance`` (m, default 0.0413); all of it is shown as YAML.
    tables : the analysis tables by name: ``probabilities``, ``quantiles``, ``sobol`` (optional),
        ``convergence_probability``, ``convergence_sobol`` (optional), ``targets``, ``failures``
        (derived from ``results`` when missing) and ``run`` (optional, one row). A missing or
        empty table leaves its section with a sentence saying so. The reproduction study adds
        ``points`` (one row per scenario: group, medium, law, parameter values, probabilities with
        Wilson bounds, quantiles), ``claims``, ``crossings``, ``envelope`` and ``audit``; with any
        of them the report gets the reproduction sections (each part whose rows are missing says so
        in a sentence), and ``first_contact`` then gives the horizon figure.
    results : one row per realization (scenario, kind, replicate, status, quantities in SI).
    trajectories : long table of recorded realizations (realization, scenario, replicate, t, x,
        y, vx, vy, r, theta, whirl_speed, phi); at most six are drawn, one per scenario first.
    out_path : the HTML file to write; its folder is created if needed.
    """
    out_path = Path(out_path)
    html = _environment().get_template(TEMPLATE_NAME).render(**build_context(study, tables, results, trajectories))
    out_path.parent.mkdir(parents=True, exist_ok=True)
    handle = tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=out_path.parent, prefix=f".{out_path.name}.",
                                         suffix=".tmp", delete=False)
    try:
        with handle:
            handle.write(html)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(handle.name, 0o644)  # NamedTemporaryFile creates 0600; a report is for reading
        os.replace(handle.name, out_path)
    finally:
        if os.path.exists(handle.name):
            os.unlink(handle.name)
    return out_path
