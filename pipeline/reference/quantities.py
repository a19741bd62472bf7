"""The registry of the per-realization quantities and the sub-window families: the columns of
``data/<study>/results/part-*.parquet`` that the kernel writes, each written down once.

What it is for: a quantity's name, stored unit, dtype kind, meaning and display are facts that the
vocabulary (symbols, labels, display units), the data dictionary (units and meanings, hence
``docs/data.md`` and the Parquet field metadata) and the results schema (dtype kinds) all need;
each of them derives its table from here. Pure data: nothing of the pipeline is imported. The
model floor does not import it either (a change of wording must never change the simulation's
code fingerprint), so ``pipeline.model.solver`` keeps its own column names and a test holds them
equal to these.

Units follow the data dictionary's convention: SI (m, s, N, m/s, rad/s), ``"1"`` a dimensionless
number (a share of time, a count of impacts), ``""`` a flag or a word. :func:`unit_word` is how the
vocabulary spells them in tables and axis labels (``-``, ``count``, ``bool``). Definitions follow
``docs/model.md`` section 7.
"""

from __future__ import annotations

from dataclasses import dataclass

#: dtype kinds of a results column (numpy's kind letters; a status is a pandas category).
KINDS = {"f": "float", "b": "boolean", "i": "integer", "category": "category of status words"}

#: Spellings of the vocabulary that are not stored units (:func:`unit_word` derives them).
_DISPLAY_SPELLINGS = ("-", "count", "bool")

MM = 1e3  # m -> mm
KN = 1e-3  # N -> kN


def in_mm(metres):
    """A length (m, scalar or array) in millimetres, as every table, sentence and axis shows it."""
    return metres * MM


def in_kN(newtons):
    """A force (N, scalar or array) in kilonewtons, as every table, sentence and axis shows it.
    Divides by 1000 rather than multiplying by :data:`KN`: 1e-3 is not a binary fraction, and
    ``w * 1e-3`` prints differently from ``w / 1e3`` for some weights (19,650 N: 19.65 against
    19.650000000000002)."""
    return newtons / 1e3


def _check_unit_and_kind(what: str, unit: str, kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"{what}: unknown dtype kind {kind!r}; known: {sorted(KINDS)}")
    if unit in _DISPLAY_SPELLINGS:
        raise ValueError(f"{what}: unit {unit!r} is a display spelling; store '1' (dimensionless) or '' (flag, word)")
    if kind in ("b", "category") and unit != "":
        raise ValueError(f"{what}: a {KINDS[kind]} has no unit, got {unit!r}")


@dataclass(frozen=True)
class Quantity:
    """A per-realization column of the results.

    ``unit`` is the stored (SI) unit, ``kind`` the dtype kind (:data:`KINDS`), ``meaning`` the
    sentence of the data dictionary; ``symbol`` (tables, axis labels), ``label`` (the long name),
    ``definition`` (the short formula of the report), ``display_unit`` and ``scale``
    (``display = stored * scale``), ``digits`` (significant digits) and ``decimals`` (fixed-point
    decimals in sentences) are how the vocabulary shows it.
    """

    name: str
    unit: str
    kind: str
    meaning: str
    symbol: str
    label: str
    definition: str
    display_unit: str = ""
    scale: float = 1.0
    digits: int = 3
    decimals: int = 2

    def __post_init__(self) -> None:
        _check_unit_and_kind(f"quantity {self.name}", self.unit, self.kind)


@dataclass(frozen=True)
class SubWindowFamily:
    """A family of sub-window columns ``swNN_<name>``: one column per sub-window NN of [0, T];
    ``meaning`` holds ``{k}`` for the sub-window's index."""

    name: str
    unit: str
    kind: str
    meaning: str

    def __post_init__(self) -> None:
        _check_unit_and_kind(f"sub-window family {self.name}", self.unit, self.kind)
        if "{k}" not in self.meaning:
            raise ValueError(f"sub-window family {self.name}: its meaning must name the sub-window as {{k}}")


def unit_word(unit: str, kind: str) -> str:
    """How the vocabulary spells a stored unit: ``bool`` for a flag, ``count`` for a dimensionless
    integer, ``-`` for another dimensionless number, any other unit as it is."""
    if kind == "b":
        return "bool"
    if unit == "1":
        return "count" if kind == "i" else "-"
    return unit


def checked(entries: tuple) -> tuple:
    """``entries`` as they are, refusing (ValueError) a name given twice."""
    names = [entry.name for entry in entries]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ValueError(f"registry: names given twice: {twice}")
    return entries


