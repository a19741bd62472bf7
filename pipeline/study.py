"""The study configuration (``configs/study.yaml``): schema, validation and where outputs go.

A study names its scenarios (parameter points with M random-collision realizations each) and,
optionally, a Sobol sensitivity design (uncertain parameters with distributions, N base points,
each replicated R times). It fixes the horizon, step and burn-in of every realization, how the
simulation is chunked and scheduled, and what the analysis reports. One seed drives everything.

Errors are :class:`~pipeline.model.params.ConfigError`: one message with the file, the key and
the rule, raised before anything runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from dataclasses import dataclass
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .model.params import MEDIUM_PRESETS, ConfigError, _suggest, config_keys, read_yaml_mapping
from .paper import ROLES, Role



def project_root() -> Path:
    """The project a command works in: the current directory (commands, and DVC's stages, run
    from the repository root). Config paths are resolved against it and confined to it."""
    return Path.cwd().resolve()

#: The group of the audit's scenarios (fixed by the schema's ``audit`` section).
AUDIT_GROUP = "audit"

#: Quantities the Sobol analysis can be asked for (replicate means of these columns).
SOBOL_QUANTITIES = (
    "r_max", "x_max", "y_max", "v_max", "contact_time_fraction", "contact_time_fraction_after_burn_in",
    "mean_whirl_speed", "contacted", "contacted_after_burn_in", "backward_whirl", "rolling",
    "impact_count", "peak_contact_force",
)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Simulation(_Section):
    t_end: float = Field(120.0, gt=0, allow_inf_nan=False)  # s
    dt: float = Field(1e-4, gt=0, allow_inf_nan=False)  # s
    burn_in: float = Field(20.0, ge=0, allow_inf_nan=False)  # s, start of the analysis window
    max_penetration: float = Field(2e-3, gt=0, allow_inf_nan=False)  # m, see RunSettings
    record_per_scenario: int = Field(1, ge=0)  # trajectories kept per scenario (first replicates)
    record_every: int = Field(50, ge=1)  # steps between recorded trajectory samples

    @field_validator("dt", "burn_in")
    @classmethod
    def _within_horizon(cls, value, info):
        t_end = info.data.get("t_end")
        if t_end is not None and value >= t_end:
            raise ValueError(f"must be smaller than t_end = {t_end} s, got {value} s")
        return value


class Execution(_Section):
    chunk_size: int = Field(128, ge=1)  # realizations per Parquet part and dask task
    scheduler: str | None = None  # None: LocalCluster on all cores; 'threads'; or tcp://host:port
    workers: int | None = Field(None, ge=1)  # LocalCluster workers (default: one per core)


class Analysis(_Section):
    confidence: float = Field(0.95, gt=0, lt=1)
    target_half_width: float = Field(0.05, gt=0, lt=0.5)  # of probabilities and Sobol indices
    bootstrap: int = Field(1000, ge=10)  # SALib resamples for Sobol confidence intervals
    max_failed_fraction: float = Field(0.01, ge=0, le=1)  # above it the analysis fails loudly
    sobol_quantities: tuple[str, ...] = ("r_max", "contact_time_fraction_after_burn_in", "mean_whirl_speed", "contacted_after_burn_in")

    @field_validator("sobol_quantities")
    @classmethod
    def _known(cls, value):
        for name in value:
            if name not in SOBOL_QUANTITIES:
                raise ValueError(f"unknown quantity '{name}'{_suggest(name, list(SOBOL_QUANTITIES))}")
        return value


class Scenario(_Section):
    medium: str = "air"
    set: dict[str, Any] = Field(default_factory=dict)  # dotted BHA keys


class Scenarios(_Section):
    replicates: int = Field(64, ge=1)  # M, realizations per scenario
    cases: dict[str, Scenario] = Field(default_factory=dict)


class Axis(_Section):
    """Values of one swept BHA key: an explicit list or ``linspace: [first, last, count]``."""

    parameter: str
    values: tuple[float, ...] | None = None
    linspace: tuple[float, float, int] | None = None

    @model_validator(mode="after")
    def _one_of(self):
        if (self.values is None) == (self.linspace is None):
            raise ValueError("give exactly one of values or linspace")
        if self.linspace is not None and self.linspace[2] < 2:
            raise ValueError("linspace needs at least 2 points")
        return self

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


class Sweep(_Section):
    """One BHA key over a list of values, for each medium and restoring law (a paper study).

    ``role`` names the part of the paper the sweep reproduces (:class:`pipeline.paper.Role`):
    the claims and the report find their data by it, whatever the sweep is called.
    """

    axis: Axis
    role: str | None = None
    media: tuple[str, ...] = ("air",)
    laws: tuple[Literal["bending", "paper"], ...] = ("bending",)
    set: dict[str, Any] = Field(default_factory=dict)  # fixed overrides for every point
    replicates: int | None = Field(None, ge=1)  # default scenarios.replicates
    record: int = Field(0, ge=0)  # trajectories kept per point

    @model_validator(mode="after")
    def _role_fits(self):
        _check_role(self.role, (self.axis.parameter,), SWEEP_ROLES)
        return self


class Grid(_Section):
    """Two BHA keys on a grid (the regime map); ``role`` as for a sweep."""

    x: Axis
    y: Axis
    role: str | None = None
    media: tuple[str, ...] = ("air",)
    laws: tuple[Literal["bending", "paper"], ...] = ("bending",)
    set: dict[str, Any] = Field(default_factory=dict)
    replicates: int | None = Field(None, ge=1)

    @model_validator(mode="after")
    def _role_fits(self):
        _check_role(self.role, (self.x.parameter, self.y.parameter), GRID_ROLES)
        return self


class Audit(_Section):
    """Time-step convergence: each case at dt times each factor, common random numbers."""

    cases: dict[str, Scenario]
    dt_factors: tuple[float, ...] = (1.0, 0.5, 0.25)
    laws: tuple[Literal["bending", "paper"], ...] = ("bending", "paper")
    replicates: int | None = Field(None, ge=1)

    @field_validator("dt_factors")
    @classmethod
    def _positive(cls, value):
        if not value or any(not (0 < f <= 1) for f in value):
            raise ValueError("dt_factors must be numbers in (0, 1]")
        return value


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
    role: str = ""  # the part of the paper it reproduces (pipeline.paper.Role), "" for none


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
    n: int = Field(64, ge=2)  # N, base points of the Sobol design (a power of two)
    replicates: int = Field(4, ge=1)  # R, realizations per design point
    parameters: dict[str, Distribution]

    @field_validator("n")
    @classmethod
    def _power_of_two(cls, value):
        if value & (value - 1):
            lower = 1 << (value.bit_length() - 1)
            raise ValueError(f"must be a power of two for the Sobol sequence, got {value} (try {lower} or {2 * lower})")
        return value


class Study(_Section):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_-]*$")  # outputs go to data/<name>/, reports/<name>.html
    seed: int = Field(ge=0)
    bha: str = "configs/bha.yaml"  # base BHA configuration, relative to the project root
    simulation: Simulation = Simulation()
    execution: Execution = Execution()
    analysis: Analysis = Analysis()
    scenarios: Scenarios = Scenarios()
    sweeps: dict[str, Sweep] = Field(default_factory=dict)
    grids: dict[str, Grid] = Field(default_factory=dict)
    audit: Audit | None = None
    sensitivity: Sensitivity | None = None

    @model_validator(mode="after")
    def _something_to_do(self):
        if not (self.scenarios.cases or self.sweeps or self.grids or self.audit) and self.sensitivity is None:
            raise ValueError("the study has no scenarios, sweeps, grids, audit or sensitivity design")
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

    def expanded_scenarios(self) -> list[ScenarioSpec]:
        """Every scenario of the study: the named cases, then sweeps, grids and the audit."""
        M, dt = self.scenarios.replicates, self.simulation.dt
        specs = [ScenarioSpec(name, case.medium, dict(case.set), M, self.simulation.record_per_scenario, dt, name)
                 for name, case in self.scenarios.cases.items()]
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
                    for factor in self.audit.dt_factors:
                        specs.append(ScenarioSpec(
                            f"audit/{case_name}/{law}/dt={dt * factor:g}", case.medium,
                            {**case.set, "model.restoring_law": law}, self.audit.replicates or M, 0, dt * factor,
                            f"audit/{case_name}", AUDIT_GROUP, "simulation.dt", dt * factor,
                            role=Role.TIME_STEP_AUDIT.value))
        names = [spec.name for spec in specs]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ConfigError("scenarios", f"duplicate scenario names {duplicates}", None)
        return specs

    # ---- the base BHA file (always inside the project's configs/ folder) ----
    @property
    def bha_path(self) -> Path:
        return confined_path(self.bha, project_root() / "configs", "bha")


def confined_path(text: str, folder: Path, key: str, source: str | None = None) -> Path:
    """Resolve a path from a config relative to the project root and refuse anything outside
    ``folder`` (no absolute paths elsewhere, no ``..`` escapes)."""
    root = project_root()
    path = (root / text).resolve()
    if folder.resolve() not in path.parents:
        raise ConfigError(key, f"must name a file inside {folder.resolve().relative_to(root)}/, got {text!r}", source)
    return path


def _explain(error: dict) -> tuple[str, str]:
    loc = [str(part) for part in error["loc"]]
    key = ".".join(loc)
    if error["type"] == "extra_forbidden":
        model: Any = Study
        for part in loc[:-1]:
            field = model.model_fields.get(part) if hasattr(model, "model_fields") else None
            if field is None:
                model = None
                break
            annotation = field.annotation
            model = next((a for a in getattr(annotation, "__args__", (annotation,)) if hasattr(a, "model_fields")), None)
            if model is None:
                break
        candidates = list(model.model_fields) if model is not None else []
        return key, "unknown key" + _suggest(loc[-1], candidates)
    message = error["msg"]
    message = message[len("Value error, "):] if message.startswith("Value error, ") else message
    rule = message[0].lower() + message[1:]
    if error["type"] not in ("value_error",) and "input" in error and not isinstance(error["input"], dict):
        rule += f", got {error['input']!r}"
    return key or "<study>", rule


def load_study(path: str | Path) -> Study:
    """Read, validate and freeze a study file (schema and the physics of its BHA parameters)."""
    source = str(path)
    tree = read_yaml_mapping(path)
    try:
        study = Study.model_validate(tree)
    except ValidationError as exc:
        key, rule = _explain(exc.errors()[0])
        raise ConfigError(key, rule, source) from None
    try:
        study.bha_path  # confined to configs/
    except ConfigError as exc:
        raise ConfigError(exc.key, exc.rule, source) from None
    keys = set(config_keys())
    for name, case in study.scenarios.cases.items():
        _check_point(f"scenarios.cases.{name}", case.medium, case.set, keys, source)
    for group, sweep in study.sweeps.items():
        for medium in sweep.media:
            _check_point(f"sweeps.{group}", medium, {**sweep.set, sweep.axis.parameter: 0}, keys, source)
    for group, grid in study.grids.items():
        for medium in grid.media:
            _check_point(f"grids.{group}", medium, {**grid.set, grid.x.parameter: 0, grid.y.parameter: 0}, keys, source)
    if study.audit is not None:
        for name, case in study.audit.cases.items():
            _check_point(f"audit.cases.{name}", case.medium, case.set, keys, source)
    if study.sensitivity is not None:
        _check_point("sensitivity", study.sensitivity.medium, {}, keys, source)
        for key in study.sensitivity.parameters:
            if key not in keys:
                raise ConfigError(f"sensitivity.parameters.{key}", "unknown BHA key" + _suggest(key, sorted(keys)), source)
            if key in ("model.restoring_law",):
                raise ConfigError(f"sensitivity.parameters.{key}", "is not a number and cannot vary in a Sobol design", source)
    _check_time_step(study, source)
    return study


def _check_point(where: str, medium: str, overrides: dict, keys: set[str], source: str) -> None:
    if medium not in MEDIUM_PRESETS:
        raise ConfigError(f"{where}.medium", f"unknown medium '{medium}', expected one of {sorted(MEDIUM_PRESETS)}", source)
    for key in overrides:
        if key not in keys:
            raise ConfigError(f"{where}.set.{key}", "unknown BHA key" + _suggest(key, sorted(keys)), source)


def _check_time_step(study: Study, source: str) -> None:
    """Refuse a step that cannot resolve the Hertz contact (it would alias a stiff impact);
    see :func:`pipeline.model.params.largest_contact_time_step`."""
    from .model.params import largest_contact_time_step, load_params

    largest = largest_contact_time_step(load_params(study.bha_path))
    if study.simulation.dt > largest:
        raise ConfigError("simulation.dt", f"{study.simulation.dt:g} s cannot resolve the Hertz contact of an impact at "
                          f"1 m/s: use dt <= {largest:.3g} s", source)


def study_as_dict(study: Study) -> dict:
    """The validated study as plain data (for metadata, hashes and the report)."""
    return study.model_dump(mode="json")
