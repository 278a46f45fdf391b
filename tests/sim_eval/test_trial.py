"""The harness must discriminate: known answers on real MuJoCo (issue C, section 2)."""
from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pybullet_data
import pytest
from scipy.spatial.transform import Rotation

from graspkit import GraspGenerator, InputError, load_mesh
from graspkit.errors import ConfigError, GripperError
from graspkit.gripper import load_gripper
from sim_eval import GraspEvaluator, GraspTrialCfg, confirm_best_grasp
from sim_eval.cli import main as cli_main
from sim_eval.trial import mount_joint_values

ROOT = Path(__file__).resolve().parents[2]
OBJ = ROOT / "data" / "objects"
PB = Path(pybullet_data.getDataPath())


def grasp(centre, x=(1, 0, 0), z=(0, 0, -1)):
    x, z = np.asarray(x, float), np.asarray(z, float)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, centre
    return T


@pytest.fixture(scope="module")
def box():
    return load_mesh(OBJ / "box.obj")


@pytest.fixture(scope="module")
def franka_box(box):
    return GraspEvaluator(*box, gripper="franka_hand")


@pytest.mark.parametrize("gripper", ["franka_hand", "parallel_jaw"])
def test_box_across_its_narrow_side_succeeds(box, gripper):
    ev = GraspEvaluator(*box, gripper=gripper)
    r = ev.evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert r.outcome == "success" and r.success
    assert r.lift_height > 0.09 and r.left_contact and r.right_contact
    assert r.drift_position < 0.01


def test_fingers_closing_beside_the_object_miss(franka_box):
    r = franka_box.evaluate(grasp([0, 0.15, 0.1])[None], [0.05])[0]
    assert r.outcome == "missed" and not r.success
    assert not (r.left_contact and r.right_contact)


def test_pose_starting_inside_the_object_collides_at_start(franka_box):
    r = franka_box.evaluate(grasp([0, 0, 0.06])[None], [0.02])[0]
    assert r.outcome == "collision_at_start"
    assert r.start_penetration > 0.002


def test_pose_through_the_floor_collides_at_start(franka_box):
    r = franka_box.evaluate(grasp([0, 0, 0.005])[None], [0.05])[0]
    assert r.outcome == "collision_at_start"


def test_heavy_object_with_default_force_is_not_held(box):
    light = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(object_mass=0.5))
    heavy = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(object_mass=5.0))
    T = grasp([0, 0, 0.1])[None]
    assert light.evaluate(T, [0.05])[0].outcome == "success"
    assert heavy.evaluate(T, [0.05])[0].outcome in ("slipped", "dropped")
    assert heavy.index.object_mass == pytest.approx(5.0)


def test_very_low_friction_on_a_smooth_cylinder_fails():
    v, f = load_mesh(OBJ / "cylinder.obj")
    T = grasp([0, 0, 0.08])[None]
    normal = GraspEvaluator(v, f).evaluate(T, [0.06])[0]
    slick = GraspEvaluator(v, f, trial_cfg=GraspTrialCfg(friction=0.05, floor_friction=0.05)).evaluate(T, [0.06])[0]
    assert normal.success
    assert not slick.success and slick.outcome in ("slipped", "dropped")


def test_random_poses_near_the_mug_succeed_far_less_than_the_top_10():
    v, f = load_mesh(PB / "objects" / "mug.obj")
    grip = load_gripper("franka_hand")
    ev = GraspEvaluator(v, f, gripper=grip)
    gen = GraspGenerator(v, f, gripper_collision_cfg=grip.collision_cfg(), hulls=ev.hulls)
    gen.generate()
    ok, P, W, _ = gen.get_valid_grasp_poses(ev.object_pose, [0, 0, -1])
    assert ok and P.shape[0] >= 10
    top = np.mean([r.success for r in ev.evaluate(P[:10], W[:10])])
    rng = np.random.default_rng(0)
    n = 200
    RP = np.tile(np.eye(4), (n, 1, 1))
    RP[:, :3, :3] = Rotation.random(n, random_state=1).as_matrix()
    RP[:, :3, 3] = v.numpy()[rng.integers(0, len(v), n)] + ev.object_pose[:3, 3] + rng.normal(scale=0.01, size=(n, 3))
    rand = np.mean([r.success for r in ev.evaluate(RP, rng.uniform(0, 0.06, n), workers=2)])
    assert top >= 0.8
    assert rand <= 0.1 and rand < top - 0.6


def _strip(results):
    return [{k: v for k, v in r.to_dict().items() if k != "wall_time"} for r in results]


def test_identical_inputs_give_identical_results_with_any_worker_count(franka_box):
    rng = np.random.default_rng(3)
    poses = np.stack([grasp([0, rng.uniform(-0.02, 0.02), rng.uniform(0.1, 0.11)]) for _ in range(6)])
    widths = np.full(6, 0.05)
    a = _strip(franka_box.evaluate(poses, widths))
    b = _strip(franka_box.evaluate(poses, widths))
    c = _strip(franka_box.evaluate(poses, widths, workers=2))
    assert a == b == c
    assert all(r["outcome"] == "success" for r in a)


