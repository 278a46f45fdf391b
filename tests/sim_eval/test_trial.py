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
from graspkit_cli.main import main as cli_main
from sim_eval.physics.scene import mount_joint_values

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
    """Franka, 70 N per finger, friction 0.8: at most 2 x 0.8 x 70 = 112 N of grip, about 11 kg."""
    light = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(object_mass=8.0))
    heavy = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(object_mass=16.0))
    T = grasp([0, 0, 0.1])[None]
    assert light.evaluate(T, [0.05])[0].outcome == "success"
    assert heavy.evaluate(T, [0.05])[0].outcome in ("slipped", "dropped")
    assert heavy.index.object_mass == pytest.approx(16.0)


def test_very_low_friction_on_a_smooth_cylinder_fails():
    v, f = load_mesh(OBJ / "cylinder.obj")
    T = grasp([0, 0, 0.08])[None]
    normal = GraspEvaluator(v, f).evaluate(T, [0.06])[0]
    # friction 0.02: at most 2 x 0.02 x 70 N = 2.8 N of grip for a 0.5 kg (4.9 N) cylinder
    slick = GraspEvaluator(v, f, trial_cfg=GraspTrialCfg(friction=0.02, floor_friction=0.05, object_mass=0.5)
                           ).evaluate(T, [0.06])[0]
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


def _geom_points(m, d, g) -> np.ndarray:
    """World points of a box or mesh geom: its 8 corners, or the vertices of its mesh (MuJoCo
    collides a mesh through its convex hull, which these vertices span)."""
    R = d.geom_xmat[g].reshape(3, 3)
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * m.geom_size[g]
    elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        k = m.geom_dataid[g]
        local = m.mesh_vert[m.mesh_vertadr[k]: m.mesh_vertadr[k] + m.mesh_vertnum[k]]
    else:
        raise AssertionError(f"finger/palm geom type {m.geom_type[g]} not handled by this test")
    return d.geom_xpos[g] + local @ R.T


def _hand_in_grasp_frame(ev, T, q):
    """Mount at grasp pose ``T``, each finger joint at ``q``; returns the mjData, per finger the
    points of its collision geoms, and the points of the other hand geoms (the palm), all in
    ``T``'s frame."""
    m, idx = ev.model, ev.index
    d = mujoco.MjData(m)
    d.qpos[idx.mount_qpos] = mount_joint_values(T)
    d.qpos[idx.finger_qpos] = q
    mujoco.mj_forward(m, d)

    def to_grasp(p):
        return (p - T[:3, 3]) @ T[:3, :3]

    fingers = [to_grasp(np.concatenate([_geom_points(m, d, g) for g in geoms])) for geoms in idx.finger_geoms]
    finger_ids = set(np.concatenate(idx.finger_geoms).tolist())
    palm = to_grasp(np.concatenate([_geom_points(m, d, g) for g in idx.robot_geoms if g not in finger_ids]))
    return d, fingers, palm


def _pads(fingers, tol=5e-4):
    """Each finger's pad, the part of its collision geometry within ``tol`` of its innermost
    plane along the closing axis (x): ``(x of that plane, y middle, z middle)``, sorted by x."""
    out = []
    for pts in fingers:
        inner = np.abs(pts[:, 0]).min()
        pad = pts[np.abs(pts[:, 0]) <= inner + tol]
        out.append((np.sign(pts[:, 0].mean()) * inner, (pad[:, 1].min() + pad[:, 1].max()) / 2,
                    (pad[:, 2].min() + pad[:, 2].max()) / 2))
    return sorted(out)


def _tilted_pose() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [2.2, -0.4, 0.9]).as_matrix()
    T[:3, 3] = [0.1, 0.05, 0.3]
    return T


POSES = {
    "approach along +x (pitch 90 deg)": grasp([0.3, -0.2, 0.25], x=(0, 1, 0), z=(1, 0, 0)),
    "tilted": _tilted_pose(),
}


