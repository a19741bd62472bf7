"""The project's words: every quantity, event, parameter, status and verdict, defined once.

Every table, figure and message takes its names, definitions, units and labels from here, so
that one word means one thing everywhere and a reader can look any word of a report up in one
place. Data stay in SI (and in the unit a BHA key names: rpm, Hz, degrees); ``scale`` turns a
stored value into its displayed unit. The definitions are those of ``docs/model.md``,
section 7 (per-realization quantities) and section 8 (ensemble statistics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from . import quantities
from .quantities import KN, MM


class Status(str, Enum):
    """How a member's integration ended (``docs/model.md#7-per-realization-quantities``)."""

    OK = "ok"  # integrated to T
    NON_FINITE = "non_finite"  # the state became NaN or infinite
    PENETRATION = "penetration"  # deeper than simulation.max_penetration into the wall

    def __str__(self) -> str:
        return self.value


#: The statuses of failed members, in the order the failure table reports them.
FAILURE_STATUSES: tuple[Status, ...] = (Status.NON_FINITE, Status.PENETRATION)

#: What each failure status means, for tables and messages.
STATUS_MEANINGS: dict[Status, str] = {
    Status.OK: "integrated to the horizon T",
    Status.NON_FINITE: "the state diverged (NaN or infinite)",
    Status.PENETRATION: "went deeper than simulation.max_penetration into the wall (counted as a contact)",
}


class Verdict(str, Enum):
    """How a claim of the paper fares against the Monte Carlo numbers."""

    AGREES = "agrees"
    DISAGREES = "disagrees"
    INCONCLUSIVE = "inconclusive"
    NOT_TESTABLE = "not testable"

    def __str__(self) -> str:
        return self.value


VERDICTS: tuple[str, ...] = tuple(v.value for v in Verdict)


# ------------------------------------------------------------------------------------------
# Per-realization quantities
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Quantity:
    """A per-realization column of the results, as it is shown.

    ``unit`` is the stored unit as the vocabulary spells it (``-`` for a share, ``count``,
    ``bool``: :func:`pipeline.reference.quantities.unit_word`), ``display_unit`` and ``scale``
    how it is shown (``display = stored * scale``), ``symbol`` the short name in tables and axis
    labels, ``label`` the long name, ``digits`` the significant digits shown. The results'
    quantities are derived from :mod:`pipeline.reference.quantities`.
    """

    name: str
    symbol: str
    label: str
    definition: str
    unit: str
    display_unit: str = ""
    scale: float = 1.0
    digits: int = 3
    decimals: int = 2  # fixed-point decimals of a value in display units, in sentences

    @property
    def shown_unit(self) -> str:
        return self.display_unit or self.unit

    def axis_label(self) -> str:
        """``maximum displacement r_max (mm)``; a symbol that is a phrase is not repeated."""
        name = self.label if " " in self.symbol or self.symbol == self.label else f"{self.label} {self.symbol}"
        unit = self.shown_unit
        return f"{name} ({unit})" if unit and unit not in ("-", "bool", "count") else name

    def format(self, value, digits: int | None = None) -> str:
        """A stored value in its display unit: ``37.2 mm``; a dash when missing."""
        try:
            shown = float(value) * self.scale
        except (TypeError, ValueError):
            return DASH
        if not math.isfinite(shown):
            return DASH
        text = f"{shown:.{digits or self.digits}g}"
        unit = self.shown_unit
        return f"{text} {unit}" if unit and unit != "-" else text


DASH = "\u2013"  # shown for a missing value


def _probability_digits(low: float, high: float) -> int:
    """Decimals that resolve an interval of this width: 2 for 0.1-wide, 3 for 0.01-wide, ..."""
    width = high - low
    if not (math.isfinite(width) and width > 0):
        return 2
    return int(min(4, max(2, math.ceil(-math.log10(width)) + 1)))


def _missing(value) -> bool:
    try:
        return value is None or not math.isfinite(float(value))
    except (TypeError, ValueError):
        return True


