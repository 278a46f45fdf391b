"""`graspkit assemble` (graspkit_cli.assemble) and the MuJoCo-ready copy helper."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pybullet_data
import pytest
import yaml

from assembly import AssemblyError, write_mujoco_urdf
from assembly.spec import load_assembly_spec
from assembly_testlib import DATA, MOUNT, files_under, load_checked
from graspkit_cli.main import main


def assemble(*argv) -> int:
    return main(["assemble", *map(str, argv)])


def write_spec(path: Path, **extra) -> Path:
    spec = {
        "robot_name": "floating_franka",
        "output": "franka.urdf",
        "components": [
            {"type": "arm", "urdf": "../mounts/floating_6dof.urdf",  # relative to the spec
             "transform": {"xyz": [0, 0, 0.3]}, "params": {"attach_link": "flange"}},
            {"type": "hand", "urdf": "pybullet_data://franka_panda/panda.urdf",
             "transform": {"rpy": [0, 0, -0.785398]}, "params": {"root_link": "panda_hand"}},
        ],
        "sensors": [
            {"name": "wrist_cam", "type": "camera", "urdf": str(DATA / "camera.urdf"),
             "parent_component": "hand", "parent_link": "panda_hand",
             "transform": {"xyz": [0.05, 0, 0.02]}},
        ],
    }
    spec.update(extra)
    path.write_text(yaml.safe_dump(spec))
    return path


def test_cli_assembles_a_spec(tmp_path, capsys):
    spec_dir = tmp_path / "specs"
    spec_dir.mkdir()
    (tmp_path / "mounts").mkdir()
    (tmp_path / "mounts" / MOUNT.name).write_bytes(MOUNT.read_bytes())
    spec = write_spec(spec_dir / "robot.yaml")
    out = tmp_path / "out"
    assert assemble(spec, "--out", out) == 0
    urdf = out / "franka.urdf"
    assert capsys.readouterr().out.strip() == str(urdf)
    robot = load_checked(urdf)
    assert robot.robot.name == "floating_franka"
    assert "wrist_cam_camera_link" in robot.link_map
    assert robot.joint_map["ARM_ATTACH_JOINT"].origin[2, 3] == pytest.approx(0.3)
    mujoco.MjModel.from_xml_path(str(urdf))
    assert assemble(spec, "--out", out, "--force", "--quiet") == 0
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda s: s["components"][0].update(type="gripper"), "rejected"),
        (lambda s: s["components"][1].update(transform={"xyz": [0, 0]}), "three numbers"),
        (lambda s: s.update(output="../escape.urdf"), "plain file name"),
        (lambda s: s.update(name_case={"joint": "upper"}), "exactly the keys"),
        (lambda s: s.update(prefixes={"arm": "bad prefix"}), "malformed"),
        (lambda s: s.update(extra_key=1), "unknown keys"),
        (lambda s: s["sensors"][0].update(parent_link="nope"), "rejected"),
    ],
)
def test_cli_reports_bad_specs(tmp_path, capsys, mutate, reason):
    spec = {
        "components": [{"type": "arm", "urdf": str(MOUNT)}, {"type": "hand", "urdf": str(DATA / "torso.urdf")}],
        "sensors": [{"name": "cam", "urdf": str(DATA / "camera.urdf"), "parent_component": "hand",
                     "parent_link": "shoulder"}],
    }
    mutate(spec)
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    assert assemble(path, "--out", out) == 2  # a bad input
    err = capsys.readouterr().err
    assert reason in err and "graspkit assemble: error:" in err
    assert not out.exists()


def test_missing_spec_file(tmp_path):
    with pytest.raises(AssemblyError, match="not found"):
        load_assembly_spec(tmp_path / "nope.yaml")


def test_mujoco_copy_resolves_packages_and_drops_unreadable_visuals(tmp_path):
    # a URDF using package:// paths and a COLLADA visual, which MuJoCo cannot read
    data = Path(pybullet_data.getDataPath())
    urdf = tmp_path / "duck.urdf"
    urdf.write_text(
        "<robot name='duck'><link name='duck'>"
        "<inertial><mass value='0.1'/><inertia ixx='1e-4' ixy='0' ixz='0' iyy='1e-4' iyz='0' izz='1e-4'/></inertial>"
        "<visual><geometry><mesh filename='package://pybullet_data/duck.dae'/></geometry></visual>"
        "<visual><geometry><mesh filename='package://pybullet_data/duck.obj'/></geometry></visual>"
        "<collision><geometry><mesh filename='package://pybullet_data/duck_vhacd.obj'/></geometry></collision>"
        "</link></robot>"
    )
    # (MuJoCo 4.0 alone cannot read package:// paths; whether a later release can does not matter:
    # what is checked is the copy written below)
    before = files_under(tmp_path)
    ready = write_mujoco_urdf(urdf, discard_visual=False, package_dirs=[data])
    assert files_under(tmp_path) - before == {ready}
    assert ready == tmp_path / "duck.mujoco.urdf"
    text = ready.read_text()
    assert "duck.dae" not in text and "duck.obj" in text and "package://" not in text
    model = mujoco.MjModel.from_xml_path(str(ready))
    assert model.nmesh == 2  # the OBJ visual and the collision mesh


def test_mujoco_copy_rejects_unreadable_collision_mesh(tmp_path):
    urdf = tmp_path / "d.urdf"
    urdf.write_text("<robot name='d'><link name='d'><collision><geometry>"
                    f"<mesh filename='{Path(pybullet_data.getDataPath()) / 'duck.dae'}'/>"
                    "</geometry></collision></link></robot>")
    with pytest.raises(AssemblyError, match="MuJoCo cannot read"):
        write_mujoco_urdf(urdf)
    assert not (tmp_path / "d.mujoco.urdf").exists()


ROBOTIQ_PKG = "pkg://airo_models/grippers/robotiq_2f_85/urdf/robotiq_2f_85.urdf"


def test_a_spec_names_a_package_file_as_a_gripper_yaml_does(tmp_path, capsys):
    """``pkg://PACKAGE/REL`` in a spec is the file a gripper.yaml's ``urdf:`` means by it (the
    shipped Robotiq's): the spec assembles to the same URDF as one naming the file by its path;
    a package that is not installed is a bad input naming it."""
    from assembly.paths import resolve_input_path
    from graspkit.gripper import load_gripper, resolve_asset_uri

    robotiq = load_gripper("robotiq_2f_85")
    assert resolve_input_path(ROBOTIQ_PKG) == resolve_asset_uri(ROBOTIQ_PKG, tmp_path) == robotiq.urdf_path
    pb = "pybullet_data://franka_panda/panda.urdf"
    assert resolve_input_path(pb) == resolve_asset_uri(pb, tmp_path)

    def spec(name: str, urdf: str) -> Path:
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump({"robot_name": "floating_robotiq", "output": "robot.urdf", "components": [
            {"type": "arm", "urdf": str(MOUNT), "params": {"attach_link": "flange"}},
            {"type": "hand", "urdf": urdf, "params": {"root_link": "base_link"}}]}))
        return path

    assert assemble(spec("by_package", ROBOTIQ_PKG), "--out", tmp_path / "a", "-q") == 0
    assert assemble(spec("by_path", str(robotiq.urdf_path)), "--out", tmp_path / "b", "-q") == 0
    assert (tmp_path / "a" / "robot.urdf").read_bytes() == (tmp_path / "b" / "robot.urdf").read_bytes()
    assert "right_inner_finger_pad" in load_checked(tmp_path / "a" / "robot.urdf").link_map
    capsys.readouterr()
    assert assemble(spec("missing", "pkg://no_such_package_xyz/hand.urdf"), "--out", tmp_path / "c") == 2
    err = capsys.readouterr().err
    assert "'no_such_package_xyz', which is not installed" in err and "pip install no-such-package-xyz" in err
    assert not (tmp_path / "c").exists()


def test_a_ur5e_with_the_bare_egk40_loads_in_mujoco_its_massless_mounts_given_a_small_mass(tmp_path, caplog):
    """airo-models' UR5e with its bare Schunk EGK40 (finger mounts without mass or geometry):
    MuJoCo refuses massless moving bodies; the merge gives each such link 0.01 kg (the inertia of
    its collision geometry, a 1 cm sphere where it has none) and says so, naming the links."""
    from lxml import etree

    from assembly.inertia import MOVING_LINK_MASS

    spec = tmp_path / "ur5e_egk40.yaml"
    spec.write_text(yaml.safe_dump({"robot_name": "ur5e_egk40", "output": "ur5e_egk40.urdf", "components": [
        {"type": "arm", "urdf": "pkg://airo_models/arms/ur5e/ur5e.urdf", "params": {"attach_link": "tool0"}},
        {"type": "hand", "urdf": "pkg://airo_models/grippers/schunk_egk40/urdf/schunk_egk40.urdf",
         "params": {"root_link": "base_link"}}]}))
    with caplog.at_level("WARNING"):
        assert assemble(spec, "--out", tmp_path / "out") == 0
    urdf = tmp_path / "out" / "ur5e_egk40.urdf"
    model = mujoco.MjModel.from_xml_path(str(urdf))  # raised "mass and inertia of moving bodies ..." before
    for name in ("left_finger_mount", "right_finger_mount"):
        assert model.body_mass[model.body(name).id] == pytest.approx(MOVING_LINK_MASS)
        assert model.body_inertia[model.body(name).id] == pytest.approx([0.4 * MOVING_LINK_MASS * 0.01 ** 2] * 3)
    assert "moving link(s) ['right_finger_mount', 'left_finger_mount'] have no mass" in caplog.text
    tree = etree.parse(str(urdf))
    assert tree.find("link[@name='wrist_3_link']/inertial/mass").get("value") == "0.1879"  # the arm's own, untouched


def test_a_massless_moving_link_whose_fixed_child_has_mass_is_left_as_it_is():
    """MuJoCo accepts a massless moving body when a body fixed to it has mass: nothing to repair."""
    from lxml import etree

    from assembly.inertia import complete_moving_masses

    robot = etree.fromstring("""<robot name="t">
      <link name="base"><inertial><mass value="1"/></inertial></link><link name="mount"/>
      <link name="finger"><inertial><mass value="0.1"/></inertial></link><link name="idle"/>
      <joint name="j" type="prismatic"><parent link="base"/><child link="mount"/></joint>
      <joint name="f" type="fixed"><parent link="mount"/><child link="finger"/></joint>
      <joint name="k" type="revolute"><parent link="base"/><child link="idle"/></joint></robot>""")
    assert complete_moving_masses(robot, lambda f: None, "t.urdf") == ["idle"]
    assert robot.find("link[@name='mount']/inertial") is None
    assert robot.find("link[@name='idle']/inertial/mass").get("value") == "0.01"


def test_an_inertia_that_is_not_positive_definite_is_repaired_about_its_axes(tmp_path, caplog):
    """hello-robot's Stretch RE1 ``link_puller`` (a CAD export): iyy = 1.1e-15 with off-diagonal
    terms of 1e-12, so its smallest principal moment is 1e-8 of the others and MuJoCo refuses the
    model ("inertia must have positive eigenvalues").  The merge raises the principal moments below 1e-4 of the
    largest to it about the same axes and warns naming the link; a sound inertia is untouched."""
    import numpy as np
    from lxml import etree

    from assembly import URDFAssemblyManager
    from assembly.inertia import MIN_EIGEN_SHARE

    puller = dict(ixx=1.09317111513898e-07, ixy=-9.31929125413026e-13, ixz=-3.36065188387015e-16,
                  iyy=1.10835075609816e-15, iyz=1.43669784789342e-12, izz=1.09317110675672e-07)
    sound = dict(ixx=1.1e-05, ixy=3.6e-05, ixz=0, iyy=0.000214, iyz=0, izz=0.000224)

    def inertia(d):
        return " ".join(f'{k}="{v!r}"' for k, v in d.items())
    hand = tmp_path / "hand.urdf"
    hand.write_text(f"""<robot name="h">
      <link name="base"><inertial><mass value="0.5"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
      <link name="puller"><inertial><mass value="0.0029"/><inertia {inertia(puller)}/></inertial>
        <collision><geometry><cylinder radius="0.01" length="0.002"/></geometry></collision></link>
      <link name="finger"><inertial><mass value="0.06"/><inertia {inertia(sound)}/></inertial></link>
      <joint name="p" type="prismatic"><parent link="base"/><child link="puller"/><axis xyz="1 0 0"/>
        <limit lower="0" upper="0.01" effort="10" velocity="1"/></joint>
      <joint name="f" type="revolute"><parent link="base"/><child link="finger"/><axis xyz="0 0 1"/>
        <limit lower="0" upper="1" effort="10" velocity="1"/></joint></robot>""")
    mgr = URDFAssemblyManager()
    mgr.add_component("hand", str(hand), root_link="base")
    out = tmp_path / "out" / "h.urdf"
    with caplog.at_level("WARNING"):
        mgr.merge_urdfs(str(out))
    assert "link(s) ['puller'] is not positive definite or nearly so" in caplog.text
    mujoco.MjModel.from_xml_path(str(out))  # raised "inertia must have positive eigenvalues" before

    def tensor(link):
        el = etree.parse(str(out)).find(f"link[@name='{link}']/inertial/inertia")
        xx, xy, xz, yy, yz, zz = (float(el.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    before = np.array([[puller["ixx"], puller["ixy"], puller["ixz"]], [puller["ixy"], puller["iyy"], puller["iyz"]],
                       [puller["ixz"], puller["iyz"], puller["izz"]]])
    w0, V0 = np.linalg.eigh(before)
    assert w0.min() < 1e-7 * w0.max()  # the file's tensor: positive definite in name only
    w = np.diag(V0.T @ tensor("puller") @ V0)  # the same principal axes ...
    np.testing.assert_allclose(V0.T @ tensor("puller") @ V0, np.diag(w), atol=1e-15)
    np.testing.assert_allclose(w, np.maximum(w0, MIN_EIGEN_SHARE * w0.max()), rtol=1e-6)  # ... moments raised
    np.testing.assert_allclose(tensor("finger"), [[1.1e-05, 3.6e-05, 0], [3.6e-05, 0.000214, 0], [0, 0, 0.000224]])
