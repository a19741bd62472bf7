"""Loading a study file: the schema, then the rules that need the whole study or its BHA file
(the BHA keys a section names, the time step, the physics of every parameter point, the analysis
window). Every error is a :class:`~pipeline.model.params.ConfigError` naming the study file, the
key path as the file writes it and the rule, raised before anything runs. At its end, the check
that building a study's design fits in this machine's memory (:func:`check_design_memory`), which
``bha sample`` and ``bha trajectory --study`` make before they build one.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..model.params import (
    MEDIUM_PRESETS,
    ConfigError,
    _suggest,
    config_keys,
    explain_validation_error,
    read_yaml_mapping,
)
from .schema import Study, Sweep


def _unknown_study_key(loc: list[str]) -> str:
    """The suggestion for a key the study schema forbids: the fields of the model its path reaches."""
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
    return _suggest(loc[-1], list(model.model_fields) if model is not None else [])


def load_study(path: str | Path) -> Study:
    """Read, validate and freeze a study file (schema and the physics of its BHA parameters)."""
    source = str(path)
    tree = read_yaml_mapping(path)
    try:
        study = Study.model_validate(tree)
    except ValidationError as exc:
        key, rule = explain_validation_error(exc.errors()[0], _unknown_study_key)
        key = key or "<study>"
        raise ConfigError(key, rule, source) from None
    try:
        _ = study.bha_path  # the property refuses a BHA file outside configs/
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
    if study.candidates is not None:
        _check_candidates(study, keys, source)
    if study.envelope is not None:
        _check_point("envelope", study.envelope.medium, study.envelope.set, keys, source)
    if study.sensitivity is not None:
        _check_point("sensitivity", study.sensitivity.medium, {}, keys, source)
        for key in study.sensitivity.parameters:
            if key not in keys:
                raise ConfigError(f"sensitivity.parameters.{key}", "unknown BHA key" + _suggest(key, sorted(keys)), source)
            if key in ("model.restoring_law",):
                raise ConfigError(f"sensitivity.parameters.{key}", "is not a number and cannot vary in a Sobol design", source)
    for kind, groups in (("sweeps", study.sweeps), ("grids", study.grids)):
        for group, sweep in groups.items():
            axes = [sweep.axis] if kind == "sweeps" else [sweep.x, sweep.y]
            _check_fixed_keys(f"{kind}.{group}.set", sweep.set, [a.parameter for a in axes], source)
    if study.audit is not None:
        for name, case in study.audit.cases.items():
            _check_fixed_keys(f"audit.cases.{name}.set", case.set, [], source)
    _check_one_target(study, source)
    from ..model.params import load_params

    base = load_params(study.bha_path)
    _check_time_step(study, base, source)
    _check_points_physics(study, base, source)
    _check_window(study, base, source)
    _check_adaptive_step(study, base, source)
    return study


def _check_one_target(study: Study, source: str) -> None:
    """A study has one absolute precision target: the half-width its precision sampling stops at
    is the one its targets table judges by (two targets in one report read as a contradiction)."""
    target = study.analysis.target_half_width
    rules = [("scenarios.precision.half_width", study.scenarios.precision)]
    rules += [(f"scenarios.cases.{name}.precision.half_width", case.precision)
              for name, case in study.scenarios.cases.items()]
    for key, rule in rules:
        if rule is not None and rule.half_width is not None and rule.half_width != target:
            raise ConfigError("analysis.target_half_width", f"{target:g} differs from {key} {rule.half_width:g}: "
                              f"a study has one precision target (set both to {rule.half_width:g})", source)


#: What a candidate may not set, and why: it is a design, compared at the operating points and
#: under the model of the study.
NOT_A_DESIGN = {
    "operation.rpm": "is an operating condition, not a design: give it in the cases or the envelope's rpm axis",
    "operation.weight_on_bit": "is an operating condition, not a design: give it in the cases or the envelope",
    "model.restoring_law": "is a model choice, not a design: every candidate runs the study BHA's law "
                           "(compare laws in a sweep's laws: [bending, paper])",
}


def _check_candidates(study: Study, keys: set[str], source: str) -> None:
    """Candidate designs: known keys, no operating condition or model choice, BHA files that exist
    inside configs/ and differ from the study's BHA only in the design."""
    from ..model.params import load_params

    base = None
    for name, design in study.candidates.designs.items():
        where = f"candidates.designs.{name}"
        _check_point(where, "air", design.set, keys, source)
        for key in design.set:
            if key in NOT_A_DESIGN:
                raise ConfigError(f"{where}.set.{key}", NOT_A_DESIGN[key], source)
        if design.bha is None:
            continue
        try:
            path = study.candidate_bha_path(name)
        except ConfigError as exc:
            raise ConfigError(exc.key, exc.rule, source) from None
        if not path.is_file():
            raise ConfigError(f"{where}.bha", f"no such file: {design.bha}", source)
        try:
            own = load_params(path).to_dict()
        except ConfigError as exc:
            raise ConfigError(f"{where}.bha", f"{design.bha} is not a valid BHA file ({exc.key}: {exc.rule})",
                              source) from None
        base = base or load_params(study.bha_path).to_dict()
        for key in NOT_A_DESIGN:
            if own.get(key) != base.get(key):
                raise ConfigError(f"{where}.bha", f"{design.bha} sets {key} = {own.get(key)!r}, the study's BHA "
                                  f"{base.get(key)!r}: {key} {NOT_A_DESIGN[key]}", source)


