"""The first screen of a report: what it decides and what was studied.

- the verdict table of a design review: one row per candidate, one column per case, each cell the
  first-contact rate per hour with its interval, the ratio to the baseline's rate with its
  interval and the verdict, and P(contact within the exposure) (the ``verdicts`` table);
- each candidate's safe rotation speeds at every weight on bit of the envelope (``envelope_bands``);
- what was studied: the baseline BHA in SI and field units and each candidate's differences
  (``designs``), the window the rates count in words, and a schematic of the BHA in its hole.

Every number comes from an analysis table (:mod:`pipeline.analysis.verdicts`); nothing is
computed here but unit conversions.
"""

from __future__ import annotations

from typing import Any, Mapping

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.patches import Circle, Rectangle

from ..reference.quantities import in_kN, in_mm
from ..analysis.envelope.rate_envelope import range_words
from ..reference.vocabulary import DASH
from .cells import HtmlTable, embed_figure, is_missing, labelled, table
from .style import figure_style

# Field units, exact by definition (NIST SP 811): the inch, the foot, the pound-force and the US
# gallon, so 1 ppg = 0.45359237 kg / 3.785411784e-3 m^3.
METRE_PER_INCH = 0.0254
METRE_PER_FOOT = 0.3048
NEWTON_PER_KLBF = 4448.2216152605
KG_M3_PER_PPG = 0.45359237 / 3.785411784e-3

#: The verdicts' colours: Okabe and Ito's colour-blind-safe palette (blue, vermilion, grey).
VERDICT_COLOURS = {"safer": "#0072B2", "riskier": "#D55E00", "indistinguishable": "#6c757d",
                   "unknown": "#adb5bd", "baseline": "#1d232a"}

#: The event the first screen decides on: the first wall contact (the envelope's default event).
DECISION_EVENT = "contact"


def _inches(metres: float) -> str:
    return f"{metres / METRE_PER_INCH:.2f}".rstrip("0").rstrip(".") + " in"


def _length_mm(metres: float) -> str:
    return f"{in_mm(metres):.4g} mm ({_inches(metres)})"


#: The quantities of "what was studied": a label, the BHA keys it reads and its text in SI and
#: field units.
def _geometry_cells(row: Mapping[str, float]) -> dict[str, str]:
    stabilizer = (row["borehole.diameter"] - row["stabilizer.diameter"]) / 2
    collar = (row["borehole.diameter"] - row["collar.outer_diameter"]) / 2
    return {
        "collar OD / ID": f"{in_mm(row['collar.outer_diameter']):.4g} / {in_mm(row['collar.inner_diameter']):.4g} mm "
                          f"({_inches(row['collar.outer_diameter'])} / {_inches(row['collar.inner_diameter'])})",
        "span between stabilizers": f"{row['collar.length']:.4g} m ({row['collar.length'] / METRE_PER_FOOT:.1f} ft)",
        "stabilizer gauge": _length_mm(row["stabilizer.diameter"]),
        "hole": _length_mm(row["borehole.diameter"]),
        "radial clearance, stabilizer / collar": f"{in_mm(stabilizer):.3g} / {in_mm(collar):.3g} mm",
        "weight on bit": f"{in_kN(row['operation.weight_on_bit']):.4g} kN "
                         f"({row['operation.weight_on_bit'] / NEWTON_PER_KLBF:.3g} klbf)",
        "mass eccentricity": f"{in_mm(row['collar.eccentricity']):.3g} mm",
        "collisions": f"every {1 / row['excitation.collision_frequency']:.3g} s",
    }


def _fluid_cell(rows: pd.DataFrame) -> list[str]:
    return [f"{r.medium}: {r.fluid_density:.4g} kg/m\u00b3 ({r.fluid_density / KG_M3_PER_PPG:.3g} ppg), "
            f"wall friction {r.friction:.2g}" for r in rows.itertuples()]


