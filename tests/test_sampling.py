"""Seeds and phase sequences: independence from ensemble composition, prefix stability, range."""

import math

import numpy as np
import pytest

from pipeline.sampling import phase_count, phase_sequence, realization_seed, validate_phase_sequence


def test_seed_is_the_spawned_child():
    """SeedSequence(seed, spawn_key=(i,)) is the i-th child of SeedSequence(seed).spawn."""
    children = np.random.SeedSequence(42).spawn(5)
    for i, child in enumerate(children):
        assert np.array_equal(realization_seed(42, i).generate_state(4), child.generate_state(4))


def test_phase_sequence_statistics_and_range():
    phi = np.concatenate([phase_sequence(1, i, 100.0, 1.0) for i in range(200)])
    assert phi.min() >= 0 and phi.max() <= math.pi
    # U(0, pi): mean pi/2, sd pi/sqrt(12); 20100 draws give a mean within 4 sd/sqrt(n) of pi/2
    assert abs(phi.mean() - math.pi / 2) < 4 * math.pi / math.sqrt(12) / math.sqrt(phi.size)


def test_longer_horizon_extends_without_changing_prefix():
    short = phase_sequence(3, 7, 10.0, 1.0)
    long = phase_sequence(3, 7, 100.0, 1.0)
    assert np.array_equal(long[: short.size], short)


def test_realizations_differ_and_seeds_differ():
    assert not np.array_equal(phase_sequence(3, 0, 10.0, 1.0), phase_sequence(3, 1, 10.0, 1.0))
    assert not np.array_equal(phase_sequence(3, 0, 10.0, 1.0), phase_sequence(4, 0, 10.0, 1.0))


@pytest.mark.parametrize("t_end, f, expected", [(120.0, 1.0, 121), (120.0, 0.2, 25), (120.0, 5.0, 601), (0.5, 1.0, 1)])
def test_phase_count(t_end, f, expected):
    assert phase_count(t_end, f) == expected


def test_validate_phase_sequence():
    with pytest.raises(ValueError):
        validate_phase_sequence([])
    with pytest.raises(ValueError):
        validate_phase_sequence([0.1, 4.0])
    with pytest.raises(ValueError):
        validate_phase_sequence([float("nan")])
    assert validate_phase_sequence([0, math.pi]).tolist() == [0, math.pi]
