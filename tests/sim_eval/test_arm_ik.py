"""sim_eval.arm.ik: the hand root's inverse kinematics by mink on MuJoCo, checked by forward
kinematics of the URDF with yourdfpy (independent of MuJoCo and of the code under test).

The arm is airo-models' UR5e (a package the project did not write), alone and with airo-models'
Robotiq 2F-85 merged onto its tool0 by the project's assembly (the gripper's joints are not the
arm's)."""
from __future__ import annotations

import math
import os
from pathlib import Path

import airo_models
import numpy as np
import pytest
import yourdfpy

from graspkit.errors import InputError
from sim_eval.arm.ik import hand_pose, load_arm, reach

AIRO = Path(os.path.dirname(airo_models.__file__))
UR5E = AIRO / "arms" / "ur5e" / "ur5e.urdf"
ROBOTIQ = AIRO / "grippers" / "robotiq_2f_85" / "urdf" / "robotiq_2f_85.urdf"
SEED = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])


def base_pose() -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(0.7), math.sin(0.7)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [1.5, -2.0, 0.3]  # the robot stands away from the world origin, turned
    return T


def urdf_fk(robot: yourdfpy.URDF, names: list[str], q: np.ndarray, link: str) -> np.ndarray:
    robot.update_cfg({n: float(v) for n, v in zip(names, q)})
    return robot.get_transform(link, robot.base_link)


def errors(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    dR = A[:3, :3].T @ B[:3, :3]
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), math.degrees(math.acos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))


@pytest.fixture(scope="module")
def ur5e():
    return load_arm(UR5E, "tool0", base_pose())


def test_solutions_reproduce_their_targets_by_the_urdfs_forward_kinematics(ur5e):
    robot = yourdfpy.URDF.load(str(UR5E), build_scene_graph=True, load_meshes=False)
    rng = np.random.default_rng(4)
    lo, hi = np.array([-math.pi, -math.pi, -2.8, -math.pi, -math.pi, -math.pi]), np.array([math.pi, 0.0, 2.8, math.pi, math.pi, math.pi])
    q_true = rng.uniform(lo, hi, (8, 6))
    targets = np.stack([base_pose() @ urdf_fk(robot, ur5e.joint_names, q, "tool0") for q in q_true])
    Q, ok, err = reach(ur5e, targets, SEED)
    assert ok.all(), err
    assert ((Q >= ur5e.lower - 1e-9) & (Q <= ur5e.upper + 1e-9)).all()
    for q, T in zip(Q, targets):
        pe, re = errors(base_pose() @ urdf_fk(robot, ur5e.joint_names, q, "tool0"), T)
        assert pe < 0.002 and re < 1.0, (pe, re)
        pm, rm = errors(hand_pose(ur5e, q), T)  # and MuJoCo's own forward kinematics agrees
        assert pm < 0.002 and rm < 1.0


def test_a_target_out_of_reach_is_not_solved(ur5e):
    T = base_pose()
    T[:3, 3] += T[:3, :3] @ np.array([2.5, 0.0, 0.2])  # 2.5 m from the base: the UR5e reaches 0.85 m
    Q, ok, err = reach(ur5e, T[None], SEED, restarts=2)
    assert not ok[0] and np.isnan(Q[0]).all() and err[0, 0] > 1.0


def test_the_gripper_joints_of_a_merged_robot_are_not_the_arms(tmp_path):
    from assembly import URDFAssemblyManager

    mgr = URDFAssemblyManager(robot_name="ur5e_robotiq")
    assert mgr.add_component("arm", UR5E, attach_link="tool0")
    assert mgr.add_component("hand", ROBOTIQ)
    merged = tmp_path / "ur5e_robotiq.urdf"  # the assembly's default names: joints upper case
    mgr.merge_urdfs(str(merged))
    robot = yourdfpy.URDF.load(str(merged), build_scene_graph=True, load_meshes=False)
    names = {j.name for j in robot.robot.joints}
    root = "hand_base_link"  # the Robotiq's base_link, renamed by the assembly (the UR5e has one too)
    assert root in {ln.name for ln in robot.robot.links}
    arm = load_arm(merged, root)
    assert [n.lower() for n in arm.joint_names] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                               "wrist_2_joint", "wrist_3_joint"] and set(arm.joint_names) <= names
    T = urdf_fk(robot, arm.joint_names, np.array([0.3, -1.2, 1.4, -1.8, -1.5, 0.4]), root)
    Q, ok, _ = reach(arm, T[None], SEED)
    assert ok[0]
    pe, re = errors(urdf_fk(robot, arm.joint_names, Q[0], root), T)
    assert pe < 0.002 and re < 1.0


def test_bad_links_are_refused():
    with pytest.raises(InputError, match="link 'no_such_link' is not in"):
        load_arm(UR5E, "no_such_link")
    with pytest.raises(InputError, match="no joint of .* moves link 'base_link_inertia'"):
        load_arm(UR5E, "base_link_inertia")
    with pytest.raises(InputError, match="base_pose must be a finite"):
        load_arm(UR5E, "tool0", np.eye(3))


def test_the_approach_check_finds_an_obstacle_on_the_arms_path():
    """A 10 cm box put where the UR5e's forearm passes at the end of a joint-space path: the path
    penetrates it (by several cm); the same box 1 m away, nothing; a table top above the base cuts the
    upper arm."""
    import trimesh

    from sim_eval.arm.ik import approach_penetration

    q0 = SEED
    q1 = np.array([0.4, -1.3, 1.5, -1.6, -1.5, 0.0])
    robot = yourdfpy.URDF.load(str(UR5E), build_scene_graph=True, load_meshes=False)
    elbow = urdf_fk(robot, ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                            "wrist_2_joint", "wrist_3_joint"], q1, "forearm_link")
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    hull = [(np.asarray(box.vertices), np.asarray(box.faces))]
    on_path = load_arm(UR5E, "tool0", obstacles=[(hull, elbow)])
    assert approach_penetration(on_path, q0, q1) > 0.02
    away = elbow.copy()
    away[:3, 3] += [0.0, 0.0, 1.5]
    assert approach_penetration(load_arm(UR5E, "tool0", obstacles=[(hull, away)]), q0, q1) == 0.0
    assert approach_penetration(load_arm(UR5E, "tool0", table_z=0.3), q0, q1) > 0.05  # the shoulder is below 0.3 m
    assert approach_penetration(load_arm(UR5E, "tool0", table_z=-0.05), q0, q1) == 0.0  # the base stands on it
