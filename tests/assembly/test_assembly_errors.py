"""Bad inputs: each gets False with a logged reason (add_component / attach_sensor) or a typed
error (merge_urdfs), and nothing is written."""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from assembly import AssemblyError, URDFAssemblyManager, URDFError, validate_robot
from assembly.xmlio import parse_xml_file
from assembly_testlib import DATA, MOUNT, PARALLEL_JAW, files_under

LINK = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'


def fixed(name: str, parent: str, child: str) -> str:
    return f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/></joint>'


BAD_URDFS = {
    "malformed": ("<robot name='x'><link name='a'></robot>", "malformed XML"),
    "not_robot": ("<sdf><model name='m'/></sdf>", "expected <robot>"),
    "no_links": ("<robot name='x'/>", "no <link>"),
    "two_roots": (f"<robot name='x'>{LINK.format('a')}{LINK.format('b')}</robot>", "2 root links"),
    "cycle": (f"<robot name='x'>{LINK.format('r')}{LINK.format('a')}{LINK.format('b')}{LINK.format('c')}"
              f"{fixed('j1', 'a', 'b')}{fixed('j2', 'b', 'c')}{fixed('j3', 'c', 'a')}</robot>",
              "form a cycle"),
    "pure_cycle": (f"<robot name='x'>{LINK.format('a')}{LINK.format('b')}"
                   f"{fixed('j1', 'a', 'b')}{fixed('j2', 'b', 'a')}</robot>", "form a cycle"),
    "two_parents": (f"<robot name='x'>{LINK.format('r')}{LINK.format('a')}{LINK.format('b')}"
                    f"{fixed('j1', 'r', 'a')}{fixed('j2', 'r', 'b')}{fixed('j3', 'a', 'b')}</robot>",
                    "child of both"),
    "dangling": (f"<robot name='x'>{LINK.format('a')}{fixed('j1', 'a', 'ghost')}</robot>", "dangling"),
    "duplicate_link": (f"<robot name='x'>{LINK.format('a')}{LINK.format('a')}</robot>", "used twice"),
    "bad_joint_type": (f"<robot name='x'>{LINK.format('a')}{LINK.format('b')}"
                       "<joint name='j' type='hinge'><parent link='a'/><child link='b'/></joint></robot>",
                       "has type 'hinge'"),
    "bad_mimic": (f"<robot name='x'>{LINK.format('a')}{LINK.format('b')}"
                  "<joint name='j' type='prismatic'><parent link='a'/><child link='b'/>"
                  "<mimic joint='nope'/></joint></robot>", "mimics joint 'nope'"),
    # a xacro given unexpanded: its macros would be ignored (declared namespace, or an undeclared prefix)
    "xacro": ('<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="x"><xacro:include filename="arm.xacro"/>'
              f'{LINK.format("world")}<xacro:arm parent="world"/></robot>',
              "a xacro file, not a URDF: it uses <xacro:arm>, <xacro:include>; expand it first"),
    "xacro_undeclared": (f"<robot name='x'>{LINK.format('a')}<xacro:property name='w' value='1'/></robot>",
                         "it uses <xacro:property>"),
    "billion_laughs": ("""<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
 <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
 <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
 <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
 <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<robot name="&lol9;"><link name="&lol9;"/></robot>""", "declares XML entities in its DOCTYPE"),  # the scan before parsing
}


@pytest.mark.parametrize("case", sorted(BAD_URDFS))
def test_bad_urdf_is_rejected_with_logged_reason(case, tmp_path, caplog):
    text, reason = BAD_URDFS[case]
    path = tmp_path / f"{case}.urdf"
    path.write_text(text)
    mgr = URDFAssemblyManager()
    with caplog.at_level(logging.ERROR, logger="assembly"):
        assert mgr.add_component("arm", path) is False
    errors = [r for r in caplog.records if r.levelno == logging.ERROR]
    assert errors and reason in errors[0].getMessage()
    assert str(path) in errors[0].getMessage()
    assert mgr.get_component("arm") is None


def test_billion_laughs_raises_urdf_error_directly(tmp_path):
    path = tmp_path / "lol.urdf"
    path.write_text(BAD_URDFS["billion_laughs"][0])
    with pytest.raises(URDFError, match="entit"):
        parse_xml_file(path)


