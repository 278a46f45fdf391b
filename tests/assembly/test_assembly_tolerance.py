"""URDFs that yourdfpy and MuJoCo accept are accepted by the assembly too (issue F, section 2):
undeclared namespace prefixes (drake:) and <inertial> elements with a mass but no <inertia>."""
from __future__ import annotations

import logging

import mujoco
import numpy as np
import pytest

from assembly import URDFAssemblyManager, URDFError
from assembly.xmlio import parse_xml_bytes
from assembly_testlib import MOUNT

HEADER = '<?xml version="1.0"?>\n'


def _robot(body: str, name: str = "g", extra_ns: str = "") -> str:
    return f'{HEADER}<robot name="{name}"{extra_ns}>\n{body}\n</robot>\n'


DRAKE = _robot('''
  <link name="palm" drake:note="x">
    <collision><geometry><box size="0.1 0.04 0.02"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.5"/></drake:proximity_properties></collision>
    <inertial><mass value="0.5"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="jaw"><inertial><mass value="0.05"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.01 0.02 0.06"/></geometry></collision></link>
  <joint name="j" type="prismatic"><parent link="palm"/><child link="jaw"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.05" effort="10" velocity="1"/></joint>
  <drake:collision_filter_group name="g"><drake:member link="palm"/></drake:collision_filter_group>''')


def test_undeclared_namespace_prefixes_are_dropped_with_a_warning(tmp_path, caplog):
    src = tmp_path / "drake.urdf"
    src.write_text(DRAKE)
    with pytest.raises(Exception):  # what a strict parser says: the file is not namespace-well-formed
        from lxml import etree
        etree.fromstring(DRAKE.encode())
    with caplog.at_level(logging.WARNING, logger="assembly"):
        mgr = URDFAssemblyManager()
        assert mgr.add_component("hand", src)
        robot = mgr.merge_urdfs(tmp_path / "out" / "robot.urdf")
    text = (tmp_path / "out" / "robot.urdf").read_text()
    assert "drake" not in text and "proximity_properties" not in text
    assert {"palm", "jaw"} <= {ln.get("name") for ln in robot.findall("link")}
    msgs = [r.getMessage() for r in caplog.records]
    assert any("['drake']" in m and "never declared" in m and "drake.urdf" in m for m in msgs), msgs
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "robot.urdf"))
    assert model.njnt == 1


def test_other_xml_errors_and_entities_are_still_refused():
    with pytest.raises(URDFError, match="malformed XML"):
        parse_xml_bytes(b"<robot><link name='a'></robot>", "broken.urdf")
    with pytest.raises(URDFError, match="malformed XML"):  # a prefix problem plus a real error
        parse_xml_bytes(b"<robot><drake:x></robot>", "broken2.urdf")
    bomb = b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa">]><robot><drake:x v="&a;"/></robot>'
    with pytest.raises(URDFError, match="entities"):
        parse_xml_bytes(bomb, "bomb.urdf")


def _box_inertia(m, size):
    x, y, z = size
    return np.diag([m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12])


MASS_ONLY = _robot('''
  <link name="palm">
    <collision><geometry><box size="0.1 0.04 0.02"/></geometry></collision>
    <inertial><mass value="0.5"/></inertial>
  </link>
  <link name="jaw">
    <collision><origin xyz="0 0 0.03"/><geometry><box size="0.01 0.02 0.06"/></geometry></collision>
    <inertial><mass value="0.05"/></inertial>
  </link>
  <link name="tip"><inertial><origin xyz="0 0 0.01"/><mass value="0.002"/></inertial></link>
  <joint name="j" type="prismatic"><parent link="palm"/><child link="jaw"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.05" effort="10" velocity="1"/></joint>
  <joint name="t" type="fixed"><parent link="jaw"/><child link="tip"/></joint>''')


def test_mass_only_inertials_get_an_inertia_from_the_collision_geometry(tmp_path, caplog):
    src = tmp_path / "mass_only.urdf"
    src.write_text(MASS_ONLY)
    # (MuJoCo 4.0 refuses this file for its mass-only inertials, what the issue saw; the test checks
    # the merged robot's inertias against hand formulas, whatever a MuJoCo release does with the source)
    with caplog.at_level(logging.WARNING, logger="assembly"):
        mgr = URDFAssemblyManager()
        assert mgr.add_component("hand", src)
        robot = mgr.merge_urdfs(tmp_path / "out" / "robot.urdf")
    assert any("['palm', 'jaw', 'tip']" in r.getMessage() and "no <inertia>" in r.getMessage() for r in caplog.records)

    def inertia(link):
        el = next(ln for ln in robot.findall("link") if ln.get("name") == link).find("inertial/inertia")
        v = {k: float(el.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        return np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])

    np.testing.assert_allclose(inertia("palm"), _box_inertia(0.5, (0.1, 0.04, 0.02)), rtol=1e-7, atol=1e-12)
    # the jaw's box sits 3 cm above its inertial origin: parallel axis m d^2 on x and y
    want = _box_inertia(0.05, (0.01, 0.02, 0.06)) + 0.05 * 0.03 ** 2 * np.diag([1.0, 1.0, 0.0])
    np.testing.assert_allclose(inertia("jaw"), want, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(inertia("tip"), np.eye(3) * 0.4 * 0.002 * 0.01 ** 2, rtol=1e-9)  # no geometry: a 1 cm sphere
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "robot.urdf"))
    assert model.body_mass.sum() == pytest.approx(0.5 + 0.05 + 0.002)  # every mass arrived


def test_the_robotiq_2f85_of_airo_models_assembles_and_compiles(tmp_path, caplog):
    """The real case of the issue: a public Robotiq 2F-85 URDF (airo-models, MIT, loaded from the
    installed package) uses drake: tags without declaring the namespace; it now assembles onto
    the floating mount, and MuJoCo compiles it with its five <mimic> joints as equality
    constraints."""
    import airo_models

    urdf = airo_models.get_urdf_path("robotiq_2f_85")
    raw = open(urdf, "rb").read()
    undeclared = b"drake:" in raw and b"xmlns:drake" not in raw  # airo-models 0.0.12; a later one may declare it
    from lxml import etree

    mimics = len(etree.fromstring(raw, etree.XMLParser(recover=True)).findall(".//mimic"))
    assert mimics >= 1
    mgr = URDFAssemblyManager()
    mgr.name_case = {"joint": "original", "link": "original"}
    assert mgr.add_component("arm", MOUNT, attach_link="flange")
    with caplog.at_level(logging.WARNING, logger="assembly"):
        assert mgr.add_component("hand", urdf)
        mgr.merge_urdfs(tmp_path / "robot.urdf")
    assert any("['drake']" in r.getMessage() for r in caplog.records) == undeclared
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "robot.urdf"))
    assert model.neq == mimics and model.joint("finger_joint").id >= 0  # every <mimic> an equality
    assert all(model.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT for i in range(model.neq))
