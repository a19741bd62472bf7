"""Derived quantities against docs/model.md section 2, and configuration errors that name their key."""

import math
import re

import pytest

from pipeline.cli.commands import main
from pipeline.model import ConfigError, config_keys, load_params
from tests.helpers import REPO

# docs/model.md section 2, to the digits given there (relative tolerance: half a unit in the last digit).
REFERENCE_AIR = {
    "annulus_area": (0.036483, 5e-7),
    "bore_area": (0.0045604, 5e-8),
    "area_moment": (1.32397e-4, 5e-10),
    "mass": (3013.58, 5e-3),
    "bending_stiffness": (1.41522e5, 0.5),
    "gyroscopic": (2.30475, 5e-6),
    "eccentric_force": (1081.18, 5e-3),
    "damping": (50.936, 5e-4),
    "stabilizer_clearance": (1.6e-3, 5e-8),
    "collar_clearance": (41.3e-3, 5e-8),
    "outer_radius": (0.1143, 5e-8),
    "friction_angle": (8.7266e-3, 5e-8),
    "omega": (4.71239, 5e-6),
}


@pytest.mark.parametrize("name", sorted(REFERENCE_AIR))
def test_derived_quantities_air(air, name):
    value, tolerance = REFERENCE_AIR[name]
    assert getattr(air.derived, name) == pytest.approx(value, abs=tolerance)


def test_derived_quantities_mud(mud):
    assert mud.derived.mass == pytest.approx(3083.01, abs=5e-3)
    assert mud.derived.damping == pytest.approx(1528.08, abs=5e-3)
    assert mud.contact_friction_coefficient == 0.1


def test_reference_orbit_radius_and_rolling_speed(air):
    # docs/model.md sections 6.1 and 6.2
    assert air.derived.forced_orbit_radius == pytest.approx(14.4909e-3, abs=5e-8)
    assert air.derived.rolling_whirl_speed == pytest.approx(-13.04, abs=5e-3)


def test_default_file_matches_schema_defaults(air):
    """configs/bha.yaml and the schema's defaults are both Table 1/2: an empty file equals it."""
    from pipeline.model.params import params_from_tree

    assert params_from_tree({}).to_dict() == air.to_dict() == load_params(REPO / "configs" / "bha.yaml").to_dict()


def table_disagreements(text: str) -> tuple[list[str], int]:
    """The keys whose value in a page's Table 1/2 rows (key in backticks in the 4th of six cells,
    its SI value leading the 5th) or mud-preset rows (key, air, mud) differs from the schema's
    defaults or MEDIUM_PRESETS; and how many rows were read."""
    from pipeline.model.params import MEDIUM_PRESETS, params_from_tree

    defaults, mud = params_from_tree({}).to_dict(), MEDIUM_PRESETS["mud"]
    key = re.compile(r"`([a-z_]+\.[a-z_0-9]+)`")
    differ, rows = [], 0
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and key.fullmatch(cells[3]):
            name, value, expected = key.fullmatch(cells[3]).group(1), cells[4], defaults
        elif len(cells) == 3 and key.fullmatch(cells[0]):
            name, value, expected = key.fullmatch(cells[0]).group(1), cells[2], mud
        else:
            continue
        rows += 1
        if float(value.split()[0]) != expected.get(name):
            differ.append(name)
    return differ, rows


def test_the_papers_tables_in_the_docs_are_the_defaults():
    """docs/paper.md keeps Table 1/2 and the mud preset once, in the docs, and they are the
    schema's defaults and MEDIUM_PRESETS, key by key."""
    differ, rows = table_disagreements((REPO / "docs" / "paper.md").read_text(encoding="utf-8"))
    assert differ == [] and rows >= 16  # 15 keys of Table 1/2, 2 of the mud preset


def test_a_documented_value_that_differs_is_refused():
    page = ("| Weight on bit | 20 kN | P | `operation.weight_on_bit` | 25000.0 (N) | axial force |\n"
            "| `fluid.density` | 50 kg/m^3 | 1200 kg/m^3 |\n| `contact.friction_coefficient` | 0.2 | 0.1 |")
    assert table_disagreements(page) == (["operation.weight_on_bit", "fluid.density"], 3)


def test_overrides_and_presets_compose():
    p = load_params(medium="mud", overrides={"operation.rpm": 50, "fluid.density": 1200})
    assert p.operation_rpm == 50 and p.fluid_density == 1200 and p.contact_friction_coefficient == 0.1
    assert p.derived.omega == pytest.approx(50 * 2 * math.pi / 60)