def test_entity_reference_without_declaration_is_rejected(tmp_path):
    path = tmp_path / "ext.urdf"
    # an external DTD is never loaded; the undeclared entity stays unresolved and is refused
    path.write_text('<!DOCTYPE robot SYSTEM "http://example.invalid/x.dtd"><robot name="x"><link name="a"/><gazebo>&ext;</gazebo></robot>')
    with pytest.raises(URDFError):
        parse_xml_file(path)


@pytest.mark.parametrize(
    "transform, reason",
    [
        (np.eye(3), "shape (4, 4)"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], "bottom row"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "not orthonormal"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), "determinant -1"),
        (np.full((4, 4), np.nan), "NaN"),
        ("identity", "cannot be read"),
    ],
)
def test_bad_transform(transform, reason, caplog):
    mgr = URDFAssemblyManager()
    with caplog.at_level(logging.ERROR, logger="assembly"):
        assert mgr.add_component("arm", MOUNT, transform) is False
    assert reason in caplog.records[-1].getMessage()


@pytest.mark.parametrize(
    "args, kwargs, reason",
    [
        (("gripper", MOUNT), {}, "unknown component type 'gripper'"),
        (("arm", Path("/nonexistent/robot.urdf")), {}, "file not found"),
        (("chassis", DATA / "chassis.urdf"), {"wheel_type": "mecanum"}, "wheel_type 'mecanum'"),
        (("arm", MOUNT), {"wheel_type": "omni"}, "chassis parameter"),
        (("arm", MOUNT), {"root_link": "nope"}, "root_link 'nope'"),
        (("arm", MOUNT), {"attach_link": "nope"}, "attach_link 'nope'"),
        (("arm", MOUNT), {"tip_link": "nope"}, "tip_link 'nope'"),
        (("arm", MOUNT), {"package_dirs": ["/nonexistent/dir"]}, "does not exist"),
    ],
)
def test_bad_component_arguments(args, kwargs, reason, caplog):
    mgr = URDFAssemblyManager()
    with caplog.at_level(logging.ERROR, logger="assembly"):
        assert mgr.add_component(*args, **kwargs) is False
    assert reason in caplog.records[-1].getMessage()


def test_rejected_component_keeps_the_previous_one(caplog):
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", MOUNT)
    assert mgr.add_component("arm", MOUNT, np.zeros((4, 4))) is False
    assert mgr.get_component("arm").urdf_path == MOUNT


@pytest.mark.parametrize(
    "call, reason",
    [
        (lambda m: m.attach_sensor("cam", DATA / "camera.urdf", "hand", "palm", sensor_type="sonar"), "sensor_type 'sonar'"),
        (lambda m: m.attach_sensor("cam", DATA / "camera.urdf", "torso", "palm"), "has not been added"),
        (lambda m: m.attach_sensor("cam", DATA / "camera.urdf", "hand", "finger_tip"), "not a link of component"),
        (lambda m: m.attach_sensor("bad name", DATA / "camera.urdf", "hand", "palm"), "is invalid"),
        (lambda m: m.attach_sensor("cam", DATA / "missing.urdf", "hand", "palm"), "file not found"),
        (lambda m: m.attach_sensor("cam", 42, "hand", "palm"), "must be a URDF path"),
        (lambda m: m.attach_sensor("cam", ET.Element("sensor"), "hand", "palm"), "pass a <robot> or a <link>"),
        (lambda m: m.attach_sensor("cam", DATA / "camera.urdf", "hand", "palm", np.eye(5)), "shape (4, 4)"),
    ],
)
def test_bad_sensor(call, reason, caplog):
    mgr = URDFAssemblyManager()
    assert mgr.add_component("hand", PARALLEL_JAW)
    with caplog.at_level(logging.ERROR, logger="assembly"):
        assert call(mgr) is False
    assert reason in caplog.records[-1].getMessage()
    assert mgr.get_attached_sensors() == {}


def test_sensor_from_element(layout):
    _, out = layout
    mgr = URDFAssemblyManager()
    assert mgr.add_component("hand", PARALLEL_JAW)
    el = ET.fromstring('<link name="imu_link"><visual><geometry><box size="0.01 0.01 0.01"/></geometry></visual></link>')
    assert mgr.attach_sensor("imu", el, "hand", "palm", sensor_type="imu")
    assert mgr.get_attached_sensors()["imu"].sensor_type == "imu"
    root = mgr.merge_urdfs(out / "r.urdf")
    joint = root.find("joint[@name='IMU_ATTACH_JOINT']")
    assert joint.find("parent").get("link") == "palm" and joint.find("child").get("link") == "imu_imu_link"


