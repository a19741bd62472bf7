"""The study schema (``configs/<study>.yaml``): pydantic models of every section, with the rules
a single section can check itself (types, ranges, distinct items, roles). The rules that need the
whole study or the BHA file live in :mod:`.load`; where the paths a study names may lead, in
:mod:`.paths`; the check of a tls:// scheduler's PEM files, in :mod:`.tls`.

The module is long because the study file is one schema: every section (simulation, scenarios
and their precision, sweeps, grids, audit, sensitivity, candidates, envelope) is a small model
here, and splitting them would scatter the one place a user reads to learn the file's keys.
"""

from __future__ import annotations

import collections
import math
import weakref
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    StrictStr,
    field_validator,
    model_validator,
)

from ..model.params import DEFAULT_MAX_STEP, ConfigError, _suggest, short_repr
from ..reference.paper import ROLES, Role
from ..reference.quantities import SOBOL_QUANTITIES
from .paths import confined_path, project_root
from .scheduler import check_scheduler, check_tls

#: The group of the audit's scenarios (fixed by the schema's ``audit`` section).
AUDIT_GROUP = "audit"

#: The group of the envelope's scenarios (one per candidate, weight on bit and lattice speed).
ENVELOPE_GROUP = "envelope"


class _Section(BaseModel):
    # strict: a boolean is not a number and a float is not an integer (see pipeline.model.params)
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def _items(item, **constraints):
    """A list of ``item`` in the YAML (read as a tuple), each item strictly typed."""
    return Annotated[tuple[item, ...], Field(strict=False, **constraints)]


def _distinct(value, what: str = "values"):
    """Refuse repeated items (they would make repeated scenarios or columns)."""
    repeated = sorted(str(v) for v, count in collections.Counter(value).items() if count > 1)
    if repeated:
        raise ValueError(f"{what} must be distinct; repeated: {', '.join(repeated)}")
    return value


def dotted_overrides(value: Any, what: str = "set") -> Any:
    """BHA overrides as dotted keys: ``{stabilizer: {diameter: 0.31}}`` is
    ``{stabilizer.diameter: 0.31}``. Both forms are accepted so that ``dvc exp run -S
    study.yaml:candidates.designs.X.set.stabilizer.diameter=0.31`` reaches a key (DVC's ``-S`` walks
    nested mappings by dots); a key given both ways is refused."""
    if not isinstance(value, Mapping):
        return value
    flat: dict[str, Any] = {}
    for key, item in value.items():
        if isinstance(item, Mapping):
            if not item:  # {stabilizer: {}}: nothing set, the baseline under another name
                raise ValueError(f"{what}: '{key}' is an empty mapping and sets nothing; give its keys "
                                 f"({key}: {{diameter: 0.31}}) or leave it out")
            for inner, leaf in dotted_overrides(item, what).items():
                name = f"{key}.{inner}"
                if name in flat:
                    raise ValueError(f"{what}: '{name}' is given twice (dotted and nested)")
                flat[name] = leaf
        else:
            if key in flat:
                raise ValueError(f"{what}: '{key}' is given twice (dotted and nested)")
            flat[str(key)] = item
    return flat


#: Fewest sub-windows a stationarity test compares: three degrees of freedom for the omnibus
#: test, and a trend over fewer points than four says little.
MIN_SUB_WINDOWS = 4

#: A rate horizon is a multiple of this many sub-windows: the settled rule reads [T/2, T] and
#: checks it against [T/4, T/2] (pipeline/analysis/rates/settled.py, SUB_WINDOW_MULTIPLE).
SETTLED_SUB_WINDOW_MULTIPLE = 4

#: The group of the cases' rate members (one sequence per candidate and case with a rate target).
RATE_GROUP = "rates"

#: The steepest edge an envelope's edge resolution is checked against, per rpm of log-rate: near
#: the design review's edges the rate grows 2-3x per rpm (0.7-1.1 per rpm), and a jump of 0.42 to
#: 3.4 per hour between 42 and 43 rpm (2.1 per rpm) was the steepest of its 600 s curves.
STEEPEST_SLOPE = 3.0


def finest_half_width(members: int, horizon: float, target: float, confidence: float = 0.95) -> float:
    """The narrowest interval an edge can have with ``members`` members at each of the two speeds
    beside it, rpm (pipeline/analysis/envelope/edges.py): both at the target rate over the late
    half of the first horizon (``members x horizon / 2`` member-seconds each, so d onsets each), the
    edge midway, and the slope :data:`STEEPEST_SLOPE`: ``z sqrt(1 / (2 d)) / slope`` (the delta
    method on the log-rate interpolated between them). A resolution below it cannot be reached."""
    from scipy import stats

    onsets = members * horizon / 2.0 / 3600.0 * target
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    return z * math.sqrt(1.0 / (2.0 * onsets)) / STEEPEST_SLOPE

Law = Literal["bending", "paper"]
Stepping = Literal["fixed", "adaptive"]


