"""``bha trajectory`` and ``bha plot-trajectory`` end to end (their refusals are in
test_command_line_refusals.py), the figure's helpers on synthetic signals, and TeX in names and
titles drawn as text."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from pipeline.cli.commands import main
from pipeline.report.style import figure_style
from pipeline.store import read_metadata

COLUMNS = ["t", "x", "y", "vx", "vy", "r", "theta", "whirl_speed", "phi"]


def test_trajectory_and_plot(project, capsys):
    out = project / "data" / "t.parquet"
    code = main(["trajectory", "--medium", "air", "--seed", "1", "--t-end", "2", "--dt", "1e-4", "--every", "5", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "r_max" in printed and "mean_whirl_speed" in printed
    frame = pd.read_parquet(out)
    assert list(frame.columns) == COLUMNS
    assert len(frame) == 2 / 1e-4 / 5 + 1
    assert frame.t.iloc[-1] == pytest.approx(2.0)
    # derived columns agree with the state columns (docs/model.md section 1)
    assert np.allclose(frame.r, np.hypot(frame.x, frame.y))
    nonzero = frame.r > 1e-6
    expected_speed = (frame.vx * frame.y - frame.vy * frame.x) / frame.r**2
    assert np.allclose(frame.whirl_speed[nonzero], expected_speed[nonzero])
    assert frame.phi.between(0, math.pi).all()
    meta = read_metadata(out)
    assert meta["params"]["collar.length"] == 21.0 and meta["phases"]["seed"] == 1

    png = project / "reports" / "t.png"
    assert main(["plot-trajectory", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_trajectory_with_explicit_phi_and_initial(project):
    out = project / "data" / "t.parquet"
    code = main(["trajectory", "--phi", "0.5,1.5", "--initial", "0,0.01,0,0", "--t-end", "2", "--dt", "2e-4",
                 "--every", "5", "--set", "operation.rpm=50", "--out", str(out)])
    assert code == 0
    frame = pd.read_parquet(out)
    assert frame.y.iloc[0] == 0.01
    assert set(frame.phi.unique()) == {0.5, 1.5}
    assert read_metadata(out)["params"]["operation.rpm"] == 50


# ------------------------------------------------------------------------------------------
# bha plot-trajectory: the zoom window, the resolution, the formats
@pytest.fixture
def short_trajectory(project):
    """A 2 s realization (never touches the wall) at data/t.parquet."""
    out = project / "data" / "t.parquet"
    assert main(["trajectory", "--seed", "1", "--t-end", "2", "--dt", "2e-4", "--every", "5", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("window", [None, "0.5", "1e6"])
def test_plot_window_and_default_resolution(short_trajectory, window):
    """Default window (10 s, longer than the run: all of it), a zoom, one far longer than the run;
    a PNG at the default 200 dpi is FIGURE_SIZE x 200 pixels."""
    from PIL import Image

    from pipeline.report.figures import FIGURE_SIZE

    png = short_trajectory.parent.parent / "reports" / "t.png"
    extra = [] if window is None else ["--window", window]
    assert main(["plot-trajectory", str(short_trajectory), "--out", str(png), *extra]) == 0
    with Image.open(png) as image:
        assert image.format == "PNG"
        assert image.size == (round(FIGURE_SIZE[0] * 200), round(FIGURE_SIZE[1] * 200))


def test_plot_dpi_and_svg(short_trajectory):
    from PIL import Image

    from pipeline.report.figures import FIGURE_SIZE

    png = short_trajectory.parent.parent / "reports" / "t.png"
    assert main(["plot-trajectory", str(short_trajectory), "--out", str(png), "--dpi", "50"]) == 0
    with Image.open(png) as image:
        assert image.size[0] == round(FIGURE_SIZE[0] * 50)
    svg = short_trajectory.parent.parent / "reports" / "t.svg"
    assert main(["plot-trajectory", str(short_trajectory), "--out", str(svg), "--window", "1"]) == 0
    text = svg.read_text()
    assert "<svg" in text[:2000] and text.rstrip().endswith("</svg>")


def test_tex_in_a_trajectory_title_is_drawn_as_text(short_trajectory):
    svg = short_trajectory.parent.parent / "reports" / "t.svg"
    assert main(["plot-trajectory", str(short_trajectory), "--out", str(svg), "--title", "rpm $\\x$ 45"]) == 0
    assert svg.stat().st_size > 0


# each of these raises ValueError in matplotlib's mathtext when parsed as math
@pytest.mark.parametrize("label", [r"case $\x$ 50", "$x^$", r"$\frac{1}$", r"air-$\omega_$"])
def test_tex_in_a_name_is_drawn_as_text(tmp_path, label):
    with figure_style():
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1], label=label)
        ax.set_title(label)
        ax.legend()
        fig.savefig(tmp_path / "figure.svg")  # mathtext would raise on an unbalanced "$"
        plt.close(fig)


# ------------------------------------------------------------------------------------------
# the figure's helpers, on synthetic signals
def test_window_start_keeps_exactly_the_last_seconds():
    from pipeline.report.figures import window_start

    t = np.arange(12001) * 0.01  # 0 ... 120 s; 110.0 is written 110.00000000000001 or so
    start = window_start(t, 10.0)
    assert t[start] == pytest.approx(110.0) and len(t) - start == 1001
    assert window_start(t, 10.004) == start  # 109.996 is not a sample: the first inside is 110
    assert t[window_start(t, 10.01)] == pytest.approx(109.99)
    assert window_start(t, 120.0) == 0 and window_start(t, 1e6) == 0  # longer than the run: all of it
    assert window_start(t, 0.005) == len(t) - 1  # less than a step: the last sample
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            window_start(t, bad)


def test_revolution_samples():
    from pipeline.report.figures import revolution_samples

    assert revolution_samples(1e-3, 60.0) == 1001  # 1 s at 1 ms, odd so that it is centred
    assert revolution_samples(1e-3, 45.0) == 1335  # 4/3 s
    assert revolution_samples(1.0, 600.0) == 1  # a step longer than a revolution: no smoothing


def test_moving_average_of_a_sine_with_spikes():
    """Whirl speed as it looks near r = 0: a mean plus a once-per-revolution oscillation plus
    rare huge spikes. Over a window of exactly one period the sine sums to zero, so away from
    the spikes the average is the mean to rounding (cumulative sums of ~1e5 in float64 leave
    ~1e-11, hence 1e-9); a spike of height H adds exactly H / width to the ``width`` averages
    around it, so the mean of the averages is the sine's mean plus k H / n, and their peak is
    H / width instead of H."""
    from pipeline.report.figures import moving_average

    width, n, mean, amplitude, height = 1001, 20000, -3.0, 8.0, 5000.0
    k = np.arange(n)
    signal = mean + amplitude * np.sin(2 * np.pi * k / width + 0.3)
    spikes = np.array([2500, 5000, 7500, 10000, 12500, 15000, 17500])  # > width apart
    signal[spikes] += height
    smoothed = moving_average(signal, width)
    half = width // 2
    interior = np.arange(half, n - half)  # full windows only
    near = np.zeros(n, dtype=bool)
    for s in spikes:
        near[s - half:s + half + 1] = True
    far = interior[~near[interior]]
    assert np.abs(smoothed[far] - mean).max() < 1e-9
    assert np.allclose(smoothed[near], mean + height / width, atol=1e-9)
    assert np.median(smoothed[interior]) == pytest.approx(mean, abs=1e-9)
    assert smoothed[interior].mean() == pytest.approx(mean + len(spikes) * height / len(interior), abs=1e-9)
    assert np.abs(smoothed - mean).max() < 1.01 * amplitude  # edges: partial windows, never a spike
    assert np.abs(signal - mean).max() > 600 * np.abs(smoothed[interior] - mean).max()


def test_moving_average_skips_non_finite_samples_and_shrinks_at_the_ends():
    from pipeline.report.figures import moving_average

    values = np.full(50, 2.0)
    values[[0, 7, 30]] = [np.nan, np.inf, -np.inf]
    assert np.allclose(moving_average(values, 5), 2.0)
    assert np.allclose(moving_average(np.arange(5.0), 3), [0.5, 1, 2, 3, 3.5])
    assert np.isnan(moving_average(np.array([np.nan]), 3)).all()
    assert moving_average(np.array([]), 3).size == 0


def test_speed_limits_follow_the_bulk_not_the_spikes():
    from pipeline.report.figures import speed_limits

    rng = np.random.default_rng(0)
    signal = -3.0 + rng.normal(0.0, 1.0, 10000)
    signal[::500] = 5000.0  # 0.2 % of the samples
    low, high = speed_limits(signal)
    assert -8 < low < -5 and -1 < high < 3
    low, high = speed_limits(signal, (-13.04, 4.71, None))  # the reference speeds stay in view
    assert low < -13.04 and high > 4.71 and high < 10
    assert speed_limits(np.array([np.nan]), ()) is None
    low, high = speed_limits(np.full(10, 5.0))  # a flat signal still gets a span
    assert low < 5.0 < high


def test_trajectory_annotations_from_metadata():
    from pipeline.report.figures import trajectory_annotations

    meta = {"settings": {"t_end": 120.0, "burn_in": None}, "summary": {"first_contact_time": 115.4375},
            "params": {"operation.rpm": 45.0}, "derived": {"rolling_whirl_speed": -13.04, "omega": 4.71}}
    assert trajectory_annotations(meta) == {"burn_in": 20.0, "first_contact": 115.4375, "rpm": 45.0,
                                            "rolling_speed": -13.04, "omega": 4.71}
    meta["settings"] = {"t_end": 10.0, "burn_in": None}  # the default rule: min(20 s, T / 2)
    meta["summary"] = {"first_contact_time": None}  # never touched (NaN is written as null)
    assert trajectory_annotations(meta)["burn_in"] == 5.0 and trajectory_annotations(meta)["first_contact"] is None
    meta["settings"]["burn_in"] = 3.0
    meta["summary"]["first_contact_time"] = float("nan")
    assert trajectory_annotations(meta)["burn_in"] == 3.0 and trajectory_annotations(meta)["first_contact"] is None
    assert set(trajectory_annotations({}).values()) == {None}


def _synthetic_frame(t_end=120.0, step=1e-3, c0=0.04):
    """A forward whirl at 0.75 c0 whose radius dips through zero once in a while."""
    t = np.arange(round(t_end / step) + 1) * step
    radius = 0.75 * c0 * np.abs(np.cos(2 * np.pi * t / 7.3)) + 1e-6
    angle = 4.7 * t
    x, y = radius * np.cos(angle), radius * np.sin(angle)
    vx, vy = np.gradient(x, step), np.gradient(y, step)
    r = np.hypot(x, y)
    return pd.DataFrame({"t": t, "x": x, "y": y, "vx": vx, "vy": vy, "r": r, "theta": angle,
                         "whirl_speed": (vx * y - vy * x) / r**2, "phi": np.full_like(t, 1.0)})


def test_trajectory_panels_zoom_markers_and_fonts():
    import matplotlib.pyplot as plt
    from matplotlib.text import Text

    from pipeline.report.figures import FIGURE_SIZE, trajectory_panels

    frame = _synthetic_frame()
    fig = trajectory_panels(frame, 0.04, "synthetic", window=10.0, burn_in=20.0, first_contact=115.4,
                            rpm=45.0, rolling_speed=-13.0, omega=4.71)
    try:
        assert tuple(fig.get_size_inches()) == FIGURE_SIZE
        fig.canvas.draw()
        by_title = {ax.get_title(loc="left")[:3]: ax for ax in fig.axes if ax.get_title(loc="left")}
        assert by_title["(b)"].get_xlim() == pytest.approx((110.0, 120.0))
        assert by_title["(c)"].get_xlim() == pytest.approx((110.0, 120.0))
        overview = by_title["who"]
        assert overview.get_xlim() == pytest.approx((0.0, 120.0))
        labels = [text.get_text() for text in overview.get_legend().get_texts()]
        assert "burn-in 20 s" in labels and "first contact 115.4 s" in labels and "zoom: last 10 s" in labels
        texts = [t for t in fig.findobj(Text) if t.get_text().strip() and t.get_visible()]
        assert any("rolling" in t.get_text() for t in texts) and any("+\u03a9" in t.get_text() for t in texts)
        assert min(t.get_fontsize() for t in texts) >= 9
        speed_axis = next(ax for ax in fig.axes if ax.get_ylabel().startswith("whirl speed"))
        low, high = speed_axis.get_ylim()  # the spikes near r = 0 reach thousands of rad/s
        assert np.abs(frame.whirl_speed).max() > 100 and -20 < low < -13 and 4.71 < high < 20
    finally:
        plt.close(fig)


def test_trajectory_panels_as_the_html_report_calls_it():
    """``trajectory_panels(frame, clearance, title)``: no markers, no smoothing, a run shorter
    than the default window drawn whole."""
    import matplotlib.pyplot as plt

    from pipeline.report.figures import trajectory_panels

    frame = _synthetic_frame(t_end=4.0)
    frame["realization"], frame["scenario"] = 3, "air"
    fig = trajectory_panels(frame, 0.04, "air, replicate 0 (realization 3)")
    try:
        fig.canvas.draw()
        overview = next(ax for ax in fig.axes if ax.get_title(loc="left").startswith("whole run"))
        labels = [text.get_text() for text in overview.get_legend().get_texts()]
        assert not any(label.startswith(("burn-in", "first contact", "zoom")) for label in labels)
        by_title = {ax.get_title(loc="left")[:3]: ax for ax in fig.axes if ax.get_title(loc="left")}
        assert by_title["(b)"].get_xlim() == pytest.approx((0.0, 4.0))
    finally:
        plt.close(fig)