def format_probability(estimate, ci_low, ci_high) -> str:
    """``0.14 [0.09, 0.21]``: an estimate and its interval, with as many decimals (2 to 4) as the
    interval's width needs; a dash when the estimate is missing."""
    if _missing(estimate):
        return DASH
    if _missing(ci_low) or _missing(ci_high):
        return f"{float(estimate):.2f}"
    digits = _probability_digits(float(ci_low), float(ci_high))
    return f"{float(estimate):.{digits}f} [{float(ci_low):.{digits}f}, {float(ci_high):.{digits}f}]"


RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


def _shown(entry: quantities.Quantity) -> Quantity:
    """The vocabulary's view of a registry entry: its unit spelled for tables and labels."""
    return Quantity(entry.name, entry.symbol, entry.label, entry.definition,
                    quantities.unit_word(entry.unit, entry.kind), entry.display_unit, entry.scale, entry.digits,
                    entry.decimals)


#: The per-realization quantities (:mod:`pipeline.reference.quantities`), in results order.
QUANTITIES: dict[str, Quantity] = {entry.name: _shown(entry) for entry in quantities.QUANTITIES}

#: Derived summary columns of the reproduction tables that are not per-realization quantities.
SUMMARY_QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    Quantity("backward_whirl_speed", "backward whirl speed in contact", "backward whirl speed in contact",
             "mean_whirl_speed of the members with backward whirl and contact after burn-in", "rad/s"),
)}


def quantity(name: str) -> Quantity:
    """The quantity ``name`` (a result column or a summary column); KeyError names the known ones."""
    for table in (QUANTITIES, SUMMARY_QUANTITIES):
        if name in table:
            return table[name]
    raise KeyError(f"unknown quantity {name!r}; known: {sorted(QUANTITIES) + sorted(SUMMARY_QUANTITIES)}")


# ------------------------------------------------------------------------------------------
# Events (yes/no outcomes of a realization whose probability the analysis estimates)
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Event:
    """An event: a member has it when every one of ``columns`` is true.

    ``decided_by_penetration``: a member that failed by penetrating the wall is a contact in
    every window that holds its failing state, so a contact event counts it (the kernel folds
    the failing state into the contact flags).
    """

    name: str
    short: str  # P(...)
    label: str  # the long description in tables
    columns: tuple[str, ...]
    decided_by_penetration: bool = False


EVENTS: dict[str, Event] = {e.name: e for e in (
    Event("contact", "P(contact, [0, T])", "contact over [0, T] (includes the start-up transient)",
          ("contacted",), decided_by_penetration=True),
    Event("contact_after_burn_in", "P(contact after burn-in)", "contact after burn-in, over [t_burn, T]",
          ("contacted_after_burn_in",), decided_by_penetration=True),
    Event("backward_whirl", "P(backward whirl)", "backward whirl (all members)", ("backward_whirl",)),
    Event("backward_whirl_in_contact", "P(backward whirl in contact)", "backward whirl in wall contact",
          ("backward_whirl", "contacted_after_burn_in")),
    Event("rolling", "P(rolling)", "rolling backward whirl on the wall", ("rolling",)),
)}

#: The two events every headline speaks about: steady contact, and the backward whirl that
#: matters for drilling (on the wall).
HEADLINE_EVENTS: tuple[str, ...] = ("contact_after_burn_in", "backward_whirl_in_contact")

#: The onsets whose rates per hour are measured, in words: the kernel records, per sub-window, the
#: first state of each (``swNN_first_contact_time``, ``swNN_first_backward_whirl_time``).
ONSET_EVENTS: dict[str, str] = {
    "contact": "wall contact (r > c_0)",
    "backward_whirl": "sustained backward whirl (a backward run of 2 s that touched the wall)",
}