def mesh_urdf(path: Path, filename: str) -> Path:
    path.write_text(
        "<robot name='m'><link name='body'><visual><geometry>"
        f"<mesh filename='{filename}'/></geometry></visual></link></robot>"
    )
    return path


def test_missing_mesh_names_link_and_path_and_writes_nothing(layout):
    inputs, out = layout
    urdf = mesh_urdf(inputs / "m.urdf", "meshes/nothing_here.stl")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", urdf)  # meshes are checked when merging
    with pytest.raises(AssemblyError, match=r"link 'body'.*meshes/nothing_here\.stl"):
        mgr.merge_urdfs(out / "robot.urdf")
    assert not out.exists()


def test_escaping_missing_mesh_path_is_an_error(layout):
    inputs, out = layout
    urdf = mesh_urdf(inputs / "m.urdf", "../../../../../../no/such/mesh.stl")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", urdf)
    with pytest.raises(AssemblyError, match="not found"):
        mgr.merge_urdfs(out / "robot.urdf")
    assert not out.exists()


def test_unsupported_mesh_type(layout):
    inputs, out = layout
    (inputs / "thing.3ds").write_bytes(b"\x00" * 16)
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", mesh_urdf(inputs / "m.urdf", "thing.3ds"))
    with pytest.raises(AssemblyError, match=r"type '\.3ds'"):
        mgr.merge_urdfs(out / "robot.urdf")


def test_ambiguous_attach_link_asks_for_attach_link(layout):
    _, out = layout
    mgr = URDFAssemblyManager()
    assert mgr.add_component("chassis", DATA / "chassis.urdf")  # three leaves, no attach_link
    assert mgr.add_component("torso", DATA / "torso.urdf")
    with pytest.raises(AssemblyError, match="attach_link"):
        mgr.merge_urdfs(out / "robot.urdf")
    assert not out.exists()


def test_merge_without_components():
    with pytest.raises(AssemblyError, match="no components"):
        URDFAssemblyManager().merge_urdfs("unused.urdf")


def test_failed_merge_leaves_previous_output_intact(layout):
    inputs, out = layout
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", MOUNT)
    mgr.merge_urdfs(out / "robot.urdf")
    before = (out / "robot.urdf").read_bytes()
    listing = files_under(out)
    assert mgr.add_component("hand", mesh_urdf(inputs / "m.urdf", "missing.obj"))
    with pytest.raises(AssemblyError):
        mgr.merge_urdfs(out / "robot.urdf")
    assert (out / "robot.urdf").read_bytes() == before
    assert files_under(out) == listing  # no temp files left behind


def _robot(xml: str) -> etree._Element:
    return etree.fromstring(xml)


def test_validate_robot_catches_two_roots_and_cycles_and_missing_meshes():
    two_roots = _robot(f"<robot name='x'>{LINK.format('a')}{LINK.format('b')}</robot>")
    with pytest.raises(AssemblyError, match="2 root links"):
        validate_robot(two_roots)
    cycle = _robot(f"<robot name='x'>{LINK.format('r')}{LINK.format('a')}{LINK.format('b')}"
                   f"{fixed('j0', 'r', 'a')}{fixed('j1', 'a', 'b')}{fixed('j2', 'b', 'a')}</robot>")
    with pytest.raises(AssemblyError, match="tree"):
        validate_robot(cycle)
    dup_joint = _robot(f"<robot name='x'>{LINK.format('a')}{LINK.format('b')}{LINK.format('c')}"
                       f"{fixed('j', 'a', 'b')}{fixed('j', 'a', 'c')}</robot>")
    with pytest.raises(AssemblyError, match="used twice"):
        validate_robot(dup_joint)
    with_mesh = _robot("<robot name='x'><link name='a'><collision><geometry><mesh filename='m.stl'/>"
                       "</geometry></collision></link></robot>")
    validate_robot(with_mesh)
    with pytest.raises(AssemblyError, match="m.stl"):
        validate_robot(with_mesh, mesh_exists=lambda f: False)


def test_sensor_on_a_link_that_a_replaced_component_no_longer_has(layout):
    _, out = layout
    mgr = URDFAssemblyManager()
    assert mgr.add_component("hand", PARALLEL_JAW)
    assert mgr.attach_sensor("cam", DATA / "camera.urdf", "hand", "left_finger")
    assert mgr.add_component("hand", DATA / "torso.urdf")
    with pytest.raises(AssemblyError, match="no longer part of component"):
        mgr.merge_urdfs(out / "r.urdf")
    assert not out.exists()