@pytest.mark.parametrize("pose", list(POSES))
@pytest.mark.parametrize("gripper", ["franka_hand", "parallel_jaw"])
def test_grasp_frame_in_sim_is_between_the_finger_pads(box, gripper, pose):
    """Where MuJoCo puts the fingers when the mount is at a grasp pose, measured from the
    compiled model's finger and palm geoms (not from the code that places the gripper): the two
    pads face each other across the grasp origin along x, their gap is the gripper's opening
    for the joint values, they are centred on it across (y), and along the approach (z) the
    origin is the middle of the fingers' length beyond the palm (gripper.yaml's TCP), all to 1 mm."""
    ev = GraspEvaluator(*box, gripper=gripper)
    T = POSES[pose]
    for q in (0.01, 0.02, 0.035):
        d, fingers, palm = _hand_in_grasp_frame(ev, T, q)
        np.testing.assert_allclose(d.xpos[ev.index.flange_body], T[:3, 3], atol=1e-6)
        np.testing.assert_allclose(d.xmat[ev.index.flange_body].reshape(3, 3), T[:3, :3], atol=1e-6)
        (x0, y0, _), (x1, y1, _) = _pads(fingers)
        assert x0 < 0 < x1  # one pad on each side of the grasp origin
        assert x1 - x0 == pytest.approx(ev.gripper.opening_from_joints([q] * len(fingers)), abs=1e-3)
        assert (x0 + x1) / 2 == pytest.approx(0.0, abs=1e-3)
        assert y0 == pytest.approx(0.0, abs=1e-3) and y1 == pytest.approx(0.0, abs=1e-3)
        palm_face = palm[:, 2].max()  # the palm's side toward the object
        for pts in fingers:
            tip = pts[:, 2].max()
            assert tip - palm_face > 0.01
            assert (palm_face + tip) / 2 == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize("gripper, finger_force", [
    ("franka_hand", None),  # panda.urdf's effort=20 must not cap gripper.yaml's 70 N
    ("franka_hand", 10.0),
    ("parallel_jaw", None),
    ("parallel_jaw", 30.0),
])
def test_fingers_squeeze_with_the_configured_force(box, gripper, finger_force):
    """Fingers driven closed on the box (the mount holding the grasp pose): once they stall, each
    finger joint gets the configured closing force (GraspTrialCfg.finger_force, else the
    gripper's max_finger_force) from its actuator, to 1 %."""
    ev = GraspEvaluator(*box, gripper=gripper, trial_cfg=GraspTrialCfg(finger_force=finger_force))
    expected = finger_force if finger_force is not None else ev.gripper.actuation.max_finger_force
    m, idx = ev.model, ev.index
    d = mujoco.MjData(m)
    d.qpos[idx.object_qpos: idx.object_qpos + 3] = ev.object_pose[:3, 3]
    d.qpos[idx.object_qpos + 3] = 1.0
    q = mount_joint_values(grasp([0, 0, 0.1]))
    d.qpos[idx.mount_qpos] = d.ctrl[idx.mount_act] = q
    d.qpos[idx.finger_qpos] = 0.03  # 6 cm open around the 5 cm side
    d.ctrl[idx.finger_act] = -0.05  # far past closed: the servo saturates
    mujoco.mj_step(m, d, nstep=150)
    # the closing direction is -q: the force on each finger joint is -expected
    np.testing.assert_allclose(d.qfrc_actuator[idx.finger_dof], -expected, rtol=0.01)


def test_a_blow_up_is_reported_as_unstable(box):
    """Absurd contact settings (a 1e-9 kg object, friction 1e6, impratio 1e8, soft 0.02 s
    contacts) make the solver fling the box away at more than 50 m/s during the close: the
    trial stops there and says so instead of reporting a grasp outcome."""
    cfg = GraspTrialCfg(object_mass=1e-9, friction=1e6, impratio=1e8, contact_timeconst=0.02)
    r = GraspEvaluator(*box, trial_cfg=cfg).evaluate(grasp([0, 0, 0.1])[None], [0.05], record=True)[0]
    assert r.outcome == "unstable" and not r.success
    assert "diverged" in r.detail
    obj = r.trajectory["object"][:, :3]
    assert np.abs(obj - obj[0]).max() > 1.0  # a box resting on the floor moved over a metre in < 0.2 s
    assert r.sim_time < cfg.close_duration  # stopped at the divergence, not run to the end


