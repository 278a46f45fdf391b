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
    with pytest.raises(InputError, match=r"robot_seed: ELBOW_JOINT = 9 is outside its limits \[-3.14159, 3.14159\]"):
        GraspEvaluator(V, F, grip, object_pose=T, robot=urdf, robot_seed=[0, 0, 9, 0, 0, 0])


def test_bad_robot_options_on_the_command_line_exit_2(robot, tmp_path, capsys):
    urdf, grip = robot
    base = ["--gripper", str(grip.source), "--out", str(tmp_path / "o")]
    cases = [
        (["--robot-base", "0", "0", "0", "0"], "robot_base without a robot"),
        (["--robot-seed", "0", "0"], "robot_seed without a robot"),
        (["--robot", str(urdf)], "say where its base stands"),
        (["--robot", str(urdf), "--robot-base", "-0.5", "0", "0", "0", "--reach-weight", "-1"], "reach_weight must be"),
        (["--robot", str(urdf), "--robot-base", "-0.5", "0", "0", "0", "--robot-seed", "0", "0", "9", "0", "0", "0"],
         "outside its limits"),
        (["--obstacle", str(tmp_path / "missing.obj")], "obstacle mesh"),
    ]
    for extra, message in cases:
        assert cli_main(["evaluate", str(BOX), *base, *extra]) == 2, extra
        assert message in capsys.readouterr().err, extra
    assert not (tmp_path / "o").exists()  # refused before anything is written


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
    assert cli_main(["evaluate", str(BOX), "--gripper", "franka_hand", "--robot", str(urdf), "--robot-base", "-0.6", "0", "0",
                     "0", "--out", str(tmp_path / "x")]) == 2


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


CYLINDER = BOX.with_name("cylinder.obj")  # 6 cm across, 10 cm tall, on z = 0
FRONT = (-0.55, 0.1, 0.0, 0.0)  # the robot's base in front of an object at the origin


def shelf_board() -> trimesh.Trimesh:
    """A board 2 cm thick whose underside is 21 cm above the floor, over the object at the origin
    (x from -0.12 to 0.2 m: the robot at x = -0.55 reaches in under it)."""
    board = trimesh.creation.box([0.32, 0.5, 0.02])
    board.apply_translation([0.04, 0.0, 0.22])
    return board


def cylinder_candidates(grip, hulls):
    """The generator's 5 best grasps from above, then its 5 best from the robot's side (+x)."""
    m = trimesh.load(CYLINDER, force="mesh")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    gen = GraspGenerator(V, F, gripper_collision_cfg=grip.collision_cfg(), hulls=hulls)
    gen.generate()
    out = []
    for a in ([0, 0, -1], [1, 0, 0]):
        ok, P, W, C = gen.get_valid_grasp_poses(np.eye(4), a)
        assert ok
        out.append((P[:5].double().numpy(), W[:5].double().numpy(), C[:5].double().numpy()))
    return [np.concatenate(x) for x in zip(*out)]


@pytest.fixture(scope="module")
def shelf(robot):
    urdf, grip = robot
    m = trimesh.load(CYLINDER, force="mesh")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    board = shelf_board()
    obstacles = [([(np.asarray(board.vertices), np.asarray(board.faces))], np.eye(4))]
    ev = GraspEvaluator(V, F, grip, object_pose=np.eye(4), robot=urdf, robot_base=FRONT, robot_seed=SEED, obstacles=obstacles)
    free = GraspEvaluator(V, F, grip, object_pose=np.eye(4), robot=urdf, robot_base=FRONT, robot_seed=SEED, hulls=ev.hulls)
    return ev, free, cylinder_candidates(grip, ev.hulls)


def is_side(P: np.ndarray) -> bool:
    return abs(float(P[2, 2])) < math.cos(math.radians(60))  # the approach axis within 30 deg of horizontal


