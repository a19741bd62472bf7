"""The paper, in one place: its citation, its studies, its numbers and the claims it makes.

Pan Fang, Kang Yang, Gao Li, Qunfang Feng, Shujie Ding, "Vibration-collision mechanism of
dual-stabilizer bottom hole assembly system in vertical wellbore trajectory", Extrica (JVE
International), published 13 March 2023, https://www.extrica.com/article/22813 (see
``docs/paper.md``).

A study names the part of the paper a sweep or grid reproduces with its ``role`` (for example
``role: rpm_critical`` on the rotation-speed sweep of Fig. 10); the claims and the report find
their data by role, never by the name a study file gives a group. Each claim is data: where the
paper makes it, its words, and a *test* (one of the small dataclasses below) that
:mod:`pipeline.analysis.reproduction.claims` evaluates against the Monte Carlo numbers. Nothing here
computes anything.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

CITATION = ("Pan Fang, Kang Yang, Gao Li, Qunfang Feng, Shujie Ding, \"Vibration-collision mechanism of "
            "dual-stabilizer bottom hole assembly system in vertical wellbore trajectory\", Extrica (JVE "
            "International), 13 March 2023, https://www.extrica.com/article/22813")


class Role(str, Enum):
    """The part of the paper a sweep or grid of a study reproduces."""

    COLLISION_FREQUENCY = "collision_frequency"  # section 3.1, Figs. 4-5
    STABILIZER_DIAMETER = "stabilizer_diameter"  # section 3.2, Fig. 6
    ROTATION_SPEED = "rotation_speed"  # section 3.3, Fig. 7
    WEIGHT_ON_BIT = "weight_on_bit"  # section 3.4, Fig. 8
    COLLAR_LENGTH = "collar_length"  # section 3.5, Fig. 9
    RPM_CRITICAL = "rpm_critical"  # section 4.1, Fig. 10
    LENGTH_CRITICAL = "length_critical"  # section 4.2, Fig. 11
    REGIME_MAP = "regime_map"  # rpm x weight on bit grid (the project's, for the operating envelope)
    TIME_STEP_AUDIT = "time_step_audit"  # the study's audit section (set by the schema, not by a sweep)

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class RoleSpec:
    """What a role needs and how the report presents it.

    ``parameters``: the swept BHA key (two for a grid), checked by the study schema.
    ``kind``: ``study`` (a discrete study of sections 3.1-3.5), ``sweep`` (a curve of section 4),
    ``grid`` or ``audit``. ``finding``: what the paper reports there, in the project's words.
    """

    role: Role
    parameters: tuple[str, ...]
    kind: str
    heading: str
    finding: str = ""


ROLES: dict[Role, RoleSpec] = {spec.role: spec for spec in (
    RoleSpec(Role.COLLISION_FREQUENCY, ("excitation.collision_frequency",), "study",
             "Collision frequency, air and mud (Figs. 4-5)",
             "The paper (one trajectory per case) finds wall contact and a late backward whirl in air at 0.2, 1 "
             "and 5 Hz, the displacement growing with f, and in mud no wall contact, forward whirl and a lateral "
             "speed below 0.2 m/s."),
    RoleSpec(Role.STABILIZER_DIAMETER, ("stabilizer.diameter",), "study", "Stabilizer diameter (Fig. 6)",
             "The paper finds the collar on the wall at 306 and 307 mm and inside the clearance at 309 and 310 "
             "mm: the larger the stabilizer, the smaller the lateral vibration."),
    RoleSpec(Role.ROTATION_SPEED, ("operation.rpm",), "study", "Rotation speed (Fig. 7)",
             "The paper finds no contact at 35 rpm, rare collisions at 40 rpm, growing displacement at 45 rpm "
             "and permanent contact at 50 rpm: increasing the rotation speed promotes the lateral vibration."),
    RoleSpec(Role.WEIGHT_ON_BIT, ("operation.weight_on_bit",), "study", "Weight on bit (Fig. 8)",
             "The paper finds the orbit inside the clearance at 10 kN, several collisions at 15 kN and the "
             "displacement growing with the weight on bit up to contact at 20 and 25 kN."),
    RoleSpec(Role.COLLAR_LENGTH, ("collar.length",), "study", "Collar length (Fig. 9)",
             "The paper finds a circular orbit inside the clearance at 12 and 16.5 m, a chaotic orbit growing "
             "to the wall at 21 m and permanent contact at 25.5 m: the longer the collar, the larger the "
             "displacement."),
    RoleSpec(Role.RPM_CRITICAL, ("operation.rpm",), "sweep", "rotation speed (Fig. 10)",
             "The paper reads three regions off Fig. 10: the air displacement reaches the clearance at 50.5 rpm "
             "and stays there; the boundary between regions II and III is 67.5 rpm; in mud the displacement "
             "stays far below the clearance at 50.5 rpm."),
    RoleSpec(Role.LENGTH_CRITICAL, ("collar.length",), "sweep", "collar length (Fig. 11)",
             "The paper reads three regions off Fig. 11: the air displacement reaches c\u2080 = 41.3 mm at "
             "22.2 m; the boundary between regions II and III is 23.3 m; in mud it is 24 mm at 22.2 m."),
    RoleSpec(Role.REGIME_MAP, ("operation.rpm", "operation.weight_on_bit"), "grid",
             "Regime map and operating envelope"),
    RoleSpec(Role.TIME_STEP_AUDIT, ("simulation.dt",), "audit", "Time-step audit"),
)}

#: The paper's operating point (Table 2): rotation speed (rpm) and weight on bit (N).
OPERATING_POINT = (45.0, 20000.0)

#: The paper's critical values (section 4, Figs. 10-11): (role, medium) -> value in the swept
#: key's unit (rpm for the rotation speed, m for the collar length).
CRITICAL_VALUES: dict[tuple[Role, str], float] = {
    (Role.RPM_CRITICAL, "air"): 50.5,
    (Role.RPM_CRITICAL, "mud"): 67.5,
    (Role.LENGTH_CRITICAL, "air"): 22.2,
    (Role.LENGTH_CRITICAL, "mud"): 23.3,
}

#: "the backward whirling speed is maintained around 13 rad/s" (section 3.1.1): negative, since
#: theta_dot < 0 is backward (docs/model.md section 1); the claim allows 10 %.
BACKWARD_WHIRL_SPEED = -13.0
BACKWARD_WHIRL_TOLERANCE = 0.10

#: "the lateral velocity is no more than 0.2 m/s" in mud (section 3.1.2), m/s.
MUD_SPEED_BOUND = 0.2

#: A single trajectory of the paper "contacts" when P(contact after burn-in) > this, "does not"
#: when it is below: the Monte Carlo reading of a yes/no statement about one trajectory.
CONTACT_LEVEL = 0.5

#: The level whose crossing along a sweep stands for the paper's critical values.
CROSSING_LEVEL = 0.5


# ------------------------------------------------------------------------------------------
# The tests a claim can ask for (evaluated by pipeline.analysis.reproduction.claims). They are declarations
# of the same shape on purpose: each names the role it reads and the numbers of its question.
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MediaComparison:
    """``quantity`` (an event or a median quantity) is larger in air than in mud at every point
    of the collision-frequency study."""

    quantity: str
    role: Role = Role.COLLISION_FREQUENCY


@dataclass(frozen=True)
class ValueComparison:
    """``quantity`` at the point ``larger`` exceeds that at ``smaller`` (same role and medium)."""

    role: Role
    medium: str
    quantity: str
    larger: float
    smaller: float


@dataclass(frozen=True)
class ContactPattern:
    """P(contact after burn-in) above :data:`CONTACT_LEVEL` at the ``contact`` points and below it
    at the ``no_contact`` points."""

    role: Role
    contact: tuple[float, ...]
    no_contact: tuple[float, ...]
    medium: str = "air"


@dataclass(frozen=True)
class Trend:
    """The median ``quantity`` rises (``increasing``) or falls along the role's points."""

    role: Role
    increasing: bool
    quantity: str = "r_max"
    medium: str = "air"