def test_params_are_frozen(air):
    with pytest.raises(AttributeError):
        air.collar_length = 3.0


# Each bad input: the overrides, the key the message must name, and a phrase of the rule.
BAD_INPUTS = [
    ({"collar.lenght": 20}, "collar.lenght", "did you mean 'collar.length'"),
    ({"operation.rpm": "fast"}, "operation.rpm", "valid number"),
    ({"operation.rpm": float("nan")}, "operation.rpm", "finite"),
    ({"collar.length": float("inf")}, "collar.length", "finite"),
    ({"collar.length": -1.0}, "collar.length", "greater than 0"),
    ({"collar.density": 0.0}, "collar.density", "greater than 0"),
    ({"collar.youngs_modulus": -2e11}, "collar.youngs_modulus", "greater than 0"),
    ({"collar.inner_diameter": 0.3}, "collar.inner_diameter", "smaller than collar.outer_diameter"),
    ({"stabilizer.diameter": 0.32}, "stabilizer.diameter", "smaller than borehole.diameter"),
    ({"collar.outer_diameter": 0.32, "stabilizer.diameter": 0.31}, "collar.outer_diameter", "borehole.diameter"),
    ({"stabilizer.diameter": 0.2}, "stabilizer.diameter", "larger than collar.outer_diameter"),
    ({"operation.weight_on_bit": 7e5}, "operation.weight_on_bit", "Euler load"),
    ({"model.restoring_law": "linear"}, "model.restoring_law", "'bending' or 'paper'"),
    ({"contact.friction_angle_deg": 95}, "contact.friction_angle_deg", "less than 90"),
    ({"excitation.collision_frequency": 0}, "excitation.collision_frequency", "greater than 0"),
]


@pytest.mark.parametrize("overrides, key, rule", BAD_INPUTS, ids=[b[1] + ":" + b[2] for b in BAD_INPUTS])
def test_bad_input_names_key_and_rule(overrides, key, rule):
    with pytest.raises(ConfigError) as info:
        load_params(overrides=overrides)
    assert info.value.key == key
    assert key in str(info.value) and rule in str(info.value)


def test_euler_load_in_message():
    with pytest.raises(ConfigError, match=r"Euler load .* = 622243 N"):
        load_params(overrides={"operation.weight_on_bit": 7e5})


def test_unknown_medium():
    with pytest.raises(ConfigError, match="unknown medium 'oil'"):
        load_params(medium="oil")


def test_unknown_section_and_misplaced_key_in_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("collar:\n  rpm: 45\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert str(path) in str(info.value) and "collar.rpm" in str(info.value)
    assert "operation.rpm" in str(info.value)  # where the key lives
    path.write_text("colar:\n  length: 21\n")
    with pytest.raises(ConfigError, match="did you mean 'collar'"):
        load_params(path)


def test_not_yaml_and_not_a_mapping(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("collar: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_params(path)
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_params(path)


def test_every_documented_key_is_in_the_schema():
    expected = {
        "collar.youngs_modulus", "collar.density", "collar.length", "collar.outer_diameter",
        "collar.inner_diameter", "collar.eccentricity", "stabilizer.diameter", "borehole.diameter",
        "operation.weight_on_bit", "operation.rpm", "fluid.density", "fluid.drag_coefficient",
        "contact.hertz_coefficient", "contact.friction_coefficient", "contact.friction_angle_deg",
        "excitation.collision_frequency", "model.restoring_law", "initial.x", "initial.y",
        "initial.vx", "initial.vy",
    }
    assert set(config_keys()) == expected


@pytest.mark.parametrize("overrides, key, rule", BAD_INPUTS[:6] + BAD_INPUTS[11:13])
def test_cli_exit_status_2_and_message(capsys, project, overrides, key, rule):
    sets = []
    for k, v in overrides.items():
        sets += ["--set", f"{k}={v}"]
    code = main(["trajectory", *sets, "--t-end", "0.01", "--dt", "1e-3", "--out", "data/t.parquet"])
    assert code == 2
    err = capsys.readouterr().err
    assert key in err
    assert not (project / "data" / "t.parquet").exists()


def test_cli_unknown_medium_exit_2(capsys, project):
    code = main(["trajectory", "--medium", "oil", "--t-end", "0.01", "--dt", "1e-3", "--out", "data/t.parquet"])
    assert code == 2
    assert "medium" in capsys.readouterr().err
