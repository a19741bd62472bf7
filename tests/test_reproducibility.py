"""Installs that reproduce: the tiny study's quantities agree with the stored reference values to
the stated cross-machine tolerance, the tolerance is far above what machine rounding moves
and far below what a real change moves, the kernel compiled for an older CPU gives this CPU's
bits, and the quick study (the README's main job) gives the committed metrics to their printed
digits."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.study.sampling import replicate_phases
from tests.helpers import REPO, run_stages
from tests.reference_values import RELATIVE_TOLERANCE, differences, load_reference, tiny_results


@pytest.fixture(scope="module")
def tiny(tiny_finished):
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tiny_finished)  # read only
        return tiny_results()


def test_the_tiny_study_agrees_with_its_stored_reference_values(tiny):
    assert differences(tiny, load_reference()) == []


@pytest.mark.parametrize("change", ["r_max by 1e-8 relative", "one impact more", "a flipped contact",
                                    "another status", "a lost row", "a lost column", "NaN for a number"])
def test_the_comparison_refuses_every_kind_of_change(tiny, change):
    changed = tiny.copy()
    if change == "r_max by 1e-8 relative":
        changed.loc[3, "r_max"] *= 1 + 1e-8
    elif change == "one impact more":
        changed.loc[0, "impact_count"] += 1
    elif change == "a flipped contact":
        changed.loc[0, "contacted"] = not changed.loc[0, "contacted"]
    elif change == "another status":
        changed["status"] = changed["status"].astype(str)
        changed.loc[5, "status"] = "diverged"
    elif change == "a lost row":
        changed = changed.iloc[:-1]
    elif change == "a lost column":
        changed = changed.drop(columns="mean_whirl_speed")
    else:
        changed.loc[2, "v_max"] = np.nan
    assert differences(changed, load_reference()) != []


def test_the_tolerance_lies_far_above_what_a_one_ulp_input_change_moves():
    """The tolerance's reason: the tiny study's air scenario (50 rpm, 3 s, every member on the
    wall) run twice, the second time with the rotary speed one ulp higher, the kind of change
    another CPU's rounding makes. Every quantity moves by under 1e-11 relative: the stored
    reference's 1e-9 holds on another machine, with margin."""
    base = load_params(overrides={"operation.rpm": 50.0})
    bumped = load_params(overrides={"operation.rpm": float(np.nextafter(50.0, 60.0))})
    assert bumped.operation_rpm != base.operation_rpm
    members = 24
    phases = replicate_phases(7, "one-ulp", members, 3.0, base.excitation_collision_frequency)
    settings = RunSettings(t_end=3.0, dt=1e-4, burn_in=1.0)
    first = simulate_ensemble([base] * members, phases, settings, threads=1).quantities
    second = simulate_ensemble([bumped] * members, phases, settings, threads=1).quantities
    assert first.contacted.all()  # the contact terms ran, where rounding differences grow fastest
    numbers = first.select_dtypes("float").columns
    scale = first[numbers].abs().where(first[numbers].abs() > 0, 1.0)
    moved = ((first[numbers] - second[numbers]).abs() / scale).max().max()
    assert 0 < moved < RELATIVE_TOLERANCE / 100


@pytest.mark.slow
def test_the_quick_study_gives_the_committed_metrics_to_their_printed_digits(tmp_path, monkeypatch):
    """The README's main job (the quick study: sample, simulate, analyze) in a scratch project
    gives data/quick/metrics.json as committed, every printed digit."""
    (tmp_path / "configs").mkdir()
    for name in ("bha.yaml", "study-quick.yaml"):
        shutil.copy(REPO / "configs" / name, tmp_path / "configs" / name)
    monkeypatch.chdir(tmp_path)
    run_stages("configs/study-quick.yaml", "sample", "simulate", "analyze")
    made = json.loads((tmp_path / "data" / "quick" / "metrics.json").read_text())
    assert made == json.loads((REPO / "data" / "quick" / "metrics.json").read_text())


#: The per-realization quantities of 32 members over 20 s at 47 rpm (about a third touch the wall),
#: adaptive and fixed steps, as an MD5 of their 17-digit CSV.
KERNEL_BITS = """
import hashlib
from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.study.sampling import replicate_phases
params = load_params(overrides={"operation.rpm": 47.0})
phases = replicate_phases(11, "cpu", 32, 20.0, params.excitation_collision_frequency)
digests = []
for stepping in ("adaptive", "fixed"):
    settings = RunSettings(t_end=20.0, dt=1e-4, burn_in=5.0, stepping=stepping)
    quantities = simulate_ensemble([params] * 32, phases, settings, threads=1).quantities
    assert quantities.contacted.sum() >= 8, quantities.contacted.sum()
    digests.append(hashlib.md5(quantities.to_csv(float_format="%.17g").encode()).hexdigest())
print(" ".join(digests))
"""


def _kernel_bits(tmp_path, cpu_name: str | None) -> str:
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / (cpu_name or "host"))}
    if cpu_name:
        environment["NUMBA_CPU_NAME"] = cpu_name  # numba compiles the kernel for that CPU, not this one
    done = subprocess.run([sys.executable, "-c", KERNEL_BITS], capture_output=True, text=True, env=environment,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout.split("\n")[-2]


@pytest.mark.slow
def test_the_kernel_compiled_for_older_cpus_gives_this_cpus_bits(tmp_path):
    """numba compiles the kernel for the CPU it runs on; compiled for an AVX2 CPU (haswell) and for
    the baseline x86-64 (SSE2, no FMA), it gives every quantity of members that touch the wall to
    the last bit, as this CPU's code does (no fast-math: LLVM may not contract or reorder). A
    one-ulp input moves the same quantities (the test above), so equal digests are not vacuous."""
    here = _kernel_bits(tmp_path, None)
    assert _kernel_bits(tmp_path, "haswell") == here
    assert _kernel_bits(tmp_path, "x86-64") == here
