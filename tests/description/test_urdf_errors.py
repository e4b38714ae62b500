"""URDF import errors: each names the file, line and element and the way out; hostile XML is refused cheaply."""

from __future__ import annotations

import tracemalloc

import pytest

from armd.description import safe_xml
from armd.description.urdf_reader import MAX_LINKS, load_urdf, read_urdf
from armd.errors import ConfigError
from tests.support.urdf_arms import URDF_TEXTS

# Line numbers below are two_joints.urdf's: 7 joint shoulder, 10 its origin, 12 its limit; 14 elbow, 19 its limit.
TWO_JOINTS = (URDF_TEXTS / "two_joints.urdf").read_text()

MEBIBYTE = 1024 * 1024


@pytest.fixture
def urdf(tmp_path):
    """Write TWO_JOINTS with replacements (old, new), each of which must apply; return the path."""

    def write(*replacements: tuple[str, str], text: str = TWO_JOINTS, name: str = "arm.urdf"):
        for old, new in replacements:
            assert old in text, old
            text = text.replace(old, new, 1)
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


def problems(path, base="base", tip="hand") -> str:
    """The message of the ConfigError that importing the chain raises."""
    with pytest.raises(ConfigError) as error:
        read_urdf(path, base=base, tip=tip)
    return str(error.value)


def test_the_template_itself_imports(urdf):
    assert load_urdf(urdf(), base="base", tip="hand").joint_names == ("shoulder", "elbow")


def test_base_not_found_suggests_a_close_name_and_lists_the_links(urdf):
    message = problems(urdf(), base="bsae")
    assert (
        message
        == f"{urdf()}: base link 'bsae' not found; did you mean 'base'? links in the file: base, upper, lower, hand"
    )


# Base and tip names that do not make a chain: the names given, what the message says and what it must not.
END_PROBLEMS = {
    "tip-without-close-name": (
        {"tip": "camera_mount"},
        ["tip link 'camera_mount' not found; links in the file: base, upper, lower, hand"],
        ["did you mean"],
    ),
    "both-ends-missing": (
        {"base": "bas", "tip": "hnd"},
        ["base link 'bas' not found; did you mean 'base'?", "tip link 'hnd' not found; did you mean 'hand'?"],
        [],
    ),
    "swapped": (
        {"base": "hand", "tip": "base"},
        ["no chain from base 'hand' down to tip 'base'", "'hand' is below 'base': swap base and tip"],
        [],
    ),
}


@pytest.mark.parametrize(("ends", "said", "unsaid"), END_PROBLEMS.values(), ids=END_PROBLEMS.keys())
def test_ends_that_make_no_chain_are_explained(urdf, ends, said, unsaid):
    message = problems(urdf(), **ends)
    assert all(text in message for text in said), message
    assert not any(text in message for text in unsaid), message


def test_no_path_between_base_and_tip_shows_what_is_above_the_tip(urdf):
    camera = '  <joint name="camera_mount" type="fixed">\n    <parent link="upper"/>\n    <child link="camera"/>\n'
    camera += "  </joint>\n"
    path = urdf(
        ('  <link name="hand"/>', '  <link name="hand"/>\n  <link name="camera"/>'), ("</robot>", camera + "</robot>")
    )
    message = problems(path, base="lower", tip="camera")
    assert "no chain from base 'lower' down to tip 'camera': above 'camera' are camera → upper → base" in message
    assert "swap" not in message


def test_xacro_element_is_refused_with_the_way_out(urdf):
    path = urdf(('  <link name="base"/>', '  <xacro:property name="pi" value="3.14159"/>\n  <link name="base"/>'))
    message = problems(path)
    assert f"{path}:3:3: this is a xacro file (<xacro:property>), not plain URDF: expand it first" in message
    assert "`xacro arm.urdf > arm.expanded.urdf` (xacro comes with ROS, or `pip install xacro`)" in message


def test_xacro_file_name_gives_the_expanded_name(urdf):
    path = urdf(('lower="-1"', 'lower="$(arg lower)"'), name="arm.urdf.xacro")
    assert "`xacro arm.urdf.xacro > arm.urdf`" in problems(path)


