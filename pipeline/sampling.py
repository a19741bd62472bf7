"""Randomness of the study: seeds per realization and the random phase-angle sequences of eq. (36).

Every random number of the project comes from a :class:`numpy.random.Generator` whose
:class:`~numpy.random.SeedSequence` is a pure function of the study seed and the realization's
index (``SeedSequence(study_seed, spawn_key=(index,))``, which is exactly the ``index``-th child
of ``SeedSequence(study_seed).spawn``). A realization's draws therefore never depend on how many
other realizations run beside it, on chunking or on worker count.
"""

from __future__ import annotations

import math

import numpy as np

from .model.kernel import PHASE_INDEX_GUARD


def realization_seed(study_seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of realization ``index`` of the study seeded with ``study_seed``."""
    if study_seed < 0 or index < 0:
        raise ValueError("seeds and realization indices must be non-negative integers")
    return np.random.SeedSequence(int(study_seed), spawn_key=(int(index),))


def realization_rng(study_seed: int, index: int) -> np.random.Generator:
    """A fresh generator for realization ``index``."""
    return np.random.Generator(np.random.PCG64(realization_seed(study_seed, index)))


def phase_count(t_end: float, collision_frequency: float) -> int:
    """Number of phases eq. (36) needs on [0, t_end]: phase k holds on [k/f, (k+1)/f)."""
    return int(t_end * collision_frequency + PHASE_INDEX_GUARD) + 1


def draw_phase_sequence(rng: np.random.Generator, n_phases: int) -> np.ndarray:
    """``phi_k = pi * U(0, 1)``, k = 0..n_phases-1 (eq. 36), rad, shape (n_phases,).

    ``Generator.random`` consumes one 64-bit draw per value, so a longer horizon extends the
    sequence without changing its first values.
    """
    return math.pi * rng.random(n_phases)


def phase_sequence(study_seed: int, index: int, t_end: float, collision_frequency: float) -> np.ndarray:
    """The phase-angle sequence of realization ``index`` over [0, t_end]."""
    return draw_phase_sequence(realization_rng(study_seed, index), phase_count(t_end, collision_frequency))


def validate_phase_sequence(phi: np.ndarray) -> np.ndarray:
    """Check an explicit (replayed) sequence: non-empty, finite, every value in [0, pi]."""
    phi = np.asarray(phi, dtype=np.float64).ravel()
    if phi.size == 0:
        raise ValueError("a phase sequence needs at least one value")
    if not np.all(np.isfinite(phi)):
        raise ValueError("phase angles must be finite")
    if np.any(phi < 0) or np.any(phi > math.pi):
        raise ValueError("phase angles must lie in [0, pi] rad (eq. 36)")
    return phi