def reviewed_table(designs: pd.DataFrame) -> HtmlTable:
    """The studied BHA, one column per design: the first (the baseline, or the study's one design)
    in SI and field units, the others only where they differ from it ("same" elsewhere)."""
    frame = designs.rename(columns={"fluid.density": "fluid_density", "contact.friction_coefficient": "friction"})
    names = list(dict.fromkeys(designs["candidate"]))
    reference = names[0]
    keys = [c for c in designs.columns if c not in ("candidate", "medium", "role")]
    shown = {"collar.outer_diameter", "collar.inner_diameter", "collar.length", "stabilizer.diameter",
             "borehole.diameter", "operation.weight_on_bit", "collar.eccentricity",
             "excitation.collision_frequency", "fluid.density", "contact.friction_coefficient"}
    columns = {}
    base_row = designs[designs["candidate"] == reference].iloc[0]
    for name in names:
        design = designs[designs["candidate"] == name].iloc[0]
        cells = _geometry_cells(design)
        cells["fluid"] = _fluid_cell(frame[frame["candidate"] == name])
        cells["other differences"] = ", ".join(
            f"{k} = {design[k]:.6g}" for k in keys if k not in shown and design[k] != base_row[k]) or DASH
        columns[name] = cells
    role = designs["role"].iloc[0]
    headings = [f"{reference} (baseline)" if role == "baseline" else (reference or "the study's base BHA"), *names[1:]]
    out = HtmlTable(["", *headings], [False] * (1 + len(names)))
    for quantity, value in columns[reference].items():
        if quantity == "other differences" and all(columns[n][quantity] == DASH for n in names):
            continue
        out.add([quantity, value] + [("same" if columns[n][quantity] == value and quantity != "other differences"
                                      else columns[n][quantity]) for n in names[1:]])
    return out


def _case_heading(rows: pd.DataFrame) -> str:
    row = rows.iloc[0]
    return f"{row['case']}: {row['rpm']:g} rpm, {in_kN(row['weight_on_bit']):g} kN, {row['medium']}"


def _short_note(note: str) -> str:
    return note.split(":")[0] if note else ""


def verdict_cell(row) -> list[Any]:
    """One candidate and case: the rate, the ratio and verdict, P(within the exposure)."""
    if is_missing(row.rate_per_hour):
        rate = labelled(f"no rate: {_short_note(row.note)}", row.note)
    else:
        rate = f"{row.rate_per_hour:.3g} /h [{row.rate_low:.3g}, {row.rate_high:.3g}]"
    if row.verdict == "baseline":
        ratio = "baseline"
    elif is_missing(row.rate_per_hour):
        ratio = row.verdict
    elif is_missing(row.ratio):
        ratio = labelled(f"{row.verdict}: {_short_note(row.note)}", row.note) if row.note else row.verdict
    else:
        ratio = f"\u00d7{row.ratio:.3g} [{row.ratio_low:.3g}, {row.ratio_high:.3g}]: {row.verdict}"
    lines = [rate, ratio]
    path = str(row.note).split("settled at ", 1)
    if len(path) == 2 and " s after: " in path[1]:  # the rate's horizon and members came about by a path: say which
        horizon, why = path[1].split(" s after: ", 1)
        lines.append(labelled(f"settled at {horizon} s", f"settled at {horizon} s after: {why}"))
    if not is_missing(row.p_exposure):
        lines.append(f"P({row.exposure:g} h) {row.p_exposure:.2f} [{row.p_exposure_low:.2f}, "
                     f"{row.p_exposure_high:.2f}]")
    return lines


def verdict_html(verdicts: pd.DataFrame, event: str = DECISION_EVENT) -> HtmlTable | None:
    """Candidates (rows) against cases (columns): :func:`verdict_cell` in each."""
    rows = verdicts[verdicts["event"] == event]
    if rows.empty:
        return None
    cases = list(dict.fromkeys(rows["case"]))
    headings = [_case_heading(rows[rows["case"] == case]) for case in cases]
    out = HtmlTable(["candidate", *headings], [False] * (1 + len(cases)), collapse_above=64)
    for candidate, group in rows.groupby("candidate", sort=False):
        by_case = {r.case: r for r in group.itertuples()}
        verdicts_here = {r.verdict for r in group.itertuples()}
        css = "miss" if "riskier" in verdicts_here else ""
        out.add([candidate] + [verdict_cell(by_case[c]) if c in by_case else DASH for c in cases], css)
    return out


def _spans(rows: pd.DataFrame, kind: str) -> str:
    parts = []
    for row in rows[rows["kind"] == kind].sort_values("rpm_from").itertuples():
        if hasattr(row, "to_low"):  # a rate target's: each end an edge with its interval
            parts.append(range_words(row) + (f" ({row.note})" if row.note else ""))
            continue
        span = f"{row.rpm_from:g}" if row.rpm_from == row.rpm_to else f"{row.rpm_from:g}-{row.rpm_to:g}"
        # a band the looks could not decide is classified by its estimate: say so
        parts.append(span if getattr(row, "certain", True) else f"{span} (by estimate)")
    return ", ".join(parts) or "none"


