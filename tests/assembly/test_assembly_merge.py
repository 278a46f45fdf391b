"""The three reference assemblies: each loads in yourdfpy with every mesh, has the composed forward
kinematics, and compiles in MuJoCo (whose own kinematics must agree)."""

from __future__ import annotations

import mujoco
import numpy as np
import yourdfpy
from lxml import etree

from assembly import URDFAssemblyManager, matrix_from_xyz_rpy
from assembly_testlib import DATA, MOUNT, PANDA, PARALLEL_JAW, files_under, fk, load_checked, rot, trans

MOUNT_Q = {"MOUNT_X_JOINT": 0.1, "MOUNT_Y_JOINT": -0.2, "MOUNT_Z_JOINT": 0.3,
           "MOUNT_ROLL_JOINT": 0.4, "MOUNT_PITCH_JOINT": -0.5, "MOUNT_YAW_JOINT": 0.6}


def mount_fk(q: dict[str, float]) -> np.ndarray:
    return (trans(q["MOUNT_X_JOINT"], q["MOUNT_Y_JOINT"], q["MOUNT_Z_JOINT"])
            @ rot("x", q["MOUNT_ROLL_JOINT"]) @ rot("y", q["MOUNT_PITCH_JOINT"])
            @ rot("z", q["MOUNT_YAW_JOINT"]))


def mujoco_pose(model: mujoco.MjModel, q: dict[str, float], body: str) -> np.ndarray:
    data = mujoco.MjData(model)
    for name, value in q.items():
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    T = np.eye(4)
    T[:3, :3] = data.body(body).xmat.reshape(3, 3)
    T[:3, 3] = data.body(body).xpos
    return T


def test_mount_plus_parallel_jaw(layout):
    _, out = layout
    A_arm = matrix_from_xyz_rpy([0.0, 0.0, 0.5], [0.0, 0.0, 0.0])
    A_hand = matrix_from_xyz_rpy([0.0, 0.0, 0.02], [0.1, 0.2, 0.3])
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", MOUNT, A_arm)
    assert mgr.add_component("hand", PARALLEL_JAW, A_hand)
    robot_el = mgr.merge_urdfs(out / "robot.urdf")
    path = out / "robot.urdf"
    assert path.is_file()
    assert robot_el.tag == "robot"

    robot = load_checked(path)
    assert {"base_link", "mount_base", "flange", "palm", "left_finger", "right_finger", "tcp"} <= set(robot.link_map)
    expected = A_arm @ mount_fk(MOUNT_Q) @ A_hand
    np.testing.assert_allclose(fk(robot, "palm", MOUNT_Q), expected, atol=1e-9)
    # the mimic joint follows its renamed leader
    assert robot.joint_map["RIGHT_FINGER_JOINT"].mimic.joint == "LEFT_FINGER_JOINT"

    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.njnt == 8 and model.neq == 1  # 6 mount + 2 fingers; the mimic as an equality
    np.testing.assert_allclose(mujoco_pose(model, MOUNT_Q, "palm"), expected, atol=1e-6)


def test_mount_plus_franka_hand_subtree(layout):
    _, out = layout
    A_hand = matrix_from_xyz_rpy([0.0, 0.0, 0.0], [0.0, 0.0, -0.7853981633974483])
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", MOUNT)
    assert mgr.add_component("hand", PANDA, A_hand, root_link="panda_hand")
    mgr.merge_urdfs(out / "robot.urdf")
    path = out / "robot.urdf"

    root = etree.parse(str(path)).getroot()
    links = {el.get("name") for el in root.findall("link")}
    assert {"panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_grasptarget"} <= links
    assert not any(name.startswith("panda_link") for name in links)  # only the hand subtree
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename")
        assert not filename.startswith(("package://", "/", "file:")) and ".." not in filename
        assert filename.startswith("meshes/hand/")
        assert (out / filename).is_file()
    # the OBJ material library and its texture came along
    assert (out / "meshes/hand/visual/hand.mtl").is_file()
    assert (out / "meshes/hand/visual/colors.png").is_file()
    assert all(out in p.parents for p in files_under(out))

    robot = load_checked(path)
    q = dict(MOUNT_Q, PANDA_FINGER_JOINT1=0.03)
    np.testing.assert_allclose(fk(robot, "panda_hand", q), mount_fk(q) @ A_hand, atol=1e-9)
    left = fk(robot, "panda_leftfinger", q)
    right = fk(robot, "panda_rightfinger", q)
    # mimic: both fingers 3 cm out along the hand's y axis
    hand = mount_fk(q) @ A_hand
    np.testing.assert_allclose(np.linalg.inv(hand) @ left[:, 3], [0, 0.03, 0.0584, 1], atol=1e-9)
    np.testing.assert_allclose(np.linalg.inv(hand) @ right[:, 3], [0, -0.03, 0.0584, 1], atol=1e-9)

    model = mujoco.MjModel.from_xml_path(str(path))
    # one mesh geom per collision mesh of the merged URDF (visuals are discarded for MuJoCo); how
    # many mesh assets MuJoCo makes of the two fingers' shared finger.obj is its own business
    collision_meshes = len(etree.parse(str(path)).getroot().findall("link/collision/geometry/mesh"))
    assert collision_meshes == 3
    assert int((model.geom_type == mujoco.mjtGeom.mjGEOM_MESH).sum()) == collision_meshes
    np.testing.assert_allclose(mujoco_pose(model, MOUNT_Q, "panda_hand"), mount_fk(MOUNT_Q) @ A_hand, atol=1e-6)


