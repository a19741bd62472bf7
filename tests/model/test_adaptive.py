"""Adaptive stepping against the reference solutions, against fixed stepping with
common random numbers, and its invariants (a member's bits do not depend on its lane, its
neighbours, the ensemble, the threads or on being recorded)."""

import math

import numpy as np
import pytest
from scipy.stats import binom

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.study.sampling import phases_from_seed, realization_seed, replicate_phases

from .test_kernel import FIXED_PI, circular_orbit_radius


def adaptive(**kwargs) -> RunSettings:
    return RunSettings(stepping="adaptive", **kwargs)


@pytest.mark.parametrize("law", ["bending", "paper"])
def test_exact_circular_orbit_with_long_steps(law):
    """docs/model.md section 5.1: the circular orbit lies off the wall and away from s_0, so every
    step is a long one (5 ms); RK4's error there is (Omega h)^4 ~ 3e-7 relative per unit of
    Omega t, i.e. about 1e-9 m after 10 s, and the dense output adds (h/2)^4 A Omega^4 / 24 ~ 2e-11 m."""
    params = load_params(overrides={"fluid.drag_coefficient": 0.0, "model.restoring_law": law})
    A = circular_orbit_radius(params)
    omega = params.derived.omega
    start = np.array([[0.0, A, A * omega, 0.0]])
    result = simulate_ensemble(params, FIXED_PI, adaptive(t_end=10.0, dt=1e-4, record_every=10),
                               record=[0], initial_state=start)
    steps = result.steps.iloc[0]
    assert steps.fine_steps == 0 and steps.rejected_steps == 0
    assert steps.steps == 2000  # 10 s in steps of 5 ms
    tr = result.trajectories[0]
    assert len(tr) == 10001 and tr.t.iloc[-1] == pytest.approx(10.0)  # every 10 dt = 1 ms
    deviation = np.hypot(tr.x - A * np.sin(omega * tr.t), tr.y - A * np.cos(omega * tr.t))
    assert deviation.max() < 1e-8
    q = result.quantities.iloc[0]
    assert q.r_max == pytest.approx(A, abs=1e-8)
    assert q.mean_whirl_speed == pytest.approx(omega, rel=1e-8)  # the RK4 phase error of 5 ms steps
    assert q.v_max == pytest.approx(A * omega, rel=1e-7)


def test_orbit_microns_from_the_wall_takes_long_steps():
    """A collar on the exact circular orbit 20 um inside the wall (law bending, eccentricity
    scaled so that A = c_0 - 20 um) has no radial speed: the radial reach bound of docs/model.md
    section 5.1, 2 |v_r| h + (|v|^2/r + A) h^2 <= gap, allows h = (gap / (|v|^2/r + 4))^(1/2)
    ~ 2 ms, where the speed bound 2 |v| h + 50 um would force dt everywhere. The orbit is
    followed as well as the one far from the wall (RK4 error ~1e-9 m after 10 s)."""
    params = load_params(overrides={"fluid.drag_coefficient": 0.0})
    d = params.derived
    target = d.collar_clearance - 20e-6
    params = load_params(overrides={"fluid.drag_coefficient": 0.0, "collar.eccentricity":
                                    params.collar_eccentricity * target / circular_orbit_radius(params)})
    A = circular_orbit_radius(params)
    assert A == pytest.approx(target, abs=1e-9)
    omega = params.derived.omega
    speed = A * omega
    expected_step = math.sqrt(20e-6 / (speed**2 / A + 4.0))
    start = np.array([[0.0, A, speed, 0.0]])
    result = simulate_ensemble(params, FIXED_PI, adaptive(t_end=10.0, dt=1e-4, record_every=10),
                               record=[0], initial_state=start)
    steps = result.steps.iloc[0]
    assert steps.fine_steps == 0 and steps.rejected_steps == 0
    assert steps.steps == pytest.approx(10.0 / expected_step, rel=0.02)
    tr = result.trajectories[0]
    deviation = np.hypot(tr.x - A * np.sin(omega * tr.t), tr.y - A * np.cos(omega * tr.t))
    assert deviation.max() < 1e-8
    q = result.quantities.iloc[0]
    assert not q.contacted and q.r_max == pytest.approx(A, abs=1e-8)


