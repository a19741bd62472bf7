"""Seeds and phase sequences: one scheme (study seed and identity -> realization seed -> phases),
independence from ensemble composition, prefix stability, range, replay from a design's seed."""

import math
import zlib

import numpy as np
import pytest

from pipeline.study.sampling import (
    phase_count,
    phases_from_seed,
    realization_seed,
    replicate_phases,
    validate_phase_sequence,
)


def test_realization_seed_is_the_documented_seed_sequence():
    """The scheme written out independently: SeedSequence(study seed, spawn_key=(crc32(kind/name),
    sample_index + 1, replicate)), first 64-bit word."""
    for kind, name, sample, replicate in (("scenario", "air-f1", -1, 3), ("sensitivity", "sensitivity", 17, 1)):
        key = (zlib.crc32(f"{kind}/{name}".encode()), sample + 1, replicate)
        expected = int(np.random.SeedSequence(2026, spawn_key=key).generate_state(1, np.uint64)[0])
        assert realization_seed(2026, kind, name, sample, replicate) == expected


def test_phase_sequence_statistics_and_range():
    phi = np.concatenate(replicate_phases(1, "statistics", 200, 100.0, 1.0))
    assert phi.min() >= 0 and phi.max() <= math.pi
    # U(0, pi): mean pi/2, sd pi/sqrt(12); 20200 draws give a mean within 4 sd/sqrt(n) of pi/2
    assert abs(phi.mean() - math.pi / 2) < 4 * math.pi / math.sqrt(12) / math.sqrt(phi.size)


def test_longer_horizon_extends_without_changing_prefix():
    seed = realization_seed(3, "scenario", "x", -1, 7)
    short, long = phases_from_seed(seed, 10.0, 1.0), phases_from_seed(seed, 100.0, 1.0)
    assert np.array_equal(long[: short.size], short)


def test_identities_and_study_seeds_draw_different_sequences():
    base = replicate_phases(3, "x", 2, 10.0, 1.0)
    assert not np.array_equal(base[0], base[1])
    assert not np.array_equal(base[0], replicate_phases(4, "x", 1, 10.0, 1.0)[0])
    assert not np.array_equal(base[0], replicate_phases(3, "y", 1, 10.0, 1.0)[0])
    # a replicate's sequence does not depend on how many replicates are drawn beside it
    assert np.array_equal(replicate_phases(3, "x", 40, 10.0, 1.0)[1], base[1])


def test_bad_identities_are_refused():
    with pytest.raises(ValueError):
        realization_seed(-1, "scenario", "x", -1, 0)
    with pytest.raises(ValueError):
        realization_seed(1, "scenario", "x", -2, 0)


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