def test_four_component_robot_with_camera(layout):
    _, out = layout
    T_chassis = matrix_from_xyz_rpy([0.0, 0.0, 0.15], [0.0, 0.0, 0.0])
    T_torso = matrix_from_xyz_rpy([-0.1, 0.0, 0.0], [0.0, 0.0, 0.1])
    T_left = matrix_from_xyz_rpy([0.0, 0.25, 0.0], [-1.5707963267948966, 0.0, 0.0])
    T_right = matrix_from_xyz_rpy([0.0, -0.25, 0.0], [1.5707963267948966, 0.0, 0.0])
    T_lhand = matrix_from_xyz_rpy([0, 0, 0], [0, 0, -0.7853981633974483])
    T_rhand = matrix_from_xyz_rpy([0, 0, 0.01], [0, 0, 0.5])
    T_cam = matrix_from_xyz_rpy([0.05, 0.0, 0.03], [0.0, -0.3, 0.0])

    mgr = URDFAssemblyManager()
    assert mgr.add_component("chassis", DATA / "chassis.urdf", T_chassis, wheel_type="differential",
                             attach_link="top_plate")
    assert mgr.add_component("torso", DATA / "torso.urdf", T_torso)
    for side, T_arm, T_hand in (("left", T_left, T_lhand), ("right", T_right, T_rhand)):
        assert mgr.add_component(f"{side}_arm", PANDA, T_arm, root_link="panda_link0", tip_link="panda_link8")
        assert mgr.add_component(f"{side}_hand", PANDA, T_hand, root_link="panda_hand")
    assert mgr.attach_sensor("wrist_cam", DATA / "camera.urdf", "left_hand", "panda_hand", T_cam,
                             sensor_type="camera")
    assert set(mgr.get_attached_sensors()) == {"wrist_cam"}
    mgr.merge_urdfs(out / "robot.urdf")
    path = out / "robot.urdf"

    robot = load_checked(path)
    links = set(robot.link_map)
    for side in ("left", "right"):
        assert {f"{side}_panda_link0", f"{side}_panda_link8", f"{side}_panda_hand",
                f"{side}_panda_leftfinger"} <= links
        assert f"{side.upper()}_PANDA_JOINT1" in robot.joint_map
        # the arm stops at panda_link8: its own copy of the hand is not included
        assert f"{side}_panda_link8" in links and f"{side}_panda_grasptarget" in links
    assert "panda_hand" not in links and "panda_link0" not in links
    assert {"wrist_cam_camera_link", "wrist_cam_optical_frame"} <= links
    assert robot.joint_map["RIGHT_PANDA_FINGER_JOINT2"].mimic.joint == "RIGHT_PANDA_FINGER_JOINT1"
    assert robot.joint_map["LEFT_PANDA_JOINT1"].parent == "left_panda_link0"

    # connection rules: base_link -> chassis -> torso (at the chassis attach link) -> arms -> hands
    assert robot.joint_map["CHASSIS_ATTACH_JOINT"].parent == "base_link"
    assert robot.joint_map["TORSO_ATTACH_JOINT"].parent == "top_plate"
    assert robot.joint_map["LEFT_ARM_ATTACH_JOINT"].parent == "shoulder"
    assert robot.joint_map["RIGHT_HAND_ATTACH_JOINT"].parent == "right_panda_link8"
    assert robot.joint_map["WRIST_CAM_ATTACH_JOINT"].parent == "left_panda_hand"

    panda = yourdfpy.URDF.load(str(PANDA), build_scene_graph=True, load_meshes=False)
    P08 = panda.get_transform(frame_to="panda_link8", frame_from="panda_link0")
    plate = matrix_from_xyz_rpy([0.05, 0, 0.1], [0, 0, 0.2])
    lift = 0.12
    torso_top = T_chassis @ plate @ T_torso @ trans(0, 0, 0.4 + lift) @ trans(0, 0, 0.1)
    cfg = {"LIFT_JOINT": lift}
    np.testing.assert_allclose(fk(robot, "right_panda_hand", cfg), torso_top @ T_right @ P08 @ T_rhand, atol=1e-9)
    np.testing.assert_allclose(fk(robot, "wrist_cam_camera_link", cfg),
                               torso_top @ T_left @ P08 @ T_lhand @ T_cam, atol=1e-9)

    # materials: both arms define panda_white; the second copy is prefixed; references follow
    root = etree.parse(str(path)).getroot()
    mats = {m.get("name") for m in root.iter("material") if m.find("color") is not None}
    assert {"panda_white", "right_panda_white"} <= mats
    right_link1 = root.find("link[@name='right_panda_link1']")
    assert right_link1.find("visual/material").get("name") == "right_panda_white"
    # the torso's material 'grey' collides with the chassis' one
    assert root.find("link[@name='torso_base']/visual/material").get("name") == "torso_grey"
    # transmission and gazebo references followed the renames (case policy applied)
    trans_el = root.find("transmission")
    assert trans_el.find("joint").get("name") == "LEFT_WHEEL_JOINT"
    assert {g.get("reference") for g in root.findall("gazebo")} == {"left_wheel", "LEFT_WHEEL_JOINT"}

    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.njnt == 2 + 1 + 2 * 7 + 2 * 2  # wheels, lift, arm joints, finger joints
    assert all(out in p.parents for p in files_under(out))