class Simulation(_Section):
    t_end: float = Field(120.0, gt=0, allow_inf_nan=False)  # s
    dt: float = Field(1e-4, gt=0, allow_inf_nan=False)  # s
    # s, start of the analysis window of the *_after_burn_in columns; "auto": that window starts at
    # min(20 s, T/2) (solver.DEFAULT_BURN_IN) and the rates start at the earliest sub-window
    # boundary after which the run is found stationary (pipeline/analysis/rates/tables.py)
    burn_in: float | Literal["auto"] = 20.0
    # K equal sub-windows of [0, T] in which the kernel also counts contacts, impacts and
    # sustained backward whirl: the stationarity tests compare them, and a rate can start at any
    # of their boundaries. 12 gives 5 s pieces of a 60 s run, several rotations and collisions
    # each; the tests need at least MIN_SUB_WINDOWS of them after the burn-in.
    sub_windows: int = Field(12)
    max_penetration: float = Field(2e-3, gt=0, allow_inf_nan=False)  # m, see RunSettings
    record_per_scenario: int = Field(1, ge=0)  # trajectories kept per scenario (first replicates)
    record_every: int = Field(50, ge=1)  # steps between recorded trajectory samples
    # how each member's steps are chosen: "adaptive" (dt near the wall, up to max_step off it,
    # steps ending on every phase switch; the time-step audit compares it with fixed dt and dt/2)
    # or "fixed" (every step dt: the paper's method, and the reference)
    stepping: Stepping = "adaptive"
    max_step: float = Field(DEFAULT_MAX_STEP, gt=0, allow_inf_nan=False)  # s, see pipeline.model.params.DEFAULT_MAX_STEP
    # s: the first horizon of the rate members (the envelope's points and the cases' rate
    # members, which stop at their first onset): their rates are read over the late half of it
    # (pipeline/analysis/rates/settled.py). None: t_end
    rate_horizon: float | None = Field(None, gt=0, allow_inf_nan=False)
    # s: the longest: a rate member's horizon doubles from rate_horizon while the late half of its
    # run disagrees with the quarter before (its members continued). None: rate_horizon
    max_rate_horizon: float | None = Field(None, gt=0, allow_inf_nan=False)
    # s: the shortest horizon a rate is read at: where most members touch before the late half of
    # rate_horizon, the same members are read at a half, a quarter, ... of it, down to this
    # (pipeline/analysis/rates/settled.py, longest_view). None: rate_horizon
    min_rate_horizon: float | None = Field(None, gt=0, allow_inf_nan=False)

    @field_validator("max_step")
    @classmethod
    def _not_shorter_than_dt(cls, value, info):
        dt, t_end = info.data.get("dt"), info.data.get("t_end")
        if dt is not None and value < dt:
            raise ValueError(f"must be at least dt = {dt} s, got {value} s")
        if t_end is not None and value > t_end:
            raise ValueError(f"must be at most t_end = {t_end} s, got {value} s")
        return value

    @field_validator("dt", "burn_in")
    @classmethod
    def _within_horizon(cls, value, info):
        if value == "auto":
            return value
        if not math.isfinite(value):
            raise ValueError(f"must be a finite number of seconds (or auto), got {value}")
        if value < 0:
            raise ValueError(f"must be at least 0 s (or auto), got {value} s")
        t_end = info.data.get("t_end")
        if t_end is not None and value >= t_end:
            raise ValueError(f"must be smaller than t_end = {t_end} s, got {value} s")
        return value

    @field_validator("sub_windows")
    @classmethod
    def _enough_sub_windows(cls, value):
        from ..model.solver import MAX_SUB_WINDOWS

        if not MIN_SUB_WINDOWS <= value <= MAX_SUB_WINDOWS:
            raise ValueError(f"must be an integer in {MIN_SUB_WINDOWS}..{MAX_SUB_WINDOWS}: the stationarity test "
                             f"compares at least {MIN_SUB_WINDOWS} sub-windows, got {value}")
        return value

    @model_validator(mode="after")
    def _rate_horizons(self):
        if self.rate_horizon is None and self.max_rate_horizon is None and self.min_rate_horizon is None:
            return self
        from ..model.solver import MAX_SUB_WINDOWS

        length = self.sub_window_length
        first = self.rate_horizon if self.rate_horizon is not None else self.t_end
        name = "rate_horizon" if self.rate_horizon is not None else "t_end"
        shortest = self.min_rate_horizon if self.min_rate_horizon is not None else first
        quarters = shortest / (SETTLED_SUB_WINDOW_MULTIPLE * length)
        if abs(quarters - round(quarters)) > 1e-9 * max(1.0, quarters) or round(quarters) < 1:
            which = "min_rate_horizon" if self.min_rate_horizon is not None else name
            raise ValueError(f"{which} = {shortest:g} s must be a whole number of {SETTLED_SUB_WINDOW_MULTIPLE} "
                             f"sub-windows ({SETTLED_SUB_WINDOW_MULTIPLE} x {length:g} s), so that the quarter and "
                             "the half of each rate horizon fall on sub-window boundaries")
        longest = self.max_rate_horizon if self.max_rate_horizon is not None else first
        for low, high, words in ((shortest, first, f"{name} = {first:g} s must be min_rate_horizon = {shortest:g} s"),
                                 (first, longest, f"max_rate_horizon = {longest:g} s must be {name} = {first:g} s")):
            doublings = math.log2(high / low)
            if high < low or abs(doublings - round(doublings)) > 1e-9:
                raise ValueError(f"{words} times a power of two (the horizons double): "
                                 f"{', '.join(f'{low * 2 ** k:g}' for k in range(4))}, ...")
        if longest / length > MAX_SUB_WINDOWS + 1e-9:
            raise ValueError(f"max_rate_horizon = {longest:g} s holds {longest / length:g} sub-windows of {length:g} s: "
                             f"at most {MAX_SUB_WINDOWS}")
        return self

    @property
    def window_start(self) -> float | None:
        """The start of the *_after_burn_in window in s (None: the solver's default)."""
        return None if self.burn_in == "auto" else float(self.burn_in)

    @property
    def sub_window_length(self) -> float:
        """The length of a sub-window, s (t_end / sub_windows; every horizon keeps it)."""
        return float(self.t_end) / int(self.sub_windows)

    def rate_horizons(self) -> tuple[float, ...]:
        """The horizons of the rate members, s: min_rate_horizon doubled up to max_rate_horizon
        (the members start at rate_horizon, :meth:`first_rate_level`; None of the three: t_end)."""
        first = float(self.rate_horizon if self.rate_horizon is not None else self.t_end)
        shortest = float(self.min_rate_horizon if self.min_rate_horizon is not None else first)
        longest = float(self.max_rate_horizon if self.max_rate_horizon is not None else first)
        levels = [shortest]
        while 2 * levels[-1] <= longest * (1 + 1e-12):
            levels.append(2 * levels[-1])
        return tuple(levels)

    def first_rate_level(self) -> int:
        """The index in :meth:`rate_horizons` of the horizon every rate member starts at."""
        first = float(self.rate_horizon if self.rate_horizon is not None else self.t_end)
        return int(np.argmin([abs(h - first) for h in self.rate_horizons()]))

    def reported_sub_windows(self, rate_members: bool) -> int:
        """The sub-window columns of every results part: those of the longest horizon any
        member may run to (the rate horizons' when the study has rate members)."""
        longest = max(float(self.t_end), self.rate_horizons()[-1]) if rate_members else float(self.t_end)
        return int(round(longest / self.sub_window_length))