_AFTER = " over the analysis window [t_burn, T]"
_WINDOW = "the analysis window [t_burn, T]"

#: The per-realization quantities, in the order of the results' columns.
QUANTITIES: tuple[Quantity, ...] = checked((
    Quantity("r_max", "m", "f",
             "Largest radial displacement r = |(x, y)| of the collar centre over the states of [0, T].",
             "r_max", "maximum displacement", "max of r = |(x, y)| over the states of [0, T]", "mm", MM, decimals=1),
    Quantity("x_max", "m", "f", "Largest |x| over the states of [0, T].",
             "x_max", "maximum |x|", "max of |x| over the states of [0, T]", "mm", MM, decimals=1),
    Quantity("y_max", "m", "f", "Largest |y| over the states of [0, T].",
             "y_max", "maximum |y|", "max of |y| over the states of [0, T]", "mm", MM, decimals=1),
    Quantity("v_max", "m/s", "f", "Largest lateral speed |(vx, vy)| over the states of [0, T].",
             "v_max", "maximum lateral speed", "max of |(vx, vy)| over the states of [0, T]", decimals=3),
    Quantity("contacted", "", "b", "Whether some state of [0, T] touches the wall (r > c_0).",
             "contacted", "wall contact", "some state of [0, T] has r > c_0"),
    Quantity("contact_time_fraction", "1", "f",
             "Share of [0, T] in contact with the wall (r > c_0): with adaptive steps the summed length of the steps "
             "that start in contact over T, with fixed steps the states in contact over all N + 1 states "
             "(docs/model.md section 7).",
             "contact time fraction", "share of time on the wall", "time with r > c_0 / T (fixed steps: states)"),
    Quantity("impact_count", "1", "i", "Contact onsets over [0, T]: states in contact whose previous state was not.",
             "impacts", "number of impacts", "onsets of r > c_0 (a contact state after one that is not)"),
    Quantity("first_contact_time", "s", "f", "Time of the first state in contact; NaN if the collar never touches.",
             "t_contact", "time of first contact", "time of the first state with r > c_0 (NaN: never)"),
    Quantity("peak_contact_force", "N", "f",
             "Largest Hertz normal force k_h (r - c_0)^1.5 over [0, T]; 0 without contact.",
             "F_peak", "peak contact force", "max Hertz normal force k_h (r - c_0)^1.5, eq. (22)", "kN", KN),
    Quantity("r_max_after_burn_in", "m", "f", f"Largest radial displacement r over the states of {_WINDOW}.",
             "r_max (after burn-in)", "maximum displacement after burn-in", "max of r" + _AFTER, "mm", MM),
    Quantity("contacted_after_burn_in", "", "b", f"Whether some state of {_WINDOW} touches the wall.",
             "contacted (after burn-in)", "wall contact after burn-in", "some state" + _AFTER + " has r > c_0"),
    Quantity("contact_time_fraction_after_burn_in", "1", "f",
             f"Share of {_WINDOW} in contact: with adaptive steps the summed length of the window's steps that "
             "start in contact over T - t_burn, with fixed steps the window's states in contact over its states.",
             "contact time fraction (after burn-in)", "share of time on the wall after burn-in",
             "time with r > c_0 / (T - t_burn)" + _AFTER + " (fixed steps: states)"),
    Quantity("impact_count_after_burn_in", "1", "i",
             f"Contact onsets in {_WINDOW} (a contact under way at t_burn is not one).",
             "impacts (after burn-in)", "number of impacts after burn-in", "onsets of r > c_0" + _AFTER),
    Quantity("first_contact_time_after_burn_in", "s", "f",
             f"Time of the first state of {_WINDOW} in contact; NaN if none.",
             "t_contact (after burn-in)", "first contact after burn-in",
             "time of the first state with r > c_0" + _AFTER + " (NaN: none)"),
    Quantity("peak_contact_force_after_burn_in", "N", "f", f"Largest Hertz normal force over the states of {_WINDOW}.",
             "F_peak (after burn-in)", "peak contact force after burn-in", "max Hertz normal force" + _AFTER, "kN", KN),
    Quantity("mean_whirl_speed", "rad/s", "f",
             f"Unwrapped change of the whirl angle theta across {_WINDOW}, divided by its length (< 0: backward); "
             "NaN for a failed member.",
             "mean whirl speed", "mean whirl speed",
             "unwrapped change of the whirl angle theta" + _AFTER + " / its length (< 0: backward)"),
    Quantity("backward_whirl", "", "b",
             "Whether mean_whirl_speed < 0 (the paper's slope criterion); false for a failed member.",
             "backward whirl", "backward whirl", "mean_whirl_speed < 0 (the paper's slope criterion)"),
    Quantity("rolling", "", "b",
             "On the wall at least 90 % of the analysis window and whirling within 5 % of -Omega R_o / c_0.",
             "rolling", "rolling backward whirl",
             "on the wall >= 90 % of the window and whirling within 5 % of -Omega R_o / c_0"),
    Quantity("status", "", "category",
             "How the member's integration ended: ok, non_finite (the state diverged) or penetration (deeper than "
             "simulation.max_penetration into the wall).",
             "status", "status", "ok, non_finite or penetration (docs/model.md section 7)"),
    Quantity("failure_time", "s", "f", "Time of the state at which a failed member failed; NaN for an ok member.",
             "t_failure", "failure time", "time of the state at which a failed member failed"),
    Quantity("contact_whirl_speed", "rad/s", "f",
             "Whirl rate d theta/dt averaged over the analysis window's time in contact; NaN without contact and "
             "for a failed member.",
             "contact whirl speed", "whirl speed in contact",
             "mean of d theta/dt over the time in contact" + _AFTER + " (NaN: no contact)"),
    Quantity("sustained_backward_whirl_time", "s", "f",
             "Start of the first backward-whirling run (d theta/dt < 0) that touched the wall and lasted 2 s; NaN if "
             "none by T.",
             "t_sustained", "onset of sustained backward whirl",
             "start of the first run with d theta/dt < 0 that touched the wall and lasted 2 s (NaN: none by T)"),
    Quantity("retired_time", "s", "f",
             "Time the member stopped at its first onset after the burn-in (a rate member: an envelope point with "
             "rates_only stops at its first contact, a case's rate member at its first sustained backward whirl; its "
             "onsets and time at risk are complete; r_max, the shares, the peak forces and the whirl speeds are NaN, "
             "its counts and flags cover [0, retired_time], and its sub-windows after this time were not observed); "
             "NaN for a member that ran to T or failed.",
             "t_retired", "time the member retired",
             "stop at the first onset after the burn-in (rates_only); NaN: ran to T"),
    Quantity("horizon", "s", "f",
             "The horizon T the member was integrated to: simulation.t_end, or for a rate member (an envelope point, "
             "a case's rate member) the horizon its rate needed to settle (simulation.rate_horizon doubled up to "
             "simulation.max_rate_horizon); its sub-windows after T were not observed.",
             "T", "horizon", "the time the member was integrated to"),
))