def safe_speeds_html(bands: pd.DataFrame) -> HtmlTable:
    """Each candidate's safe rotation speeds (rpm) at every weight on bit of the envelope."""
    weights = sorted(bands["weight_on_bit"].unique())
    out = HtmlTable(["candidate", *[f"safe at {in_kN(w):g} kN (rpm)" for w in weights]], [False] * (1 + len(weights)))
    for candidate, rows in bands.groupby("candidate", sort=False):
        out.add([candidate or "design"] + [_spans(rows[rows["weight_on_bit"] == w], "safe") for w in weights])
    return out


def window_words(rates: pd.DataFrame | None, settings: Mapping[str, Any]) -> str:
    """What the rates and probabilities count, in words."""
    t_end = float(settings.get("t_end", float("nan")))
    if rates is None or rates.empty:
        burn = float(settings.get("burn_in", float("nan")))
        return (f"Probabilities count events in the {t_end - burn:g} s after a {burn:g} s start-up of each "
                f"{t_end:g} s run: a share of short runs, not a rate per hour of drilling.")
    exposure = float(rates["exposure"].iloc[0])
    shown = rates[(rates["case"] != "envelope") & (rates["event"] == "contact")]
    shown = shown if len(shown) else rates
    burn, horizon = shown["burn_in_s"].astype(float), shown["t_end_s"].astype(float)

    def spread(values) -> str:
        return f"{values.min():g} s" if values.min() == values.max() else f"{values.min():g}-{values.max():g} s"

    chance = (f"P({exposure:g} h) = 1 - exp(-rate x {exposure:g} h) is the chance of at least one contact in "
              f"{exposure:g} h of drilling at that point while the rate holds.")
    members = (horizon != t_end).to_numpy()  # rate members: read where the hazard has settled
    settled = (f"over the late half of {'each' if members.all() else 'its'} case's horizon "
               f"({spread(horizon[members])}; from {spread(burn[members])}), where the hazard has settled: it is "
               "checked against the quarter before, and a case whose two disagree gets more members, then twice "
               "the horizon") if members.any() else ""
    full_runs = (f"in each {t_end:g} s run after a start-up transient that the stationarity tests remove "
                 f"({spread(burn[~members])})") if not members.all() else ""
    if settled and full_runs:
        named = ", ".join(dict.fromkeys(shown.loc[members, "case"].astype(str)))
        return (f"Rates count first wall contacts per hour of drilling: {named} on rate members {settled}; the other "
                f"cases {full_runs}. " + chance)
    return f"Rates count first wall contacts per hour of drilling {settled or full_runs}" + (
        ". " if settled else "; ") + chance


def bha_schematic(designs: pd.DataFrame):
    """The baseline BHA in its hole: cross-sections at a stabilizer and at mid-span to scale, and
    the span in elevation (radial scale exaggerated)."""
    row = designs.iloc[0]
    hole, stabilizer = in_mm(row["borehole.diameter"]), in_mm(row["stabilizer.diameter"])
    outer, inner, length = in_mm(row["collar.outer_diameter"]), in_mm(row["collar.inner_diameter"]), row["collar.length"]
    with figure_style("white"):
        fig, axes = plt.subplots(1, 3, figsize=(9.5, 3.3), layout="constrained",
                                 gridspec_kw={"width_ratios": [1, 1, 1.6]})
        for ax, title, ring in ((axes[0], "at a stabilizer (to scale)", stabilizer),
                                (axes[1], "at mid-span, centred (to scale)", None)):
            ax.add_patch(Circle((0, 0), hole / 2 + 12, color="#c9b79c"))
            ax.add_patch(Circle((0, 0), hole / 2, color="white"))
            if ring is not None:
                ax.add_patch(Circle((0, 0), ring / 2, color="#8a94a0"))
            ax.add_patch(Circle((0, 0), outer / 2, color="#4a5562"))
            ax.add_patch(Circle((0, 0), inner / 2, color="white"))
            limit = hole / 2 + 14
            ax.set_xlim(-limit, limit)
            ax.set_ylim(-limit, limit)
            ax.set_aspect("equal")
            ax.axis("off")
            ax.set_title(title)
        clearance = (hole - stabilizer) / 2
        axes[0].annotate(f"{clearance:.3g} mm to the wall", (stabilizer / 2, 0), (0, -hole / 2 - 10), ha="center",
                         arrowprops={"arrowstyle": "->", "color": "black"})
        axes[1].annotate(f"c\u2080 = {(hole - outer) / 2:.3g} mm", ((outer / 2 + hole / 2) / 2, 0),
                         (0, -hole / 2 - 10), ha="center", arrowprops={"arrowstyle": "->", "color": "black"})
        ax = axes[2]
        ax.add_patch(Rectangle((-hole / 2, -0.6), hole, length + 1.2, color="white", ec="#c9b79c", lw=3))
        ax.add_patch(Rectangle((-outer / 2, 0), outer, length, color="#4a5562"))
        for z in (0.0, length):
            ax.add_patch(Rectangle((-stabilizer / 2, z - 0.4), stabilizer, 0.8, color="#8a94a0"))
        ax.annotate("", (hole / 2 + 20, 0), (hole / 2 + 20, length), arrowprops={"arrowstyle": "<->"})
        ax.text(hole / 2 + 28, length / 2, f"L = {length:.3g} m", va="center")
        ax.set_xlim(-hole / 2 - 10, hole / 2 + 110)
        ax.set_ylim(-1.5, length + 1.5)
        ax.set_xlabel("radius (mm)")
        ax.set_ylabel("depth along the span (m)")
        ax.set_title("the span, stabilizers at both ends\n(radial scale exaggerated)")
        ax.spines[["top", "right"]].set_visible(False)
    return fig