class Tls(_Section):
    """The client's TLS files for a ``tls://`` scheduler (PEM paths; outside the project is fine:
    certificates often live in ~/.dask). Checked where a connection is made (:func:`.scheduler.check_tls`,
    by the simulate stage on a tls:// scheduler), not when the study loads: sample, analyze and report
    connect to nothing, and run on a machine without the files."""

    ca_file: str
    cert: str
    key: str

    @field_validator("ca_file", "cert", "key")
    @classmethod
    def _a_path(cls, value):
        if not value.strip() or "\0" in value:
            raise ValueError(f"must name a file, got {short_repr(value)}")
        return str(Path(value).expanduser())


class Execution(_Section):
    chunk_size: int = Field(128, ge=1)  # realizations per Parquet part and dask task
    scheduler: str | None = None  # None: LocalCluster on all cores; 'threads'; or tcp://host:port
    workers: int | None = Field(None, ge=1)  # LocalCluster workers (default: one per core)
    # keep every member's end state (data/<study>/end_states/), so that a later run with a longer
    # simulation.t_end continues each member instead of starting over (about 1 kB per member)
    keep_end_states: bool = False
    # TLS for a tls:// scheduler: a distributed.Security that requires encryption (None: dask's
    # own configuration, DASK_DISTRIBUTED__COMM__TLS__*, decides)
    tls: Tls | None = None

    @field_validator("scheduler")
    @classmethod
    def _scheduler(cls, value):
        return check_scheduler(value)

    def security(self):
        """The ``distributed.Security`` of :attr:`tls`, or None."""
        if self.tls is None:
            return None
        check_tls(self.tls)  # before dask loads them: a missing file or an encrypted key in one line, no prompt
        from distributed import Security

        return Security(tls_ca_file=self.tls.ca_file, tls_client_cert=self.tls.cert, tls_client_key=self.tls.key,
                        require_encryption=True)


class Analysis(_Section):
    confidence: float = Field(0.95, gt=0, lt=1)
    target_half_width: float = Field(0.05, gt=0, lt=0.5)  # of probabilities and Sobol indices
    bootstrap: int = Field(1000, ge=10)  # SALib resamples for Sobol confidence intervals
    max_failed_fraction: float = Field(0.01, ge=0, le=1)  # above it the analysis fails loudly
    sobol_quantities: _items(StrictStr, min_length=1) = ("r_max", "contact_time_fraction_after_burn_in",
                                                          "mean_whirl_speed", "contacted_after_burn_in")

    @field_validator("sobol_quantities")
    @classmethod
    def _known(cls, value):
        for name in value:
            if name not in SOBOL_QUANTITIES:
                raise ValueError(f"unknown quantity '{name}'{_suggest(name, list(SOBOL_QUANTITIES))}")
        return _distinct(value, "the quantities")


#: The events a precision target or an envelope may name (pipeline.reference.vocabulary.EVENTS).
def _known_event(name: str) -> str:
    from ..reference.vocabulary import EVENTS

    if name not in EVENTS:
        raise ValueError(f"unknown event '{name}'{_suggest(name, list(EVENTS))}")
    return name


class Precision(_Section):
    """Sampling to a precision instead of a fixed M: batches of ``batch`` replicates until every
    event's Wilson half-width is at most ``half_width``, and (with ``relative_half_width``) every
    onset rate of ``rate_events`` is known to +-``relative_half_width`` of itself, or until
    ``max_replicates`` are spent. The looks are the fixed schedule batch, 2 batch, ...,
    max_replicates, so the result is deterministic for a seed (pipeline/analysis/review/stopping_rule.py,
    ``precision_stop``; pipeline/analysis/rates/precision.py)."""

    half_width: float | None = Field(None, gt=0, lt=0.5)  # of the window probabilities of ``events``
    relative_half_width: float | None = Field(None, gt=0, lt=1)  # of the onset rates of ``rate_events``
    max_replicates: int = Field(ge=1)
    batch: int = Field(256, ge=1)
    events: _items(StrictStr, min_length=1) = ("contact_after_burn_in",)
    rate_events: _items(Literal["contact", "backward_whirl"], min_length=1) = ("contact",)

    @model_validator(mode="after")
    def _a_target(self):
        if self.half_width is None and self.relative_half_width is None:
            raise ValueError("give half_width (of window probabilities), relative_half_width (of rates per "
                             "hour) or both")
        return self

    @field_validator("events")
    @classmethod
    def _events(cls, value):
        for name in value:
            _known_event(name)
        return _distinct(value, "events")

    @model_validator(mode="after")
    def _batch_fits(self):
        if self.batch > self.max_replicates:
            raise ValueError(f"batch = {self.batch} must not exceed max_replicates = {self.max_replicates}")
        return self


#: The events a rare-event estimate can target, with the continuous margin whose sign decides
#: them (m; negative or zero: the event happened): the collar's clearance to the wall.
RARE_EVENT_MARGINS = {"contact": "r_max", "contact_after_burn_in": "r_max_after_burn_in"}


class RareEvent(_Section):
    """A small probability by subset simulation on the standard-normal image of the collision
    sequence (pipeline/execution/subset.py), beside the scenario's plain Monte Carlo estimate."""

    event: str = "contact_after_burn_in"
    method: Literal["subset"] = "subset"
    p0: float = Field(0.1, gt=0, lt=1)  # the conditional probability of each level
    samples_per_level: int = Field(2000, ge=10)
    max_levels: int = Field(10, ge=1, le=30)
    # independent runs of the estimator, each with a seed of its own: the estimate is their mean,
    # and its uncertainty the wider of their spread and the within-run c.o.v. (which counts the
    # chains' correlation within a level but not across levels, and understates at the last ones)
    repeats: int = Field(8, ge=2, le=64)
    # the relative precision a small probability is judged by: the c.o.v. of the mean of the
    # repeats (an absolute half-width says nothing of a probability of 1e-5)
    target_cov: float = Field(0.3, gt=0, le=1, allow_inf_nan=False)

    def estimator_options(self) -> dict:
        """The options that decide one repeat's numbers (its store key with the repeat index)."""
        return self.model_dump(mode="json", exclude={"repeats", "target_cov"})

    @field_validator("event")
    @classmethod
    def _has_margin(cls, value):
        if value not in RARE_EVENT_MARGINS:
            raise ValueError(f"event '{value}' has no margin to the wall; rare events: "
                             f"{', '.join(RARE_EVENT_MARGINS)}{_suggest(value, list(RARE_EVENT_MARGINS))}")
        return value

    @model_validator(mode="after")
    def _whole_chains(self):
        seeds = self.p0 * self.samples_per_level
        if abs(seeds - round(seeds)) > 1e-9 or round(seeds) < 1:
            raise ValueError(f"p0 x samples_per_level = {seeds:g} must be a whole number of chains (at least 1)")
        chain = 1.0 / self.p0
        if abs(chain - round(chain)) > 1e-9:
            raise ValueError(f"1 / p0 = {chain:g} must be a whole number (the length of each chain): "
                             "use 0.1, 0.2, 0.25 or 0.5")
        return self