def test_a_spinning_object_is_not_a_blow_up_but_a_spinning_hand_is(box):
    """An object squeezed out between the fingertips spins at 50-65 rad/s for real: only its
    own limit (max_spin, 1000 rad/s) calls that unstable; every other velocity keeps max_speed."""
    import mujoco

    ev = GraspEvaluator(*box, trial_cfg=GraspTrialCfg())
    r = ev._runner
    m, d = r.model, r.data
    mujoco.mj_resetData(m, d)
    o = r._object_dof
    d.qvel[o + 3: o + 6] = [60.0, -30.0, 20.0]  # 70 rad/s
    assert r._stable()
    d.qvel[o + 3: o + 6] = [900.0, 500.0, 0.0]  # 1030 rad/s
    assert not r._stable()
    d.qvel[:] = 0.0
    d.qvel[o] = 60.0  # the object flying at 60 m/s
    assert not r._stable()
    d.qvel[:] = 0.0
    d.qvel[0] = 60.0  # the first mount joint
    assert not r._stable()


class _Inject:
    """MuJoCo's control callback (``mjcb_control``, run inside every ``mj_step``) writing ``value``
    into the object's velocity once the simulated time passes ``at`` s: a state the project's
    detection must catch, made by the test itself rather than by how a MuJoCo release reacts to
    absurd settings."""

    def __init__(self, value, at=0.1):
        self.value, self.at, self.fired = value, at, 0

    def __call__(self, m, d):
        if d.time >= self.at and not self.fired:
            free = int(m.jnt_dofadr[int(np.flatnonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0])])
            d.qvel[free: free + 3] = self.value  # the object's linear velocity
            self.fired += 1

    def __enter__(self):
        mujoco.set_mjcb_control(self)
        return self

    def __exit__(self, *exc):
        mujoco.set_mjcb_control(None)


def test_box_grasp_without_injection_succeeds(franka_box):
    """The reference for the injections below: the same grasp, untouched, holds."""
    with _Inject(0.0, at=1e9) as inj:
        r = franka_box.evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert r.outcome == "success" and inj.fired == 0


@pytest.mark.parametrize("at,phase", [(0.1, "closing"), (0.8, "lifting")])
def test_non_finite_state_is_reported_as_unstable(franka_box, tmp_path, monkeypatch, at, phase):
    """A NaN in the state mid-trial (MuJoCo resets it and counts a warning, or lets it through):
    the trial must say unstable in the phase it happened, and MuJoCo's warning must not land in
    MUJOCO_LOG.TXT in the current folder."""
    monkeypatch.chdir(tmp_path)
    with _Inject(np.nan, at=at) as inj:
        r = franka_box.evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert inj.fired == 1
    assert r.outcome == "unstable" and phase in r.detail
    assert list(tmp_path.iterdir()) == []


def test_absurd_speed_is_reported_as_unstable(franka_box):
    """A finite but absurd velocity (1e4 m/s, past ``max_speed``): unstable, not a drop."""
    with _Inject(1e4, at=0.8) as inj:
        r = franka_box.evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert inj.fired == 1 and r.outcome == "unstable"