@dataclass(frozen=True)
class CriticalValue:
    """The paper's critical value lies within the crossing's interval."""

    role: Role
    medium: str


@dataclass(frozen=True)
class CrossingOrder:
    """The mud crossing lies above the air crossing."""

    role: Role


@dataclass(frozen=True)
class BackwardWhirlSpeed:
    """The median backward whirl speed in contact lies within the tolerance of the paper's."""

    role: Role = Role.COLLISION_FREQUENCY
    speed: float = BACKWARD_WHIRL_SPEED
    tolerance: float = BACKWARD_WHIRL_TOLERANCE


@dataclass(frozen=True)
class LevelInMud:
    """P(event) in mud lies below (``above=False``) or above the contact level at every point."""

    event: str
    above: bool
    paper_says: str
    role: Role = Role.COLLISION_FREQUENCY


@dataclass(frozen=True)
class SpeedBound:
    """The lateral speed in mud stays below the paper's bound."""

    bound: float = MUD_SPEED_BOUND
    role: Role = Role.COLLISION_FREQUENCY


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: where it is made, its words, and its test."""

    claim_id: str
    section: str
    statement: str
    test: object


CF = Role.COLLISION_FREQUENCY
CLAIMS: tuple[Claim, ...] = (
    Claim("air_mud_contact", "3.1.2; 5 (1)",
          "\"the collision between drill collar and sidewall will be happened in air drilling\"; \"the collision "
          "between drill collar and sidewall is more likely to occur\" [in air than in mud]",
          MediaComparison("contact_after_burn_in")),
    Claim("air_mud_displacement", "3.1.2; 5 (1), Figs. 4-5",
          "\"lateral displacement and velocity in air drilling are greater than that in mud drilling\" "
          "(displacement, per collision frequency)", MediaComparison("r_max")),
    Claim("air_mud_velocity", "3.1.2, Figs. 4-5",
          "\"The lateral velocity of drill collar in the mud drilling is much smaller than air drilling process\"",
          MediaComparison("v_max")),
    Claim("frequency_displacement_air", "3.1.1, Fig. 4(a); 5 (2)",
          "\"With the increase of collision frequency ... the lateral displacement of drill collar is more severe\" "
          "(air, f = 5 Hz vs 0.2 Hz)", ValueComparison(CF, "air", "r_max", 5.0, 0.2)),
    Claim("frequency_velocity_air", "3.1.1, Fig. 4(b)-(c)",
          "\"in the case of low frequency collision, the maximum lateral velocity is decreased comparing with "
          "frequent frequency collision\" (air, f = 5 Hz vs 0.2 Hz)", ValueComparison(CF, "air", "v_max", 5.0, 0.2)),
    Claim("frequency_displacement_mud", "3.1.2, Fig. 5(a)",
          "\"the lateral displacement of drill collar is increased with the increase of collision frequency\" "
          "(mud, f = 5 Hz vs 0.2 Hz)", ValueComparison(CF, "mud", "r_max", 5.0, 0.2)),
    Claim("frequency_velocity_mud", "3.1.2, Fig. 5(b)-(c)",
          "\"the velocities in two directions are both increased with the collision frequency\" (mud, f = 5 Hz vs "
          "0.2 Hz)", ValueComparison(CF, "mud", "v_max", 5.0, 0.2)),
    Claim("low_frequency_backward_whirl", "3.1.1, Fig. 4(d)",
          "\"the lower collision frequency is more likely to induce the backward whirling of drill collar\" "
          "(air, f = 0.2 Hz vs 5 Hz)", ValueComparison(CF, "air", "backward_whirl_in_contact", 0.2, 5.0)),
    Claim("backward_whirl_speed", "3.1.1, Fig. 4(d); 5 (1)",
          "\"the backward whirling speed is maintained around 13 rad/s, which is three times of the rotation speed "
          "of BHA\" (theta_dot < 0 is backward: -13 rad/s, within 10 %)", BackwardWhirlSpeed()),
    Claim("air_mud_backward_whirl", "3.1.2",
          "\"the backward whirling of drill collar is more likely to occur in air drilling process\"",
          MediaComparison("backward_whirl_in_contact")),
    Claim("mud_forward_whirl", "3.1.2, Fig. 5(d)",
          "\"the average whirling speed is always positive, i.e., the drill collar is always forward whirling\" "
          "[in mud]", LevelInMud("backward_whirl", above=False, paper_says="forward")),
    Claim("mud_no_contact", "3.1.2, Fig. 5(a)",
          "\"the maximum lateral displacement is less than the clearance between drill collar and sidewall ... the "
          "contact between drill collar and sidewall is disappeared\" [in mud]",
          LevelInMud("contact_after_burn_in", above=False, paper_says="no contact")),
    Claim("mud_speed_bound", "3.1.2, Fig. 5(b)-(c)", "\"the lateral velocity is no more than 0.2 m/s\" [in mud]",
          SpeedBound()),
    Claim("stabilizer_contact", "3.2, Fig. 6",
          "306 mm: \"drill collar always contacts the sidewall\"; 307 mm: \"the collision between drill collar and "
          "sidewall is occurred\"; 309 mm: \"the displacements ... are always less than the clearance\"; 310 mm: "
          "trajectory \"mainly concentrated in near the center of borehole\"",
          ContactPattern(Role.STABILIZER_DIAMETER, contact=(0.306, 0.307), no_contact=(0.309, 0.310))),
    Claim("stabilizer_trend", "3.2; 5 (3)",
          "\"the larger the diameter of stabilizer, the smaller the lateral vibration of drill collar\"",
          Trend(Role.STABILIZER_DIAMETER, increasing=False)),
    Claim("rpm_contact", "3.3, Fig. 7",
          "35 r/min: \"the drill collar is not contact with the sidewall\"; 50 r/min: \"the drill collar is always in "
          "contact with sidewall\"", ContactPattern(Role.ROTATION_SPEED, contact=(50.0,), no_contact=(35.0,))),
    Claim("rpm_trend", "3.3; 5 (3)", "\"increasing rotation speed can promote the lateral vibration of drill collar\"",
          Trend(Role.ROTATION_SPEED, increasing=True)),
    Claim("wob_contact", "3.4, Fig. 8",
          "10 kN: \"there is no collision between drill collar and sidewall\"; 25 kN: \"the drill collar is always in "
          "contact with sidewall\"", ContactPattern(Role.WEIGHT_ON_BIT, contact=(25000.0,), no_contact=(10000.0,))),
    Claim("wob_trend", "3.4; 5 (3)", "\"with the rising of WOB, the lateral displacement of drill collar is increased\"",
          Trend(Role.WEIGHT_ON_BIT, increasing=True)),
    Claim("length_contact", "3.5, Fig. 9",
          "12 and 16.5 m: the trajectory \"is always limited in the red circle\"; 25.5 m: \"drill collar is rotated "
          "and contacted with the sidewall all the time\"",
          ContactPattern(Role.COLLAR_LENGTH, contact=(25.5,), no_contact=(12.0, 16.5))),
    Claim("length_trend", "3.5; 5 (3)", "\"the longer the length of drill collar, the greater the lateral displacement\"",
          Trend(Role.COLLAR_LENGTH, increasing=True)),
    Claim("rpm_critical_air", "4.1, Fig. 10",
          "\"When the rotation speed is arrived in 50.5 r/min, the maximum lateral displacement in air drilling is "
          "approached to the value of clearance\" (read: P(contact after burn-in) crosses 0.5 at 50.5 rpm)",
          CriticalValue(Role.RPM_CRITICAL, "air")),
    Claim("rpm_critical_mud", "4.1, Fig. 10",
          "\"The critical rotation speed between II and III regions is 67.5 r/min\" (compared with the mud crossing)",
          CriticalValue(Role.RPM_CRITICAL, "mud")),
    Claim("rpm_mud_above_air", "4.1, Fig. 10",
          "\"the rotation speed of BHA making drill collar contacted with sidewall in mud drilling is larger than air "
          "drilling\"", CrossingOrder(Role.RPM_CRITICAL)),
    Claim("length_critical_air", "4.2, Fig. 11",
          "\"When the length of drill collar is arrived in 22.2 m, the maximum lateral displacement is increased to "
          "0.0413 m in air drilling, in this situation, the drill collar is in contact with sidewall\"",
          CriticalValue(Role.LENGTH_CRITICAL, "air")),
    Claim("length_critical_mud", "4.2, Fig. 11",
          "\"The critical length of drill collar between II and III regions is 23.3 m\" (compared with the mud "
          "crossing)", CriticalValue(Role.LENGTH_CRITICAL, "mud")),
    Claim("length_mud_above_air", "4.2, Fig. 11",
          "\"the length of drill collar making drill collar arrived in the maximum lateral displacement in air "
          "drilling is shorter than mud drilling\"", CrossingOrder(Role.LENGTH_CRITICAL)),
)

#: One sentence that every reproduction section of the report carries.
MONTE_CARLO_NOTE = (
    "Every probability here is a Monte Carlo estimate over random collision sequences (the stabilizer "
    "contact phase angle redrawn at random every 1/f s, eq. 36) with its 95 % Wilson interval, and every "
    "displacement a quantile over those realizations: not the outcome of one trajectory, which is what "
    "each of the paper's figures shows.")