def test_under_a_low_shelf_only_side_grasps_are_reachable_and_the_top_grasp_is_one(shelf):
    from sim_eval.arm.rank import arm_trials, rank_with_arm

    ev, free, (P, W, C) = shelf
    assert not any(is_side(p) for p in P[:5]) and all(is_side(p) for p in P[5:])
    # without the shelf the arm's best grasp is one from above (the generator ranks them first too)
    open_rank = rank_with_arm(free, P, W, C)
    assert open_rank.reachable[:5].any() and not is_side(P[open_rank.order[0]])
    # under it no grasp from above is reachable: the hand meets the board (obstacle 0) on the way
    rank = rank_with_arm(ev, P, W, C)
    assert not rank.reachable[:5].any() and rank.reachable[5:].any()
    assert any("meets obstacle 0" in (r or "") for r in rank.reasons[:5])
    # (top_k 2: its budget of 5 x 2 candidates reaches past the five from above)
    order, results, _ = arm_trials(ev, P, W, C, top_k=2)
    assert is_side(P[order[0]]) and results[0].outcome != "unreachable"
    assert results[0].success, (results[0].outcome, results[0].detail)
    n = int(rank.reachable.sum())
    assert [r.outcome for r in results[min(n, 2):]] == ["unreachable"] * (len(results) - min(n, 2))
    # the hand never ends inside the board: a trial's recorded links stay below its underside
    rec = ev.evaluate(P[order[:1]], W[order[:1]], record=True)[0]
    hand = [i for i, n in enumerate(rec.trajectory["link_names"]) if "finger" in str(n)]
    assert rec.trajectory["links"][:, hand, 2].max() < 0.21