def test_speed_below_the_limit_is_not_unstable(box):
    """The same injection under a limit it does not reach: the object is knocked out of the hand,
    which is a drop, not a blow-up (the limit is what decides)."""
    ev = GraspEvaluator(*box, gripper="franka_hand", trial_cfg=GraspTrialCfg(max_speed=1e6))
    with _Inject(1e4, at=0.8) as inj:
        r = ev.evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert inj.fired == 1 and r.outcome in ("dropped", "slipped")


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
    data = json.loads((tmp_path / "objects" / "box" / "results.json").read_text())
    assert data["counts"]["trials"] == 3 and len(data["trials"]) == 3
    assert data["best_rank"] == 0 and data["trials"][0]["outcome"] == "success"
    assert {"rank", "cost", "outcome", "lift_height", "drift_position", "pose"} <= set(data["trials"][0])
    out = capsys.readouterr().out
    assert "confirmed best grasp: rank 0" in out and "success" in out


def test_cli_evaluate_reports_a_missing_mesh(tmp_path, capsys):
    assert cli_main(["evaluate", str(tmp_path / "nope.obj"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


def _shake_window(r, cfg):
    """Masks of a recorded trial's frames: inside the shake phase (it starts after close, lift
    and hold), and in lift + hold before it."""
    t = r.trajectory["t"]
    t0 = cfg.close_duration + cfg.lift_duration + cfg.hold_duration
    return (t > t0 + 1e-9) & (t <= t0 + cfg.shake_duration + 1e-9), (t > cfg.close_duration + 1e-9) & (t <= t0 + 1e-9)


@pytest.mark.parametrize("amplitude, frequency", [(0.02, 2.0), (0.05, 3.0)])
def test_shake_moves_a_firmly_held_object_with_the_hand(box, amplitude, frequency):
    """The optional shake really shakes: during it the hand and the object sweep the commanded
    peak-to-peak 2 x amplitude along world x (at least 80 % of it, sampled every 20 ms), and
    a firm grasp (the 0.19 kg box) keeps it within 6 mm of where it sat in the hand."""
    cfg = GraspTrialCfg(shake=True, shake_amplitude=amplitude, shake_frequency=frequency)
    r = GraspEvaluator(*box, trial_cfg=cfg).evaluate(grasp([0, 0, 0.1])[None], [0.05], record=True)[0]
    assert r.success, r.detail
    during, held = _shake_window(r, cfg)
    assert during.sum() >= 20
    obj, hand = r.trajectory["object"][:, :3], r.trajectory["gripper"][:, :3]
    assert np.ptp(hand[during, 0]) > 1.6 * amplitude
    assert np.ptp(obj[during, 0]) > 1.6 * amplitude
    rel = obj - hand
    assert np.abs(rel[during] - rel[held][-1]).max() < 0.006


def test_shake_drops_a_marginal_grasp_that_survives_the_lift(box):
    """A 1 kg box squeezed with 20 N per finger (at most 2 x 0.8 x 20 = 32 N of grip against 9.8 N
    of weight) is held through close, lift and hold, but a brisk shake (5 cm, 3 Hz: about 18 m/s²
    peak) pulls it out of the hand."""
    T = grasp([0, 0, 0.1])[None]
    plain = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(object_mass=1.0, finger_force=20.0)).evaluate(T, [0.05])[0]
    assert plain.success, plain.detail
    cfg = GraspTrialCfg(object_mass=1.0, finger_force=20.0, shake=True, shake_amplitude=0.05, shake_frequency=3.0)
    r = GraspEvaluator(*box, trial_cfg=cfg).evaluate(T, [0.05], record=True)[0]
    assert r.outcome in ("slipped", "dropped") and not r.success
    during, held = _shake_window(r, cfg)
    obj, hand = r.trajectory["object"][:, :3], r.trajectory["gripper"][:, :3]
    rel = obj - hand
    assert obj[held][-1, 2] - obj[0, 2] > cfg.lift_fraction * cfg.lift_height  # lifted and held before the shake
    assert np.abs(rel[held] - rel[held][0]).max() < 0.01
    assert np.abs(rel[during] - rel[held][-1]).max() > cfg.max_drift_position  # lost during the shake


def _q0_open_variant(tmp_path):
    """parallel_jaw rewritten the other usual way: q = 0 is fully open and each joint moves its
    finger inward, so opening = 0.1 - q_left - q_right (offset 0.1 m, gains -1)."""
    import shutil

    src = ROOT / "data" / "grippers" / "parallel_jaw"
    d = tmp_path / "q0_open"
    shutil.copytree(src, d)
    urdf = (d / "parallel_jaw.urdf").read_text()
    left = urdf[urdf.index('<joint name="left_finger_joint"'):urdf.index("</joint>", urdf.index('<joint name="left_finger_joint"'))]
    right = urdf[urdf.index('<joint name="right_finger_joint"'):urdf.index("</joint>", urdf.index('<joint name="right_finger_joint"'))]
    urdf = urdf.replace(left, left.replace('xyz="0 0 0.12"', 'xyz="-0.05 0 0.12"').replace('<axis xyz="-1 0 0"/>', '<axis xyz="1 0 0"/>'))
    urdf = urdf.replace(right, right.replace('xyz="0 0 0.12"', 'xyz="0.05 0 0.12"').replace('<axis xyz="1 0 0"/>', '<axis xyz="-1 0 0"/>'))
    (d / "parallel_jaw.urdf").write_text(urdf)
    y = (d / "gripper.yaml").read_text()
    y = y.replace("{name: left_finger_joint, gain: 1.0}", "{name: left_finger_joint, gain: -1.0}")
    y = y.replace("{name: right_finger_joint, gain: 1.0}", "{name: right_finger_joint, gain: -1.0}")
    y = y.replace("opening_offset: 0.0", "opening_offset: 0.1").replace("name: parallel_jaw", "name: parallel_jaw_q0_open")
    (d / "gripper.yaml").write_text(y)
    return d / "gripper.yaml"


def test_offset_and_negative_gains_open_and_close_like_the_original(box, tmp_path, monkeypatch):
    """opening_offset and the closing direction come from the description (they were ignored:
    q = opening / sum(gain), closing always towards q = -0.05)."""
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    variant = load_gripper(_q0_open_variant(tmp_path))
    assert variant.opening_from_joints([0.0, 0.0]) == pytest.approx(0.1)
    T = grasp([0, 0, 0.1])[None]
    results = {}
    for g in ("parallel_jaw", variant):
        ev = GraspEvaluator(*box, gripper=g)
        r = ev.evaluate(T, [0.05], record=True)[0]
        results[getattr(g, "name", g)] = r
        assert r.outcome == "success", (g, r.detail)
        assert r.trajectory["opening"][0] == pytest.approx(0.05 + 0.01, abs=1e-9)  # open length + margin
    a, b = results["parallel_jaw"], results["parallel_jaw_q0_open"]
    assert b.trajectory["opening"][-1] == pytest.approx(a.trajectory["opening"][-1], abs=1e-3)  # same grip


def test_multiccd_off_gives_one_contact_per_pad_and_face(box):
    """``GraspTrialCfg.multiccd``: MuJoCo's multi-point convex collision on (default: a flat pad on
    the box's flat face touches at several points) or off (``mjDSBL_MULTICCD``: one point per geom
    pair: the parallel jaw's pads then pivot on one point each and this grasp slips, which is why
    it stays on)."""
    counts, outcomes = {}, {}
    for on in (True, False):
        ev = GraspEvaluator(*box, gripper="parallel_jaw", trial_cfg=GraspTrialCfg(multiccd=on))
        assert bool(ev.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MULTICCD) is (not on)
        r = ev.evaluate(grasp([0, 0, 0.1])[None], [0.05], record=True)[0]
        outcomes[on] = r.outcome
        counts[on] = int(np.max(r.trajectory["contact_count"][np.asarray(r.trajectory["phase"]) == 1]))
    assert counts[True] >= 2 * counts[False] >= 4, counts  # while closing: measured 8 points vs 3 (one per geom pair)
    assert outcomes == {True: "success", False: "slipped"}