@pytest.mark.slow  # runs long (about 20-35 s of kernel time on 2 cores)
def test_a_design_far_beyond_the_reach_bound_keeps_the_statistics():
    """The radial reach bound assumes |a| <= REACH_ACCELERATION (4 m/s^2) off the wall. A collar
    with 80 times the eccentricity (a hostile input: eccentric force per unit mass 22.7 m/s^2,
    5.7 A) must still be integrated as fixed dt integrates it: the medians of r_max and v_max
    agree within 1 %, the contact share within 2 % (32 members, 20 s; no step misjudges its reach
    there, the factors 2 of the bound cover it). A collar at rest by the wall does misjudge it,
    and the rejection of those steps keeps it on fixed stepping's track."""
    from pipeline.model import kernel

    params = load_params(overrides={"collar.eccentricity": 80 * 0.0127, "operation.rpm": 40.0})
    assert params.derived.eccentric_force / params.derived.mass > 5 * kernel.REACH_ACCELERATION
    phases = replicate_phases(21, "beyond the bound", 32, 20.0, params.excitation_collision_frequency)
    runs = {s: simulate_ensemble(params, phases, RunSettings(t_end=20.0, dt=1e-4, burn_in=5.0, stepping=s)).quantities
            for s in ("fixed", "adaptive")}
    fixed, free = runs["fixed"], runs["adaptive"]
    assert (fixed.status == "ok").all() and (free.status == "ok").all()
    assert fixed.contacted.all() and free.contacted.all()
    for quantity, tolerance in (("r_max", 0.01), ("v_max", 0.01), ("contact_time_fraction_after_burn_in", 0.02)):
        assert np.median(free[quantity]) == pytest.approx(np.median(fixed[quantity]), rel=tolerance), quantity

    # where the bound is wrong, the rejection catches it: at rest 20 um inside the wall with the
    # eccentric force (22.7 m/s^2) pushing outwards, a step of sqrt(gap / A) = 2.2 ms would move
    # the collar 55 um; the stage states touch the wall and the step is redone with dt
    start = np.array([[0.0, params.derived.collar_clearance - 20e-6, 0.0, 0.0]])
    one = {s: simulate_ensemble(params, [np.array([math.pi])], RunSettings(t_end=1.0, dt=1e-4, burn_in=0.5, stepping=s),
                                initial_state=start) for s in ("fixed", "adaptive")}
    assert one["adaptive"].steps.rejected_steps.iloc[0] > 0
    fixed, free = one["fixed"].quantities.iloc[0], one["adaptive"].quantities.iloc[0]
    assert free.first_contact_time == pytest.approx(fixed.first_contact_time, abs=1e-4)  # within one dt
    assert free.impact_count == fixed.impact_count
    assert free.r_max == pytest.approx(fixed.r_max, rel=1e-4)


def test_mud_stays_off_the_wall_and_whirls_forward(mud):
    phases = replicate_phases(0, "test", 6, 60.0, mud.excitation_collision_frequency)
    result = simulate_ensemble(mud, phases, adaptive(t_end=60.0, dt=1e-4))
    q = result.quantities
    assert not q.contacted.any() and (q.status == "ok").all()
    assert np.allclose(q.mean_whirl_speed, mud.derived.omega, rtol=0.25)
    assert (q.v_max < 0.2).all()
    # off the wall nearly every step is long: 60 s / 5 ms = 12,000 plus the 60 phase switches
    assert (result.steps.steps < 13000).all()


def test_steps_end_on_the_phase_switches():
    """An explicit sequence: phase k holds on [k/f, (k+1)/f) exactly, and the row at t = 1 s,
    the end of the step ending on the switch, still shows the old phase."""
    air = load_params()
    settings = adaptive(t_end=3.0, dt=1e-3, record_every=100, max_step=0.03)
    res = simulate_ensemble(air, [np.array([0.5, 2.5])], settings, record=[0])
    tr = res.trajectories[0]
    assert np.all(tr.phi[(tr.t > 0.001) & (tr.t <= 1.0 + 1e-12)] == 0.5)
    assert np.all(tr.phi[tr.t > 1.001] == 2.5)
    again = simulate_ensemble(air, [np.array([0.5, 2.5, 2.5, 2.5])], settings)
    assert again.quantities.equals(res.quantities)


@pytest.mark.slow  # runs long (about 20-35 s of kernel time on 2 cores)
def test_member_independent_of_lane_neighbours_threads_and_recording():
    settings = adaptive(t_end=4.0, dt=1e-4, burn_in=1.0)
    params = load_params(overrides={"excitation.collision_frequency": 5.0, "operation.rpm": 55})
    target = replicate_phases(5, "test", 3, 4.0, 5.0)
    alone = simulate_ensemble(params, target, settings, threads=1)
    others = replicate_phases(9, "test", 67, 4.0, 5.0)
    mixed = others[:37] + target[:1] + others[37:50] + target[1:] + others[50:]
    positions = [37, 51, 52]
    crowd = simulate_ensemble(params, mixed, settings, threads=2, record=[3, 37, 52])
    assert alone.quantities.reset_index(drop=True).equals(crowd.quantities.iloc[positions].reset_index(drop=True))
    assert np.array_equal(alone.final_state, crowd.final_state[positions])
    assert alone.steps.reset_index(drop=True).equals(crowd.steps.iloc[positions].reset_index(drop=True))
    recorded = simulate_ensemble(params, target, settings, threads=1, record=[0, 1, 2])
    assert recorded.quantities.equals(alone.quantities)  # dense output: recording changes no step