def _check_fixed_keys(where: str, overrides: dict, axes: list[str], source: str) -> None:
    """A sweep's ``set`` may not fix what the sweep itself varies: its axes and its laws."""
    for key in overrides:
        if key == "model.restoring_law":
            raise ConfigError(f"{where}.{key}", "the laws are given by laws: [bending, paper], not by set", source)
        if key in axes:
            raise ConfigError(f"{where}.{key}", "is the swept parameter: its values are the axis's", source)


def _check_points_physics(study: Study, base, source: str) -> None:
    """Every parameter point the study names, validated by the core's own rules; an error names
    the study file and the key path as the study file writes it."""
    from ..model.params import with_overrides

    def check(where: str, medium: str, overrides: dict, axes: dict[str, float]) -> None:
        try:
            with_overrides(base, {**MEDIUM_PRESETS[medium], **overrides, **axes}, source)
        except ConfigError as exc:
            point = ", ".join(f"{k} = {v:g}" for k, v in axes.items())
            if exc.key in axes:
                key = f"{where}.axis ({point})"
            elif exc.key in overrides:
                key = f"{where}.set.{exc.key}"
            else:
                key = f"{where} ({exc.key}" + (f" at {point})" if point else ")")
            raise ConfigError(key, exc.rule, source) from None

    for name, case in study.scenarios.cases.items():
        check(f"scenarios.cases.{name}", case.medium, case.set, {})
    for group, sweep in study.sweeps.items():
        for medium in sweep.media:
            for value in sweep.axis.points():
                check(f"sweeps.{group}", medium, sweep.set, {sweep.axis.parameter: value})
    for group, grid in study.grids.items():
        for medium in grid.media:
            for x in grid.x.points():
                for y in grid.y.points():
                    check(f"grids.{group}", medium, grid.set, {grid.x.parameter: x, grid.y.parameter: y})
    if study.audit is not None:
        for name, case in study.audit.cases.items():
            check(f"audit.cases.{name}", case.medium, case.set, {})
    for candidate, overrides in study.candidate_overrides().items():
        where = f"candidates.designs.{candidate}" if candidate else None
        for case in study.scenarios.cases.values() if where else ():
            check(where, case.medium, {**overrides, **case.set}, {})
        if study.envelope is not None:
            envelope = study.envelope
            for rpm in (envelope.rpm.low, envelope.rpm.high):
                for wob in envelope.weight_on_bit:
                    check(where or "envelope", envelope.medium, {**overrides, **envelope.set},
                          {"operation.rpm": rpm, "operation.weight_on_bit": wob})


