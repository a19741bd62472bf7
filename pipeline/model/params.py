"""Model parameters: the configuration schema, its validation, medium presets and derived quantities.

A BHA configuration is a nested YAML mapping (``configs/bha.yaml``) whose keys are the dotted
names of the table below (``collar.length``, ``operation.rpm``, ...). :func:`load_params` reads
it, applies a medium preset and dotted-key overrides, validates schema and physics, and returns
a frozen :class:`BhaParams` whose :attr:`BhaParams.derived` holds the quantities of docs/model.md
section 2, computed once. Everything is SI except the three keys whose unit is in their name
(``operation.rpm``, ``contact.friction_angle_deg``) and the collision frequency in Hz.

Errors are :class:`ConfigError`: one message naming the file, the key and the rule broken.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Mapping

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .config_input import ConfigError, read_yaml_mapping, short_repr

#: Restoring-force laws (docs/model.md section 4).
RESTORING_LAWS = ("bending", "paper")

#: Medium presets (paper section 3.1.2): what changes relative to Table 2 (air).
MEDIUM_PRESETS: dict[str, dict[str, float]] = {
    "air": {},
    "mud": {"fluid.density": 1500.0, "contact.friction_coefficient": 0.1},
}

#: What a BHA configuration without a file is called in errors: the schema's defaults below are
#: Table 1 and Table 2 (air), as configs/bha.yaml of a checkout is (tests/model/test_params.py holds
#: the two equal, and the tables of docs/paper.md equal to both).
DEFAULT_SOURCE = "Table 1 and Table 2 (the defaults)"


# --------------------------------------------------------------------------------------------
# Schema (pydantic): types, finiteness and sign rules, unknown keys.
# --------------------------------------------------------------------------------------------
class _Section(BaseModel):
    # strict: a boolean is not a number (YAML reads yes/no/on/off as booleans) and a float is not
    # an integer; an integer is still a valid float
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class Collar(_Section):
    youngs_modulus: float = Field(210e9, gt=0, allow_inf_nan=False)  # E, Pa (Table 1)
    density: float = Field(7860.0, gt=0, allow_inf_nan=False)  # rho_a, kg/m^3
    length: float = Field(21.0, gt=0, allow_inf_nan=False)  # L, m, span between stabilizers
    outer_diameter: float = Field(0.2286, gt=0, allow_inf_nan=False)  # D_o, m (9 in)
    inner_diameter: float = Field(0.0762, gt=0, allow_inf_nan=False)  # D_i, m (3 in)
    eccentricity: float = Field(0.0127, ge=0, allow_inf_nan=False)  # e, m (0.5 in)


class Stabilizer(_Section):
    diameter: float = Field(0.308, gt=0, allow_inf_nan=False)  # D_s, m


class Borehole(_Section):
    diameter: float = Field(0.3112, gt=0, allow_inf_nan=False)  # D_h, m (12 1/4 in)


class Operation(_Section):
    weight_on_bit: float = Field(20e3, ge=0, allow_inf_nan=False)  # P, N
    # Omega, rev/min; > 0: a collar that does not turn has no unbalance forcing and no rotation
    # period (the window and the excitation are measured in it)
    rpm: float = Field(45.0, gt=0, allow_inf_nan=False)


class Fluid(_Section):
    density: float = Field(50.0, ge=0, allow_inf_nan=False)  # rho_c, kg/m^3 (compressed air)
    drag_coefficient: float = Field(1.0, ge=0, allow_inf_nan=False)  # C_d, -


class Contact(_Section):
    hertz_coefficient: float = Field(6.78e11, gt=0, allow_inf_nan=False)  # k_h, N/m^1.5
    # mu_h, -; at most 1: steel on rock or casing is 0.1-0.5 (mud 0.1, air 0.2 here), and above 1
    # the Coulomb force exceeds the normal force, which no lubricated or dry contact of a BHA reaches
    friction_coefficient: float = Field(0.2, ge=0, le=1.0, allow_inf_nan=False)
    # beta in degrees; below 90 deg so that cos(beta) > 0 (a friction angle is atan(mu) < 90 deg).
    friction_angle_deg: float = Field(0.5, ge=0, lt=90, allow_inf_nan=False)


class Excitation(_Section):
    collision_frequency: float = Field(1.0, gt=0, allow_inf_nan=False)  # f, Hz (eq. 36)


class Model(_Section):
    restoring_law: Literal["bending", "paper"] = "bending"


class Initial(_Section):
    x: float = Field(0.0, allow_inf_nan=False)  # m
    y: float = Field(0.0, allow_inf_nan=False)  # m
    vx: float = Field(0.0, allow_inf_nan=False)  # m/s
    vy: float = Field(0.0, allow_inf_nan=False)  # m/s


class BhaConfig(_Section):
    collar: Collar = Collar()
    stabilizer: Stabilizer = Stabilizer()
    borehole: Borehole = Borehole()
    operation: Operation = Operation()
    fluid: Fluid = Fluid()
    contact: Contact = Contact()
    excitation: Excitation = Excitation()
    model: Model = Model()
    initial: Initial = Initial()


def config_keys() -> list[str]:
    """All valid dotted keys, in schema order."""
    return [
        f"{section}.{name}"
        for section, info in BhaConfig.model_fields.items()
        for name in info.annotation.model_fields
    ]


def _suggest(bad: str, candidates: list[str]) -> str:
    close = difflib.get_close_matches(bad, candidates, n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def explain_type_error(error: Mapping[str, Any]) -> str | None:
    """The rule of a strict-type error, in words; None for other errors."""
    value = error.get("input")
    kind = error["type"]
    if isinstance(value, bool) and kind in ("float_type", "int_type", "float_parsing", "int_parsing"):
        return f"must be a number, not a boolean (YAML reads true/false, yes/no, on/off as booleans), got {value!r}"
    if kind in ("int_type", "int_from_float") and isinstance(value, float):
        return f"must be an integer, got the float {short_repr(value)}"
    return None


def explain_validation_error(error: Mapping[str, Any], unknown_key: Callable[[list[str]], str]) -> tuple[str, str]:
    """Turn one pydantic error into (dotted key, rule), for a BHA file and a study file alike.

    ``unknown_key(loc)`` gives the suggestion for a key the model forbids (its candidates depend
    on which model the key path reaches); a validator's own message is kept without pydantic's
    "Value error, " prefix, and the offending input is appended where the message does not
    already speak of it."""
    loc = [str(part) for part in error["loc"]]
    key = ".".join(loc)
    kind = error["type"]
    if kind == "extra_forbidden":
        return key, "unknown key" + unknown_key(loc)
    if kind == "finite_number":
        return key, f"must be a finite number, got {short_repr(error.get('input'))}"
    typed = explain_type_error(error)
    if typed:
        return key, typed
    message = error["msg"].removeprefix("Value error, ")
    rule = message[0].lower() + message[1:]
    if kind != "value_error" and "input" in error and not isinstance(error["input"], dict):
        rule += f", got {short_repr(error['input'])}"
    return key, rule


def _unknown_bha_key(loc: list[str]) -> str:
    if len(loc) == 1:
        candidates = list(BhaConfig.model_fields)
    else:
        candidates = [k.split(".", 1)[1] for k in config_keys() if k.startswith(loc[0] + ".")]
    return _suggest(loc[-1], candidates) + _suggest_full(".".join(loc))


def _suggest_full(key: str) -> str:
    # When the section part is right but the name is wrong, the section-local suggestion above is
    # enough; a full-key suggestion helps when the key sits in the wrong section.
    if key in config_keys():
        return ""
    leaf = key.rsplit(".", 1)[-1]
    for full in config_keys():
        if full.endswith("." + leaf) and not key.startswith(full.split(".")[0] + "."):
            return f" ('{leaf}' lives under '{full}')"
    return ""


def _set_dotted(tree: dict, key: str, value: Any, source: str) -> None:
    if key not in config_keys():
        raise ConfigError(key, "unknown key" + _suggest(key, config_keys()), source)
    section, name = key.split(".")
    node = tree.setdefault(section, {})
    if not isinstance(node, dict):
        raise ConfigError(section, "must be a mapping of keys", source)
    node[name] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``KEY=VALUE`` from the command line; VALUE is read as a YAML scalar."""
    if "=" not in text:
        raise ConfigError(text, "an override must be KEY=VALUE, e.g. operation.rpm=50", "--set")
    key, raw = text.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw
    if isinstance(value, str):  # YAML 1.1 reads 1e6 (no dot) as a string: a number is meant
        try:
            value = float(value.strip())
        except ValueError:
            pass
    return key.strip(), value