def test_unexpanded_xacro_substitution_is_refused(urdf):
    message = problems(urdf(('lower="-1"', 'lower="${-pi}"')))
    assert ":12:5: this is a xacro file ('${-pi}')" in message


def test_xacro_namespace_left_by_xacro_output_is_accepted(urdf):
    path = urdf(('<robot name="two">', '<robot name="two" xmlns:xacro="http://www.ros.org/wiki/xacro">'))
    assert load_urdf(path, base="base", tip="hand").dof == 2


def test_missing_attribute_names_element_line_and_attribute(urdf):
    path = urdf(('lower="-2" upper="2"', 'lower="-2"'))
    assert problems(path) == f"{path}:19:5: joint 'elbow': <limit> has no upper=\"...\" attribute"


@pytest.mark.parametrize("value", ["fast", "nan", "inf", ""])
def test_malformed_number_names_the_value(urdf, value):
    path = urdf(
        (
            'velocity="2" effort="1"/>\n  </joint>\n  <joint name="elbow"',
            f'velocity="{value}" effort="1"/>\n  </joint>\n  <joint name="elbow"',
        )
    )
    expected = "<limit> has no velocity=" if value == "" else f'<limit velocity="{value}">: not a finite number'
    assert problems(path) == f"{path}:12:5: joint 'shoulder': {expected}" + ('"..." attribute' if value == "" else "")


@pytest.mark.parametrize("value", ["0 0", "0 0 0 1", "0 zero 0", "0 0 nan"])
def test_malformed_vector_names_the_attribute(urdf, value):
    path = urdf(('xyz="0 0 0.1"', f'xyz="{value}"'))
    assert problems(path) == f"{path}:10:5: joint 'shoulder': <origin xyz=\"{value}\">: expected three finite numbers"


def test_revolute_without_limit_is_refused(urdf):
    path = urdf(('    <limit lower="-1" upper="1" velocity="2" effort="1"/>\n', ""))
    message = problems(path)
    assert (
        message
        == f'{path}:7:3: joint \'shoulder\': a revolute joint needs <limit lower="..." upper="..." velocity="..."/>'
    )


def test_continuous_without_velocity_is_refused(urdf):
    path = urdf(
        ('type="revolute"', 'type="continuous"'), ('    <limit lower="-1" upper="1" velocity="2" effort="1"/>\n', "")
    )
    assert "joint 'shoulder': a continuous joint needs <limit velocity=\"...\"/>: armd needs a speed limit" in problems(
        path
    )


def test_continuous_ignores_lower_and_upper(urdf):
    path = urdf(('type="revolute"', 'type="continuous"'))
    shoulder = load_urdf(path, base="base", tip="hand").joints[0]
    assert (shoulder.limits.lower, shoulder.limits.upper) == (-3.141592653589793, 3.141592653589793)


# One replacement in the template, and the problem it must raise (file:line:column, the joint, what).
ONE_PROBLEM = {
    "empty-range": (('lower="-2" upper="2"', 'lower="2" upper="2"'),
                    ':19:5: joint \'elbow\': <limit lower="2.0" upper="2.0">: lower must be below upper'),
    "zero-velocity": (('upper="2" velocity="2"', 'upper="2" velocity="0"'),
                      ":19:5: joint 'elbow': <limit velocity=\"0.0\">: must be above 0"),
    "zero-axis": (('    <axis xyz="0 1 0"/>\n    <limit lower="-2"', '    <axis xyz="0 0 0"/>\n    <limit lower="-2"'),
                  ":18:5: joint 'elbow': <axis xyz=\"0 0 0\">: the axis has no direction"),
    "mimic-on-chain": (('<origin xyz="0.2 0 0"/>', '<origin xyz="0.2 0 0"/>\n    <mimic joint="shoulder"/>'),
                       ":14:3: joint 'elbow': mimics joint 'shoulder': a coupled joint cannot be on the chain"),
    "unknown-type": (('name="elbow" type="revolute"', 'name="elbow" type="hinge"'),
                     ":14:3: joint 'elbow': type \"hinge\" is not a URDF joint type (revolute, continuous, prismatic"),
    "undeclared-link": (('<child link="lower"/>', '<child link="lowr"/>'),
                        ":16:5: joint 'elbow': <child link=\"lowr\">: no such link in the file"),
    "no-parent": (('    <parent link="upper"/>\n', ""), ":14:3: joint 'elbow': has no <parent link=\"...\"/>"),
    "two-parents": (('<child link="hand"/>', '<child link="lower"/>'),
                    ":21:3: joint 'wrist': link 'lower' already has parent joint 'elbow'"),
}  # fmt: skip