def _study_rpms(study: Study, base, high: bool) -> list[float]:
    """Every rotation speed (rpm) a realization of the study can have at the ``high`` (or low)
    end of each range: the scenarios, audit cases, sweeps, grids, envelope and Sobol bounds."""
    rpms = [base.operation_rpm]
    for case in list(study.scenarios.cases.values()) + list((study.audit.cases if study.audit else {}).values()):
        rpms.append(case.set.get("operation.rpm", base.operation_rpm))
    for group in list(study.sweeps.values()) + list(study.grids.values()):
        rpms.append(group.set.get("operation.rpm", base.operation_rpm))
        for axis in ([group.axis] if isinstance(group, Sweep) else [group.x, group.y]):
            if axis.parameter == "operation.rpm":
                rpms += axis.points()
    if study.envelope is not None:
        rpms.append(study.envelope.rpm.high if high else study.envelope.rpm.low)
    if study.sensitivity is not None and "operation.rpm" in study.sensitivity.parameters:
        spec = study.sensitivity.parameters["operation.rpm"]
        rpms.append(spec.value if spec.distribution == "fixed" else (spec.high if high else spec.low))
    return [float(r) for r in rpms if isinstance(r, (int, float)) and not isinstance(r, bool) and r > 0]


def slowest_rpm(study: Study, base) -> float:
    """The slowest rotation speed (rpm) any realization of the study can have."""
    return min(_study_rpms(study, base, high=False))


def fastest_rpm(study: Study, base) -> float:
    """The fastest rotation speed (rpm) any realization of the study can have (a Sobol range's
    upper bound where rpm is uncertain)."""
    return max(_study_rpms(study, base, high=True))


def _check_adaptive_step(study: Study, base, source: str) -> None:
    """Refuse a ``max_step`` that adaptive stepping cannot take at the study's fastest rotation
    (the kernel's rotation series are exact only for Omega h / 2 <= MAX_HALF_ANGLE), here at load
    instead of mid-simulate."""
    from ..model.kernel import MAX_HALF_ANGLE

    steppings = {study.simulation.stepping} | {spec.stepping for spec in study.expanded_scenarios() if spec.stepping}
    if "adaptive" not in steppings:
        return
    rpm = fastest_rpm(study, base)
    omega = rpm * 2.0 * math.pi / 60.0
    limit = 2.0 * MAX_HALF_ANGLE / omega
    if study.simulation.max_step > limit:
        raise ConfigError("simulation.max_step", f"{study.simulation.max_step:g} s is too long for adaptive stepping "
                          f"at the study's fastest rotation, {rpm:g} rpm: at most {limit:.3g} s", source)


def check_analysis_window(t_end: float, burn_in: float, rpm: float) -> str | None:
    """Why an analysis window [burn_in, t_end] (s) is too short for a rotation at ``rpm``, or
    None: the mean whirl speed and the contact fractions need at least one rotation period."""
    period = 60.0 / rpm
    if t_end - burn_in < period:
        return (f"the analysis window [burn_in, t_end] = [{burn_in:g}, {t_end:g}] s must hold at least one rotation "
                f"period, {period:.3g} s at {rpm:g} rpm")
    return None


def _check_window(study: Study, base, source: str) -> None:
    from ..model.solver import RunSettings

    sim = study.simulation
    burn = RunSettings(t_end=sim.t_end, dt=sim.dt, burn_in=sim.window_start).burn_in_time
    rpm = slowest_rpm(study, base)
    problem = check_analysis_window(sim.t_end, burn, rpm)
    if problem:
        raise ConfigError("simulation.burn_in" if sim.burn_in is not None else "simulation.t_end",
                          problem + " (the slowest rotation of the study)", source)