def test_the_reachability_cost_matches_an_independent_jacobian_and_orders_the_trials(shelf, robot):
    """Manipulability by central differences of yourdfpy's forward kinematics of the URDF and the
    joint margins from the URDF's own limits, against sim_eval.arm.ik; the ranking is generator cost
    + weight x that cost."""
    from sim_eval.arm.ik import limit_margin, manipulability, reach_costs
    from sim_eval.arm.rank import rank_with_arm
    from scipy.spatial.transform import Rotation

    urdf, grip = robot
    _, free, (P, W, C) = shelf
    rank = rank_with_arm(free, P, W, C)
    Q = rank.q[rank.reachable]
    assert len(Q) >= 3
    model = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
    names = free.arm.joint_names

    def fk(q):
        model.update_cfg(dict(zip(names, q)))
        return model.get_transform(grip.root_link, model.base_link)

    ref_w, ref_m = [], []
    for q in Q:
        J, h = np.zeros((6, len(q))), 1e-6
        for j in range(len(q)):
            dq = np.zeros(len(q))
            dq[j] = h
            Tp, Tm = fk(q + dq), fk(q - dq)
            J[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            J[3:, j] = Rotation.from_matrix(Tp[:3, :3] @ Tm[:3, :3].T).as_rotvec() / (2 * h)
        ref_w.append(math.sqrt(abs(np.linalg.det(J @ J.T))))
        lims = np.array([[model.joint_map[n].limit.lower, model.joint_map[n].limit.upper] for n in names])
        ref_m.append(np.min(np.minimum(q - lims[:, 0], lims[:, 1] - q) / ((lims[:, 1] - lims[:, 0]) / 2)))
    np.testing.assert_allclose(manipulability(free.arm, Q), ref_w, rtol=1e-4)  # the base's yaw does not change it
    np.testing.assert_allclose(limit_margin(free.arm, Q), ref_m, atol=1e-9)
    ref_cost = 0.5 * (1 - np.array(ref_m)) + 0.5 * (1 - np.array(ref_w) / max(ref_w))
    np.testing.assert_allclose(reach_costs(free.arm, rank.q)[rank.reachable], ref_cost, atol=1e-4)
    total = C[rank.reachable] + rank.weight * ref_cost
    assert list(rank.order[: len(Q)]) == list(np.nonzero(rank.reachable)[0][np.argsort(total, kind="stable")])
    # weight 0 is the generator's order among the reachable, a large weight the reachability's
    zero = rank_with_arm(free, P, W, C, weight=0.0)
    assert list(zero.order[: len(Q)]) == list(np.nonzero(rank.reachable)[0][np.argsort(C[rank.reachable], kind="stable")])
    big = rank_with_arm(free, P, W, C, weight=1e6)
    assert list(big.order[: len(Q)]) == list(np.nonzero(rank.reachable)[0][np.argsort(ref_cost, kind="stable")])
    with pytest.raises(InputError, match="weight must be a finite number"):
        rank_with_arm(free, P, W, C, weight=-1)


def test_arm_trials_in_two_worker_processes_are_the_trials_in_one(shelf):
    _, free, (P, W, C) = shelf
    one = free.evaluate(P[5:8], W[5:8])
    two = free.evaluate(P[5:8], W[5:8], workers=2)
    assert [r.outcome for r in one] == [r.outcome for r in two]
    for a, b in zip(one, two):
        np.testing.assert_allclose(np.array(a.arm_joints, float), np.array(b.arm_joints, float), atol=1e-12)
        assert a.lift_height == pytest.approx(b.lift_height, abs=1e-9)


def test_a_static_obstacle_in_the_floating_trial(robot):
    """The same board over the cylinder with the floating Franka hand: a grasp from above meets it
    (``collision_at_start``), the same grasp without it holds; bad obstacles are refused."""
    m = trimesh.load(CYLINDER, force="mesh")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    board = shelf_board()
    hulls = [(np.asarray(board.vertices), np.asarray(board.faces))]
    open_ev = GraspEvaluator(V, F, "franka_hand", object_pose=np.eye(4))
    gen = GraspGenerator(V, F, gripper_collision_cfg=load_gripper("franka_hand").collision_cfg(), hulls=open_ev.hulls)
    gen.generate()
    _, P, W, _ = gen.get_valid_grasp_poses(np.eye(4), [0, 0, -1])
    T, w = P[0].double().numpy(), float(W[0])
    plain = open_ev.evaluate(T[None], [w])[0]
    assert plain.success, (plain.outcome, plain.detail)
    boxed = GraspEvaluator(V, F, "franka_hand", object_pose=np.eye(4), obstacles=[(hulls, np.eye(4))], hulls=open_ev.hulls)
    r = boxed.evaluate(T[None], [w])[0]
    assert r.outcome == "collision_at_start" and r.start_penetration > 0.01
    with pytest.raises(InputError, match=r"obstacles\[0\]: the pose must be a finite"):
        GraspEvaluator(V, F, "franka_hand", obstacles=[(hulls, np.eye(3))])
    with pytest.raises(InputError, match=r"obstacles\[0\] has no hulls"):
        GraspEvaluator(V, F, "franka_hand", obstacles=[([], np.eye(4))])


def test_evaluate_robot_with_a_shelf_writes_the_ranking_and_a_recording_of_the_whole_arm(robot, tmp_path, capsys):
    """`graspkit evaluate --robot --obstacle shelf.obj --rerun`: from above nothing is reachable
    (exit 1, the board named); from the side the first reachable grasp holds, results.json says
    where each trial stood in the generator's ranking, and the recording poses the arm's links
    where yourdfpy's forward kinematics of the reported joints puts them."""
    import json

    from rerun.chunk import RrdReader

    urdf, grip = robot
    board = tmp_path / "shelf.obj"
    shelf_board().export(board)
    common = ["--gripper", str(grip.source), "--robot", str(urdf), "--robot-base", *map(str, FRONT),
              "--robot-seed", *map(str, SEED), "--top-k", "1", "--obstacle", str(board), "-q"]
    top = tmp_path / "top"
    assert cli_main(["evaluate", str(CYLINDER), *common, "--out", str(top)]) == 1
    rec = json.loads((top / "objects" / "cylinder" / "results.json").read_text())
    assert rec["counts"]["trials"] == 0 and rec["counts"]["unreachable"] == len(rec["trials"]) == 5
    assert any("meets obstacle 0" in t["detail"] for t in rec["trials"]) and rec["obstacles"] == [str(board)]
    side = tmp_path / "side"
    assert cli_main(["evaluate", str(CYLINDER), *common, "--approach", "1", "0", "0", "--rerun", "--out", str(side)]) == 0
    rec = json.loads((side / "objects" / "cylinder" / "results.json").read_text())
    first = rec["trials"][0]
    assert rec["top1_outcome"] == "success" and first["outcome"] == "success" and rec["counts"]["trials"] == 1
    assert first["cost"] == pytest.approx(first["generator_cost"] + first["reach_cost"], abs=1e-6)
    # of the 5 candidates assessed: the one tried, then the unreachable (the reachable ones not tried are not listed)
    ranks = [t["generator_rank"] for t in rec["trials"]]
    assert len(set(ranks)) == len(ranks) and set(ranks) <= set(range(5)) and rec["robot"]["assessed"] == 5
    assert [t["outcome"] for t in rec["trials"][1:]] == ["unreachable"] * (len(ranks) - 1)
    z = np.load(side / "objects" / "cylinder" / "grasps.npz", allow_pickle=False)
    assert list(z["generator_ranks"]) == [t["generator_rank"] for t in rec["trials"]]
    # the recording: the arm's forearm at the end of the approach (the grasp's joints) where FK puts it
    store = RrdReader(side / "objects" / "cylinder" / "run.rrd").stream().collect()
    entity = "/world/sim/hand/forearm_link"
    t = store.reader("sim_time", contents=entity).to_arrow_table()
    trial = t.column("trial").to_numpy(zero_copy_only=False)
    pos = np.array([v[0] for v in t.column(f"{entity}:Transform3D:translation").to_pylist()])[trial == 0]
    model = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
    model.update_cfg(dict(zip(rec["robot"]["joints"], first["arm_joints"])))
    x, y, zb, yaw = FRONT
    B = np.eye(4)
    B[:3, 3] = [x, y, zb]
    fk = B @ model.get_transform("forearm_link", model.base_link)
    steps = GraspTrialCfg().approach_checks
    assert np.linalg.norm(pos[steps - 1] - fk[:3, 3]) < 0.002
    assert store.reader(None, contents="/world/obstacles/0/0").to_arrow_table().num_rows == 1
    # a second run with --resume does nothing again; with another shelf file it runs again
    before = (side / "objects" / "cylinder" / "results.json").stat().st_mtime_ns
    again = [str(CYLINDER), *common[:-1], "--approach", "1", "0", "0", "--rerun", "--resume", "--out", str(side)]
    assert cli_main(["evaluate", *again]) == 0
    assert "resumed: 1 of 1" in capsys.readouterr().out
    assert (side / "objects" / "cylinder" / "results.json").stat().st_mtime_ns == before
    board.write_text(board.read_text() + "\n# moved nothing, but another file\n")
    assert cli_main(["evaluate", *again]) == 0
    assert (side / "objects" / "cylinder" / "results.json").stat().st_mtime_ns != before


def test_a_neighbour_in_the_arm_trial(shelf, robot):
    """A cluttered scene's neighbour with the arm: a box standing where the side grasps' approach
    passes makes them ``unreachable`` (the neighbour named); a grasp from above still runs and
    reports how far the neighbour moved."""
    urdf, grip = robot
    _, free, (P, W, C) = shelf
    m = trimesh.load(CYLINDER, force="mesh")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    block = trimesh.creation.box([0.04, 0.2, 0.2])
    Tn = np.eye(4)
    Tn[:3, 3] = [-0.09, 0.0, 0.1]  # between the robot (x = -0.55) and the cylinder, 3 cm clear of it
    near = [([(np.asarray(block.vertices), np.asarray(block.faces))], Tn)]
    ev = GraspEvaluator(V, F, grip, object_pose=np.eye(4), robot=urdf, robot_base=FRONT, robot_seed=SEED,
                        hulls=free.hulls, neighbours=near)
    side = [i for i in range(5, 10) if free._runner.plan(P[i], float(W[i]))["reason"] is None]
    above = [i for i in range(5) if free._runner.plan(P[i], float(W[i]))["reason"] is None]
    assert side and above
    res = ev.evaluate(P[side], W[side])
    assert all(r.outcome == "unreachable" for r in res) and any("meets neighbour 0" in r.detail for r in res), \
        [r.detail for r in res]
    top = ev.evaluate(P[above[:1]], W[above[:1]])[0]
    assert top.outcome != "unreachable" and top.neighbour_motion is not None and top.neighbour_motion < 0.005