# --------------------------------------------------------------------------------------------
# The frozen parameter object and its derived quantities.
# --------------------------------------------------------------------------------------------
#: How a member's steps are chosen: ``fixed`` (every step dt, the paper's method and the reference)
#: or ``adaptive`` (a long step ``max_step`` off the wall, dt near it, steps ending on every phase
#: switch; docs/model.md section 5.1 and :func:`pipeline.model.kernel.integrate_ensemble_adaptive`).
STEPPING_SCHEMES = ("fixed", "adaptive")

#: Default long step of adaptive stepping, s. Off the wall the fastest time scale is the bending
#: mode, sqrt(K_b/m) = 6.85 rad/s at the defaults (the rotation is 4.7 rad/s at 45 rpm): at
#: 5 ms, omega h = 0.034 and RK4's local error (omega h)^5 / 120 is 4e-10 of the amplitude per
#: step. An independent two-rate implementation with this step kept every member's contact
#: outcome and r_max quantiles within 0.02 mm of fixed dt (docs/model.md section 5). Sampled
#: designs with a stiffer collar (shorter L) still have omega h < 0.1 for omega < 20 rad/s.
DEFAULT_MAX_STEP = 5e-3


@dataclass(frozen=True)
class DerivedQuantities:
    """Quantities of docs/model.md section 2, SI units, computed once from a :class:`BhaParams`."""

    annulus_area: float  # A_a, m^2, steel cross-section
    bore_area: float  # A_c, m^2, fluid inside the collar
    area_moment: float  # I, m^4
    mass: float  # m, kg, modal mass of the first mode (eq. 34-35)
    bending_stiffness: float  # K_b, N/m, (dU/dr)/r from eq. 12
    euler_load: float  # N, P at which K_b = 0 (first-mode buckling)
    gyroscopic: float  # G, kg/s, eq. 29
    eccentric_force: float  # F_e, N, amplitude of the unbalance forcing
    damping: float  # c_f, kg/m, eqs. 26-27
    stabilizer_clearance: float  # s_0, m
    collar_clearance: float  # c_0, m
    outer_radius: float  # R_o, m
    friction_angle: float  # beta, rad
    omega: float  # Omega, rad/s
    rolling_whirl_speed: float  # -Omega R_o / c_0, rad/s: pure rolling backward whirl
    forced_orbit_radius: float  # F_e/(K_b + G Omega - m Omega^2), m: docs/model.md section 6.1 (law bending)