def _check_point(where: str, medium: str, overrides: dict, keys: set[str], source: str) -> None:
    if medium not in MEDIUM_PRESETS:
        raise ConfigError(f"{where}.medium", f"unknown medium '{medium}', expected one of {sorted(MEDIUM_PRESETS)}", source)
    for key in overrides:
        if key not in keys:
            raise ConfigError(f"{where}.set.{key}", "unknown BHA key" + _suggest(key, sorted(keys)), source)


def _check_time_step(study: Study, base, source: str) -> None:
    """Refuse a step that cannot resolve the Hertz contact (it would alias a stiff impact);
    see :func:`pipeline.model.params.largest_contact_time_step`."""
    from ..model.params import largest_contact_time_step

    largest = largest_contact_time_step(base)
    if study.simulation.dt > largest:
        raise ConfigError("simulation.dt", f"{study.simulation.dt:g} s cannot resolve the Hertz contact of an impact at "
                          f"1 m/s: use dt <= {largest:.3g} s", source)


# ---- how large the study's design is: the check bha sample and bha trajectory --study make first ----
#: Peak memory of building a design, bytes per realization: 634 MB peak RSS for 163,864
#: realizations (the tiny study with sensitivity.n = 16384), of which about 200 MB is the
#: interpreter and its libraries: (634 - 200) MB / 163,864 = 2.65 kB, rounded up.
DESIGN_BYTES_PER_REALIZATION = 2800

#: What the process itself takes before the design (interpreter, numpy, pandas, numba), bytes.
BASE_BYTES = 250 * 2**20


def design_size(study) -> tuple[int, int]:
    """(scenario realizations, Sobol realizations) of the study's design, without building it:
    the replicates of every expanded scenario, and N (D + 2) R for a first-order Saltelli design."""
    scenarios = sum(spec.replicates for spec in study.expanded_scenarios())
    sensitivity = study.sensitivity
    sobol = 0 if sensitivity is None else sensitivity.n * (len(sensitivity.parameters) + 2) * sensitivity.replicates
    return scenarios, sobol


def available_memory() -> int | None:
    """Bytes this machine can give a process now: psutil's ``available`` (MemAvailable on Linux,
    free + inactive pages on macOS, the free physical memory on Windows); None where psutil cannot
    read it (a sandbox or container that hides /proc)."""
    import psutil  # imported here: only the stages that build a design pay for it

    try:
        return int(psutil.virtual_memory().available)
    except (OSError, RuntimeError, psutil.Error):  # an unreadable /proc, or psutil's own failure
        return None


def _to_stderr(line: str) -> None:
    print(line, file=sys.stderr)


def check_design_memory(study, study_file, available: int | None = None, log=_to_stderr) -> None:
    """Refuse, before any memory is spent, a design whose building would not fit in memory
    (``available``, bytes: what :func:`available_memory` reads unless given). Where the machine's
    memory cannot be read, ``log`` says so with the design's size, and the design is built."""
    available = available_memory() if available is None else available
    scenarios, sobol = design_size(study)
    need = (scenarios + sobol) * DESIGN_BYTES_PER_REALIZATION + BASE_BYTES
    if available is None:
        log(f"bha: warning: the memory available could not be read; the design ({scenarios + sobol:,} "
            f"realizations, about {need / 2**30:.1f} GiB to build) is built unchecked")
        return
    if need > available:
        key = "sensitivity.n" if sobol >= scenarios else "scenarios"
        raise ConfigError(key, f"the design has {scenarios + sobol:,} realizations ({scenarios:,} scenario, "
                          f"{sobol:,} Sobol); building it takes about {need / 2**30:.1f} GiB "
                          f"({DESIGN_BYTES_PER_REALIZATION / 1e3:g} kB each, measured), more than the "
                          f"{available / 2**30:.1f} GiB this machine has available: use fewer", str(study_file))
