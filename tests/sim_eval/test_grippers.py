"""Every shipped gripper, the same known answers on real MuJoCo (issue F, section 3): the
parallel jaw, the Franka hand, a Robotiq 2F-85 (four-bar linkage, one driven joint and five
mimics) and a Schunk EGK40 (two independent jaws with opposite-sign ranges), the last two
loaded from the installed airo-models package."""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from graspkit import load_mesh
from graspkit.gripper import list_grippers, load_gripper
from sim_eval import GraspEvaluator, GraspTrialCfg
from sim_eval.grippers.check import check_gripper_description
from sim_eval.physics.scene import apply_couplings, build_scene
from sim_eval.physics.scene import mount_joint_values
from test_trial import grasp  # grasp frame at a centre, closing along x, approaching along -z

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = list_grippers()


@pytest.fixture(scope="module")
def box():
    return load_mesh(ROOT / "data" / "objects" / "box.obj")  # 5 x 8 x 16 cm: narrow side along x


def test_at_least_two_real_grippers_beyond_the_first_two_ship():
    assert {"parallel_jaw", "franka_hand", "robotiq_2f_85", "schunk_egk40"} <= set(SHIPPED)
    rq, sk = load_gripper("robotiq_2f_85"), load_gripper("schunk_egk40")
    assert rq.version == 2 and rq.drive_joints == ("finger_joint",) and len(rq.mimics) == 5
    import airo_models

    assert "urdf: pkg://airo_models/" in rq.yaml_text  # loaded from the installed package, not copied
    assert Path(airo_models.__file__).parent in rq.urdf_path.parents
    assert sk.drive_joints == ("right_finger_mount_joint", "left_finger_mount_joint")
    np.testing.assert_array_equal(sk.closing_sign, [-1, 1])  # opposite senses on the same +x axis


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_gripper_passes_gripper_check(name):
    checks = check_gripper_description(name, sim_trials=10)
    assert [c.name for c in checks if not c.ok] == [], [c.message for c in checks if not c.ok]
    assert checks[-1].name == "self_test"


@pytest.mark.parametrize("name", SHIPPED)
def test_known_answers(name, box):
    """Across the narrow side: success; 15 cm beside the box: missed; 4 cm into it: collision
    at start; 3x heavier than the pads' friction can carry: not success."""
    g = load_gripper(name)
    ev = GraspEvaluator(*box, gripper=g)
    poses = np.stack([grasp([0, 0, 0.1]), grasp([0, 0.15, 0.1]), grasp([0, 0, 0.06])])
    r = ev.evaluate(poses, [0.05, 0.05, 0.02])
    assert [x.outcome for x in r] == ["success", "missed", "collision_at_start"], [x.detail for x in r]
    assert r[0].lift_height > 0.09 and r[0].left_contact and r[0].right_contact
    carried = 2 * GraspTrialCfg().friction * g.actuation.max_finger_force / 9.81  # kg two pads can lift
    heavy = GraspEvaluator(*box, gripper=g, trial_cfg=GraspTrialCfg(object_mass=3 * carried), hulls=ev.hulls)
    assert heavy.evaluate(poses[:1], [0.05])[0].outcome in ("slipped", "dropped")


def _pad_gap(m, d, pads, x):
    """Distance between the facing surfaces of the two pad bodies' collision geoms along ``x``
    (world), from MuJoCo's own geom poses: box corners or mesh vertices."""
    sides = []
    for body in pads:
        b = m.body(body).id
        pts = []
        for gid in np.nonzero(m.geom_bodyid == b)[0]:
            R = d.geom_xmat[gid].reshape(3, 3)
            if m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX:
                local = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * m.geom_size[gid]
            else:
                k = m.geom_dataid[gid]
                local = m.mesh_vert[m.mesh_vertadr[k]: m.mesh_vertadr[k] + m.mesh_vertnum[k]]
            pts.append(d.geom_xpos[gid] + local @ R.T)
        sides.append(np.concatenate(pts) @ x)
    a, b = sides if sides[0].mean() < sides[1].mean() else sides[::-1]
    return float(b.min() - a.max())


