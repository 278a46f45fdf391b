"""The shipped gripper descriptions assemble onto the floating mount as the simulator builds them."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from assembly import URDFAssemblyManager, matrix_from_xyz_rpy
from assembly_testlib import MOUNT, fk, load_checked
from graspkit.gripper import load_gripper


@pytest.mark.parametrize("name", ["parallel_jaw", "franka_hand"])
def test_gripper_on_floating_mount(name, layout):
    _, out = layout
    g = load_gripper(name)
    mgr = URDFAssemblyManager()
    mgr.name_case = {"joint": "original", "link": "original"}
    assert mgr.add_component("arm", MOUNT, attach_link="flange")
    assert mgr.add_component("hand", g.urdf_path, root_link=g.root_link)
    path = out / f"{name}.urdf"
    mgr.merge_urdfs(path)
    robot = load_checked(path)
    assert {j.name for j in g.finger_joints} <= set(robot.joint_map)
    q = {"mount_x_joint": 0.2, "mount_z_joint": 0.4, "mount_pitch_joint": 0.3}
    q.update(g.joint_values(0.5 * g.max_opening))
    expected_root = matrix_from_xyz_rpy([0.2, 0, 0.4], [0, 0.3, 0])
    np.testing.assert_allclose(fk(robot, g.root_link, q), expected_root, atol=1e-9)
    tcp = fk(robot, g.root_link, q) @ g.tcp
    np.testing.assert_allclose(tcp[:3, 3], expected_root[:3, :3] @ g.tcp[:3, 3] + expected_root[:3, 3], atol=1e-9)

    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    for jname, value in q.items():
        data.qpos[model.joint(jname).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.body(g.root_link).xpos, expected_root[:3, 3], atol=1e-6)
    for fj in g.finger_joints:
        assert model.joint(fj.name).type == mujoco.mjtJoint.mjJNT_SLIDE