class Scenario(_Section):
    medium: str = "air"
    set: dict[str, Any] = Field(default_factory=dict)  # BHA keys, dotted or nested (dotted_overrides)
    precision: Precision | None = None  # instead of scenarios.replicates (default scenarios.precision)
    rare_event: RareEvent | None = None  # a subset-simulation estimate beside the plain one

    @field_validator("set", mode="before")
    @classmethod
    def _dotted(cls, value):
        return dotted_overrides(value)


class Scenarios(_Section):
    replicates: int = Field(64, ge=1)  # M, realizations per scenario
    precision: Precision | None = None  # every case samples to this precision instead of M
    cases: dict[str, Scenario] = Field(default_factory=dict)


class Candidate(_Section):
    """A candidate design: dotted BHA overrides of the study's BHA, or its own BHA file."""

    set: dict[str, Any] = Field(default_factory=dict)  # BHA keys, dotted or nested (dotted_overrides)
    bha: str | None = None  # a BHA file in configs/; its values that differ from the study's BHA

    @field_validator("set", mode="before")
    @classmethod
    def _dotted(cls, value):
        return dotted_overrides(value)


class Candidates(_Section):
    """Candidate designs compared with common random numbers: replicate k of a scenario sees the
    same collision sequence under every candidate."""

    baseline: str
    designs: dict[str, Candidate] = Field(min_length=2)

    @field_validator("designs")
    @classmethod
    def _names(cls, value):
        for name in value:
            # fullmatch: "$" of re.match also matches before a trailing newline
            if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
                raise ValueError(f"a candidate name must be letters, digits, '.', '_' or '-', got {short_repr(name)}")
        return value

    @model_validator(mode="after")
    def _baseline_named(self):
        if self.baseline not in self.designs:
            raise ValueError(f"baseline '{self.baseline}' is not one of the designs "
                             f"{', '.join(self.designs)}{_suggest(self.baseline, list(self.designs))}")
        return self


class RpmRange(_Section):
    low: float = Field(gt=0, allow_inf_nan=False)  # rev/min
    high: float = Field(gt=0, allow_inf_nan=False)  # rev/min
    resolution: float = Field(1.0, gt=0, allow_inf_nan=False)  # rev/min, the lattice spacing

    @model_validator(mode="after")
    def _lattice(self):
        if not self.low < self.high:
            raise ValueError(f"low = {self.low} must be smaller than high = {self.high}")
        count = (self.high - self.low) / self.resolution
        if abs(count - round(count)) > 1e-9 * max(1.0, count):
            raise ValueError(f"high - low = {self.high - self.low:g} rpm must be a whole number of "
                             f"resolution = {self.resolution:g} rpm")
        if round(count) + 1 > 1000:  # a design row per point and replicate: keep it bounded
            raise ValueError(f"{round(count) + 1} lattice points: at most 1000 (coarsen the resolution)")
        return self

    def points(self) -> list[float]:
        """The lattice low, low + resolution, ..., high (rev/min), rounded to 1e-9 rpm so that
        40.000000001 prints and compares as 40 (far below any speed a rig can hold); the envelope's
        search (pipeline.analysis.envelope.search) answers to this lattice's spacing."""
        count = int(round((self.high - self.low) / self.resolution))
        return [float(v) for v in np.round(self.low + self.resolution * np.arange(count + 1), 9)]


class OperatingPoint(_Section):
    rpm: float = Field(gt=0, allow_inf_nan=False)
    weight_on_bit: float = Field(gt=0, allow_inf_nan=False)


class RateTarget(_Section):
    """An envelope's target as a rate: the first-event hazard per hour of ``event`` after the
    burn-in (pipeline/analysis/rates/tables.py) must stay at or below ``rate_per_hour``."""

    event: Literal["contact", "backward_whirl"] = "contact"
    rate_per_hour: float = Field(gt=0, allow_inf_nan=False)  # 1/h


