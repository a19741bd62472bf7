"""The ensemble RK4 kernels: all numba code of the project, float64 arrays and scalars only.

It advances a whole ensemble of realizations of the Cartesian form of eqs. (34)-(35)
(docs/model.md section 3), each member with its own parameters and its own phase-angle sequence, and
accumulates the per-realization quantities of docs/model.md section 7 on the fly, so memory does not
grow with the number of steps. Readable wrappers live in :mod:`pipeline.model.solver`.

The package holds all numba code, as ROSS keeps its kernels in one place, in four modules:

- :mod:`.layout`: the rows of the arrays the kernels exchange with the wrapper, and the
  constants both kernels share;
- :mod:`.forces`: the force evaluation both kernels share (eqs. 12-29);
- :mod:`.fixed`: the fixed-step kernel, its lane buffer and its observation of a state;
- :mod:`.adaptive`: the adaptive kernel, its lane buffer and its observation.

Compilation. Each kernel has two entry points, ``integrate_ensemble*`` and
``integrate_ensemble*_series`` (every member's friction angle small enough for the series of
r cos(alpha)); :func:`entry_point` names the one a run needs, so a run compiles one function.
numba's own inlining (``inline="always"``) copies a callee's IR into its caller before LLVM
sees it, and its cost grows faster than the caller: with the stage bodies inlined at every call
site and for every flag combination, a cold compile grows with the copies (CHANGELOG.md has
the times before and after). Now only what a lane loop must see whole to vectorize is
inlined (the force evaluation, the stage body, the observation of a state); every other helper
is a plain call. The RK4 stages share one call site, ``last`` decided at run time (LLVM turns the
loop-invariant flag into selects), and only ``series`` and ``contact`` stay literals, so each
entry point holds two stage bodies. Literal integer arguments would each compile a helper once
more, so the kernels pass ``np.int64`` values where a constant would do. ``bha bench --against
REV`` measures the cold compile of both kernels side by side with an earlier revision.

Layout, chosen for speed (``bha bench`` measures it): members are processed in blocks
of ``BLOCK_WIDTH`` lanes, one block after the other (the kernels are serial; the solver runs one
per thread on its own members). Inside a block the time loop is
outermost and every inner loop runs over the block's lanes with struct-of-arrays state, so LLVM
vectorizes across members. What makes that possible, and what it costs to keep:

- ``error_model="numpy"``: no Python ZeroDivisionError checks, whose branches stop vectorization
  (divisors here are positive by construction);
- all per-lane arrays are rows of one buffer, so LLVM sees every access as one base plus a
  constant offset and needs no runtime alias checks (with separate arrays it gives up);
- branch-free force evaluation: restoring and contact terms are computed for every lane and
  selected by masks; blocks are full, so there is no scalar remainder loop;
- the step is bound by square roots and divisions, so it does as few as the physics allows:
  ``r cos(alpha) = sqrt(r^2 - (h sin beta)^2)`` (eq. 19) instead of ``cos(alpha)`` and a second
  projection, one division per evaluation, the mass folded into the force constants, and the
  state's ``r`` and speed computed once per step for both the observation of the state and
  the first RK4 stage; one set of accumulators serves both the whole run and the analysis
  window (saved and reset at the window's start);
- no transcendental functions in the step: the eccentric forcing's ``sin/cos(Omega t)`` advance
  by a rotation recurrence, resynchronized exactly every ``RESYNC_STEPS`` steps, and the whirl
  angle is accumulated by counting crossings of the branch cut of ``atan2`` instead of calling
  it every step.

No ``fastmath``: every lane does the same IEEE operations in the same order (no contraction into
FMAs, which would differ between machines), so a member's result does not depend on its lane,
its block, the ensemble size, the thread count or the worker it runs on.
"""


from .adaptive import (
    EVENT_SLACK,
    MAX_HALF_ANGLE,
    N_ADAPTIVE_ROWS,
    NEAR_WALL_MARGIN,
    REACH_ACCELERATION,
    integrate_ensemble_adaptive,
    integrate_ensemble_adaptive_series,
)
from .fixed import N_LANE_ROWS, integrate_ensemble, integrate_ensemble_series
from .forces import _accelerations, _hertz_force  # tests/model/test_equations.py checks the force
from .layout import *  # the rows and shared constants: the kernels' interface


def entry_point(adaptive: bool, series: bool):
    """The compiled kernel a run needs: adaptive or fixed stepping, and the series of
    r cos(alpha) when ``series`` (every member has sin^2(beta) <= ``SERIES_MAX_SIN2``)."""
    if adaptive:
        return integrate_ensemble_adaptive_series if series else integrate_ensemble_adaptive
    return integrate_ensemble_series if series else integrate_ensemble