@pytest.mark.parametrize(("replacement", "expected"), ONE_PROBLEM.values(), ids=ONE_PROBLEM.keys())
def test_a_malformed_joint_is_refused_with_its_place(urdf, replacement, expected):
    assert expected in problems(urdf(replacement))


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_and_planar_joints_on_the_chain_are_refused(urdf, kind):
    message = problems(urdf(('name="elbow" type="revolute"', f'name="elbow" type="{kind}"')))
    assert f":14:3: joint 'elbow': a {kind} joint is on the chain: armd drives serial chains" in message
    assert "choose a base link below it" in message


def test_floating_joint_above_the_base_is_fine(urdf):
    path = urdf(('name="shoulder" type="revolute"', 'name="shoulder" type="floating"'))
    assert load_urdf(path, base="upper", tip="hand").joint_names == ("elbow",)


def test_joint_without_type_or_name_is_refused(urdf):
    message = problems(
        urdf(
            ('name="elbow" type="revolute"', 'name="elbow"'),
            ('<joint name="wrist" type="fixed">', '<joint type="fixed">'),
        )
    )
    assert ":14:3: joint 'elbow': <joint> has no type=\"...\" attribute" in message
    assert ':21:3: joint: <joint> has no name="..." attribute' in message


def test_duplicate_names_and_two_parents_are_refused(urdf):
    path = urdf(
        ('  <link name="hand"/>', '  <link name="hand"/>\n  <link name="upper"/>'),
        (
            '<joint name="wrist" type="fixed">\n    <parent link="lower"/>',
            '<joint name="elbow" type="fixed">\n    <parent link="base"/>',
        ),
    )
    message = problems(path)
    assert ":7:3: link 'upper': a second link with this name" in message
    assert ":22:3: joint 'elbow': a second joint with this name" in message


def test_chain_without_moving_joint_is_refused(urdf):
    message = problems(urdf(), base="lower", tip="hand")
    assert "no moving joint between base 'lower' and tip 'hand': nothing for armd to drive" in message


def test_every_problem_on_the_chain_is_reported_at_once(urdf):
    path = urdf(
        (
            'velocity="2" effort="1"/>\n  </joint>\n  <joint name="elbow"',
            'velocity="-1" effort="1"/>\n  </joint>\n  <joint name="elbow"',
        ),
        ('lower="-2" upper="2"', 'lower="-2"'),
    )
    with pytest.raises(ConfigError) as error:
        read_urdf(path, base="base", tip="hand")
    assert [p.split(": ")[0] for p in error.value.problems] == [f"{path}:12:5", f"{path}:19:5"]


def test_malformed_joints_off_the_chain_do_not_matter(urdf):
    path = urdf(('<origin xyz="0.1 0 0"/>', '<origin xyz="one"/>'))
    assert load_urdf(path, base="base", tip="lower").dof == 2


def test_a_root_other_than_robot_is_refused(urdf):
    path = urdf(text='<?xml version="1.0"?>\n<sdf version="1.6"><model name="m"/></sdf>\n')
    assert problems(path) == f"{path}:2:1: the root element is <sdf>, not <robot>: this is not a URDF"


def test_broken_xml_gives_its_line(urdf):
    path = urdf(('<child link="upper"/>', '<child link="upper">'))
    assert problems(path) == f"{path}:13:5: not a readable URDF: mismatched tag"