class Envelope(_Section):
    """The operating envelope at resolution, for each weight on bit (and candidate).

    ``method: curve`` (the default): the severity curve, every lattice speed's rate per hour
    (a rate ``target: {event, rate_per_hour}``) or P(``event``) (a probability ``target``) with
    more replicates only where a point is undecided, and the safe rpm intervals and unsafe bands
    it gives, assuming nothing about how risk varies with rpm (pipeline/analysis/envelope/rate_curve.py).
    ``method: bisection`` (a probability target only): the largest speed with P(event) <= target
    by a sequential bisection, which assumes P rises with rpm and checks it at one look of every
    speed first; where the check fails it gives no limit (pipeline/analysis/envelope/search.py)."""

    medium: str = "air"
    set: dict[str, Any] = Field(default_factory=dict)
    event: str = "contact_after_burn_in"  # of a probability target
    target: RateTarget | Annotated[float, Field(gt=0, lt=1)] = 0.1
    method: Literal["curve", "bisection"] = "curve"
    rpm: RpmRange
    weight_on_bit: _items(StrictFloat, min_length=1)  # N
    batch: int = Field(128, ge=1)  # replicates per look at a point
    max_replicates: int = Field(512, ge=1)  # the last look at a point
    operating_point: OperatingPoint | None = None  # marked on the chart
    # a point asks of a member only its first onset of the rate target's event: with this, the
    # kernel stops the member there (after the burn-in) and its lane takes the next member; what
    # the rest of the run would give (r_max, shares, impacts after the onset) is missing
    rates_only: bool = False
    # a rate target's edges (pipeline/analysis/envelope/rate_envelope.py): the half-width, rpm, to
    # which each edge's interval is refined by adding members beside it, the most members a speed
    # may take for it (default four times max_replicates), and the onsets whose edges are read
    # (default the target's event)
    edge_resolution: float = Field(0.5, gt=0, allow_inf_nan=False)
    edge_max_replicates: int | None = Field(None, ge=1)
    edge_events: _items(StrictStr, min_length=1) | None = None

    @field_validator("event")
    @classmethod
    def _event(cls, value):
        return _known_event(value)

    @field_validator("target", mode="before")
    @classmethod
    def _target(cls, value):
        """One message per way to get the target wrong (a union's own message names only its
        first branch)."""
        if isinstance(value, dict):
            unknown = sorted(set(value) - {"event", "rate_per_hour"})
            if unknown:
                raise ValueError(f"unknown key {unknown[0]!r} of a rate target {{event, rate_per_hour}}")
            if "rate_per_hour" not in value:
                raise ValueError("a rate target needs rate_per_hour (1/h), e.g. {event: contact, rate_per_hour: 1.0}")
            rate = value["rate_per_hour"]
            if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (math.isfinite(rate) and rate > 0):
                raise ValueError(f"rate_per_hour must be a positive finite number of events per hour, got {short_repr(rate)}")
            if value.get("event", "contact") not in ("contact", "backward_whirl"):
                raise ValueError(f"the event of a rate target must be contact or backward_whirl, got "
                                 f"{short_repr(value.get('event'))}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"must be a probability in (0, 1) or a rate {{event: contact, rate_per_hour: 1.0}}, "
                             f"got {short_repr(value)}")
        if not 0 < value < 1:
            raise ValueError(f"a probability target must be greater than 0 and less than 1, got {value}")
        return float(value)

    @field_validator("weight_on_bit")
    @classmethod
    def _wob(cls, value):
        if any(not (math.isfinite(v) and v > 0) for v in value):
            raise ValueError("weights on bit must be positive finite numbers (N)")
        return tuple(sorted(_distinct(value, "weights on bit")))

    @field_validator("set")
    @classmethod
    def _not_axes(cls, value):
        for key in ("operation.rpm", "operation.weight_on_bit"):
            if key in value:
                raise ValueError(f"{key} is an axis of the envelope, not a fixed value")
        return value

    @field_validator("edge_events")
    @classmethod
    def _onsets(cls, value):
        from ..reference.vocabulary import ONSET_EVENTS

        for name in value:
            if name not in ONSET_EVENTS:
                raise ValueError(f"'{name}' is not an onset the members record (an edge is where the rate of an "
                                 f"onset crosses the target): {', '.join(ONSET_EVENTS)}"
                                 f"{_suggest(name, list(ONSET_EVENTS))}")
        return _distinct(value, "edge_events")

    @property
    def is_rate(self) -> bool:
        return isinstance(self.target, RateTarget)

    @property
    def edge_budget(self) -> int:
        """The most members one speed takes (its first looks' and its edge's)."""
        return self.edge_max_replicates if self.edge_max_replicates is not None else 4 * self.max_replicates

    def onsets(self) -> tuple[str, ...]:
        """The onsets whose edges are read (a rate target's)."""
        return self.edge_events if self.edge_events is not None else (self.target.event,)

    def retires_at(self) -> str:
        """The onset a member stops at with rates_only: the target's, or sustained backward whirl
        when an edge of it is read (a whirl on the wall comes after a contact, so both onsets are
        whole by then)."""
        return "backward_whirl" if "backward_whirl" in self.onsets() else self.target.event

    @model_validator(mode="after")
    def _batch_fits(self):
        if self.batch > self.max_replicates:
            raise ValueError(f"batch = {self.batch} must not exceed max_replicates = {self.max_replicates}")
        edge_keys = sorted({"edge_resolution", "edge_max_replicates", "edge_events"} & self.model_fields_set)
        if edge_keys and not isinstance(self.target, RateTarget):
            raise ValueError(f"{', '.join(edge_keys)}: edges are read for a rate target {{event, rate_per_hour}}, "
                             "this envelope's target is a probability")
        if self.edge_budget < self.max_replicates:
            raise ValueError(f"edge_max_replicates = {self.edge_budget} is smaller than the first looks' "
                             f"max_replicates = {self.max_replicates}: a speed's edge budget holds its first looks")
        if self.rates_only and not isinstance(self.target, RateTarget):
            raise ValueError("rates_only: true needs a rate target {event, rate_per_hour}: a probability target "
                             "reads the whole window of every member")
        if self.method == "bisection" and isinstance(self.target, RateTarget):
            raise ValueError("method: bisection needs a probability target; a rate target's envelope is the "
                             "rpm curve (method: curve), which assumes nothing about how the rate varies with rpm")
        return self


#: Keys a sweep, grid or Sobol design cannot vary, and why.
NOT_SWEPT = {"model.restoring_law": "it is not a number; give the laws to compare in laws: [bending, paper]"}


class Axis(_Section):
    """Values of one swept BHA key: an explicit list or ``linspace: [first, last, count]``."""

    parameter: str
    values: _items(StrictFloat, min_length=1) | None = None
    linspace: Annotated[tuple[StrictFloat, StrictFloat, StrictInt], Field(strict=False)] | None = None

    @model_validator(mode="after")
    def _one_of(self):
        if (self.values is None) == (self.linspace is None):
            raise ValueError("give exactly one of values or linspace")
        if self.linspace is not None and self.linspace[2] < 2:
            raise ValueError("linspace needs at least 2 points")
        if self.linspace is not None and not all(math.isfinite(v) for v in self.linspace[:2]):
            raise ValueError("linspace bounds must be finite numbers")
        if self.values is not None:
            if not all(math.isfinite(v) for v in self.values):
                raise ValueError("values must be finite numbers")
            _distinct(self.values)
        return self

    @field_validator("parameter")
    @classmethod
    def _sweepable(cls, value):
        if value in NOT_SWEPT:
            raise ValueError(f"{value} cannot be swept: {NOT_SWEPT[value]}")
        return value

    def points(self) -> list[float]:
        if self.values is not None:
            return [float(v) for v in self.values]
        first, last, count = self.linspace
        return [float(v) for v in np.linspace(first, last, int(count))]


