"""A run compiles exactly the kernels it needs, and the choice of entry point never
changes a number."""

import pandas as pd
import pytest

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model import kernel as K
from pipeline.model.compilation import compile_kernels, series_allowed
from pipeline.study.sampling import replicate_phases
from pipeline.stages.simulate import kernels_needed
from pipeline.execution.worker import ChunkTask


def test_the_series_boundary_is_the_kernels_own():
    # sin^2(beta) <= 2e-4: beta <= 0.8103 degrees
    assert series_allowed(0.5) and series_allowed(0.81)
    assert not series_allowed(0.82) and not series_allowed(5.0)
    assert series_allowed(0.0)


def _task(steppings, angles=None):
    rows = pd.DataFrame({"stepping": steppings})
    if angles is not None:
        rows["contact.friction_angle_deg"] = angles
    return ChunkTask(first=0, last=len(rows) - 1, rows=rows, base_params={"contact.friction_angle_deg": 0.5},
                     simulation={"stepping": "adaptive"})


def test_kernels_needed_follow_each_call_of_a_chunk():
    # one kernel call per stepping of a chunk; the series only when every member of that call allows it
    assert kernels_needed([_task(["adaptive"] * 3)]) == {("adaptive", True)}
    assert kernels_needed([_task(["adaptive", "fixed"], [0.5, 0.5])]) == {("adaptive", True), ("fixed", True)}
    assert kernels_needed([_task(["adaptive", "adaptive"], [0.5, 5.0])]) == {("adaptive", False)}
    assert kernels_needed([_task(["adaptive"], [0.5]), _task(["adaptive"], [5.0])]) == {("adaptive", True),
                                                                                       ("adaptive", False)}
    assert kernels_needed([]) == set()


def test_compile_kernels_in_processes_leaves_them_ready_here():
    pairs = compile_kernels([("fixed", True), ("adaptive", True), ("fixed", True)])
    assert pairs == [("adaptive", True), ("fixed", True)]
    assert K.integrate_ensemble_series.signatures and K.integrate_ensemble_adaptive_series.signatures
    with pytest.raises(ValueError, match="stepping"):
        compile_kernels([("rk45", True)])


@pytest.mark.slow  # compiles each kernel cold in a fresh process (about 20 s each)
@pytest.mark.parametrize("stepping", ["fixed", "adaptive"])
def test_both_entry_points_give_the_same_bits(stepping):
    """The series of r cos(alpha) is exact where a member allows it: a member gets the same bits
    from the series entry point (an ensemble of small friction angles only) and from the general
    one (the same member beside one with a wide angle)."""
    small = load_params(overrides={"operation.rpm": 55.0})
    wide = load_params(overrides={"operation.rpm": 55.0, "contact.friction_angle_deg": 5.0})
    phases = replicate_phases(3, "entry-points", 2, 4.0, small.excitation_collision_frequency)
    settings = RunSettings(t_end=4.0, dt=1e-4, stepping=stepping)
    alone = simulate_ensemble([small, small], phases, settings, threads=1).quantities
    mixed = simulate_ensemble([small, wide], phases, settings, threads=1).quantities
    assert alone.contacted.iloc[0]  # the contact terms ran
    pd.testing.assert_series_equal(alone.iloc[0], mixed.iloc[0], check_exact=True)
    assert not alone.iloc[1].equals(mixed.iloc[1])  # the wide angle is another member