def worst_html(worst: pd.DataFrame) -> HtmlTable:
    """The worst members by each criterion, with the replay command."""
    out = HtmlTable(["design", "scenario", "worst by", "value", "realization", "replay with"],
                    [False, False, False, True, True, False])
    for row in worst.itertuples():
        if row.criterion.startswith("peak_contact_force"):
            criterion, value = "peak contact force after burn-in", f"{in_kN(row.value):.4g} kN"
        else:
            criterion, value = "time on the wall after burn-in", f"{row.value:.1%}"
        out.add([row.candidate or DASH, row.scenario, criterion, value, str(row.realization), row.command])
    return out


def decision_section(tables: Mapping[str, pd.DataFrame]) -> dict[str, Any]:
    """The template's first-screen context: ``enabled`` when the analysis wrote ``designs``."""
    designs = table(tables, "designs")
    if designs is None:
        return {"enabled": False}
    # the baseline first: the other rows say how they differ from it
    designs = pd.concat([designs[designs["role"] == "baseline"], designs[designs["role"] != "baseline"]],
                        ignore_index=True)
    settings = table(tables, "settings")
    settings = {} if settings is None else settings.iloc[0].to_dict()
    verdicts, bands = table(tables, "verdicts"), table(tables, "envelope_bands")
    section = {"enabled": True, "verdicts": None, "safe_speeds": None, "reviewed": reviewed_table(designs),
               "window": window_words(table(tables, "rates"), settings), "baseline": None}
    if verdicts is not None:
        section["verdicts"] = verdict_html(verdicts)
        baseline = verdicts[verdicts["verdict"] == "baseline"]
        section["baseline"] = str(baseline["candidate"].iloc[0]) if len(baseline) else None
    if bands is not None and "target_per_hour" in bands:
        section["safe_speeds"] = safe_speeds_html(bands)
        section["safe_target"] = f"{bands['event'].iloc[0]} rate <= {bands['target_per_hour'].iloc[0]:g} per hour"
    worst = table(tables, "worst_members")
    scenarios = table(tables, "scenarios")
    if worst is not None and scenarios is not None and "shown" in scenarios:
        # the scenarios the report's other sections show (a reproduction study has hundreds)
        shown = set(scenarios.loc[scenarios["shown"].astype(bool), "scenario"].astype(str))
        worst = worst[worst["scenario"].astype(str).isin(shown) | (worst["candidate"].astype(str) != "")]
    if worst is not None and len(worst):
        section["worst"] = worst_html(worst)
    section["schematic"] = embed_figure(
        lambda: bha_schematic(designs),
        "The studied BHA in its hole. Left and middle: cross-sections to scale, hole (white, in rock), stabilizer "
        "(light grey), collar (dark grey) around its bore. Right: the span between the two stabilizers; the "
        "radial scale is exaggerated against the length. The candidates' differences are in the Conclusions' table of what was studied.",
        f"schematic of the BHA: a {in_mm(designs.iloc[0]['collar.outer_diameter']):.4g} mm collar between "
        f"stabilizers {designs.iloc[0]['collar.length']:.3g} m apart in a "
        f"{in_mm(designs.iloc[0]['borehole.diameter']):.4g} mm hole")
    return section