#: The roles a sweep or grid may name (the audit's is set by the schema itself).
SWEEP_ROLES = tuple(r.value for r, spec in ROLES.items() if spec.kind in ("study", "sweep"))
GRID_ROLES = tuple(r.value for r, spec in ROLES.items() if spec.kind == "grid")


def _check_role(role: str | None, parameters: tuple[str, ...], allowed: tuple[str, ...]) -> str | None:
    if role is None:
        return None
    if role not in allowed:
        raise ValueError(f"unknown role '{role}'{_suggest(role, list(allowed))}; roles: {', '.join(allowed)}")
    wanted = ROLES[Role(role)].parameters
    if tuple(parameters) != wanted:
        raise ValueError(f"role '{role}' reproduces a study of {' x '.join(wanted)}, "
                         f"but the axis sweeps {' x '.join(parameters)}")
    return role


class _Points(_Section):
    """What a sweep and a grid share: media and laws each named once (the fields themselves are
    declared by each, in the order of its keys)."""

    @field_validator("media", "laws", check_fields=False)
    @classmethod
    def _distinct_items(cls, value, info):
        return _distinct(value, info.field_name)


class Sweep(_Points):
    """One BHA key over a list of values, for each medium and restoring law (a paper study).

    ``role`` names the part of the paper the sweep reproduces (:class:`pipeline.reference.paper.Role`):
    the claims and the report find their data by it, whatever the sweep is called.
    """

    axis: Axis
    role: str | None = None
    media: _items(StrictStr, min_length=1) = ("air",)
    laws: _items(Law, min_length=1) = ("bending",)
    set: dict[str, Any] = Field(default_factory=dict)  # fixed overrides for every point
    replicates: int | None = Field(None, ge=1)  # default scenarios.replicates
    record: int = Field(0, ge=0)  # trajectories kept per point

    @model_validator(mode="after")
    def _role_fits(self):
        _check_role(self.role, (self.axis.parameter,), SWEEP_ROLES)
        return self


class Grid(_Points):
    """Two BHA keys on a grid (the regime map); ``role`` as for a sweep."""

    x: Axis
    y: Axis
    role: str | None = None
    media: _items(StrictStr, min_length=1) = ("air",)
    laws: _items(Law, min_length=1) = ("bending",)
    set: dict[str, Any] = Field(default_factory=dict)
    replicates: int | None = Field(None, ge=1)

    @model_validator(mode="after")
    def _role_fits(self):
        _check_role(self.role, (self.x.parameter, self.y.parameter), GRID_ROLES)
        if self.x.parameter == self.y.parameter:
            raise ValueError(f"x and y sweep the same parameter {self.x.parameter}")
        return self


class Audit(_Section):
    """Time-step convergence: each case at dt times each factor, common random numbers."""

    cases: dict[str, Scenario] = Field(min_length=1)
    dt_factors: _items(StrictFloat, min_length=1) = (1.0, 0.5, 0.25)
    laws: _items(Law, min_length=1) = ("bending", "paper")
    # each case at every dt factor with each stepping scheme (fixed is the reference)
    steppings: _items(Stepping, min_length=1) = ("fixed", "adaptive")
    replicates: int | None = Field(None, ge=1)

    @field_validator("steppings")
    @classmethod
    def _steppings(cls, value):
        value = _distinct(value, "steppings")
        if "fixed" not in value:
            raise ValueError("steppings must include fixed, the reference of the audit")
        return value

    @field_validator("dt_factors")
    @classmethod
    def _positive(cls, value):
        if any(not (0 < f <= 1) for f in value):
            raise ValueError("dt_factors must be numbers in (0, 1]")
        return _distinct(value, "dt_factors")

    @field_validator("laws")
    @classmethod
    def _laws(cls, value):
        return _distinct(value, "laws")


@dataclass(frozen=True)
class ScenarioSpec:
    """One expanded scenario: what the design needs to draw its realizations."""

    name: str
    medium: str
    overrides: dict
    replicates: int
    record: int
    dt: float
    seed_name: str  # scenarios with the same seed_name share collision sequences
    group: str = ""
    parameter: str = ""
    value: float = float("nan")
    parameter2: str = ""
    value2: float = float("nan")
    role: str = ""  # the part of the paper it reproduces (pipeline.reference.paper.Role), "" for none
    stepping: str = ""  # "fixed" or "adaptive"; "" for the study's simulation.stepping
    candidate: str = ""  # the candidate design, "" in a study without candidates
    sequence: str = ""  # the sequential unit it belongs to ("" when all its replicates run)
    precision: Precision | None = None  # sample to a precision: replicates is then the maximum
    rare_event: RareEvent | None = None


class Distribution(_Section):
    distribution: Literal["uniform", "loguniform", "truncnormal", "fixed"]
    low: float | None = Field(None, allow_inf_nan=False)
    high: float | None = Field(None, allow_inf_nan=False)
    mean: float | None = Field(None, allow_inf_nan=False)
    sd: float | None = Field(None, gt=0, allow_inf_nan=False)
    value: float | None = Field(None, allow_inf_nan=False)

    @model_validator(mode="after")
    def _shape(self):
        kind = self.distribution
        needs = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
                 "truncnormal": ("mean", "sd", "low", "high"), "fixed": ("value",)}[kind]
        missing = [name for name in needs if getattr(self, name) is None]
        if missing:
            raise ValueError(f"a {kind} distribution needs {', '.join(needs)}; missing {', '.join(missing)}")
        if kind != "fixed" and not self.low < self.high:
            raise ValueError(f"inverted bounds: low = {self.low} must be smaller than high = {self.high}")
        if kind == "loguniform" and self.low <= 0:
            raise ValueError(f"a loguniform distribution needs low > 0, got {self.low}")
        if kind == "truncnormal" and not self.low <= self.mean <= self.high:
            raise ValueError(f"mean = {self.mean} must lie within [low, high] = [{self.low}, {self.high}]")
        return self


class Sensitivity(_Section):
    medium: str = "air"
    # N, base points of the Sobol design: a power of two (the Sobol sequence) and at least 8, for
    # below that the Saltelli estimators and their bootstrap rest on a handful of rows and are not
    # estimates (N = 2 gave S1 = 2.07)
    n: int = Field(64, ge=8)
    # R, realizations per design point: at least 2, for the aleatory share E[Var(Y | X)] needs a
    # variance over replicates at each point
    replicates: int = Field(4, ge=2)
    parameters: dict[str, Distribution] = Field(min_length=1)

    @field_validator("n")
    @classmethod
    def _power_of_two(cls, value):
        if value & (value - 1):
            lower = 1 << (value.bit_length() - 1)
            raise ValueError(f"must be a power of two for the Sobol sequence, got {value} (try {lower} or {2 * lower})")
        return value