@dataclass(frozen=True)
class BhaParams:
    """Validated inputs of one BHA configuration (SI except rpm, degrees and Hz, as in the keys)."""

    collar_youngs_modulus: float
    collar_density: float
    collar_length: float
    collar_outer_diameter: float
    collar_inner_diameter: float
    collar_eccentricity: float
    stabilizer_diameter: float
    borehole_diameter: float
    operation_weight_on_bit: float
    operation_rpm: float
    fluid_density: float
    fluid_drag_coefficient: float
    contact_hertz_coefficient: float
    contact_friction_coefficient: float
    contact_friction_angle_deg: float
    excitation_collision_frequency: float
    model_restoring_law: str
    initial_x: float
    initial_y: float
    initial_vx: float
    initial_vy: float
    derived: DerivedQuantities = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "derived", _derive(self))

    # dotted-key access, so that designs and tables can speak the config's language
    def get(self, key: str) -> Any:
        return getattr(self, key.replace(".", "_"))

    def to_dict(self) -> dict[str, Any]:
        """The inputs as a flat ``{dotted key: value}`` mapping."""
        return {key: self.get(key) for key in config_keys()}

    @property
    def initial_state(self) -> tuple[float, float, float, float]:
        return (self.initial_x, self.initial_y, self.initial_vx, self.initial_vy)