def test_missing_file_is_a_config_error(tmp_path):
    missing = tmp_path / "nope.urdf"
    assert problems(missing) == f"{missing}: cannot read the file: No such file or directory"


# --- Hostile documents: no entity is expanded, no file is read, no memory is spent on them. ---

BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE robot [
  <!ENTITY lol "lol">
  <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
  <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
  <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
  <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
  <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
  <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
  <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
  <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
  <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<robot name="&lol9;"><link name="&lol9;"/></robot>
"""

EXTERNAL_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<robot name="x"><link name="&secret;"/></robot>
"""

PARAMETER_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY % remote SYSTEM "file:///etc/passwd"> %remote;]>
<robot name="x"/>
"""


@pytest.mark.parametrize(
    "text", [BILLION_LAUGHS, EXTERNAL_ENTITY, PARAMETER_ENTITY], ids=["laughs", "external", "parameter"]
)
def test_doctype_is_refused_before_any_entity_is_read(urdf, text):
    path = urdf(text=text)
    tracemalloc.start()
    try:
        message = problems(path, base="x", tip="x")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    refusal = "<!DOCTYPE robot> refused: a URDF needs no DTD, and DTD entities are unsafe"
    assert message == f"{path}:2:17: not a readable URDF: {refusal}"
    assert peak < MEBIBYTE
    assert "root:" not in message


def test_entity_reference_without_declaration_is_refused(urdf):
    assert problems(urdf(text='<robot name="&secret;"/>')).endswith(
        "arm.urdf:1:1: not a readable URDF: undefined entity"
    )


def test_oversized_document_is_refused_before_parsing(urdf, monkeypatch):
    monkeypatch.setattr(safe_xml, "MAX_DOCUMENT_BYTES", 100)
    message = problems(urdf())
    assert f"{len(TWO_JOINTS)} bytes is larger than the 100 allowed" in message


def test_deep_nesting_is_no_crash(urdf):
    depth = 20_000
    path = urdf(text=f'<robot name="deep"><link name="a">{"<x>" * depth}{"</x>" * depth}</link></robot>')
    assert "base link 'base' not found; links in the file: a" in problems(path)


def test_elements_are_visited_in_document_order():
    root = safe_xml.parse_bytes(b"<a><b><c/></b><d/></a>")
    assert [e.tag for e in root.iter()] == ["a", "b", "c", "d"]


def test_a_cycle_of_joints_is_refused_naming_the_joint_that_closes_it(urdf):
    loop = '  <joint name="loop" type="fixed">\n    <parent link="hand"/>\n    <child link="base"/>\n  </joint>\n'
    message = problems(urdf(("</robot>", loop + "</robot>")))
    assert ":26:3: joint 'loop': closes a cycle of joints: base → upper → lower → hand → base" in message


def test_more_links_than_the_cap_are_refused(urdf):
    links = "".join(f'  <link name="extra{i}"/>\n' for i in range(MAX_LINKS))
    message = problems(urdf(('  <link name="hand"/>\n', '  <link name="hand"/>\n' + links)))
    assert f"more than {MAX_LINKS} links: this is not an arm's description" in message


def test_a_long_chain_of_fixed_joints_below_the_cap_imports(urdf):
    """Thousands of fixed joints fold into the tool frame (the walk up the chain is linear)."""
    count = MAX_LINKS - 5
    links = "".join(f'  <link name="f{i}"/>\n' for i in range(count))
    joints = "".join(
        f'  <joint name="j{i}" type="fixed"><parent link="{"hand" if i == 0 else f"f{i - 1}"}"/>'
        f'<child link="f{i}"/><origin xyz="0.0001 0 0"/></joint>\n'
        for i in range(count)
    )
    path = urdf(("</robot>", links + joints + "</robot>"))
    chain = read_urdf(path, base="base", tip=f"f{count - 1}")
    assert chain.spec.tool.origin.xyz[0] == pytest.approx(0.1 + count * 0.0001)
