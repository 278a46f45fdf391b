"""gripper.yaml loader: both shipped grippers, their URDFs, box models and opening maps."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
import yourdfpy

from graspkit.collision import GripperCollisionCfg
from graspkit.errors import GripperError
from graspkit.gripper import GRIPPERS_DIR, list_grippers, load_gripper

NAMES = ["franka_hand", "parallel_jaw"]


def urdf_of(g) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(g.urdf_path), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)


def grasp_frame_pose(robot: yourdfpy.URDF, g, link: str, opening: float) -> np.ndarray:
    """Pose of ``link`` in the grasp frame with the jaws at ``opening``."""
    robot.update_cfg({name: q for name, q in g.joint_values(opening).items()})
    root_to_link = robot.get_transform(frame_to=link, frame_from=g.root_link)
    return np.linalg.inv(g.tcp) @ root_to_link


def test_shipped_grippers_are_listed_and_load():
    assert set(NAMES) <= set(list_grippers())
    for name in NAMES:
        g = load_gripper(name)
        assert g.name == name and g.urdf_path.is_file()
        assert g.source == GRIPPERS_DIR / name / "gripper.yaml"
        cfg = g.collision_cfg()
        assert isinstance(cfg, GripperCollisionCfg)
        assert cfg.max_open_length == g.max_opening == g.box_model.max_open_length
        assert cfg.finger_length == g.box_model.finger_length
        assert isinstance(cfg.max_decomposition_hulls, int)
        np.testing.assert_allclose(g.tcp[:3, :3].T @ g.tcp[:3, :3], np.eye(3), atol=1e-12)
        assert g.actuation.max_finger_force > 0 and g.actuation.speed > 0


def test_load_by_folder_and_by_yaml_path():
    a = load_gripper(GRIPPERS_DIR / "parallel_jaw")
    b = load_gripper(GRIPPERS_DIR / "parallel_jaw" / "gripper.yaml")
    assert a.source == b.source and a.box_model == b.box_model and np.array_equal(a.tcp, b.tcp)


def test_franka_hand_comes_from_the_installed_pybullet_package():
    import pybullet_data

    g = load_gripper("franka_hand")
    assert g.urdf_path == (Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf").absolute()
    assert g.root_link == "panda_hand" and g.max_opening == pytest.approx(0.08)


@pytest.mark.parametrize("name", NAMES)
def test_urdf_has_root_link_and_finger_joints_consistent_with_opening(name):
    g = load_gripper(name)
    robot = urdf_of(g)
    assert g.root_link in robot.link_map
    upper = 0.0
    for fj in g.finger_joints:
        joint = robot.joint_map[fj.name]
        assert joint.type == "prismatic"
        upper += fj.gain * joint.limit.upper
    # the URDF's joint limits give exactly the advertised opening range
    assert g.opening_offset + upper == pytest.approx(g.opening_range[1])


@pytest.mark.parametrize("name", NAMES)
def test_opening_maps_round_trip(name):
    g = load_gripper(name)
    for opening in np.linspace(*g.opening_range, 5):
        q = g.joint_values(float(opening))
        assert g.opening_from_joints(q) == pytest.approx(opening)
        assert g.opening_from_joints([q[j.name] for j in g.finger_joints]) == pytest.approx(opening)
    with pytest.raises(GripperError, match="outside its range"):
        g.joint_values(g.max_opening + 0.01)
    with pytest.raises(GripperError, match="expected 2 joint values"):
        g.opening_from_joints([0.01])
    with pytest.raises(GripperError, match="missing"):
        g.opening_from_joints({})


def _design_boxes(cfg: GripperCollisionCfg, open_length: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """docs/design.md box model: (centre, size) of the left finger, right finger and palm."""
    w = open_length + cfg.open_check_margin
    fx = w / 2 + cfg.x_thickness / 2
    finger = np.array([cfg.x_thickness, cfg.y_thickness, cfg.finger_length])
    palm = np.array(cfg.palm_size)
    return [(np.array([-fx, 0, 0]), finger), (np.array([fx, 0, 0]), finger),
            (np.array([0, 0, -(cfg.finger_length + cfg.root_z_width) / 2]), palm)]


@pytest.mark.parametrize("open_length", [0.0, 0.03, 0.09])
def test_parallel_jaw_urdf_is_exactly_the_box_model(open_length):
    g = load_gripper("parallel_jaw")
    cfg = g.collision_cfg()
    robot = urdf_of(g)
    # the box model at open_length has its fingers where the URDF puts them at open_length + margin
    opening = open_length + cfg.open_check_margin
    for link, (centre, size) in zip(("left_finger", "right_finger", "palm"), _design_boxes(cfg, open_length)):
        (coll,) = robot.link_map[link].collisions
        T = grasp_frame_pose(robot, g, link, opening) @ coll.origin
        np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(T[:3, 3], centre, atol=1e-12)
        np.testing.assert_allclose(coll.geometry.box.size, size, atol=1e-12)
    # and the tcp link of the URDF is the grasp frame
    np.testing.assert_allclose(robot.get_transform("tcp", "palm"), g.tcp, atol=1e-12)


def test_franka_tcp_and_box_model_match_the_real_finger_meshes():
    g = load_gripper("franka_hand")
    cfg = g.collision_cfg()
    robot = urdf_of(g)
    opening = 0.05
    pads = {}
    for link in ("panda_leftfinger", "panda_rightfinger"):
        (coll,) = robot.link_map[link].collisions
        mesh = trimesh.load(str(g.urdf_path.parent / coll.geometry.mesh.filename.replace("package://", "")),
                            force="mesh")
        origin = coll.origin if coll.origin is not None else np.eye(4)
        T = grasp_frame_pose(robot, g, link, opening) @ origin
        pads[link] = trimesh.transform_points(mesh.vertices, T)
    left, right = pads["panda_leftfinger"], pads["panda_rightfinger"]
    # x is the closing axis: the fingers sit on either side, the pads' inner faces at -+opening/2
    inner_left = left[:, 0].max() if left[:, 0].mean() < 0 else left[:, 0].min()
    inner_right = right[:, 0].max() if right[:, 0].mean() < 0 else right[:, 0].min()
    assert sorted([inner_left, inner_right]) == pytest.approx([-opening / 2, opening / 2], abs=2e-4)
    (coll,) = robot.link_map["panda_hand"].collisions
    hand = trimesh.load(str(g.urdf_path.parent / coll.geometry.mesh.filename.replace("package://", "")), force="mesh")
    hand_pts = trimesh.transform_points(hand.vertices, np.linalg.inv(g.tcp))
    palm_face = hand_pts[:, 2].max()  # where the fingers come out of the palm
    for verts in (left, right):
        # the finger box spans the finger from the palm face to the tip, centred on the TCP
        assert palm_face == pytest.approx(-cfg.finger_length / 2, abs=1e-3)
        assert verts[:, 2].max() == pytest.approx(cfg.finger_length / 2, abs=1e-3)
        # the pad (vertices on the inner face) lies inside the finger box, centred across it
        pad = verts[np.abs(np.abs(verts[:, 0]) - opening / 2) < 5e-4]
        assert pad[:, 2].min() >= -cfg.finger_length / 2 - 1e-3 and pad[:, 2].max() <= cfg.finger_length / 2 + 1e-3
        assert (pad[:, 1].min() + pad[:, 1].max()) / 2 == pytest.approx(0.0, abs=1e-3)
        assert np.ptp(pad[:, 1]) <= cfg.y_thickness
    # the palm box reaches back to the hand's back face and has the hand's footprint
    assert hand_pts[:, 2].min() == pytest.approx(-(cfg.finger_length / 2 + cfg.root_z_width), abs=1.5e-3)
    px, py, _ = cfg.palm_size
    assert np.ptp(hand_pts[:, 0]) <= px + 1e-3 and np.ptp(hand_pts[:, 0]) >= px - 5e-3
    assert np.ptp(hand_pts[:, 1]) <= py + 1e-3 and np.ptp(hand_pts[:, 1]) >= py - 5e-3


def _write(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load((GRIPPERS_DIR / "parallel_jaw" / "gripper.yaml").read_text())
    mutate(data)
    folder = tmp_path / "g"
    folder.mkdir(exist_ok=True)
    (folder / "parallel_jaw.urdf").write_bytes((GRIPPERS_DIR / "parallel_jaw" / "parallel_jaw.urdf").read_bytes())
    path = folder / "gripper.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda d: d.pop("root_link"), "root_link"),
        (lambda d: d.update(urdf="missing.urdf"), "does not exist"),
        (lambda d: d.update(urdf="pybullet_data://no/such.urdf"), "does not exist"),
        (lambda d: d["box_model"].pop("finger_length"), "missing \\['finger_length'\\]"),
        (lambda d: d["box_model"].update(colour=1), "unknown \\['colour'\\]"),
        (lambda d: d["box_model"].update(x_thickness=-0.01), "must be > 0"),
        (lambda d: d["box_model"].update(max_decomposition_hulls=2.5), "integer"),
        (lambda d: d["box_model"].update(max_open_length=0.2), "must equal"),
        (lambda d: d["fingers"].update(opening_range=[0.1, 0.0]), "opening_range"),
        (lambda d: d["fingers"].update(joints=[]), "non-empty list"),
        (lambda d: d["fingers"].update(joints=[{"name": "j", "gain": 0.0}]), "sum to 0"),
        (lambda d: d["tcp"].update(xyz=[0, 0]), "three finite numbers"),
        (lambda d: d.pop("actuation"), "actuation"),
        (lambda d: d["actuation"].update(speed="fast"), "finite number"),
    ],
)
def test_malformed_descriptions_raise_gripper_error(tmp_path, mutate, reason):
    with pytest.raises(GripperError, match=reason):
        load_gripper(_write(tmp_path, mutate))


def test_unknown_gripper_and_missing_file(tmp_path):
    with pytest.raises(GripperError, match="unknown gripper 'robotiq'"):
        load_gripper("robotiq")
    with pytest.raises(GripperError, match="not found"):
        load_gripper(tmp_path / "nothing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed")
    with pytest.raises(GripperError, match="cannot read"):
        load_gripper(bad)


def test_loader_does_not_import_assembly_or_sim_eval():
    code = ("import sys, graspkit.gripper as g; g.load_gripper('parallel_jaw').collision_cfg(); "
            "bad = [m for m in ('assembly', 'sim_eval') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parents[2])


def test_a_stored_copy_of_a_description_loads_without_its_files(tmp_path):
    from graspkit.errors import GripperError
    from graspkit.gripper import gripper_from_copy, load_gripper

    g = load_gripper("parallel_jaw")
    assert g.yaml_text == (g.source).read_text() and len(g.digest) == 64
    copy = gripper_from_copy(g.yaml_text, tmp_path / "gone" / "gripper.yaml")  # the URDF is not there
    assert copy.name == g.name and copy.digest == ""
    np.testing.assert_array_equal(copy.tcp, g.tcp)
    assert copy.box_model == g.box_model and copy.opening_range == g.opening_range
    with pytest.raises(GripperError, match="gripper.yaml"):
        gripper_from_copy("name: [broken", tmp_path / "gripper.yaml")


# --- version 2 --------------------------------------------------------------------------------
def _write_v2(tmp_path, mutate) -> Path:
    data = yaml.safe_load((GRIPPERS_DIR / "robotiq_2f_85" / "gripper.yaml").read_text())
    mutate(data)
    path = tmp_path / "v2" / "gripper.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda d: d.update(version=3), "'version' must be 1 or 2"),
        (lambda d: d.update(fingers={"joints": []}), "version-1 sections"),
        (lambda d: d.pop("version"), "version-2 sections"),
        (lambda d: d.update(urdf="pkg://no_such_package_xyz/g.urdf"), "no_such_package_xyz.*not installed"),
        (lambda d: d["drive"].update(joints=[]), "at least one driven joint"),
        (lambda d: d["drive"].update(force=0), "'force' must be > 0"),
        (lambda d: d.update(pads=["left_inner_finger_pad"]), "exactly 2"),
        (lambda d: d["kinematics"].update(q=d["kinematics"]["q"][:-1]), "same number of rows"),
        (lambda d: d["kinematics"].update(q=[[v[0], v[0]] for v in d["kinematics"]["q"]]), "rows of 1"),
        (lambda d: d["kinematics"]["opening"].__setitem__(5, d["kinematics"]["opening"][2]), "monotonically"),
        (lambda d: d.update(opening_range=[0.0, 0.0860]), "not covered by the kinematics table"),
        (lambda d: d["axes"].update(closing=[0.0, 1.0, 0.0]), "axes.closing"),
        # negative is allowed (the palm box rising between the fingers), down to -finger_length
        (lambda d: d["box_model"].update(finger_extension=-d["box_model"]["finger_length"] - 0.01), "finger_extension"),
    ],
)
def test_malformed_version_2_descriptions_raise_gripper_error(tmp_path, mutate, reason):
    with pytest.raises(GripperError, match=reason):
        load_gripper(_write_v2(tmp_path, mutate))


@pytest.mark.parametrize("name", ["robotiq_2f_85", "schunk_egk40"])
def test_version_2_tables_round_trip_and_the_tcp_follows_the_pads(name):
    g = load_gripper(name)
    for opening in np.linspace(*g.opening_range, 7):
        q = g.joint_values(float(opening))
        assert g.opening_from_joints(q) == pytest.approx(opening, abs=1e-9)
    # the TCP at an opening is the table's pad middle there (the reference TCP at the widest)
    np.testing.assert_allclose(g.tcp_at(g.max_opening)[:3, 3], g.tcp[:3, 3], atol=1e-6)
    for k in range(len(g.table_opening)):
        if g.opening_range[0] <= g.table_opening[k] <= g.opening_range[1]:
            np.testing.assert_allclose(g.tcp_at(float(g.table_opening[k]))[:3, 3],
                                       g.table_tcp[k] + (g.tcp[:3, 3] - g.table_tcp[-1]), atol=1e-9)
    cfg = g.collision_cfg()
    assert (cfg.tcp_shift is not None) == (name == "robotiq_2f_85")  # the linkage's pads move along the approach
    if cfg.tcp_shift is not None:
        assert max(dz for _, dz in cfg.tcp_shift) == pytest.approx(0.0141, abs=5e-4)
