"""Compile the kernels a run needs before it starts, in parallel processes when it needs several.

A kernel is compiled on its first call and kept in numba's cache (``cache=True``), so only the
first run of a checkout pays for it (about 10 s per kernel on the project's 2-core machine, see
docs/performance.md, "First run"). A run names what it needs as ``(stepping, series)`` pairs
(:func:`pipeline.model.kernel.entry_point`); :func:`compile_kernels` compiles exactly those, one
spawned process per kernel when there are several and more than one core, then loads each from
the cache the processes wrote. Nothing here changes a number: it only moves the compilation
earlier.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Iterable

import numpy as np

from .kernel import SERIES_MAX_SIN2
from .params import load_params
from .solver import RunSettings, simulate_ensemble

#: Friction angles whose runs take each entry point: sin^2(0.5 deg) = 7.6e-5 allows the series
#: of r cos(alpha) (at most SERIES_MAX_SIN2 = 2e-4), sin^2(5 deg) = 7.6e-3 does not.
_FRICTION_ANGLE_DEG = {True: 0.5, False: 5.0}

STEPPINGS = ("fixed", "adaptive")


def series_allowed(friction_angle_deg: float) -> bool:
    """Whether a member with this friction angle (degrees) allows the series, as the solver
    decides it (``sin(radians(beta))**2 <= SERIES_MAX_SIN2``)."""
    import math

    return math.sin(math.radians(float(friction_angle_deg))) ** 2 <= SERIES_MAX_SIN2


def compile_kernel(stepping: str, series: bool) -> None:
    """Compile one entry point (or load it from numba's cache) by running a 10-step ensemble."""
    if stepping not in STEPPINGS:
        raise ValueError(f"stepping must be one of {STEPPINGS}, got {stepping!r}")
    params = load_params(overrides={"contact.friction_angle_deg": _FRICTION_ANGLE_DEG[bool(series)]})
    simulate_ensemble(params, [np.array([0.0])], RunSettings(t_end=1e-3, dt=1e-4, stepping=stepping), threads=1)


def _compile_pair(pair: tuple[str, bool]) -> None:
    compile_kernel(*pair)


def compile_kernels(needed: Iterable[tuple[str, bool]], processes: bool = True) -> list[tuple[str, bool]]:
    """Compile every ``(stepping, series)`` kernel in ``needed``; return them, sorted.

    With several and more than one core, each compiles in a spawned process of its own, at the
    same time, and this process then loads them from numba's cache (a fraction of a second
    each); a process that fails only means this process compiles that kernel itself.
    """
    pairs = sorted({(str(s), bool(series)) for s, series in needed})
    cores = os.cpu_count() or 1
    if processes and len(pairs) > 1 and cores > 1:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(len(pairs), cores), mp_context=context) as pool:
            for future in [pool.submit(_compile_pair, pair) for pair in pairs]:
                future.exception()  # wait; a failure here is repeated (and raised) below
    for pair in pairs:
        compile_kernel(*pair)
    return pairs