@pytest.mark.slow  # runs long (about 20-35 s of kernel time on 2 cores)
def test_recorded_trajectory_follows_the_fixed_step_one():
    """On and off the wall the interpolated rows stay within micrometres of fixed dt's."""
    params = load_params(overrides={"operation.rpm": 55})
    phases = replicate_phases(5, "test", 1, 4.0, 1.0)
    fixed = simulate_ensemble(params, phases, RunSettings(t_end=4.0, dt=1e-4, record_every=10), record=[0])
    free = simulate_ensemble(params, phases, adaptive(t_end=4.0, dt=1e-4, record_every=10), record=[0])
    a, b = fixed.trajectories[0], free.trajectories[0]
    assert len(a) == len(b) and np.allclose(a.t, b.t)
    assert np.abs(a.x - b.x).max() < 1e-4 and np.abs(a.y - b.y).max() < 1e-4
    assert (a.phi.to_numpy() == b.phi.to_numpy()).all()


def test_failures_end_the_member_and_free_its_lane():
    """A member started far outside the wall fails at t = 0 with nothing integrated; one driven
    into the wall fails by penetration; neighbours are unaffected."""
    air = load_params()
    d = air.derived
    start = np.array([[0, 0, 0, 0], [0, 1.0, 0, 0], [0.0, d.collar_clearance - 1e-4, 0.0, 30.0], [0, 0, 0, 0]],
                     dtype=float)
    res = simulate_ensemble(air, [np.array([1.0])] * 4, adaptive(t_end=1.0, dt=1e-6, max_step=1e-3),
                            initial_state=start)
    q = res.quantities
    assert list(q.status) == ["ok", "penetration", "penetration", "ok"]
    assert q.failure_time.iloc[1] == 0.0 and res.steps.steps.iloc[1] == 0
    assert 0 < q.failure_time.iloc[2] < 1e-3
    assert q.iloc[0].equals(q.iloc[3])
    assert np.isnan(q.mean_whirl_speed.iloc[1])


def test_an_adaptive_failure_is_frozen_at_the_state_that_failed():
    """A paper-law member at 50 rpm (study seed 0, replicate 2 of scenario "failing", found among
    the 4 x 128 members that give tests/model/test_kernel.py its FAILING) reaches r = s_0 from
    below in a step of dt, meets the law's singular force there (docs/model.md section 4) and is
    thrown through the wall at hundreds of m/s. Its quantities are those of the failing state,
    as with fixed stepping: a run stopped at its failure time gives the same accumulators (to
    the rounding of the last step's length, which that run ends on its horizon), and nothing
    after the failure moves them."""
    params = load_params(overrides={"model.restoring_law": "paper", "operation.rpm": 50.0})
    phases = [phases_from_seed(realization_seed(0, "scenario", "failing", -1, 2), 25.0, 1.0)]
    long_run = simulate_ensemble(params, phases, adaptive(t_end=25.0, dt=1e-4, burn_in=10.0), threads=1).quantities
    failed = long_run.iloc[0]
    assert failed.status == "penetration" and 10.0 < failed.failure_time < 25.0
    c_0 = params.derived.collar_clearance
    # the failing state: beyond the bound, reached from inside it within one step of dt
    assert failed.r_max > c_0 + 2e-3 and failed.r_max - c_0 < failed.v_max * 1e-4
    stopped = simulate_ensemble(params, phases, adaptive(t_end=failed.failure_time, dt=1e-4, burn_in=10.0),
                                threads=1).quantities.iloc[0]
    for column in ("r_max", "x_max", "y_max", "v_max", "peak_contact_force", "first_contact_time",
                   "r_max_after_burn_in", "peak_contact_force_after_burn_in", "failure_time"):
        assert stopped[column] == pytest.approx(failed[column], rel=1e-9), column
    for column in ("status", "contacted", "impact_count", "contacted_after_burn_in", "impact_count_after_burn_in"):
        assert stopped[column] == failed[column], column