@pytest.mark.parametrize("gripper", ["franka_hand", "parallel_jaw"])
def test_grasp_frame_in_sim_matches_graspkit(box, gripper):
    """TCP at a known point: the finger pads straddle it along grasp x, centred in y and z."""
    ev = GraspEvaluator(*box, gripper=gripper)
    m, d, idx = ev.model, mujoco.MjData(ev.model), ev.index
    c = np.array([0.3, -0.2, 0.25])
    T = grasp(c, x=(0, 1, 0), z=(1, 0, 0))
    d.qpos[idx.mount_qpos] = mount_joint_values(T)
    width = 0.04
    d.qpos[idx.finger_qpos] = width / idx.finger_gain.sum()
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.xpos[idx.flange_body], c, atol=1e-6)
    np.testing.assert_allclose(d.xmat[idx.flange_body].reshape(3, 3), T[:3, :3], atol=1e-6)
    sides = []
    for geoms in idx.finger_geoms:
        lo = np.full(3, np.inf)
        hi = -lo
        for g in geoms:  # world AABB of the finger's collision geoms, in the grasp frame
            centre = d.geom_xpos[g] + d.geom_xmat[g].reshape(3, 3) @ m.geom_aabb[g, :3]
            local = T[:3, :3].T @ (centre - c)
            lo, hi = np.minimum(lo, local), np.maximum(hi, local)
        sides.append((lo + hi) / 2)
    xs = sorted(s[0] for s in sides)
    assert xs[0] < -width / 2 + 0.005 and xs[1] > width / 2 - 0.005  # one pad each side of the TCP
    for s in sides:
        assert abs(s[1]) < 0.01  # centred across the closing axis
        assert abs(s[2]) < 0.03  # the TCP is at the pads' height along the approach


def test_divergence_is_reported_as_unstable(box):
    ev = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(max_speed=1e-6))
    assert ev.evaluate(grasp([0, 0, 0.1])[None], [0.05])[0].outcome == "unstable"


def test_confirm_best_grasp_returns_the_first_success(box, franka_box):
    grip = load_gripper("franka_hand")
    gen = GraspGenerator(*box, gripper_collision_cfg=grip.collision_cfg(), hulls=franka_box.hulls)
    c = confirm_best_grasp(gen, franka_box, franka_box.object_pose, [0, 0, -1], max_trials=5)
    assert c.success and c.rank == 0 and c.result.success
    assert c.pose.shape == (4, 4) and 0 < c.open_length < 0.08
    assert len(c.tried) == 1


def test_confirm_best_grasp_says_when_nothing_holds():
    import trimesh

    big = trimesh.creation.box([0.2, 0.2, 0.2])
    big.apply_translation([0, 0, 0.1])
    ev = GraspEvaluator(big.vertices, big.faces)
    gen = GraspGenerator(big.vertices, big.faces, hulls=ev.hulls)
    c = confirm_best_grasp(gen, ev, ev.object_pose, [0, 0, -1])
    assert not c.success and c.rank == -1 and c.pose is None
    assert "no collision-free grasp" in c.reason


def test_bad_inputs_get_typed_errors(box, franka_box):
    with pytest.raises(InputError):
        franka_box.evaluate(np.eye(3)[None], [0.05])
    with pytest.raises(InputError):
        franka_box.evaluate(grasp([0, 0, 0.1])[None], [0.05, 0.05])
    with pytest.raises(ValueError):
        franka_box.evaluate(grasp([0, 0, 0.1])[None], [0.05], workers=0)
    with pytest.raises(GripperError):
        GraspEvaluator(*box, gripper="no_such_gripper")
    with pytest.raises(ConfigError):
        GraspTrialCfg(cone="square")
    with pytest.raises(ConfigError):
        GraspTrialCfg(timestep=0.05)
    with pytest.raises(ConfigError):
        GraspTrialCfg(object_mass=-1.0)
    with pytest.raises(TypeError):
        GraspEvaluator(*box, trial_cfg={"timestep": 0.002})


def test_cli_evaluate_writes_results_and_prints_a_table(tmp_path, capsys):
    rc = cli_main(["evaluate", str(OBJ / "box.obj"), "--top-k", "3", "--n-sample", "4000", "--out", str(tmp_path)])
    assert rc == 0
    data = json.loads((tmp_path / "box" / "results.json").read_text())
    assert data["counts"]["trials"] == 3 and len(data["trials"]) == 3
    assert data["best_rank"] == 0 and data["trials"][0]["outcome"] == "success"
    assert {"rank", "cost", "outcome", "lift_height", "drift_position", "pose"} <= set(data["trials"][0])
    out = capsys.readouterr().out
    assert "confirmed best grasp: rank 0" in out and "success" in out


def test_cli_evaluate_reports_a_missing_mesh(tmp_path, capsys):
    assert cli_main(["evaluate", str(tmp_path / "nope.obj"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_optional_shake_runs_after_the_hold(box):
    T = grasp([0, 0, 0.1])[None]
    plain = GraspEvaluator(*box).evaluate(T, [0.05])[0]
    shaken = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(shake=True)).evaluate(T, [0.05])[0]
    assert plain.success and shaken.success
    cfg = GraspTrialCfg()
    assert shaken.sim_time == pytest.approx(plain.sim_time + cfg.shake_duration + 0.1, abs=0.03)
