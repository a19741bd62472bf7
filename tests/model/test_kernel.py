"""The ensemble kernel against reference solutions (docs/model.md section 6) and its invariants."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.study.sampling import phases_from_seed, realization_seed, replicate_phases

FIXED_PI = [np.array([math.pi])]  # phi held at pi: h = 0, alpha = 0


def circular_orbit_radius(params):
    """Stable radius A of the exact circular orbit (docs/model.md section 6.1), solved independently."""
    d = params.derived
    if params.model_restoring_law == "bending":
        return d.eccentric_force / (d.bending_stiffness + d.gyroscopic * d.omega - d.mass * d.omega**2)
    s_0 = d.stabilizer_clearance

    def residual(A):
        return A * (d.bending_stiffness * A / (A - s_0) + d.gyroscopic * d.omega - d.mass * d.omega**2) - d.eccentric_force

    return brentq(residual, 2 * s_0, d.collar_clearance, xtol=1e-15)


@pytest.mark.parametrize("law, expected_mm", [("bending", 14.4909), ("paper", 10.9359)])
def test_exact_circular_orbit(law, expected_mm):
    params = load_params(overrides={"fluid.drag_coefficient": 0.0, "model.restoring_law": law})
    A = circular_orbit_radius(params)
    assert A * 1e3 == pytest.approx(expected_mm, abs=5e-5)  # docs/model.md section 6.1 values
    omega = params.derived.omega
    start = np.array([[0.0, A, A * omega, 0.0]])
    result = simulate_ensemble(params, FIXED_PI, RunSettings(t_end=10.0, dt=1e-3, record_every=1),
                               record=[0], initial_state=start)
    tr = result.trajectories[0]
    deviation = np.hypot(tr.x - A * np.sin(omega * tr.t), tr.y - A * np.cos(omega * tr.t))
    assert deviation.max() < 1e-9
    q = result.quantities.iloc[0]
    assert q.r_max == pytest.approx(A, abs=1e-9)
    assert q.mean_whirl_speed == pytest.approx(omega, rel=1e-9)  # forward whirl at Omega
    assert q.v_max == pytest.approx(A * omega, rel=1e-8)


def test_rk4_fourth_order():
    """Perturbed forced orbit (free vibration on top, no contact, phi fixed): error ~ dt^4."""
    params = load_params()
    A = circular_orbit_radius(params)
    omega = params.derived.omega
    start = np.array([[0.0, A + 3e-3, A * omega, 0.05]])  # r stays within (s_0, c_0): smooth
    t_end = 5.0

    def final_state(dt):
        res = simulate_ensemble(params, FIXED_PI, RunSettings(t_end=t_end, dt=dt), initial_state=start)
        assert res.quantities.r_max.iloc[0] < params.derived.collar_clearance
        return res.final_state[0]

    reference = final_state(1e-4)
    steps = [8e-3, 4e-3, 2e-3]
    errors = [np.max(np.abs(final_state(dt)[:2] - reference[:2])) for dt in steps]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]
    assert all(3.7 < order < 4.3 for order in orders), (errors, orders)


@pytest.mark.parametrize("stepping", ["fixed", "adaptive"])
@pytest.mark.parametrize("law", ["bending", "paper"])
def test_rolling_backward_whirl(law, stepping):
    """docs/model.md section 6.2: started on the wall moving backwards, the collar locks into rolling
    (docs/model.md section 5.1 with adaptive steps: on the wall every step is the fine one, and the contact
    share, a sum of step lengths, is capped at the window)."""
    params = load_params(overrides={"model.restoring_law": law})
    d = params.derived
    start = np.array([[0.0, d.collar_clearance, -0.8 * d.outer_radius * d.omega, 0.0]])
    phases = replicate_phases(3, "test", 1, 30.0, params.excitation_collision_frequency)
    settings = RunSettings(t_end=30.0, dt=1e-5, burn_in=15.0, stepping=stepping)
    result = simulate_ensemble(params, phases, settings, initial_state=start)
    q = result.quantities.iloc[0]
    ideal = -d.omega * d.outer_radius / d.collar_clearance
    assert ideal == pytest.approx(-13.0418, abs=1e-4)
    # Hertz penetration makes the rolling radius slightly larger than c_0: 0.019 % below the
    # ideal speed (-13.0393 against -13.0418 rad/s)
    assert q.mean_whirl_speed == pytest.approx(-13.039, abs=2e-3)
    assert q.mean_whirl_speed > ideal
    assert q.contact_time_fraction_after_burn_in == 1.0
    assert q.rolling and q.backward_whirl and q.status == "ok"
    # always on the wall: the whirl speed in contact is the mean whirl speed (to the one state of
    # the window's end the whirl angle does not weigh), and the backward run starts at t = 0
    assert q.contact_whirl_speed == pytest.approx(q.mean_whirl_speed, abs=1e-4)
    assert q.sustained_backward_whirl_time == 0.0


def test_contact_whirl_and_sustained_backward_whirl_match_the_trajectory():
    """An independent reading of the two whirl quantities from every recorded state of a bouncing
    backward whirl (55 rpm in air, in contact 5-80 % of the time) and a forward whirl (40 rpm)."""
    from pipeline.model.kernel import SUSTAINED_BACKWARD_WHIRL

    for rpm in (55.0, 40.0):
        params = load_params(overrides={"operation.rpm": rpm})
        c_0 = params.derived.collar_clearance
        phases = replicate_phases(7, "whirl", 3, 30.0, 1.0)
        result = simulate_ensemble([params] * 3, phases, RunSettings(t_end=30.0, dt=1e-4, burn_in=10.0, record_every=1),
                                   record=[0, 1, 2])
        for m in range(3):
            tr, q = result.trajectories[m], result.quantities.iloc[m]
            window = tr[tr.t >= 10.0 - 1e-9]
            rate = (window.y * window.vx - window.x * window.vy) / window.r**2
            touching = (window.r - c_0 > 0).to_numpy()
            expected = rate[touching].mean() if touching.any() else math.nan
            assert q.contact_whirl_speed == pytest.approx(expected, rel=1e-9, nan_ok=True)
            # runs of consecutive backward states that touched the wall, lasting 2 s
            all_rate = np.where(tr.r > 0, (tr.y * tr.vx - tr.x * tr.vy) / tr.r**2, 0.0)
            entry, start, touched = math.nan, None, False
            for t, w, on in zip(tr.t.to_numpy(), all_rate, (tr.r - c_0 > 0).to_numpy()):
                if w < 0:
                    start = t if start is None else start
                    touched = touched or on
                    if touched and t - start >= SUSTAINED_BACKWARD_WHIRL - 1e-9:
                        entry = start
                        break
                else:
                    start, touched = None, False
            assert q.sustained_backward_whirl_time == pytest.approx(entry, abs=1e-9, nan_ok=True)
            if rpm == 55.0:  # the backward whirl the paper describes, every member
                assert q.contact_whirl_speed < 0 and q.sustained_backward_whirl_time >= 0
            else:
                assert math.isnan(q.sustained_backward_whirl_time)


def test_mud_stays_off_the_wall_and_whirls_forward(mud):
    """docs/model.md section 6.4 and paper 3.1.2: in mud, no contact, forward whirl near Omega, v < 0.2 m/s."""
    phases = replicate_phases(0, "test", 6, 60.0, mud.excitation_collision_frequency)
    q = simulate_ensemble(mud, phases, RunSettings(t_end=60.0, dt=1e-4)).quantities
    assert q.contact_whirl_speed.isna().all() and q.sustained_backward_whirl_time.isna().all()
    assert not q.contacted.any()
    assert (q.status == "ok").all()
    assert (q.mean_whirl_speed > 0).all()
    assert np.allclose(q.mean_whirl_speed, mud.derived.omega, rtol=0.25)
    assert (q.v_max < 0.2).all()


def test_same_seed_bit_identical(air):
    phases = replicate_phases(11, "test", 3, 5.0, 1.0)
    settings = RunSettings(t_end=5.0, dt=1e-4)
    a = simulate_ensemble(air, phases, settings).quantities
    b = simulate_ensemble(air, [p.copy() for p in phases], settings).quantities
    assert a.equals(b)


def test_member_independent_of_ensemble_size_position_and_threads(air):
    settings = RunSettings(t_end=4.0, dt=1e-4, burn_in=1.0)
    target = replicate_phases(5, "test", 3, 4.0, 5.0)
    params = load_params(overrides={"excitation.collision_frequency": 5.0, "operation.rpm": 55})
    alone = simulate_ensemble(params, target, settings, threads=1)
    # same members at other lanes and blocks, among 67 others, on 2 threads
    others = replicate_phases(9, "test", 67, 4.0, 5.0)
    mixed = others[:37] + target[:1] + others[37:50] + target[1:] + others[50:]
    positions = [37, 51, 52]
    crowd = simulate_ensemble(params, mixed, settings, threads=2)
    expected = alone.quantities.reset_index(drop=True)
    got = crowd.quantities.iloc[positions].reset_index(drop=True)
    assert expected.equals(got)
    assert np.array_equal(alone.final_state, crowd.final_state[positions])


def test_explicit_phase_sequence_replays_and_holds_last_value(air):
    """An explicit sequence is used as given; its last value holds to the end."""
    settings = RunSettings(t_end=3.0, dt=1e-3, record_every=100)
    res = simulate_ensemble(air, [np.array([0.5, 2.5])], settings, record=[0])
    tr = res.trajectories[0]
    # the phase of the step ending at t is the one in force at its start, t - dt
    assert np.all(tr.phi[(tr.t > 0.001) & (tr.t <= 1.0)] == 0.5)
    assert np.all(tr.phi[tr.t > 1.001] == 2.5)
    again = simulate_ensemble(air, [np.array([0.5, 2.5, 2.5, 2.5])], settings)
    assert again.quantities.equals(res.quantities)


def test_non_finite_member_is_flagged_alone(air):
    """A member started absurdly fast blows up; it is flagged and its neighbours are unharmed."""
    settings = RunSettings(t_end=1.0, dt=1e-4)
    phases = [np.array([1.0])] * 3
    start = np.array([[0, 0, 0, 0], [0, 0.01, 1e150, 0], [0, 0, 0, 0]], dtype=float)
    res = simulate_ensemble(air, phases, settings, initial_state=start)
    q = res.quantities
    assert list(q.status) == ["ok", "non_finite", "ok"]
    # quadratic damping squares the speed every step until it overflows, within a few steps
    assert 0 < q.failure_time.iloc[1] <= 5e-4
    assert np.isnan(q.mean_whirl_speed.iloc[1])
    assert q.iloc[0].equals(q.iloc[2])


def test_penetration_beyond_bound_is_flagged(air):
    """Driven into the wall at 30 m/s the collar penetrates more than 2 mm: status penetration."""
    d = air.derived
    start = np.array([[0.0, d.collar_clearance - 1e-4, 0.0, 30.0]])
    q = simulate_ensemble(air, [np.array([1.0])], RunSettings(t_end=0.1, dt=1e-6), initial_state=start).quantities
    assert q.status.iloc[0] == "penetration"
    assert 0 < q.failure_time.iloc[0] < 1e-3


def test_member_independent_of_neighbours_friction_angle():
    """The series for cos(alpha) is chosen per member by its own beta, so a small-beta member
    gives the same bits in a block with a large-beta neighbour as alone."""
    settings = RunSettings(t_end=3.0, dt=1e-4)
    small = load_params()
    large = load_params(overrides={"contact.friction_angle_deg": 3.0})
    phases = replicate_phases(2, "test", 2, 3.0, 1.0)
    alone = simulate_ensemble(small, phases[:1], settings).quantities
    mixed = simulate_ensemble([small, large], phases, settings).quantities
    assert alone.iloc[0].equals(mixed.iloc[0])
    assert not mixed.iloc[0].equals(mixed.iloc[1])


def test_member_independent_of_a_neighbour_on_the_wall(air):
    """Blocks where no lane can touch the wall skip the contact terms; that must change no bit
    of a member that stays off the wall when a neighbour rolls on it."""
    d = air.derived
    settings = RunSettings(t_end=3.0, dt=1e-4)
    phases = replicate_phases(4, "test", 2, 3.0, 1.0)
    free = np.array([[0.0, 0.0, 0.0, 0.0]])
    on_wall = np.array([[0.0, d.collar_clearance, -0.8 * d.outer_radius * d.omega, 0.0]])
    alone = simulate_ensemble(air, phases[:1], settings, initial_state=free)
    together = simulate_ensemble(air, phases, settings, initial_state=np.vstack([free, on_wall]))
    assert not alone.quantities.contacted.iloc[0]
    assert together.quantities.contacted.iloc[1]
    assert alone.quantities.iloc[0].equals(together.quantities.iloc[0])
    assert np.array_equal(alone.final_state[0], together.final_state[0])


# ---- failed members are frozen ----
#: Two members of law paper at 50 rpm that go deeper than 2 mm into the wall, found by searching
#: 4 x 128 members (scenario "failing", study seeds 0-3): replicate 108 of seed 1 during the
#: start-up transient, replicate 85 of seed 2 after the burn-in.
FAILING = {"members": ((1, 108), (2, 85)), "rpm": 50.0}


def failing_run(t_end, record=(0, 1), every=10):
    params = load_params(overrides={"model.restoring_law": "paper", "operation.rpm": FAILING["rpm"]})
    phases = [phases_from_seed(realization_seed(seed, "scenario", "failing", -1, replicate), 25.0, 1.0)
              for seed, replicate in FAILING["members"]]
    settings = RunSettings(t_end=t_end, dt=1e-4, burn_in=10.0 if t_end > 10.0 else 0.0, record_every=every)
    return params, simulate_ensemble(params, phases, settings, record=list(record), threads=1)


ACCUMULATED = ["r_max", "x_max", "y_max", "v_max", "contacted", "impact_count", "first_contact_time",
               "peak_contact_force", "r_max_after_burn_in", "contacted_after_burn_in", "impact_count_after_burn_in",
               "status", "failure_time"]


def test_a_failed_member_is_frozen_at_its_failure():
    """A member that fails stops there: its accumulators equal those of the same member
    integrated only up to its failure time (an independent run whose last state is the failing
    one), its trajectory has no row after the failure, and the failing state, deeper than the
    wall, is a contact in every window that holds it."""
    params, long_run = failing_run(25.0)
    q = long_run.quantities
    assert list(q.status) == ["penetration", "penetration"]
    early, late = q.failure_time
    assert early < 10.0 < late < 25.0  # one fails before the burn-in ends, one after
    c_0 = params.derived.collar_clearance
    for member, failed_at in enumerate(q.failure_time):
        stopped = failing_run(failed_at, record=())[1].quantities.iloc[member]
        frozen = q.iloc[member]
        for column in ACCUMULATED:
            if column in ("r_max_after_burn_in", "contacted_after_burn_in", "impact_count_after_burn_in") and failed_at < 10.0:
                continue  # the stopped run's window [10 s, T] does not exist
            assert frozen[column] == stopped[column], (member, column)
        assert frozen.r_max > c_0 + 2e-3 and frozen.contacted  # the failing state is folded in
        rows = long_run.trajectories[member]
        assert rows.t.iloc[-1] <= failed_at and len(rows) == int(round(failed_at / 1e-4)) // 10 + 1
        assert rows.r.max() <= frozen.r_max
    assert not q.contacted_after_burn_in.iloc[0]  # frozen at the centre after its early failure
    assert q.contacted_after_burn_in.iloc[1]


def test_a_start_outside_the_wall_fails_at_once_and_says_how_far():
    """Started 1 m out (far beyond the wall): the member fails at t = 0 with r_max = 1 m, not
    with the millimetres of some motion integrated after a reset."""
    params = load_params()
    result = simulate_ensemble(params, [np.array([1.0])], RunSettings(t_end=1.0, dt=1e-4), record=[0],
                               initial_state=np.array([[1.0, 0.0, 0.0, 0.0]]), threads=1)
    q = result.quantities.iloc[0]
    assert (q.status, q.failure_time, q.r_max) == ("penetration", 0.0, 1.0)
    assert len(result.trajectories[0]) == 1