def _derive(p: BhaParams) -> DerivedQuantities:
    pi = math.pi
    L = p.collar_length
    D_o, D_i = p.collar_outer_diameter, p.collar_inner_diameter
    A_a = pi / 4 * (D_o**2 - D_i**2)
    A_c = pi / 4 * D_i**2
    I = pi / 64 * (D_o**4 - D_i**4)
    rho_a, rho_c = p.collar_density, p.fluid_density
    omega = p.operation_rpm * 2 * pi / 60
    mass = 0.5 * (rho_a * A_a * L + rho_c * A_c * L + pi**2 * rho_a * I / L)
    E = p.collar_youngs_modulus
    K_b = E * I * pi**4 / (2 * L**3) - p.operation_weight_on_bit * pi**2 / (2 * L)
    G = pi**2 * rho_a * I * omega / L
    F_e = 2 * p.collar_eccentricity * omega**2 * rho_a * A_a * L / pi
    R_o = D_o / 2
    c_0 = (p.borehole_diameter - D_o) / 2
    denominator = K_b + G * omega - mass * omega**2
    return DerivedQuantities(
        annulus_area=A_a,
        bore_area=A_c,
        area_moment=I,
        mass=mass,
        bending_stiffness=K_b,
        euler_load=pi**2 * E * I / L**2,
        gyroscopic=G,
        eccentric_force=F_e,
        damping=4 / (3 * pi) * rho_c * p.fluid_drag_coefficient * R_o * L,
        stabilizer_clearance=(p.borehole_diameter - p.stabilizer_diameter) / 2,
        collar_clearance=c_0,
        outer_radius=R_o,
        friction_angle=math.radians(p.contact_friction_angle_deg),
        omega=omega,
        rolling_whirl_speed=-omega * R_o / c_0,
        forced_orbit_radius=F_e / denominator if denominator != 0 else math.inf,
    )


def _check_physics(p: BhaParams, source: str | None) -> None:
    """Rules that involve several keys; each names the key a user would change."""
    if p.collar_inner_diameter >= p.collar_outer_diameter:
        raise ConfigError(
            "collar.inner_diameter",
            f"must be smaller than collar.outer_diameter ({p.collar_inner_diameter} m >= "
            f"{p.collar_outer_diameter} m)",
            source,
        )
    if p.collar_outer_diameter >= p.borehole_diameter:
        raise ConfigError(
            "collar.outer_diameter",
            f"must be smaller than borehole.diameter ({p.collar_outer_diameter} m >= "
            f"{p.borehole_diameter} m): the collar does not fit in the hole",
            source,
        )
    if p.stabilizer_diameter >= p.borehole_diameter:
        raise ConfigError(
            "stabilizer.diameter",
            f"must be smaller than borehole.diameter ({p.stabilizer_diameter} m >= "
            f"{p.borehole_diameter} m): the stabilizer does not fit in the hole",
            source,
        )
    if p.stabilizer_diameter <= p.collar_outer_diameter:
        raise ConfigError(
            "stabilizer.diameter",
            f"must be larger than collar.outer_diameter ({p.stabilizer_diameter} m <= "
            f"{p.collar_outer_diameter} m): a stabilizer narrower than the collar stabilizes "
            "nothing",
            source,
        )
    d = p.derived
    if d.bending_stiffness <= 0:
        raise ConfigError(
            "operation.weight_on_bit",
            f"{p.operation_weight_on_bit:.6g} N buckles the collar: it must stay below the "
            f"Euler load pi^2 E I / L^2 = {d.euler_load:.6g} N for collar.length = "
            f"{p.collar_length} m (K_b = {d.bending_stiffness:.6g} N/m <= 0)",
            source,
        )
    r = math.hypot(p.initial_x, p.initial_y)
    if r > d.collar_clearance + 1e-3:
        # 1 mm beyond the wall is already a Hertz force of k_h (1e-3)^1.5, about 2e7 N at the
        # default k_h: no physical start; the kernel would flag it as penetrating at once.
        named = [key for key, value in (("initial.x", p.initial_x), ("initial.y", p.initial_y)) if value != 0.0]
        raise ConfigError(
            ", ".join(named),
            f"the initial position is {r:.6g} m from the centre, more than 1 mm beyond the "
            f"collar-wall clearance c_0 = {d.collar_clearance:.6g} m",
            source,
        )


