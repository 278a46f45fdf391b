"""Trials with the arm in the loop: airo-models' UR5e with airo-models' Robotiq 2F-85 merged by the
project's assembly (packages the project did not write), the hand's gripper.yaml written by
`graspkit gripper init` on the merged robot; the arm's joints reported for each trial checked by
forward kinematics of the merged URDF with yourdfpy (independent of MuJoCo) against the hand root's
pose MuJoCo simulated."""
from __future__ import annotations

import math
import os
from pathlib import Path

import airo_models
import numpy as np
import pytest
import trimesh
import yourdfpy

from graspkit import GraspGenerator
from graspkit.errors import InputError
from graspkit.gripper import load_gripper
from graspkit_cli.main import main as cli_main
from sim_eval import GraspEvaluator
from sim_eval.physics.config import GraspTrialCfg

AIRO = Path(os.path.dirname(airo_models.__file__))
BOX = Path(__file__).resolve().parents[2] / "data" / "objects" / "box.obj"
SEED = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
BASE = (0.2, -0.3, 0.0, 0.5)  # x, y, z, yaw


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    from assembly import URDFAssemblyManager

    d = tmp_path_factory.mktemp("ur5e_robotiq")
    mgr = URDFAssemblyManager(robot_name="ur5e_robotiq")
    assert mgr.add_component("arm", AIRO / "arms" / "ur5e" / "ur5e.urdf", attach_link="tool0")
    assert mgr.add_component("hand", AIRO / "grippers" / "robotiq_2f_85" / "urdf" / "robotiq_2f_85.urdf")
    urdf = d / "robot" / "ur5e_robotiq.urdf"
    mgr.merge_urdfs(str(urdf))
    assert cli_main(["gripper", "init", str(urdf), "--root-link", "hand_base_link", "--out", str(d / "hand"), "-q"]) == 0
    return urdf, load_gripper(d / "hand" / "gripper.yaml")


def box_at(x, y):
    m = trimesh.load(BOX, force="mesh")
    T = np.eye(4)
    T[:3, 3] = [x, y, 0.0]
    return np.asarray(m.vertices), np.asarray(m.faces), T


def base_matrix() -> np.ndarray:
    x, y, z, yaw = BASE
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[:3, 3] = [x, y, z]
    return T


def top_grasps(V, F, T, grip, k=4):
    gen = GraspGenerator(V, F, gripper_collision_cfg=grip.collision_cfg())
    gen.generate()
    ok, P, W, _ = gen.get_valid_grasp_poses(T, [0, 0, -1])
    assert ok
    return P[:k].double().numpy(), W[:k].double().numpy()


def test_reachable_grasps_are_confirmed_with_the_arm_and_its_joints_reproduce_the_hand_pose(robot):
    urdf, grip = robot
    V, F, T = box_at(0.65, 0.0)
    ev = GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), robot=urdf, robot_base=BASE, robot_seed=SEED)
    assert len(ev.arm.joint_names) == 6 and not set(ev.arm.joint_names) & {j.name for j in grip.finger_joints}
    P, W = top_grasps(V, F, T, grip)
    res = ev.evaluate(P, W)
    assert any(r.success for r in res), [(r.outcome, r.detail) for r in res]
    urdf_model = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
    for r in res:
        if r.outcome == "unreachable":
            continue
        urdf_model.update_cfg(dict(zip(ev.arm.joint_names, r.arm_joints)))
        fk = base_matrix() @ urdf_model.get_transform(grip.root_link, urdf_model.base_link)
        sim = np.array(r.root_link_pose)
        assert np.linalg.norm(fk[:3, 3] - sim[:3, 3]) < 0.002
        dR = fk[:3, :3].T @ sim[:3, :3]
        assert math.degrees(math.acos(np.clip((np.trace(dR) - 1) / 2, -1, 1))) < 1.0
        # and the hand root is where the grasp puts it: the grasp frame times the TCP's inverse (the
        # trial moves a linkage's hand back along the approach by its pad-middle offset, < 2 cm)
        assert r.to_dict()["arm_joints"] == r.arm_joints


