"""Randomness of the study, in one scheme, and the study design: one row per realization.

Every random number of a realization comes from its *realization seed*, a 64-bit integer that is
a pure function of the study seed and the realization's identity (its kind, the seed name of its
scenario, its Sobol sample index and its replicate)::

    realization seed = SeedSequence(study_seed,
                                    spawn_key=(crc32(kind/name), sample_index + 1, replicate))
                       .generate_state(1, uint64)[0]
    phases           = pi * default_rng(realization seed).random(n_phases)        (eq. 36)

The design stores the realization seed of every row (column ``seed``), so ``bha trajectory
--seed S`` with a row's seed replays that member, and adding or removing other scenarios, samples
or replicates changes no other realization's draws; nor do chunking, worker count or lanes.
Scenarios that share a seed name (both restoring laws at one point, one audit case at several
time steps) share their collision sequences: common random numbers. The benchmark and the tests
draw their ensembles the same way (:func:`replicate_phases`).
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pandas as pd

from ..model.kernel import PHASE_INDEX_GUARD

#: Columns every design carries (then one column per varying dotted BHA key).
#: ``candidate`` names the candidate design of a design-review study ("" otherwise); ``sequence``
#: the sequential unit a row belongs to ("" when every replicate of its scenario runs; else
#: ``precision/<scenario>``, ``rates/<scenario>`` or ``envelope/<candidate>/wob=<N>``, whose rows
#: run only as far as :mod:`pipeline.analysis.review.sequential` asks, and, for rate members, to
#: the horizon it asks).
DESIGN_COLUMNS = ("realization", "kind", "scenario", "group", "sample_index", "replicate", "seed", "medium", "dt",
                  "stepping", "record", "candidate", "sequence")


def realization_seed(study_seed: int, kind: str, name: str, sample_index: int, replicate: int) -> int:
    """The realization seed of one realization: a pure function of the study seed and its identity.

    ``kind`` is ``scenario`` or ``sensitivity`` (or another word for ensembles outside a study),
    ``name`` the scenario's seed name, ``sample_index`` the Sobol sample (-1 for scenarios),
    ``replicate`` the replicate number.
    """
    if int(study_seed) < 0 or int(replicate) < 0 or int(sample_index) < -1:
        raise ValueError("seeds and replicates must be non-negative integers, sample indices >= -1")
    name_key = zlib.crc32(f"{kind}/{name}".encode())
    sequence = np.random.SeedSequence(int(study_seed), spawn_key=(name_key, int(sample_index) + 1, int(replicate)))
    return int(sequence.generate_state(1, np.uint64)[0])


def phase_count(t_end: float, collision_frequency: float) -> int:
    """Number of phases eq. (36) needs on [0, t_end]: phase k holds on [k/f, (k+1)/f)."""
    return int(t_end * collision_frequency + PHASE_INDEX_GUARD) + 1


def phases_from_seed(seed: int, t_end: float, collision_frequency: float) -> np.ndarray:
    """The phase sequence of a realization seed (eq. 36): ``phi_k = pi U(0, 1)``, rad, for the
    phases on [0, t_end]. ``Generator.random`` consumes one 64-bit draw per value, so a longer
    horizon extends the sequence without changing its first values."""
    rng = np.random.default_rng(int(seed))
    return math.pi * rng.random(phase_count(t_end, collision_frequency))


def replicate_phases(study_seed: int, name: str, replicates: int, t_end: float, collision_frequency: float,
                     kind: str = "scenario") -> list[np.ndarray]:
    """The phase sequences of replicates 0 .. ``replicates``-1 of the scenario ``name``: what a
    design with this study seed gives them."""
    return [phases_from_seed(realization_seed(study_seed, kind, name, -1, r), t_end, collision_frequency)
            for r in range(int(replicates))]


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


# ------------------------------------------------------------------------------------------
# Designs: one row per realization.
# ------------------------------------------------------------------------------------------
#: Working precision of the design's transforms, bits: IEEE quad's 113 leave 60 bits beyond the 53
#: of a float64, so the one rounding to float64 at the end is the only one that shows.
TRANSFORM_PRECISION_BITS = 113


def _context(extra_bits: int = 0):
    """An mpmath context of its own (the global ``mpmath.mp`` is the user's) at the transforms'
    precision plus ``extra_bits``; float() of its numbers rounds to nearest."""
    import mpmath

    context = mpmath.MPContext()
    context.prec = TRANSFORM_PRECISION_BITS + int(extra_bits)
    return context


def log_uniform_quantile(unit: np.ndarray, low: float, high: float) -> np.ndarray:
    """Inverse CDF of the log-uniform distribution on [low, high]: ``low (high/low)**u`` for the
    U(0, 1) samples ``unit`` (shape (n,)).

    mpmath's integer arithmetic at 113 bits, rounded once to float64: the same bits on every CPU,
    where numpy's ``exp`` and ``log`` give other last bits on other vector code.
    """
    mp = _context()
    ln_low, ln_high = mp.log(low), mp.log(high)
    return np.array([float(mp.exp(ln_low + mp.mpf(u) * (ln_high - ln_low))) for u in np.asarray(unit, float).tolist()],
                    dtype=np.float64)


def truncated_normal_quantile(unit: np.ndarray, mean: float, sd: float, low: float, high: float) -> np.ndarray:
    """Inverse CDF of the normal distribution N(``mean``, ``sd``) truncated to [low, high], for the
    U(0, 1) samples ``unit`` (shape (n,)): ``mean + sd Phi^-1(Phi(a) + u (Phi(b) - Phi(a)))`` with
    a, b the standardized bounds; u = 0 and 1 give the bounds themselves.

    As :func:`log_uniform_quantile`, in mpmath, at 113 bits and as many more as ``2 p - 1`` loses
    near a tail of mass q (-log2 q bits, where ``Phi^-1`` is taken as ``sqrt 2 erfinv(2 p - 1)``).
    """
    def standardized(context, x):
        return (context.mpf(x) - mean) / sd

    def normal_cdf(context, z):
        return context.erfc(-z / context.sqrt(2)) / 2

    coarse = _context()
    smaller_tail = min(normal_cdf(coarse, standardized(coarse, low)), normal_cdf(coarse, -standardized(coarse, high)))
    mp = _context(extra_bits=max(0, int(-coarse.floor(coarse.log(smaller_tail, 2)))))
    below_low, below_high = (normal_cdf(mp, standardized(mp, x)) for x in (low, high))  # Phi(a), Phi(b)
    values = [float(mean + sd * mp.sqrt(2) * mp.erfinv(2 * (below_low + mp.mpf(u) * (below_high - below_low)) - 1))
              for u in np.asarray(unit, float).tolist()]
    return np.clip(np.array(values, dtype=np.float64), low, high)  # the last ulp of u = 0 or 1 stays inside


def _unit_to_distribution(u: np.ndarray, spec) -> np.ndarray:
    """Map U(0,1) samples to a parameter distribution by its inverse CDF, bit-identically on every
    CPU: the uniform map is two IEEE operations, the others run in mpmath."""
    kind = spec.distribution
    if kind == "uniform":
        return spec.low + u * (spec.high - spec.low)
    if kind == "loguniform":
        return log_uniform_quantile(u, spec.low, spec.high)
    if kind == "truncnormal":
        return truncated_normal_quantile(u, spec.mean, spec.sd, spec.low, spec.high)
    return np.full_like(u, spec.value)


def sobol_unit_sample(n_parameters: int, n: int, seed: int) -> np.ndarray:
    """SALib's Saltelli/Sobol sample on the unit hypercube, (n (D + 2), D), first order only."""
    from SALib.sample import sobol

    problem = {"num_vars": n_parameters, "names": [f"u{i}" for i in range(n_parameters)], "bounds": [[0.0, 1.0]] * n_parameters}
    return sobol.sample(problem, n, calc_second_order=False, scramble=True, seed=int(seed) % (2**32))


def build_design(study, base_params, source: str = "study design") -> pd.DataFrame:
    """Every realization of the study, validated: scenarios then the sensitivity design.

    Each distinct parameter point is validated with the same rules as a BHA configuration
    (the study's scenario points already were, by ``load_study``); a Sobol sample outside the
    physical range raises ConfigError naming ``source`` (the study file) and the sample.
    """
    from ..model.params import MEDIUM_PRESETS, ConfigError, with_overrides
    from .schema import ENVELOPE_GROUP, RATE_GROUP

    rows: list[dict] = []

    def point_values(medium: str, overrides: dict, where: str) -> dict:
        merged = {**MEDIUM_PRESETS[medium], **overrides}
        try:
            params = with_overrides(base_params, merged, source=where)
        except ConfigError as exc:
            key, _, point = where.partition(": ")
            raise ConfigError(key, f"{point}: {exc.key} {exc.rule}", source) from None
        return params.to_dict()

    seed_names: list[str] = []
    for spec in study.expanded_scenarios():
        values = point_values(spec.medium, spec.overrides, f"scenarios: scenario '{spec.name}'")
        for replicate in range(spec.replicates):
            # the envelope's points and the cases' rate members are kinds of their own: the
            # scenario tables do not list them (and the rate members draw other dice than the
            # case's full runs)
            kind = {ENVELOPE_GROUP: "envelope", RATE_GROUP: "rate"}.get(spec.group, "scenario")
            rows.append({"kind": kind, "scenario": spec.name, "group": spec.group, "sample_index": -1,
                         "replicate": replicate, "medium": spec.medium, "dt": spec.dt,
                         "stepping": spec.stepping or study.simulation.stepping,
                         "record": replicate < spec.record, "candidate": spec.candidate,
                         "sequence": spec.sequence, **values})
            seed_names.append(spec.seed_name)
    sensitivity = study.sensitivity
    if sensitivity is not None:
        names = list(sensitivity.parameters)
        unit = sobol_unit_sample(len(names), sensitivity.n, study.seed)
        columns = {key: _unit_to_distribution(unit[:, i], sensitivity.parameters[key]) for i, key in enumerate(names)}
        for index in range(unit.shape[0]):
            overrides = {key: float(columns[key][index]) for key in names}
            where = "sensitivity.parameters: sample " + str(index) + " (" + ", ".join(
                f"{k}={v:.6g}" for k, v in overrides.items()) + ")"
            values = point_values(sensitivity.medium, overrides, where)
            for replicate in range(sensitivity.replicates):
                rows.append({"kind": "sensitivity", "scenario": "sensitivity", "group": "sensitivity",
                             "sample_index": index, "replicate": replicate, "medium": sensitivity.medium,
                             "dt": study.simulation.dt, "stepping": study.simulation.stepping,
                             "record": False, "candidate": "", "sequence": "", **values})
                seed_names.append("sensitivity")
    design = pd.DataFrame(rows)
    design.insert(0, "realization", np.arange(len(design), dtype=np.int64))
    design["seed"] = [
        realization_seed(study.seed, k, s, i, r)
        for k, s, i, r in zip(design.kind, seed_names, design.sample_index, design.replicate)
    ]
    design["seed"] = design["seed"].astype(np.uint64)
    parameter_columns = [c for c in design.columns if c not in DESIGN_COLUMNS]
    # a column the worker could not rebuild from the base BHA and the medium preset must stay:
    # it varies, or some row differs from the base there (a candidate's own BHA file)
    base_values = base_params.to_dict()
    varying = [c for c in parameter_columns if design[c].nunique(dropna=False) > 1
               or _differs_from_base(design, c, base_values.get(c), MEDIUM_PRESETS)]
    return design[list(DESIGN_COLUMNS) + varying].reset_index(drop=True)


def _differs_from_base(design: pd.DataFrame, column: str, base_value, presets: dict) -> bool:
    """Whether a constant column differs from what the base BHA and each row's medium preset give."""
    value = design[column].iloc[0]
    for medium in design["medium"].unique():
        expected = presets[medium].get(column, base_value)
        if value != expected:
            return True
    return False