def largest_contact_time_step(params: BhaParams, impact_speed: float = 1.0, steps_per_period: int = 10) -> float:
    """The largest RK4 step (s) that resolves the Hertz contact of an impact at ``impact_speed``.

    Linearized at the penetration delta of a head-on impact at speed v, the contact stiffness is
    1.5 k_h delta^0.5 with delta = (5 m v^2 / (4 k_h))^(2/5) (eq. 22 and energy balance); its
    period 2 pi / omega_c must span ``steps_per_period`` steps for RK4 to follow the impact
    (classical RK4 is stable to omega dt < 2.8; at omega dt = 0.63 its amplification factor
    |R(i omega dt)| = 0.99959 per step loses 4.1e-3 of the amplitude per period, and an impact
    lasts half a period). v = 1 m/s is above the lateral speeds the
    model produces at the paper's operating points (medians 0.2-0.6 m/s in air). Default
    parameters: 2.3e-4 s.
    """
    k_h, m = params.contact_hertz_coefficient, params.derived.mass
    delta = (5 * m * impact_speed**2 / (4 * k_h)) ** 0.4
    omega_c = math.sqrt(1.5 * k_h * math.sqrt(delta) / m)
    return 2 * math.pi / omega_c / steps_per_period


def params_from_tree(tree: Mapping[str, Any], source: str | None = None,
                     origins: Mapping[str, str] | None = None) -> BhaParams:
    """Validate a nested ``{section: {name: value}}`` mapping into a :class:`BhaParams`.

    ``origins``: ``{dotted key: where it was set}`` (``--set``, a scenario), so that an error
    on an overridden key names where the value came from instead of the file.
    """
    origins = dict(origins or {})
    try:
        config = BhaConfig.model_validate(dict(tree))
    except ValidationError as exc:
        key, rule = explain_validation_error(exc.errors()[0], _unknown_bha_key)
        raise ConfigError(key, rule, _origin(key, origins, source)) from None
    flat = {
        f"{section}_{name}": value
        for section, sub in config.model_dump().items()
        for name, value in sub.items()
    }
    params = BhaParams(**flat)
    try:
        _check_physics(params, source)
    except ConfigError as exc:
        raise ConfigError(exc.key, exc.rule, _origin(exc.key, origins, source)) from None
    return params


def _origin(key: str, origins: Mapping[str, str], source: str | None) -> str | None:
    """Where the value of ``key`` (or of one of the keys it names, ``a, b``) came from."""
    for part in (k.strip() for k in key.split(",")):
        if part in origins:
            return origins[part]
    return source


def load_params(
    path: str | Path | None = None,
    medium: str = "air",
    overrides: Mapping[str, Any] | None = None,
    override_source: str = "--set",
) -> BhaParams:
    """Load, validate and freeze a BHA configuration.

    Parameters
    ----------
    path
        YAML file with the sections of ``configs/bha.yaml``; ``None``: Table 1 and Table 2 (air),
        the schema's defaults. A key the file leaves out takes its Table 1/2 value.
    medium
        ``"air"`` (the file as it is) or ``"mud"`` (fluid.density 1500 kg/m^3 and
        contact.friction_coefficient 0.1, paper section 3.1.2), applied after the file.
    overrides
        ``{dotted key: value}`` applied last, e.g. ``{"operation.rpm": 50}``.
    override_source
        Where the overrides come from, named in their errors (default ``--set``).

    Raises
    ------
    ConfigError
        Naming the file (or ``--set``/``--medium``), the key and the rule broken.
    """
    source = str(path) if path is not None else DEFAULT_SOURCE
    tree = read_yaml_mapping(path) if path is not None else {}
    tree = {k: (dict(v) if isinstance(v, dict) else v) for k, v in tree.items()}
    if medium not in MEDIUM_PRESETS:
        raise ConfigError(
            "medium", f"unknown medium '{medium}', expected one of {sorted(MEDIUM_PRESETS)}"
            + _suggest(str(medium), list(MEDIUM_PRESETS)), "--medium")
    for key, value in MEDIUM_PRESETS[medium].items():
        _set_dotted(tree, key, value, "--medium")
    for key, value in (overrides or {}).items():
        _set_dotted(tree, key, value, override_source)
    # an error on an overridden key names where the override came from, any other the file
    origins = {key: override_source for key in (overrides or {})}
    return params_from_tree(tree, source, origins)


def with_overrides(params: BhaParams, overrides: Mapping[str, Any], source: str = "overrides") -> BhaParams:
    """A new validated :class:`BhaParams` with some dotted keys changed; errors name ``source``."""
    tree: dict[str, dict[str, Any]] = {}
    for key, value in params.to_dict().items():
        section, name = key.split(".")
        tree.setdefault(section, {})[name] = value
    for key, value in overrides.items():
        _set_dotted(tree, key, value, source)
    return params_from_tree(tree, source)