# ------------------------------------------------------------------------------------------
# BHA parameters (the dotted keys of configs/bha.yaml)
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Parameter:
    """A BHA key as it is shown: ``unit`` is the key's own (SI, or rpm/Hz/degree where the key
    names it), ``display_unit`` and ``scale`` how a value is shown."""

    key: str
    symbol: str
    label: str
    unit: str
    display_unit: str = ""
    scale: float = 1.0
    point_symbol: str | None = None  # the symbol that names a point ("f = 1 Hz"); "" for none ("45 rpm")

    @property
    def shown_unit(self) -> str:
        return self.display_unit or self.unit

    def point(self, value) -> str:
        """A point of a study along this key: ``f = 1 Hz``, ``D_s = 306 mm``, ``45 rpm``."""
        symbol = self.symbol if self.point_symbol is None else self.point_symbol
        return f"{symbol} = {self.format(value)}" if symbol else self.format(value)

    def axis_label(self) -> str:
        unit = self.shown_unit
        return f"{self.label} ({unit})" if unit and unit != "-" else self.label

    def format(self, value) -> str:
        """A value in the display unit without trailing zeros: ``308 mm``, ``20 kN``."""
        try:
            shown = float(value) * self.scale
        except (TypeError, ValueError):
            return str(value)
        if not math.isfinite(shown):
            return DASH
        unit = self.shown_unit
        text = f"{shown:.4g}"
        return f"{text} {unit}" if unit and unit != "-" else text


PARAMETERS: dict[str, Parameter] = {p.key: p for p in (
    Parameter("collar.youngs_modulus", "E", "Young's modulus E", "Pa", "GPa", 1e-9),
    Parameter("collar.density", "rho_a", "collar density rho_a", "kg/m^3"),
    Parameter("collar.length", "L", "collar length L", "m"),
    Parameter("collar.outer_diameter", "D_o", "collar outer diameter D_o", "m", "mm", MM),
    Parameter("collar.inner_diameter", "D_i", "collar inner diameter D_i", "m", "mm", MM),
    Parameter("collar.eccentricity", "e", "eccentricity e", "m", "mm", MM),
    Parameter("stabilizer.diameter", "D_s", "stabilizer diameter D_s", "m", "mm", MM),
    Parameter("borehole.diameter", "D_h", "borehole diameter D_h", "m", "mm", MM),
    Parameter("operation.weight_on_bit", "WOB", "weight on bit", "N", "kN", KN),
    Parameter("operation.rpm", "Omega", "rotation speed", "rpm", point_symbol=""),
    Parameter("fluid.density", "rho_c", "fluid density rho_c", "kg/m^3"),
    Parameter("fluid.drag_coefficient", "C_d", "drag coefficient C_d", "-"),
    Parameter("contact.hertz_coefficient", "k_h", "Hertz coefficient k_h", "N/m^1.5"),
    Parameter("contact.friction_coefficient", "mu_h", "friction coefficient mu_h", "-"),
    Parameter("contact.friction_angle_deg", "beta", "stabilizer friction angle beta", "degree"),
    Parameter("excitation.collision_frequency", "f", "collision frequency f", "Hz"),
    Parameter("simulation.dt", "dt", "time step dt", "s"),
)}


def parameter(key) -> Parameter:
    """The display of a BHA key; an unknown key is shown as it is, without unit."""
    if key is None or (isinstance(key, float) and math.isnan(key)):
        return Parameter("", "", "parameter", "")
    return PARAMETERS.get(str(key), Parameter(str(key), str(key), str(key), ""))


# ------------------------------------------------------------------------------------------
# Restoring laws and media
# ------------------------------------------------------------------------------------------
LAW_LABELS: dict[str, str] = {"bending": "bending law (k = K_b)", "paper": "paper law (eq. 13)"}
MEDIUM_LABELS: dict[str, str] = {"air": "air", "mud": "mud"}


def law_label(law: str) -> str:
    return LAW_LABELS.get(str(law), str(law))


def column_display(name: str) -> tuple[str, str, float]:
    """(label, display unit, scale) of a summary column: ``p_<event>`` or an event name is a
    probability (no unit), ``<quantity>_qNN`` the NN % quantile of a quantity (``_q50``: the
    median) in the quantity's display unit; an unknown name is shown as it is."""
    import re

    event = name[2:] if name.startswith("p_") else name
    if event in EVENTS:
        return EVENTS[event].short, "", 1.0
    match = re.fullmatch(r"(.+?)_q(\d{2})", name)
    base, level = (match.group(1), int(match.group(2))) if match else (name, None)
    prefix = "median" if level == 50 else (f"{level} % quantile" if level is not None else "")
    try:
        q = quantity(base)
    except KeyError:
        return (f"{prefix} {base}".strip(), "", 1.0)
    unit = q.shown_unit if q.shown_unit not in ("-", "bool", "count") else ""
    return (f"{prefix} {q.symbol}".strip(), unit, q.scale)