class Operation(_Section):
    """How long the operation the rates answer for lasts."""

    # h: P(event within the exposure) = 1 - exp(-rate x exposure) is reported beside each rate;
    # one hour of drilling at a speed is the unit a driller plans in
    exposure: float = Field(1.0, gt=0, allow_inf_nan=False)


#: Each live study's expanded scenarios, by the study's id (:meth:`Study.expanded_scenarios`):
#: beside the model, not in it, so that two equal studies still compare equal.
_EXPANDED: dict[int, list] = {}


class Study(_Section):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_-]*$")  # outputs go to data/<name>/, reports/<name>.html
    seed: int = Field(ge=0)
    bha: str = "configs/bha.yaml"  # base BHA configuration, relative to the project root
    simulation: Simulation = Simulation()
    execution: Execution = Execution()
    analysis: Analysis = Analysis()
    operation: Operation = Operation()
    scenarios: Scenarios = Scenarios()
    sweeps: dict[str, Sweep] = Field(default_factory=dict)
    grids: dict[str, Grid] = Field(default_factory=dict)
    audit: Audit | None = None
    sensitivity: Sensitivity | None = None
    candidates: Candidates | None = None  # scenarios and envelope run for every candidate
    envelope: Envelope | None = None

    @model_validator(mode="after")
    def _something_to_do(self):
        if (not (self.scenarios.cases or self.sweeps or self.grids or self.audit or self.envelope)
                and self.sensitivity is None):
            raise ValueError("the study has no scenarios, sweeps, grids, audit, envelope or sensitivity design")
        if self.envelope is not None and self.envelope.rates_only and self.simulation.stepping != "adaptive":
            raise ValueError("envelope.rates_only: true needs simulation.stepping: adaptive (the fixed kernel runs "
                             "every member of a block to t_end)")
        if self.rate_cases() and self.simulation.stepping != "adaptive":
            raise ValueError(f"the rate targets of {', '.join(self.rate_cases())} (relative_half_width) run rate "
                             "members that stop at their first onset: they need simulation.stepping: adaptive")
        if self.has_rate_members:
            self._check_rate_horizon()
        if self.candidates is not None and not (self.scenarios.cases or self.envelope):
            raise ValueError("candidates are compared on scenarios.cases and the envelope: give at least one")
        seen: dict[str, str] = {}
        for kind, groups in (("sweeps", self.sweeps), ("grids", self.grids)):
            for name, group in groups.items():
                if group.role is None:
                    continue
                if group.role in seen:
                    raise ValueError(f"role '{group.role}' is given to both {seen[group.role]} and {kind}.{name}: "
                                     "a role names one part of the paper")
                seen[group.role] = f"{kind}.{name}"
        return self

    def retire_at(self) -> dict[str, str]:
        """{design group: the onset its members retire at} (:class:`pipeline.model.RunSettings`'s
        ``retire_at``): the envelope's points with ``envelope.rates_only``, and the cases' rate
        members, which retire at sustained backward whirl (their contact and whirl onsets are both
        whole then); every other group runs its members to t_end."""
        retire = {}
        if self.envelope is not None and self.envelope.rates_only:
            retire[ENVELOPE_GROUP] = self.envelope.retires_at()
        if self.rate_cases():
            retire[RATE_GROUP] = "backward_whirl"
        return retire

    def rate_cases(self) -> list[str]:
        """The cases whose onset rates are sampled on rate members (a precision with
        ``relative_half_width``)."""
        return [name for name, case in self.scenarios.cases.items()
                if (case.precision or self.scenarios.precision) is not None
                and (case.precision or self.scenarios.precision).relative_half_width is not None]

    @property
    def has_rate_members(self) -> bool:
        """Whether some members are rate members: a rate-target envelope's points or a case's rate
        members (their horizons are :meth:`Simulation.rate_horizons`)."""
        return bool(self.rate_cases()) or (self.envelope is not None and self.envelope.is_rate)

    def rate_groups(self) -> set[str]:
        """The design groups of the rate members."""
        groups = {RATE_GROUP} if self.rate_cases() else set()
        if self.envelope is not None and self.envelope.is_rate:
            groups.add(ENVELOPE_GROUP)
        return groups

    def _check_rate_horizon(self) -> None:
        """The first rate horizon splits into quarters of whole sub-windows, and an envelope's edge
        resolution is one its budget can reach."""
        simulation = self.simulation
        shortest, first = simulation.rate_horizons()[0], simulation.rate_horizons()[simulation.first_rate_level()]
        quarters = shortest / (SETTLED_SUB_WINDOW_MULTIPLE * simulation.sub_window_length)
        if abs(quarters - round(quarters)) > 1e-9 * max(1.0, quarters) or round(quarters) < 1:
            key = "simulation.rate_horizon" if simulation.rate_horizon is not None else "simulation.t_end"
            raise ValueError(f"{key} = {shortest:g} s, the shortest horizon of the rate members, must be a whole number of "
                             f"{SETTLED_SUB_WINDOW_MULTIPLE} sub-windows ({SETTLED_SUB_WINDOW_MULTIPLE} x "
                             f"{simulation.sub_window_length:g} s): the rates are read over its late half and "
                             "checked against the quarter before")
        envelope = self.envelope
        if envelope is not None and envelope.is_rate:
            finest = finest_half_width(envelope.edge_budget, first, envelope.target.rate_per_hour,
                                       self.analysis.confidence)
            if envelope.edge_resolution < finest:
                raise ValueError(f"envelope.edge_resolution = {envelope.edge_resolution:g} rpm is finer than "
                                 f"{envelope.edge_budget} members a speed can give at {first:g} s: about "
                                 f"+-{finest:.2g} rpm even at the steepest edge; raise envelope.edge_max_replicates "
                                 "or ask for a coarser resolution")

    def expanded_scenarios(self) -> list[ScenarioSpec]:
        """Every scenario of the study: the named cases, then sweeps, grids and the audit.

        Expanded once per study object (a frozen model: it cannot change) and kept beside it, so
        that the stages and tables that ask again cost nothing; a new list each call."""
        kept = _EXPANDED.get(id(self))
        if kept is None:
            kept = self._expand()
            _EXPANDED[id(self)] = kept
            weakref.finalize(self, _EXPANDED.pop, id(self), None)
        return list(kept)

    def _expand(self) -> list[ScenarioSpec]:
        M, dt = self.scenarios.replicates, self.simulation.dt
        specs = []
        for candidate, design in self.candidate_overrides().items():
            prefix = f"{candidate}/" if candidate else ""
            for name, case in self.scenarios.cases.items():
                precision = case.precision or self.scenarios.precision
                # full runs: to the window target (half_width) or M; a rate target is sampled on
                # rate members of their own (below)
                window = (precision.model_copy(update={"relative_half_width": None})
                          if precision is not None and precision.half_width is not None else None)
                # the seed name is the case's, whatever the candidate: common random numbers
                specs.append(ScenarioSpec(
                    prefix + name, case.medium, {**design, **case.set},
                    window.max_replicates if window else M, self.simulation.record_per_scenario, dt, name,
                    candidate=candidate, sequence=f"precision/{prefix}{name}" if window else "",
                    precision=window, rare_event=case.rare_event))
                if precision is not None and precision.relative_half_width is not None:
                    # members that stop at their first sustained backward whirl (after a contact),
                    # run to a horizon where both onset rates have settled: the verdicts' rates
                    rates = precision.model_copy(update={"half_width": None})
                    specs.append(ScenarioSpec(
                        f"{RATE_GROUP}/{prefix}{name}", case.medium, {**design, **case.set}, precision.max_replicates,
                        0, dt, name, RATE_GROUP, candidate=candidate, sequence=f"{RATE_GROUP}/{prefix}{name}",
                        precision=rates))
        for group, sweep in self.sweeps.items():
            short = sweep.axis.parameter.split(".")[-1]
            for medium in sweep.media:
                for value in sweep.axis.points():
                    point = f"{group}/{medium}/{short}={value:g}"
                    for law in sweep.laws:
                        specs.append(ScenarioSpec(
                            f"{group}/{medium}/{law}/{short}={value:g}", medium,
                            {**sweep.set, sweep.axis.parameter: value, "model.restoring_law": law},
                            sweep.replicates or M, sweep.record, dt, point, group, sweep.axis.parameter, value,
                            role=sweep.role or ""))
        for group, grid in self.grids.items():
            short_x, short_y = grid.x.parameter.split(".")[-1], grid.y.parameter.split(".")[-1]
            for medium in grid.media:
                for x in grid.x.points():
                    for y in grid.y.points():
                        point = f"{group}/{medium}/{short_x}={x:g},{short_y}={y:g}"
                        for law in grid.laws:
                            specs.append(ScenarioSpec(
                                f"{group}/{medium}/{law}/{short_x}={x:g},{short_y}={y:g}", medium,
                                {**grid.set, grid.x.parameter: x, grid.y.parameter: y, "model.restoring_law": law},
                                grid.replicates or M, 0, dt, point, group, grid.x.parameter, x, grid.y.parameter, y,
                                role=grid.role or ""))
        if self.audit is not None:
            for case_name, case in self.audit.cases.items():
                for law in self.audit.laws:
                    for stepping in self.audit.steppings:
                        scheme = "" if stepping == "fixed" else f"{stepping}/"
                        for factor in self.audit.dt_factors:
                            specs.append(ScenarioSpec(
                                f"audit/{case_name}/{law}/{scheme}dt={dt * factor:g}", case.medium,
                                {**case.set, "model.restoring_law": law}, self.audit.replicates or M, 0,
                                dt * factor, f"audit/{case_name}", AUDIT_GROUP, "simulation.dt", dt * factor,
                                role=Role.TIME_STEP_AUDIT.value, stepping=stepping))
        if self.envelope is not None:
            envelope = self.envelope
            lattice = envelope.rpm.points()
            for candidate, design in self.candidate_overrides().items():
                prefix = f"{candidate}/" if candidate else ""
                for wob in envelope.weight_on_bit:
                    for rpm in lattice:
                        specs.append(ScenarioSpec(
                            f"envelope/{prefix}wob={wob:g}/rpm={rpm:g}", envelope.medium,
                            {**design, **envelope.set, "operation.rpm": float(rpm), "operation.weight_on_bit": wob},
                            envelope.edge_budget if envelope.is_rate else envelope.max_replicates, 0, dt,
                            # one sequence per weight on bit for every candidate and speed: the
                            # search compares neighbouring speeds and candidates on the same dice
                            f"envelope/wob={wob:g}", ENVELOPE_GROUP, "operation.rpm", float(rpm),
                            "operation.weight_on_bit", wob, candidate=candidate,
                            sequence=f"envelope/{prefix}wob={wob:g}"))
        counts = collections.Counter(spec.name for spec in specs)  # linear: a grid has tens of thousands
        duplicates = sorted(name for name, count in counts.items() if count > 1)
        if duplicates:
            raise ConfigError("scenarios", f"duplicate scenario names {duplicates}", None)
        return specs

    def candidate_overrides(self) -> dict[str, dict]:
        """Each candidate's dotted BHA overrides of the study's BHA (``{"": {}}`` without
        candidates); a candidate's BHA file enters as its values that differ from the study's."""
        if self.candidates is None:
            return {"": {}}
        out = {}
        base = None
        for name, design in self.candidates.designs.items():
            overrides = {}
            if design.bha is not None:
                from ..model.params import load_params

                base = base or load_params(self.bha_path).to_dict()
                own = load_params(self.candidate_bha_path(name)).to_dict()
                overrides = {key: value for key, value in own.items() if base.get(key) != value}
            out[name] = {**overrides, **design.set}
        return out

    def candidate_bha_path(self, name: str) -> Path:
        return confined_path(self.candidates.designs[name].bha, project_root() / "configs", f"candidates.designs.{name}.bha")

    # ---- the base BHA file (always inside the project's configs/ folder) ----
    @property
    def bha_path(self) -> Path:
        return confined_path(self.bha, project_root() / "configs", "bha")
