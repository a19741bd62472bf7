"""``bha trajectory`` and ``bha plot-trajectory`` end to end, through a real subprocess too."""

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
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


@pytest.mark.parametrize("argv, needle", [
    (["--phi", "0.5,9"], "--phi"),
    (["--initial", "0,0,0"], "--initial"),
    (["--dt", "0"], "dt"),
    (["--set", "collar.length"], "KEY=VALUE"),
])
def test_bad_arguments_exit_2(project, capsys, argv, needle):
    base = {"--t-end": "1", "--dt": "2e-4", "--out": "data/t.parquet"}
    for flag in ("--dt",):
        if flag in argv:
            base.pop(flag)
    args = ["trajectory", *argv, *[item for pair in base.items() for item in pair]]
    assert main(args) == 2
    assert needle in capsys.readouterr().err


def test_time_step_too_coarse_for_the_contact(project, capsys):
    """The largest dt that resolves a 1 m/s Hertz impact at the defaults is about 2.3e-4 s."""
    assert main(["trajectory", "--t-end", "1", "--dt", "1e-3", "--out", "data/t.parquet"]) == 2
    err = capsys.readouterr().err
    assert "--dt" in err and "use dt <= 0.000229 s" in err


def test_plot_refuses_a_foreign_file(project, capsys):
    (project / "data").mkdir()
    path = project / "data" / "foreign.parquet"
    pd.DataFrame({"a": [1, 2]}).to_parquet(path)
    assert main(["plot-trajectory", str(path), "--out", "reports/x.png"]) == 2
    assert "not a trajectory" in capsys.readouterr().err


def test_console_script_runs_as_module(project):
    """``python -m pipeline``: the real entry point, a real process, a real exit status."""
    bad = subprocess.run([sys.executable, "-m", "pipeline", "trajectory", "--set", "collar.inner_diameter=0.5",
                          "--t-end", "1", "--dt", "1e-3", "--out", "data/t.parquet"],
                         capture_output=True, text=True)
    assert bad.returncode == 2
    assert "collar.inner_diameter" in bad.stderr and "Traceback" not in bad.stderr