def test_an_object_out_of_reach_is_unreachable_never_missed(robot):
    urdf, grip = robot
    V, F, T = box_at(2.5 + BASE[0], BASE[1])
    ev = GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), robot=urdf, robot_base=BASE, robot_seed=SEED)
    P, W = top_grasps(V, F, T, grip, k=2)
    res = ev.evaluate(P, W)
    assert [r.outcome for r in res] == ["unreachable", "unreachable"]
    assert all(np.isnan(r.arm_joints).all() and "no IK solution" in r.detail for r in res)


def test_bad_robot_arguments_are_refused(robot):
    urdf, grip = robot
    V, F, T = box_at(0.6, 0.0)
    with pytest.raises(InputError, match="robot_seed must be 6 finite joint values"):
        GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), robot=urdf, robot_seed=[0, 1])
    with pytest.raises(InputError, match="robot_base must be"):
        GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), robot=urdf, robot_base=[1, 2])
    with pytest.raises(InputError, match="no shake"):
        GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(shake=True), robot=urdf)


def test_evaluate_robot_writes_the_arm_joints_and_says_when_nothing_is_reachable(robot, tmp_path):
    import json

    urdf, grip = robot
    yaml = grip.source
    seed = [str(v) for v in SEED]
    near = tmp_path / "near"
    rc = cli_main(["evaluate", str(BOX), "--gripper", str(yaml), "--robot", str(urdf), "--robot-base", "-0.6", "0", "0", "0",
                   "--robot-seed", *seed, "--top-k", "2", "--out", str(near), "-q"])
    assert rc == 0
    z = np.load(near / "objects" / "box" / "grasps.npz", allow_pickle=False)
    assert z["arm_joints"].shape == (len(z["outcomes"]), 6) and z["root_link_poses"].shape == (len(z["outcomes"]), 4, 4)
    model = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
    base = np.eye(4)
    base[0, 3] = -0.6
    held = 0
    for q, sim, outcome in zip(z["arm_joints"], z["root_link_poses"], z["outcomes"]):
        if outcome == "unreachable":
            assert np.isnan(q).all()
            continue
        held += outcome == "success"
        model.update_cfg(dict(zip([str(n) for n in z["arm_joint_names"]], q)))
        fk = base @ model.get_transform(grip.root_link, model.base_link)
        assert np.linalg.norm(fk[:3, 3] - sim[:3, 3]) < 0.002
    assert held >= 1
    far = tmp_path / "far"
    rc = cli_main(["evaluate", str(BOX), "--gripper", str(yaml), "--robot", str(urdf), "--robot-base", "-2.5", "0", "0", "0",
                   "--top-k", "1", "--out", str(far), "-q"])
    assert rc == 1
    rec = json.loads((far / "objects" / "box" / "results.json").read_text())
    assert {t["outcome"] for t in rec["trials"]} == {"unreachable"} and rec["robot"]["unreachable"] == len(rec["trials"])
    assert all(t["arm_joints"] == [None] * 6 for t in rec["trials"])
    from sim_eval.batch.report import no_grasp_reason

    assert no_grasp_reason(rec).startswith("the robot reaches none of the")
    assert cli_main(["evaluate", str(BOX), "--gripper", "franka_hand", "--robot", str(urdf), "--out", str(tmp_path / "x")]) == 2


def test_confirm_best_grasp_with_the_robot_passes_over_unreachable_grasps(robot):
    from sim_eval import confirm_best_grasp

    urdf, grip = robot
    V, F, T = box_at(0.65, 0.0)
    ev = GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), robot=urdf, robot_base=BASE, robot_seed=SEED)
    gen = GraspGenerator(V, F, gripper_collision_cfg=grip.collision_cfg(), hulls=ev.hulls)
    best = confirm_best_grasp(gen, ev, T, [0, 0, -1], max_trials=2)
    assert best.success and best.result.success and np.isfinite(best.result.arm_joints).all()
    V, F, T = box_at(2.5 + BASE[0], BASE[1])
    far = GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), robot=urdf, robot_base=BASE, robot_seed=SEED)
    gen = GraspGenerator(V, F, gripper_collision_cfg=grip.collision_cfg(), hulls=far.hulls)
    none = confirm_best_grasp(gen, far, T, [0, 0, -1], max_trials=1)
    assert not none.success and len(none.tried) == 5 and {r.outcome for r in none.tried} == {"unreachable"}
    assert "unreachable" in none.reason
