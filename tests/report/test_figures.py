"""The figure functions of the report, drawn from small constructed tables: every figure fits the
page (at most MAX_WIDTH inches wide, nothing drawn outside it), every text is at least 9 pt, the
global rcParams stay as they were, and the figure-specific promises hold (the Sobol bars flag an
estimate outside [0, 1], the convergence figure has one panel per Sobol quantity, scenario
labels passed in are the labels drawn, ...). Fast: no study is run here."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.container import ErrorbarContainer
from matplotlib.text import Text

from pipeline.analysis.sobol import outside_unit_interval
from pipeline.reference.paper import Role
from pipeline.report import reproduction_figures as rf
from pipeline.report import study_figures as sf
from pipeline.report.style import MAX_WIDTH, SMALL_PT, figure_style, panel_grid
from pipeline.reference.vocabulary import EVENTS, HEADLINE_EVENTS, QUANTITIES, parameter

CLEARANCE = 0.0413  # m
EVENTS_DRAWN = ("contact_after_burn_in", "backward_whirl_in_contact")
LONG_NAMES = [f"frequency/{medium}/{law}/collision_frequency={f:g}"
              for medium in ("air", "mud") for law in ("bending", "paper") for f in (0.2, 1.0, 5.0)]
SHORT = {name: f"{name.split('/')[1]}, f = {name.split('=')[1]} Hz, {name.split('/')[2]}" for name in LONG_NAMES}
SOBOL_PARAMETERS = ("stabilizer.diameter", "operation.rpm", "operation.weight_on_bit", "collar.length",
                    "collar.eccentricity", "contact.friction_coefficient", "excitation.collision_frequency")
SOBOL_QUANTITIES = ("r_max", "contact_time_fraction_after_burn_in", "mean_whirl_speed", "contacted_after_burn_in")


# ------------------------------------------------------------------------------------------
# what every figure must satisfy
def _texts(fig) -> list[Text]:
    """The texts a reader sees: visible, non-empty, in a visible axes (or on the figure)."""
    shown = []
    for text in fig.findobj(Text):
        if not text.get_text().strip() or not text.get_visible():
            continue
        axes = text.axes
        if axes is not None and not axes.get_visible():
            continue
        shown.append(text)
    return shown


def check_figure(fig) -> None:
    """At most MAX_WIDTH wide, every text >= 9 pt, nothing drawn outside the figure."""
    width, height = fig.get_size_inches()
    assert width <= MAX_WIDTH + 1e-9, f"{width:.2f} in wide"
    fig.canvas.draw()
    small = sorted({(t.get_text()[:40], t.get_fontsize()) for t in _texts(fig) if t.get_fontsize() < SMALL_PT})
    assert not small, f"texts under {SMALL_PT} pt: {small}"
    box = fig.get_tightbbox(fig.canvas.get_renderer())  # inches
    slack = 0.05
    assert box.x0 >= -slack and box.y0 >= -slack and box.x1 <= width + slack and box.y1 <= height + slack, \
        f"drawn outside the {width:.2f} x {height:.2f} in figure: {box}"


def draw(make, *args, **kwargs):
    """Call a figure function, check that it leaves the global rcParams alone and returns an open
    figure, and check the figure; the caller closes it."""
    before = dict(matplotlib.rcParams)
    fig = make(*args, **kwargs)
    assert dict(matplotlib.rcParams) == before, "the figure function changed the global rcParams"
    assert plt.fignum_exists(fig.number)
    check_figure(fig)
    return fig


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _legend_texts(fig) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    for sub in getattr(fig, "subfigs", []):
        legends += list(sub.legends)
    return [t.get_text() for legend in legends for t in legend.get_texts()]


def _columns(axes) -> int:
    """How many panels side by side: distinct left edges."""
    return len({round(ax.get_position().x0, 3) for ax in axes})


# ------------------------------------------------------------------------------------------
# constructed tables
def probabilities(scenarios) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    rows = []
    for scenario in scenarios:
        for event in EVENTS_DRAWN:
            p = float(rng.uniform())
            rows.append({"scenario": scenario, "event": event, "estimate": p, "ci_low": max(0.0, p - 0.1),
                         "ci_high": min(1.0, p + 0.1)})
    return pd.DataFrame(rows)


def results(scenarios, n: int = 20) -> pd.DataFrame:
    rng = np.random.default_rng(4)
    frames = []
    for k, scenario in enumerate(scenarios):
        touched = rng.uniform(size=n) < 0.5
        frames.append(pd.DataFrame({
            "scenario": scenario, "kind": "scenario", "status": "ok",
            "r_max": rng.uniform(0.02, 0.045, n), "v_max": rng.uniform(0.1, 0.3, n),
            "contact_time_fraction": np.where(touched, rng.uniform(0, 0.01, n), 0.0),
            "mean_whirl_speed": rng.normal(5.0 - k, 1.0, n),
            "peak_contact_force_after_burn_in": np.where(touched, rng.uniform(1e5, 4e5, n), 0.0),
            "impact_count_after_burn_in": np.where(touched, rng.integers(1, 5, n), 0).astype(float),
        }))
    frame = pd.concat(frames, ignore_index=True)
    frame.loc[3, "status"] = "penetration"
    return frame


def sobol(quantities=SOBOL_QUANTITIES, parameters=SOBOL_PARAMETERS, wild: bool = True) -> pd.DataFrame:
    rng = np.random.default_rng(5)
    rows = []
    for q in quantities:
        for p in parameters:
            rows.append({"quantity": q, "parameter": p, "S1": float(rng.uniform(0, 0.6)), "S1_conf": 0.1,
                         "ST": float(rng.uniform(0.05, 0.9)), "ST_conf": 0.15, "status": "ok",
                         "aleatory_share": 0.05})
    frame = pd.DataFrame(rows)
    if wild:  # what SALib gives on a small design
        frame.loc[(frame["quantity"] == quantities[0]) & (frame["parameter"] == parameters[1]), "ST"] = 2.13
        frame.loc[(frame["quantity"] == quantities[0]) & (frame["parameter"] == parameters[2]), "S1"] = -0.54
        frame.loc[(frame["quantity"] == quantities[-1]) & (frame["parameter"] == parameters[0]), "S1"] = -0.08
        # sampling noise around an index of 0: read as 0, not flagged
        frame.loc[(frame["quantity"] == quantities[-1]) & (frame["parameter"] == parameters[1]), "S1"] = -0.03
    return frame


def convergence_probability(scenarios, sizes=(8, 16, 32, 64)) -> pd.DataFrame:
    rows = [{"scenario": s, "event": e, "sample_size": n, "half_width": 0.5 / math.sqrt(n) * (1 + 0.05 * k)}
            for k, s in enumerate(scenarios) for e in EVENTS_DRAWN for n in sizes]
    return pd.DataFrame(rows)


def convergence_sobol(quantities=SOBOL_QUANTITIES, parameters=SOBOL_PARAMETERS, sizes=(64, 128, 256, 512)):
    rows = [{"quantity": q, "parameter": p, "sample_size": n, "ST_conf": (1 + k) / math.sqrt(n), "ST": 0.3}
            for q in quantities for k, p in enumerate(parameters) for n in sizes]
    return pd.DataFrame(rows)


def targets(scenarios, quantities=SOBOL_QUANTITIES) -> pd.DataFrame:
    rows = [{"kind": "probability", "scenario": s, "event": e, "quantity": "", "target": 0.05}
            for s in scenarios for e in EVENTS_DRAWN]
    rows += [{"kind": "sobol", "scenario": "", "event": "", "quantity": q, "target": 0.05} for q in quantities]
    return pd.DataFrame(rows)


def view(role: Role, key: str, values, laws=("bending", "paper"), media=("air", "mud"),
         key2: str = "", values2=(math.nan,)) -> pd.DataFrame:
    """Rows of the scenario view for one role."""
    rng = np.random.default_rng(6)
    rows = []
    for law in laws:
        for medium in media:
            for value in values:
                for value2 in values2:
                    row = {"scenario": f"{role.value}/{medium}/{law}/{key}={value:g},{value2:g}", "group": role.value,
                           "role": role.value, "medium": medium, "law": law, "parameter": key, "value": value,
                           "parameter2": key2, "value2": value2, "dt": 1e-4, "n": 48, "n_failed": 0}
                    for event in ("contact_after_burn_in", "backward_whirl", "backward_whirl_in_contact"):
                        p = float(rng.uniform())
                        row |= {f"p_{event}": p, f"p_{event}_low": max(0.0, p - 0.1),
                                f"p_{event}_high": min(1.0, p + 0.1)}
                    for q in ("x_max", "y_max", "r_max"):
                        middle = float(rng.uniform(0.02, 0.04))
                        row |= {f"{q}_q05": middle - 0.005, f"{q}_q50": middle, f"{q}_q95": middle + 0.005}
                    rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------
def test_style_is_local_and_wraps_panels():
    before = dict(matplotlib.rcParams)
    with figure_style():
        assert matplotlib.rcParams["xtick.labelsize"] >= SMALL_PT
        assert matplotlib.rcParams["legend.fontsize"] >= SMALL_PT
    assert dict(matplotlib.rcParams) == before
    assert panel_grid(4, 2, 5.0, 3.0)[:2] == (2, 2)
    assert panel_grid(3, 3, 7.5, 3.0, extra_width=0.9)[:2] == (3, 1)  # one 7.5 in panel per row
    rows, columns, (width, height) = panel_grid(7, 3, 3.0, 2.0, extra_width=1.5)
    assert (rows, columns) == (3, 3) and width <= MAX_WIDTH and height == 6.0
    assert panel_grid(2, 2, 20.0, 1.0)[2][0] == MAX_WIDTH  # one panel wider than the page: capped


@pytest.mark.parametrize("labels", [None, SHORT])
def test_probability_intervals_use_the_labels(labels):
    fig = draw(sf.probability_intervals, probabilities(LONG_NAMES), scenarios=LONG_NAMES, labels=labels)
    ax = fig.axes[0]
    # without labels the names themselves, each cut to MAX_LABEL_CHARS with an ellipsis
    expected = [SHORT[s] for s in LONG_NAMES] if labels else [sf.shorten(s) for s in LONG_NAMES]
    assert [t.get_text() for t in ax.get_yticklabels()] == expected  # the first scenario on top
    assert all(len(text) <= sf.MAX_LABEL_CHARS for text in expected)
    assert ax.get_ylim()[0] > ax.get_ylim()[1]
    assert {EVENTS[e].short for e in EVENTS_DRAWN} <= set(_legend_texts(fig))


def test_probability_intervals_keep_the_old_call():
    fig = draw(sf.probability_intervals, probabilities(["air-50rpm", "mud-45rpm"]))
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["air-50rpm", "mud-45rpm"]


@pytest.mark.parametrize("names, labels, columns", [(["air-50rpm", "mud-45rpm"], None, 3), (LONG_NAMES, None, 2),
                                                    (LONG_NAMES, SHORT, 3)])
def test_quantity_distributions_six_panels_with_labels(names, labels, columns):
    frame = results(names)
    fig = draw(sf.quantity_distributions, frame, CLEARANCE, scenarios=names, labels=labels)
    panels = [ax for ax in fig.axes if ax.get_xlabel()]
    assert [ax.get_xlabel() for ax in panels] == [QUANTITIES[q].axis_label() for q in sf.DISTRIBUTION_QUANTITIES]
    assert _columns(panels) == columns
    shown = [SHORT[n] for n in names] if labels else [sf.shorten(n) for n in names]
    assert [t.get_text() for t in panels[0].get_yticklabels()] == shown
    # the labels once per row, on the left
    assert all(not any(t.get_visible() and t.get_text() for t in ax.get_yticklabels())
               for ax in panels if round(ax.get_position().x0, 3) != round(panels[0].get_position().x0, 3))


def _points(ax) -> int:
    return sum(len(c.get_offsets()) for c in ax.collections if len(c.get_offsets()))


def test_quantity_distributions_skip_nan_members_and_keep_zero_forces():
    names = ["air-50rpm", "mud-45rpm"]
    frame = results(names, n=20)
    frame.loc[frame.index[:5], "peak_contact_force_after_burn_in"] = np.nan  # not measured
    frame.loc[frame["scenario"] == "mud-45rpm", "peak_contact_force_after_burn_in"] = 0.0  # never touched
    fig = draw(sf.quantity_distributions, frame, CLEARANCE)
    by_label = {ax.get_xlabel(): ax for ax in fig.axes if ax.get_xlabel()}
    ok = frame[frame["status"] == "ok"]
    force = by_label[QUANTITIES["peak_contact_force_after_burn_in"].axis_label()]
    assert _points(force) == int(ok["peak_contact_force_after_burn_in"].notna().sum())
    impacts = by_label[QUANTITIES["impact_count_after_burn_in"].axis_label()]
    assert _points(impacts) == len(ok)
    ticks = [t for t in impacts.get_xticks() if impacts.get_xlim()[0] <= t <= impacts.get_xlim()[1]]
    assert all(float(t).is_integer() for t in ticks)  # counts on an integer axis


def _flags(fig) -> list:
    return [p for ax in fig.axes for p in ax.patches if p.get_hatch()]


def test_sobol_bars_are_horizontal_labelled_with_intervals_and_flag_the_unresolved():
    table = sobol()
    fig = draw(sf.sobol_indices, table)
    assert len(fig.axes) == len(SOBOL_QUANTITIES)
    assert _columns(fig.axes) <= 2
    names = [parameter(p).label for p in SOBOL_PARAMETERS]
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == names
    for ax in fig.axes:
        assert ax.get_xlim() == pytest.approx(sf.SOBOL_RANGE)
        assert sum(isinstance(c, ErrorbarContainer) for c in ax.containers) == 2  # S1 and ST
    assert sf.OUTSIDE_UNIT in _legend_texts(fig)
    # further than sampling noise outside [0, 1] (the analysis' rule, also the conclusions')
    outside = int(sum(outside_unit_interval(v) for v in pd.concat([table["S1"], table["ST"]])))
    assert len(_flags(fig)) == outside == 3
    first = fig.axes[0]
    written = {t.get_text() for t in first.texts}
    assert {"2.13", "-0.54"} <= written  # beyond the axis: drawn to the edge, the value written
    edges = [line for line in first.lines if line.get_marker() in (">", "<")]
    assert sorted(float(line.get_xdata()[0]) for line in edges) == pytest.approx(list(sf.SOBOL_RANGE))


def test_sobol_bars_without_wild_estimates_have_no_flag():
    fig = draw(sf.sobol_indices, sobol(quantities=("r_max",), parameters=SOBOL_PARAMETERS[:3], wild=False))
    assert sf.OUTSIDE_UNIT not in _legend_texts(fig)
    assert not _flags(fig)


def test_sobol_bars_leave_constant_quantities_out():
    table = sobol(wild=False)
    table.loc[table["quantity"] == "contacted_after_burn_in", "status"] = "constant"
    fig = draw(sf.sobol_indices, table)
    assert len(fig.axes) == len(SOBOL_QUANTITIES) - 1
    with pytest.raises(ValueError):
        sf.sobol_indices(table.assign(status="constant"))


def test_convergence_has_one_panel_per_sobol_quantity():
    scenarios = ["air-f1", "air-f5", "mud-f1"]
    fig = draw(sf.convergence_half_widths, convergence_probability(scenarios), targets(scenarios),
               convergence_sobol())
    sobol_axes = [ax for ax in fig.axes if ax.get_title().startswith("ST of ")]
    assert [ax.get_title() for ax in sobol_axes] == [f"ST of {QUANTITIES[q].label}" for q in SOBOL_QUANTITIES]
    names = {parameter(p).label for p in SOBOL_PARAMETERS}
    for ax in sobol_axes:
        assert {line.get_label() for line in ax.lines} & names == names  # its parameters as lines
        assert any(line.get_color() == "red" for line in ax.lines)  # the target
    probability_axes = [ax for ax in fig.axes if ax not in sobol_axes]
    assert [ax.get_title() for ax in probability_axes] == [EVENTS[e].short for e in EVENTS_DRAWN]
    assert set(scenarios) <= set(_legend_texts(fig))


def test_convergence_splits_many_scenarios_and_uses_the_labels():
    fig = draw(sf.convergence_half_widths, convergence_probability(LONG_NAMES), targets(LONG_NAMES), None,
               labels=SHORT)
    assert len(fig.axes) == len(EVENTS_DRAWN) * math.ceil(len(LONG_NAMES) / sf.MAX_LINES)
    for ax in fig.axes:
        lines = [line for line in ax.lines if line.get_label() in SHORT.values()]
        assert 0 < len(lines) <= sf.MAX_LINES
    assert set(SHORT.values()) <= set(_legend_texts(fig))
    assert not set(LONG_NAMES) & set(_legend_texts(fig))


def test_convergence_keeps_the_old_call():
    fig = draw(sf.convergence_half_widths, convergence_probability(["a", "b"]))
    assert len(fig.axes) == len(EVENTS_DRAWN)


# ------------------------------------------------------------------------------------------
def test_sweep_panels():
    rows = view(Role.RPM_CRITICAL, "operation.rpm", np.linspace(30.0, 90.0, 25))
    crossings = pd.DataFrame([{"role": "rpm_critical", "medium": m, "law": law, "estimate": 55.0, "low": 50.0,
                               "high": 60.0, "paper_value": 67.5} for m in ("air", "mud") for law in ("bending", "paper")])
    fig = draw(rf.sweep_panels, rows, Role.RPM_CRITICAL, crossings, CLEARANCE)
    assert len(fig.axes) == 6


@pytest.mark.parametrize("values, media, rows_of_panels", [((0.2, 1.0, 5.0), ("air", "mud"), 1),
                                                           ((0.306, 0.307, 0.308, 0.309, 0.310), ("air",), 1),
                                                           ((0.306, 0.307, 0.308, 0.309, 0.310), ("air", "mud"), 2)])
def test_study_bars_wrap_when_many_values(values, media, rows_of_panels):
    key = "excitation.collision_frequency" if values[0] < 0.3 else "stabilizer.diameter"
    role = Role.COLLISION_FREQUENCY if values[0] < 0.3 else Role.STABILIZER_DIAMETER
    fig = draw(rf.study_bars, view(role, key, values, media=media), role, CLEARANCE)
    assert len(fig.axes) == 3
    assert len({round(ax.get_position().y0, 3) for ax in fig.axes}) == rows_of_panels
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == [parameter(key).format(v) for v in values]


@pytest.mark.parametrize("rpms, wobs, laws", [((40.0, 60.0), (10000.0, 25000.0), ("bending",)),
                                              (tuple(np.linspace(30.0, 85.0, 12)), (5000.0, 20000.0, 40000.0),
                                               ("bending", "paper"))])
def test_regime_map_cells_hold_their_values(rpms, wobs, laws):
    rows = view(Role.REGIME_MAP, "operation.rpm", rpms, laws=laws, media=("air",),
                key2="operation.weight_on_bit", values2=wobs)
    envelope = pd.DataFrame({"weight_on_bit": wobs, "rpm_estimate": 50.0, "rpm_conservative": 45.0,
                             "rpm_optimistic": 55.0, "target": 0.1})
    fig = draw(rf.regime_heatmaps, rows, envelope)
    maps = [ax for ax in fig.axes if ax.get_title()]
    assert len(maps) == len(HEADLINE_EVENTS) * len(laws)  # the headline events, one row per law
    renderer = fig.canvas.get_renderer()
    for ax in maps:
        box = ax.get_window_extent(renderer)
        cell_w, cell_h = box.width / len(rpms) / fig.dpi, box.height / len(wobs) / fig.dpi
        assert cell_w >= 0.45 and cell_h >= 0.45, (cell_w, cell_h)
        values = [t for t in ax.texts if t.get_text().replace(".", "").isdigit()]
        assert len(values) == len(rpms) * len(wobs)
        widest = max(t.get_window_extent(renderer).width for t in values) / fig.dpi
        assert widest < cell_w
    # one row per law at least: no panel of a law shares a row with another law's
    for law in laws:
        rows_of = {round(ax.get_position().y0, 3) for ax in maps if rf.law_label(law) in ax.get_title()}
        others = {round(ax.get_position().y0, 3) for ax in maps if rf.law_label(law) not in ax.get_title()}
        assert not rows_of & others


def test_envelope_curve():
    envelope = pd.DataFrame({"weight_on_bit": [10000.0, 20000.0, 30000.0], "rpm_estimate": [60.0, 50.0, 40.0],
                             "rpm_conservative": [55.0, 45.0, 35.0], "rpm_optimistic": [65.0, 55.0, 45.0],
                             "target": [0.1] * 3})
    draw(rf.envelope_curve, envelope)


def test_timestep_audit_wraps_its_panels():
    rows = []
    for law in ("bending", "paper"):
        for case in ("base", "rpm-55", "length-25"):
            for dt in (1e-4, 5e-5, 2.5e-5):
                for quantity, value in (("p_contact_after_burn_in", 0.4), ("p_contact", 0.5), ("r_max_q50", 0.03),
                                        ("v_max_q50", 0.2)):
                    rows.append({"case": case, "law": law, "medium": "air", "dt": dt, "quantity": quantity,
                                 "value": value * (1 + dt * 1e3), "change": 0.0, "converged": dt < 1e-4})
    fig = draw(rf.timestep_audit, pd.DataFrame(rows))
    assert len(fig.axes) == 4 and _columns(fig.axes) == 2


def test_horizon_uses_the_labels():
    scenarios = LONG_NAMES[:4]
    t = np.linspace(0.0, 120.0, 30)
    first = pd.concat([pd.DataFrame({"scenario": s, "t": t, "probability": np.clip(t / 150.0, 0, 1),
                                     "ci_low": 0.0, "ci_high": 1.0}) for s in scenarios], ignore_index=True)
    labels = {s: f"{s.split('/')[2]}, {SHORT[s].rsplit(', ', 1)[0]}" for s in scenarios}
    fig = draw(rf.horizon, first, scenarios, labels, 20.0, 120.0)
    assert [labels[s] for s in scenarios] == _legend_texts(fig)[:len(scenarios)]


def test_long_scenario_labels_are_cut_in_the_middle_and_stay_distinct():
    assert sf.shorten("short") == "short"
    long = "air-50rpm-" + "x" * 100 + "-end"
    cut = sf.shorten(long)
    assert len(cut) == sf.MAX_LABEL_CHARS and cut.startswith("air-50rpm-") and cut.endswith("-end") and "\u2026" in cut
    # two names that only differ in the middle: cut alike, so the full names are kept
    a, b = "a" * 30 + "1" + "z" * 30, "a" * 30 + "2" + "z" * 30
    assert sf._names([a, b], None) == [a, b]
    assert sf._names(["p", "q"], {"p": long, "q": "mud"}) == [cut, "mud"]


def test_an_envelope_at_one_weight_on_bit_is_one_bar_per_candidate():
    """A line over weight on bit through one point draws nothing: one bar per candidate instead,
    reaching its limit."""
    import pandas as pd

    from pipeline.report.review_sections import envelope_chart

    envelope = pd.DataFrame({"candidate": ["a", "b"], "weight_on_bit": [2e4, 2e4], "rpm_limit": [42.0, 46.0],
                             "rpm_low": [41.0, 45.0], "rpm_high": [43.0, float("nan")], "target": [0.1, 0.1],
                             "event": ["contact_after_burn_in"] * 2})
    fig = envelope_chart(envelope, {"rpm": 45.0, "weight_on_bit": 2e4}, (30.0, 60.0))
    ax = fig.axes[0]
    bars = [p for p in ax.patches if p.get_width() > 0]
    assert sorted(p.get_x() + p.get_width() for p in bars) == [42.0, 46.0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["a", "b"]
    plt.close(fig)