def sobol_quantities(names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` checked as quantities a Sobol analysis can take: registry quantities whose replicate
    mean is a number (float, integer or boolean columns; not the status)."""
    kinds = {q.name: q.kind for q in QUANTITIES}
    wrong = [name for name in names if kinds.get(name) not in ("f", "i", "b")]
    if wrong:
        raise ValueError(f"Sobol quantities must be numeric or boolean results columns: {wrong}")
    return names


#: Quantities the Sobol analysis can be asked for (``analysis.sobol_quantities``: replicate means of
#: these columns). The times and the whirl rate in contact are left out: NaN for every member
#: that never touches, they have no replicate mean over a design that mostly stays off the wall.
SOBOL_QUANTITIES = sobol_quantities((
    "r_max", "x_max", "y_max", "v_max", "contact_time_fraction", "contact_time_fraction_after_burn_in",
    "mean_whirl_speed", "contacted", "contacted_after_burn_in", "backward_whirl", "rolling",
    "impact_count", "peak_contact_force",
))


#: The sub-window families, in the order of their columns within one sub-window.
SUB_WINDOW_FAMILIES: tuple[SubWindowFamily, ...] = checked((
    SubWindowFamily("contact_share", "1", "f", "Share of the time of sub-window {k} on the wall (r > c_0)."),
    SubWindowFamily("impacts", "1", "i", "Contact onsets in sub-window {k}."),
    SubWindowFamily("first_contact_time", "s", "f",
                    "Time, from t = 0, of the first state in contact in sub-window {k}; NaN if none."),
    SubWindowFamily("backward_whirl_share", "1", "f",
                    "Share of the time of sub-window {k} in sustained backward whirl."),
    SubWindowFamily("first_backward_whirl_time", "s", "f",
                    "Time, from t = 0, of the first state in sustained backward whirl in sub-window {k}; NaN if none."),
))
