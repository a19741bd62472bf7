"""The production kernel against the straightforward baseline kernel of benchmarks/, and the
``bha bench`` command."""

import json

import numpy as np
import pytest

from pipeline.bench.baseline_kernel import run_baseline
from pipeline.cli.commands import main
from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.solver import summarize
from pipeline.study.sampling import replicate_phases


# The paper law starts on its circular orbit (r = 10.9 mm): from rest it would cross r = s_0,
# where its singular force turns rounding differences into O(1) kicks (docs/model.md section 4).
CASES = {
    "benchmark-case": {},
    "55rpm-contact": {"operation.rpm": 55},
    "paper-law-5Hz": {"model.restoring_law": "paper", "excitation.collision_frequency": 5.0,
                      "initial.y": 0.0109359, "initial.vx": 0.0109359 * 4.71238898},
}


@pytest.mark.parametrize("overrides", CASES.values(), ids=CASES.keys())
def test_production_agrees_with_baseline(overrides):
    """Same physics, different arithmetic order (mass folded into constants, series for
    cos(alpha), one division per evaluation): the two differ by rounding, ~1e-16, amplified by
    the orbit's sensitivity. Over 3 s that stays below ~1e-13 (measured 3e-14); 1e-9 leaves
    four orders of margin, while any physics difference is far larger (the smallest force, the
    gyroscopic term, changes r_max by ~1e-4 relative when its sign is flipped)."""
    params = load_params(overrides=overrides)
    settings = RunSettings(t_end=3.0, dt=1e-4, burn_in=1.0)
    phases = replicate_phases(8, "test", 40, 3.0, params.excitation_collision_frequency)
    members = [params] * len(phases)
    production = simulate_ensemble(members, phases, settings).quantities
    baseline = summarize(run_baseline(members, phases, settings), members, settings)
    for column in ["r_max", "x_max", "y_max", "v_max", "r_max_after_burn_in", "mean_whirl_speed"]:
        np.testing.assert_allclose(production[column], baseline[column], rtol=1e-9, err_msg=column)
    # counts and flags are discrete: equal unless a state sits within rounding of the wall
    for column in ["contacted", "impact_count", "contact_time_fraction", "backward_whirl", "status"]:
        assert (production[column] == baseline[column]).mean() >= 0.95, column
    if overrides.get("operation.rpm") == 55:
        assert production.contacted.all()  # the contact code paths were exercised
        np.testing.assert_allclose(production.peak_contact_force, baseline.peak_contact_force, rtol=1e-6)


def test_bench_json(capsys):
    code = main(["bench", "--realizations", "32", "--t-end", "0.2", "--repeats", "1", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    rows = {(t["kernel"], t["threads"]): t for t in data["timings"]}
    assert {k for k, _ in rows} == {"fixed", "adaptive", "baseline"} and (("fixed", 1) in rows)
    assert ("fixed", data["threads"]) in rows  # single-thread and all-thread figures side by side
    fixed = rows[("fixed", 1)]
    # 4 force evaluations per step of dt = 1e-4 s: 40,000 per simulated second, by definition
    assert fixed["force_evaluations_per_simulated_s"] == pytest.approx(4e4)
    assert fixed["fine_step_share"] == 1.0
    assert rows[("adaptive", 1)]["force_evaluations_per_simulated_s"] < 4e4
    ratio = data["speedup_adaptive_over_fixed"]["1"]
    assert ratio == pytest.approx(rows[("adaptive", 1)]["realizations_per_s"] / fixed["realizations_per_s"])
    assert data["max_relative_difference"] < 1e-9
    assert data["adaptive_same_contact_outcome"] == 1.0


@pytest.mark.parametrize("argv", [["--realizations", "0"], ["--rpm", "0"], ["--rpm", "nan"], ["--rpm", "true"],
                                  ["--threads", "0"]])
def test_bench_rejects_bad_arguments(argv):
    assert main(["bench", *argv]) == 2


def test_scipy_reference_agrees_with_the_kernel():
    """solve_ivp (RK45, rtol 1e-8) on the readable reference equations and the production kernel
    at dt = 1e-5 s reach the same final state over 2 s off the wall (no contact, so no Hertz
    stiffness): the two differ by the integrators' errors, ~1e-9 m, far below any physics change."""
    from pipeline.bench.scipy_reference import solve_with_scipy

    params = load_params()
    phases = replicate_phases(8, "test", 1, 2.0, params.excitation_collision_frequency)
    reference = solve_with_scipy(params, phases[0], 2.0)
    kernel = simulate_ensemble(params, phases, RunSettings(t_end=2.0, dt=1e-5))
    assert kernel.quantities.r_max.iloc[0] < params.derived.collar_clearance
    np.testing.assert_allclose(kernel.final_state[0][:2], reference["final_state"][:2], atol=1e-8)
    # solve_ivp samples r only at its own (long) steps, so its r_max can only fall short of the
    # kernel's, which samples every 1e-5 s; by the curvature over one RK45 step, ~1e-6 m
    assert reference["r_max"] <= kernel.quantities.r_max.iloc[0] + 1e-9
    assert reference["r_max"] == pytest.approx(kernel.quantities.r_max.iloc[0], abs=2e-6)


def test_bench_against_a_revision_that_does_not_exist_is_one_line(capsys):
    assert main(["bench", "--against", "no-such-revision-26", "--realizations", "32", "--t-end", "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no-such-revision-26" in err and "--against" in err


def test_an_exported_revision_runs_the_driver_on_its_own_code(tmp_path):
    """``bha bench --against REV`` times REV's code: the export holds that revision's package and
    the driver, started on it, imports the package from there (not this checkout's)."""
    import subprocess
    import sys

    from pipeline.bench.harness import REPO_ROOT, export_revision

    short = export_revision("HEAD", tmp_path)
    assert short and (tmp_path / "pipeline" / "model" / "solver.py").is_file()
    assert (tmp_path / "configs" / "bha.yaml").is_file()
    where = subprocess.run([sys.executable, "-c", "import pipeline; print(pipeline.__file__)"], cwd=tmp_path,
                           env={"PYTHONPATH": str(tmp_path), "PATH": ""}, capture_output=True, text=True, check=True)
    assert where.stdout.strip() == str(tmp_path / "pipeline" / "__init__.py")
    assert REPO_ROOT != tmp_path


def test_bench_against_a_revision_the_driver_cannot_time_is_one_line(capsys):
    """The project's first commit has neither benchmarks/ nor the API the driver uses: the
    export takes what the revision has, and the failed import comes back as one line naming it."""
    import subprocess

    from pipeline.bench.harness import REPO_ROOT

    roots = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-list", "--max-parents=0", "HEAD"],
                           capture_output=True, text=True).stdout.split()
    if not roots:
        pytest.skip("no git history here")
    root = roots[-1][:12]
    assert main(["bench", "--against", root, "--realizations", "32", "--t-end", "0.01", "--repeats", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--against" in err and "could not be timed" in err
    assert "internal error" not in err
