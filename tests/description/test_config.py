"""The YAML arm description: bundled configs, strict validation with places, resolution."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from armd.cli.check import approximate_reach, summarize
from armd.description import locate as configfiles
from armd.description.yaml_nodes import MAX_CONFIG_BYTES
from armd.description.yaml_reader import bundled_configs, load_spec, resolve_config
from armd.errors import ConfigError
from tests.support.configs import VALID, write


def variant(*changes: tuple[str, str]) -> str:
    """VALID with each (old, new) replacement applied; each ``old`` must occur exactly once."""
    text = VALID
    for old, new in changes:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def where(text: str, anchor: str) -> str:
    """``line:column`` of the ``|`` in ``anchor`` (which, without it, occurs once in ``text``)."""
    plain = anchor.replace("|", "")
    assert text.count(plain) == 1, anchor
    offset = text.index(plain) + anchor.index("|")
    line = text.count("\n", 0, offset) + 1
    column = offset - (text.rfind("\n", 0, offset) + 1) + 1
    return f"{line}:{column}"


def problems_of(path: Path) -> list[str]:
    """The problems load_spec reports for a file (which must be invalid)."""
    with pytest.raises(ConfigError) as caught:
        load_spec(path)
    assert str(caught.value) == "\n".join(caught.value.problems)
    return caught.value.problems


# -- bundled configs ------------------------------------------------------------------------


def test_bundled_names() -> None:
    assert bundled_configs() == ["koch_follower", "koch_leader", "openmanipulator_x", "wx250s"]


@pytest.mark.parametrize("name", bundled_configs())
def test_bundled_config_loads_with_rest_inside_limits(name: str) -> None:
    spec = load_spec(resolve_config(name))
    assert spec.name == name
    assert spec.source.endswith(f"{name}.yaml")
    assert len(spec.rest) == spec.dof
    for pose in [spec.rest, *spec.poses.values()]:
        assert all(spec.lower <= pose) and all(pose <= spec.upper)


def test_openmanipulator_x_matches_robotis_numbers() -> None:
    spec = load_spec(resolve_config("openmanipulator_x"))
    assert spec.dof == 4
    assert [j.servos[0].id for j in spec.joints] == [11, 12, 13, 14]
    assert {j.servos[0].model for j in spec.joints} == {"XM430-W350"}
    assert spec.joints[0].origin.xyz == (0.012, 0.0, 0.017)
    assert spec.gripper is not None and spec.gripper.servo.id == 15


def test_wx250s_shadows_follow_their_primaries_reversed() -> None:
    spec = load_spec(resolve_config("wx250s"))
    assert spec.dof == 6
    shoulder, elbow = spec.joints[1], spec.joints[2]
    for joint, primary, shadow in ((shoulder, 2, 3), (elbow, 4, 5)):
        assert [s.id for s in joint.servos] == [primary, shadow]
        assert joint.servos[1].follows == primary
        assert joint.servos[1].direction == -1
        assert joint.servos[1].model == joint.servos[0].model
    assert spec.joints[5].servos[0].model == "XL430-W250"
    assert spec.gripper is not None and spec.gripper.servo.id == 9


# -- reading values as written --------------------------------------------------------------


def test_valid_file_becomes_spec(tmp_path: Path) -> None:
    path = write(tmp_path, VALID)
    spec = load_spec(path)
    assert spec.source == str(path)
    assert spec.joint_names == ("j1", "j2")
    assert spec.joints[0].axis == (0.0, 0.0, 1.0)  # normalised
    assert spec.joints[0].limits.lower == pytest.approx(-math.pi / 2)
    assert spec.joints[0].servos[0].offset == pytest.approx(math.radians(10))
    assert spec.rest == pytest.approx((0.0, math.radians(30)))
    assert spec.joints[1].servos[1].follows == 2
    assert spec.gripper is None and spec.poses == {}


@pytest.mark.parametrize(
    ("written", "value"),
    [("1e-4", 1e-4), ("1.5e3", 1500.0), (".5", 0.5), ("-2", -2.0), ("+3", 3.0), ("1_000", 1000.0)],
)
def test_numbers_are_read_as_written(tmp_path: Path, written: str, value: float) -> None:
    text = variant(("origin: {xyz: [0.1, 0, 0]}", f"origin: {{xyz: [{written}, 0, 0]}}"))
    assert load_spec(write(tmp_path, text)).tool.origin.xyz[0] == value


def test_exponent_without_dot_is_a_float_in_ik_settings(tmp_path: Path) -> None:
    text = VALID + "ik: {regularization: 1e-4, position_tolerance: 5e-5, max_iterations: 50}\n"
    ik = load_spec(write(tmp_path, text)).ik
    assert ik.regularization == 1e-4 and isinstance(ik.regularization, float)
    assert ik.position_tolerance == 5e-5
    assert ik.max_iterations == 50


@pytest.mark.parametrize(
    ("written", "degrees"),
    [("-90deg", -90.0), ("12.5 deg", 12.5), ("'45deg'", 45.0), ('"1e1deg"', 10.0)],
)
def test_angles_in_degrees(tmp_path: Path, written: str, degrees: float) -> None:
    text = variant(
        ("rpy: [0, 0, 0]", f"rpy: [{written}, 0, 0]"),
        ("rest: {j1: 0,", f"rest: {{j1: {written},"),
    )
    spec = load_spec(write(tmp_path, text))
    assert spec.joints[1].origin.rpy[0] == pytest.approx(math.radians(degrees))
    assert spec.rest[0] == pytest.approx(math.radians(degrees))


# -- every error class, with its place and field --------------------------------------------

ERROR_CASES = {
    "lower not below upper": (
        ("lower: -1.5, upper: 1.5", "lower: 1.2, upper: 0.5"),
        "upper: |0.5",
        "joints[1].limits.upper: must be greater than lower (got 0.5 rad = 28.6479deg <= 1.2 rad = 68.7549deg)",
    ),
    "lower not below upper, written in degrees": (
        ("lower: -1.5, upper: 1.5", "lower: 100deg, upper: 50deg"),
        "upper: |50deg",
        "joints[1].limits.upper: must be greater than lower (got 0.872665 rad = 50deg <= 1.74533 rad = 100deg)",
    ),
    "zero axis": (
        ("axis: [0, 1, 0]", "axis: [0, 0, 0]"),
        "axis: |[0, 0, 0]",
        "joints[1].axis: must not be zero",
    ),
    "zero velocity": (
        ("90deg, velocity: 2.0", "90deg, velocity: 0"),
        "velocity: |0,",
        "joints[0].limits.velocity: must be positive (got 0)",
    ),
    "negative acceleration": (
        ("1.5, velocity: 2.0, acceleration: 5.0", "1.5, velocity: 2.0, acceleration: -5"),
        "acceleration: |-5",
        "joints[1].limits.acceleration: must be positive (got -5)",
    ),
    "duplicate joint name": (
        ("- name: j2", "- name: j1"),
        "  - name: |j1\n    type: revolute\n    origin: {xyz: [0, 0, 0.2]",
        "joints[1].name: duplicate joint name 'j1' (first on line 3)",
    ),
    "shadow reuses a joint's id": (
        ("[{id: 3, direction: -1}]", "[{id: 1, direction: -1}]"),
        "[{id: |1,",
        "joints[1].shadows[0].id: servo id 1 is already used by joints[0].servo (line 8)",
    ),
    "gripper reuses a shadow's id": (
        (
            "rest:",
            "gripper: {servo: {id: 3, model: XL430-W250}, open: {angle: 1, width: 0.05},"
            " closed: {angle: 0, width: 0.01}}\nrest:",
        ),
        "gripper: {servo: {id: |3",
        "gripper.servo.id: servo id 3 is already used by joints[1].shadows[0] (line 15)",
    ),
    "servo id out of range": (
        ("servo: {id: 2,", "servo: {id: 253,"),
        "servo: {id: |253",
        "joints[1].servo.id: must be a servo id in 0..252 (got 253)",
    ),
    "unknown servo model": (
        ("model: XM430-W350, offset", "model: XM430-W530, offset"),
        "model: |XM430-W530",
        "joints[0].servo.model: unknown value 'XM430-W530' (did you mean 'XM430-W350'?)",
    ),
    "direction not one": (
        ("direction: -1", "direction: 2"),
        "direction: |2",
        "joints[1].shadows[0].direction: must be 1 or -1 (got '2')",
    ),
    "rest outside limits": (
        ("j2: 30deg}", "j2: 100deg}"),
        "j2: |100deg",
        "rest.j2: outside the joint limits (got 1.74533 rad = 100deg, limits -1.5..1.5 rad",
    ),
    "rest names an unknown joint": (
        ("j2: 30deg}", "j2: 30deg, j3: 0}"),
        "|j3: 0",
        "rest.j3: unknown joint (expected one of: j1, j2)",
    ),
    "rest misses a joint": (
        ("rest: {j1: 0, j2: 30deg}", "rest: {j1: 0}"),
        "rest: |{j1",
        "rest: missing joints j2 (give every joint)",
    ),
    "named pose outside limits": (
        ("rest:", "poses: {up: {j1: 0, j2: 2.0}}\nrest:"),
        "j2: |2.0",
        "poses.up.j2: outside the joint limits",
    ),
    "named pose misses a joint": (
        ("rest:", "poses: {up: {j2: 0}}\nrest:"),
        "up: |{j2",
        "poses.up: missing joints j1",
    ),
    "NaN": (
        ("90deg, velocity: 2.0", "90deg, velocity: .nan"),
        "velocity: |.nan",
        "joints[0].limits.velocity: must be finite (got '.nan')",
    ),
    "infinity": (
        ("xyz: [0, 0, 0.2]", "xyz: [0, 0, -.inf]"),
        "0, |-.inf",
        "joints[1].origin.xyz[2]: must be finite (got '-.inf')",
    ),
    "overflow": (
        ("xyz: [0, 0, 0.2]", "xyz: [0, 0, 1e999]"),
        "0, |1e999",
        "joints[1].origin.xyz[2]: must be finite (got '1e999')",
    ),
    "boolean for a number": (
        ("xyz: [0, 0, 0.1]", "xyz: [0, yes, 0.1]"),
        "[0, |yes",
        "joints[0].origin.xyz[1]: must be a number (got boolean 'yes')",
    ),
    "text for a number": (
        ("xyz: [0.1, 0, 0]", "xyz: [0.1m, 0, 0]"),
        "[|0.1m",
        "tool.origin.xyz[0]: must be a number (got '0.1m')",
    ),
    "text for an angle": (
        ("j2: 30deg}", "j2: thirty}"),
        "j2: |thirty",
        "rest.j2: must be an angle (radians, or a text like '-90deg') (got 'thirty')",
    ),
    "deg where no angle is expected": (
        ("90deg, velocity: 2.0", "90deg, velocity: 90deg"),
        "velocity: |90deg",
        "joints[0].limits.velocity: must be a number; a 'deg' suffix is only for angles",
    ),
    "deg for a prismatic joint": (
        (
            "type: revolute\n    origin: {xyz: [0, 0, 0.2]",
            "type: prismatic\n    origin: {xyz: [0, 0, 0.2]",
        ),
        "j2: |30deg",
        "rest.j2: must be a number; a 'deg' suffix is only for angles (got '30deg')",
    ),
    "vector of the wrong length": (
        ("axis: [0, 1, 0]", "axis: [0, 1]"),
        "axis: |[0, 1]",
        "joints[1].axis: must have 3 elements (got 2)",
    ),
    "unknown key with a suggestion": (
        ("acceleration: 5.0}\n    servo: {id: 2", "acceleraton: 5.0}\n    servo: {id: 2"),
        "|acceleraton",
        "joints[1].limits.acceleraton: unknown key (did you mean 'acceleration'?)",
    ),
    "unknown joint type": (
        (
            "type: revolute\n    origin: {xyz: [0, 0, 0.1]",
            "type: revolut\n    origin: {xyz: [0, 0, 0.1]",
        ),
        "type: |revolut\n",
        "joints[0].type: unknown value 'revolut' (did you mean 'revolute'?)",
    ),
    "missing key": (
        ("    axis: [0, 0, 2]\n", ""),
        "  - |name: j1",
        "joints[0].axis: missing (this key is required)",
    ),
    "duplicate key": (
        ("rest: {j1: 0, j2: 30deg}", "rest: {j1: 0, j2: 30deg, j1: 0.1}"),
        "30deg, |j1",
        "rest.j1: duplicate key (first given at line 17, column 8)",
    ),
    "non-integer servo id": (
        ("servo: {id: 2,", "servo: {id: 2.0,"),
        "servo: {id: |2.0",
        "joints[1].servo.id: must be an integer (got '2.0')",
    ),
    "bad baud rate": (
        ("rest:", "bus: {baudrate: 12345}\nrest:"),
        "baudrate: |12345",
        "bus.baudrate: must be a Dynamixel baud rate, one of 9600, 57600",
    ),
    "protocol 1": (
        ("rest:", "bus: {protocol: 1.0}\nrest:"),
        "protocol: |1.0",
        "bus.protocol: only protocol 2.0 is supported (got 1.0)",
    ),
    "misspelt key in the controller section": (
        ("rest:", "controller: {rate: 100}\nrest:"),
        "|rate",
        "controller.rate: unknown key (did you mean 'rate_hz'?)",
    ),
    "non-positive IK tolerance": (
        ("rest:", "ik: {position_tolerance: 0}\nrest:"),
        "position_tolerance: |0",
        "ik.position_tolerance: must be positive (got 0)",
    ),
    "gripper widths reversed": (
        (
            "rest:",
            "gripper: {servo: {id: 9, model: XL430-W250}, open: {angle: 1, width: 0.01},"
            " closed: {angle: 0, width: 0.05}}\nrest:",
        ),
        "open: |{angle",
        "gripper.open.width: must be greater than closed.width (got 0.01 <= 0.05)",
    ),
}


@pytest.mark.parametrize("case", ERROR_CASES, ids=list(ERROR_CASES))
def test_error_names_file_line_column_and_field(tmp_path: Path, case: str) -> None:
    change, anchor, message = ERROR_CASES[case]
    text = variant(change)
    path = write(tmp_path, text)
    expected = f"{path}:{where(text, anchor)}: {message}"
    problems = problems_of(path)
    assert any(p.startswith(expected) for p in problems), (expected, problems)


def test_every_problem_is_reported_at_once_in_file_order(tmp_path: Path) -> None:
    text = variant(
        ("lower: -1.5, upper: 1.5", "lower: 1.2, upper: 0.5"),
        ("model: XM430-W350, offset", "model: XM999, offset"),
        ("j2: 30deg}", "j2: 30deg, j7: 0}"),
        ("[{id: 3, direction: -1}]", "[{id: 1, direction: -1}]"),
    )
    problems = problems_of(write(tmp_path, text))
    assert len(problems) == 4
    fields = [p.split(": ")[1] for p in problems]
    assert fields == [
        "joints[0].servo.model",
        "joints[1].limits.upper",
        "joints[1].shadows[0].id",
        "rest.j7",
    ]


def test_duplicate_top_level_key_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, VALID + "name: other\n")
    (problem,) = problems_of(path)
    assert problem == f"{path}:18:1: name: duplicate key (first given at line 1, column 1)"


def test_yaml_syntax_error_reports_its_line(tmp_path: Path) -> None:
    path = write(tmp_path, variant(("axis: [0, 1, 0]", "axis: [0, 1, 0")))
    (problem,) = problems_of(path)
    match = re.fullmatch(rf"{re.escape(str(path))}:(\d+):(\d+): YAML syntax error: .+", problem)
    assert match is not None, problem
    assert 12 <= int(match.group(1)) <= 14


def test_merge_keys_are_refused(tmp_path: Path) -> None:
    text = variant(
        ("rest: {j1: 0, j2: 30deg}", "rest: &r {j1: 0, j2: 30deg}\nposes: {a: {<<: *r}}")
    )
    problems = problems_of(write(tmp_path, text))
    assert any("merge keys ('<<') are not supported" in p for p in problems)


def test_missing_and_empty_files(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    (problem,) = problems_of(missing)
    assert problem.startswith(f"{missing}: cannot read the file")
    (problem,) = problems_of(write(tmp_path, "# nothing\n"))
    assert problem.endswith("the file is empty")


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    (problem,) = problems_of(write(tmp_path, "- just\n- a list\n"))
    assert problem.endswith("1:1: must be a mapping (got a list)")


# -- resolution -----------------------------------------------------------------------------


@pytest.fixture
def no_site_config(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """No $ARMD_CONFIG and no /etc/armd/arm.yaml, whatever the machine has."""
    monkeypatch.delenv(configfiles.ENV_VARIABLE, raising=False)
    monkeypatch.setattr(configfiles, "SYSTEM_CONFIG", tmp_path / "absent" / "arm.yaml")


def test_explicit_path_and_bundled_names(tmp_path: Path, no_site_config: None) -> None:
    path = write(tmp_path, VALID)
    assert resolve_config(path) == path
    assert resolve_config(str(path)) == path
    bundled = resolve_config("openmanipulator_x")
    assert bundled.name == "openmanipulator_x.yaml" and bundled.is_file()
    assert resolve_config("openmanipulator_x.yaml") == bundled


def test_default_is_the_bundled_six_dof_arm(no_site_config: None) -> None:
    path = resolve_config(None)
    assert path.name == "wx250s.yaml"
    assert load_spec(path).dof == 6


def test_environment_comes_before_system_config(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, no_site_config: None
) -> None:
    system = write(tmp_path, VALID, "system.yaml")
    monkeypatch.setattr(configfiles, "SYSTEM_CONFIG", system)
    assert resolve_config(None) == system
    env = write(tmp_path, VALID, "env.yaml")
    monkeypatch.setenv(configfiles.ENV_VARIABLE, str(env))
    assert resolve_config(None) == env
    monkeypatch.setenv(configfiles.ENV_VARIABLE, "openmanipulator_x")
    assert resolve_config(None).name == "openmanipulator_x.yaml"
    explicit = write(tmp_path, VALID, "explicit.yaml")
    assert resolve_config(explicit) == explicit


def test_unknown_name_lists_the_bundled_names(
    monkeypatch: pytest.MonkeyPatch, no_site_config: None
) -> None:
    with pytest.raises(ConfigError, match="bundled: koch_follower, koch_leader, openmanipulator_x, wx250s"):
        resolve_config("widowx")
    monkeypatch.setenv(configfiles.ENV_VARIABLE, "widowx")
    with pytest.raises(
        ConfigError, match=r"\$ARMD_CONFIG .*bundled: koch_follower, koch_leader, openmanipulator_x, wx250s"
    ):
        resolve_config(None)


# -- the check summary ----------------------------------------------------------------------


def test_summary_shows_dof_joints_in_degrees_servos_and_reach() -> None:
    spec = load_spec(resolve_config("wx250s"))
    text = summarize(spec)
    assert "wx250s: 6 DOF" in text
    shoulder = next(line for line in text.splitlines() if line.startswith("shoulder"))
    assert "-108.0°" in shoulder and "114.0°" in shoulder
    assert "2 XM430-W350 + shadow 3 XM430-W350 reversed" in shoulder
    assert f"approximate reach: {approximate_reach(spec):.3f} m" in text
    assert "upper bound" in text


def test_reach_is_the_sum_of_link_offsets_after_the_first_joint() -> None:
    spec = load_spec(resolve_config("openmanipulator_x"))
    links = [0.0595, math.hypot(0.024, 0.128), 0.124, 0.126]
    assert approximate_reach(spec) == pytest.approx(sum(links))


def test_installed_copy_of_bundled_configs_comes_first(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    installed = tmp_path / "_bundled_config"
    installed.mkdir()
    write(installed, VALID, "only_here.yaml")
    monkeypatch.setattr(configfiles, "_INSTALLED_DIR", installed)
    assert bundled_configs() == ["only_here"]
    assert resolve_config("only_here") == installed / "only_here.yaml"


def test_readme_example_is_a_valid_config(tmp_path: Path) -> None:
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    section = readme.split("## The arm description (YAML)", 1)[1]
    example = section.split("```yaml\n", 1)[1].split("```", 1)[0]
    spec = load_spec(write(tmp_path, example))
    assert spec.dof == 3
    assert spec.joints[1].servos[1].follows == 2


def test_a_joint_without_a_servo_is_a_kinematic_description(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, variant(("    servo: {id: 1, model: XM430-W350, offset: 10deg}\n", ""))))
    assert spec.joints[0].servos == () and spec.joints[1].servos[0].id == 2


def test_shadows_without_a_primary_servo_are_refused(tmp_path: Path) -> None:
    text = variant(("    servo: {id: 2, model: XM430-W350}\n", ""))
    with pytest.raises(ConfigError) as caught:
        load_spec(write(tmp_path, text))
    place = f"{tmp_path / 'arm.yaml'}:{where(text, '    shadows: |[')}"
    assert caught.value.problems == [f"{place}: joints[1].shadows: a shadow needs a primary servo: add servo"]


# -- hostile files: every one gets a file:line error at once -----------------------------


def test_a_servo_id_of_thousands_of_digits_is_an_error_not_a_traceback(tmp_path: Path) -> None:
    text = variant(("servo: {id: 1,", f"servo: {{id: {'9' * 5000},"))
    (problem,) = problems_of(write(tmp_path, text))
    assert problem.startswith(f"{tmp_path / 'arm.yaml'}:{where(text, 'servo: {id: |9')}: joints[0].servo.id:")
    assert "too long" in problem


def test_yaml_nested_thousands_deep_is_refused_with_its_line(tmp_path: Path) -> None:
    text = VALID + "poses: " + "[" * 2000 + "]" * 2000 + "\n"
    (problem,) = problems_of(write(tmp_path, text))
    assert re.fullmatch(rf"{re.escape(str(tmp_path / 'arm.yaml'))}:\d+:\d+: .*nested too deeply.*", problem), problem


def test_a_long_angle_text_is_refused_by_its_length(tmp_path: Path) -> None:
    """'1<160,000 spaces>degx' took 74 s in a backtracking pattern; now its length refuses it at once."""
    text = variant(("lower: -90deg", f"lower: '1{' ' * 160_000}degx'"))
    (problem,) = problems_of(write(tmp_path, text))
    assert "joints[0].limits.lower:" in problem
    assert "too long" in problem


def test_a_file_larger_than_the_cap_is_refused_unread(tmp_path: Path) -> None:
    path = write(tmp_path, VALID + "# " + "x" * MAX_CONFIG_BYTES + "\n")
    (problem,) = problems_of(path)
    assert problem == f"{path}: the file is larger than {MAX_CONFIG_BYTES} bytes; is it an arm description?"