def test_settings_refuse_inconsistent_steps():
    with pytest.raises(ValueError, match="stepping must be one of"):
        RunSettings(t_end=1.0, dt=1e-4, stepping="Adaptive")
    with pytest.raises(ValueError, match="shorter than dt"):
        adaptive(t_end=1.0, dt=1e-3, max_step=1e-4)
    with pytest.raises(ValueError, match="max_step"):
        adaptive(t_end=1.0, dt=1e-4, max_step=math.nan)
    fast = load_params(overrides={"operation.rpm": 300.0})
    with pytest.raises(ValueError, match="too long for Omega"):
        simulate_ensemble(fast, FIXED_PI, adaptive(t_end=1.0, dt=1e-4, max_step=0.05))


# ---- the audit: adaptive against fixed dt and dt/2, common random numbers ----
AUDIT_CASES = {
    "air, f = 1 Hz": {},
    "air, f = 5 Hz": {"excitation.collision_frequency": 5.0},
    "50 rpm, rolling": {"operation.rpm": 50.0},
    "short collar": {"collar.length": 12.5},
    "long collar": {"collar.length": 25.5},
    "paper law": {"model.restoring_law": "paper"},
}


def _paired_half_width(a: np.ndarray, b: np.ndarray) -> float:
    """95 % half-width of the mean paired difference of two yes/no outcomes of the same members
    (common random numbers), floored at one member in n."""
    d = a.astype(float) - b.astype(float)
    return max(1.96 * d.std(ddof=1) / math.sqrt(len(d)) if len(d) > 1 else 0.0, 1.0 / len(d))


def _median_interval(values: np.ndarray) -> tuple[float, float]:
    """Distribution-free 95 % interval of the median: order statistics at the binomial ranks."""
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    k = int(binom.ppf(0.025, n, 0.5))
    return x[max(k - 1, 0)], x[min(n - k, n - 1)]


SOBOL_POINTS = "Sobol points"


def sobol_points(n: int) -> list[dict]:
    """``n`` points of the full study's Sobol ranges (configs/study.yaml), scrambled Sobol, seed 5."""
    from scipy.stats import qmc

    ranges = {"stabilizer.diameter": (0.306, 0.310), "operation.rpm": (35.0, 70.0),
              "operation.weight_on_bit": (10e3, 25e3), "collar.length": (12.0, 25.5),
              "excitation.collision_frequency": (0.2, 5.0)}
    unit = qmc.Sobol(len(ranges), scramble=True, seed=5).random(64)[:n]
    return [{key: float(low + u * (high - low)) for u, (key, (low, high)) in zip(row, ranges.items())} for row in unit]


@pytest.mark.parametrize("case", [*AUDIT_CASES, SOBOL_POINTS])
def test_adaptive_statistics_agree_with_fixed_dt_and_dt_half(case):
    """The time-step audit, on distributions (a short collar is not converged member by member,
    docs/model.md section 5): against fixed dt and fixed dt/2, every probability within its
    paired 95 % interval, every median within 1 % or within the reference's 95 % interval.
    48 members, 40 s, burn-in 10 s."""
    n, t_end = 48, 40.0
    if case == SOBOL_POINTS:
        members = [load_params(overrides=point) for point in sobol_points(n)]
    else:
        members = [load_params(overrides=AUDIT_CASES[case])] * n
    phases = [replicate_phases(13, case, n, t_end, m.excitation_collision_frequency)[i] for i, m in enumerate(members)]
    runs = {name: simulate_ensemble(members, phases, RunSettings(t_end=t_end, dt=dt, burn_in=10.0, stepping=s)).quantities
            for name, dt, s in [("fixed dt", 1e-4, "fixed"), ("fixed dt/2", 5e-5, "fixed"),
                                ("adaptive", 1e-4, "adaptive")]}
    free = runs["adaptive"]
    ok = (free.status == "ok").to_numpy()
    for name in ("fixed dt", "fixed dt/2"):
        reference = runs[name]
        both = ok & (reference.status == "ok").to_numpy()
        for event in ("contacted_after_burn_in", "backward_whirl", "contacted"):
            a, b = reference[event].to_numpy()[both], free[event].to_numpy()[both]
            assert abs(a.mean() - b.mean()) <= _paired_half_width(a, b) + 1e-12, (name, event, a.mean(), b.mean())
        for quantity in ("r_max", "r_max_after_burn_in", "v_max", "mean_whirl_speed"):
            a, b = reference[quantity].to_numpy()[both], free[quantity].to_numpy()[both]
            low, high = _median_interval(a)
            median = np.median(b)
            assert abs(median - np.median(a)) <= 0.01 * abs(np.median(a)) or low <= median <= high, \
                (name, quantity, np.median(a), median, low, high)