@pytest.mark.parametrize("name", SHIPPED)
def test_sim_opening_follows_the_kinematics_table_within_a_millimetre(name):
    """The drive servoed to the table's joint values for an opening, the mimic joints left to
    MuJoCo's equality constraints: the pads end up that opening apart (1 mm), measured on the
    pads' collision geoms in the compiled model."""
    g = load_gripper(name)
    h = 0.005
    cube = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    faces = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                      [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    far = np.eye(4)
    far[:3, 3] = [1.0, 1.0, h]
    model, idx = build_scene(g, [(cube, faces)], far, GraspTrialCfg())
    d = mujoco.MjData(model)
    pads = g.pads or [model.body(int(model.jnt_bodyid[model.joint(j).id])).name for j in g.drive_joints]
    lo, hi = g.opening_range
    for opening in np.linspace(max(lo, 0.005), hi, 5):
        mujoco.mj_resetData(model, d)
        q_mount = mount_joint_values(grasp([0, 0, 0.5]))
        d.qpos[idx.mount_qpos] = q_mount
        d.ctrl[idx.mount_act] = q_mount
        q = np.array(list(g.joint_values(float(opening)).values()))
        d.qpos[idx.finger_qpos] = q
        apply_couplings(d.qpos, idx.couplings)
        d.ctrl[idx.finger_act] = q
        mujoco.mj_step(model, d, nstep=150)  # 0.3 s of servoing
        x = d.xmat[idx.flange_body].reshape(3, 3)[:, 0]  # the grasp frame's closing axis
        assert _pad_gap(model, d, pads, x) == pytest.approx(opening, abs=1e-3), (name, opening)


@pytest.mark.parametrize("name", SHIPPED)
def test_the_pads_not_the_knuckles_touch_the_box(name, box):
    g = load_gripper(name)
    ev = GraspEvaluator(*box, gripper=g)
    r = ev.evaluate(grasp([0, 0, 0.1])[None], [0.05], record=True)[0]
    t = r.trajectory
    close_end = int(np.nonzero(t["phase"] == 1)[0][-1])
    start = int(t["contact_count"][:close_end].sum())
    fingers = t["contact_finger"][start: start + int(t["contact_count"][close_end])]
    assert len(fingers) >= 2 and set(fingers.tolist()) == {0, 1}, fingers  # only pad geoms (-1: another link)


def test_a_coupled_drive_keeps_independent_jaw_joints_together(box, tmp_path):
    """The EGK40's URDF has two independent jaw joints; the jaws run on one motor, so the
    description says `coupled` and the simulator ties them (else the pair of saturated servos
    lets the jaws and a light object float along the closing axis: 20 mm 'slips')."""
    import yaml

    g = load_gripper("schunk_egk40")
    assert g.coupled and g.drive_coupling()[0][:2] == ("left_finger_mount_joint", "right_finger_mount_joint")
    assert g.drive_coupling()[0][3] == pytest.approx(-1.0, abs=1e-9)
    ev = GraspEvaluator(*box, gripper=g, trial_cfg=GraspTrialCfg(object_mass=0.05))
    r = ev.evaluate(grasp([0.004, 0, 0.1])[None], [0.05])[0]  # 4 mm off-centre: one jaw touches first
    assert r.outcome == "success" and r.drift_position < 0.002
    q = ev._runner.data.qpos[ev.index.finger_qpos]
    assert q[0] == pytest.approx(-q[1], abs=5e-4)
    data = yaml.safe_load(g.source.read_text())
    data["drive"]["coupled"] = False
    data["urdf"] = str(g.urdf_path)
    path = tmp_path / "free" / "gripper.yaml"
    path.parent.mkdir()
    path.write_text(yaml.safe_dump(data))
    free = load_gripper(path)
    assert not free.coupled and free.drive_coupling() == []
    ev_free = GraspEvaluator(*box, gripper=free, trial_cfg=GraspTrialCfg(object_mass=0.05), hulls=ev.hulls)
    assert ev_free.model.neq == ev.model.neq - 1
