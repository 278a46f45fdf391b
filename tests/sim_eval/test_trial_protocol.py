"""The dataset trial (issue G): the grasp-frame shake, ACRONYM's measurements, the fast preset.

Real MuJoCo, no mocks; every assertion is about behaviour (poses, outcomes, motions), none
about speed."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspkit import GraspGenerator, load_mesh
from graspkit.errors import ConfigError
from graspkit.gripper import load_gripper
from sim_eval import GraspEvaluator, GraspTrialCfg
from sim_eval.physics.scene import mount_joint_path, mount_joint_values
from sim_eval.physics.trial import PHASES, TrialResult

from test_trial import grasp  # grasp frame at a centre, closing along x, approaching along -z

ROOT = Path(__file__).resolve().parents[2]
OBJ = ROOT / "data" / "objects"
SHAKE = PHASES.index("shake")
HOLD = PHASES.index("hold")


@pytest.fixture(scope="module")
def box():
    return load_mesh(OBJ / "box.obj")


@pytest.fixture(scope="module")
def cylinder():
    return load_mesh(OBJ / "cylinder.obj")


def _strip(r: TrialResult) -> dict:
    d = r.to_dict()
    d.pop("wall_time")
    return d


def _shake_frames(r):
    """(poses of the gripper during the shake (k, 4, 4), its pose at the start of the shake)."""
    tr = r.trajectory
    g = tr["gripper"]

    def mat(row):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(row[[4, 5, 6, 3]]).as_matrix()
        T[:3, 3] = row[:3]
        return T

    start = mat(g[np.nonzero(tr["phase"] == HOLD)[0][-1]])
    return np.stack([mat(row) for row in g[tr["phase"] == SHAKE]]), start


# --- the shake -------------------------------------------------------------------------------

SHAKE_CASES = {
    # a top grasp of the box across its 5 cm side: roll = 180 deg, the angle that wraps
    "box from above": ("box", grasp([0, 0, 0.1]), 0.05),
    # a side grasp of the cylinder along world -x (the mount's gimbal lock: the trial runs turned)
    "cylinder from +x": ("cylinder", grasp([0.012, 0, 0.05], x=(0, 1, 0), z=(-1, 0, 0)), 0.065),
}


@pytest.mark.parametrize("case", list(SHAKE_CASES))
def test_grasp_shake_moves_the_hand_along_the_approach_and_about_the_closing_axis(box, cylinder, case):
    """Recorded flange poses during the shake (phase 4), in the grasp frame of its start: the
    displacement is along grasp z with the commanded amplitude (1 cm, at least 80 % of it) and
    at most 1 mm across; the rotation is about grasp x with the commanded amplitude (0.1 rad, at
    least 80 %) and at most 0.01 rad about the other axes.  The object stays in the hand."""
    name, T, width = SHAKE_CASES[case]
    mesh = box if name == "box" else cylinder
    cfg = GraspTrialCfg.dataset(fast=False)
    r = GraspEvaluator(*mesh, gripper="franka_hand", trial_cfg=cfg).evaluate(T[None], [width], record=True)[0]
    assert r.success, r.detail
    frames, start = _shake_frames(r)
    assert len(frames) >= 25  # 0.5 s of shake + 0.1 s of settle, 20 ms per frame
    rel = np.linalg.inv(start)[None] @ frames  # the hand relative to where the shake started
    d = rel[:, :3, 3]
    rv = Rotation.from_matrix(rel[:, :3, :3]).as_rotvec()
    assert np.abs(d[:, 2]).max() > 0.8 * cfg.shake_linear_amplitude
    assert np.ptp(d[:, 2]) > 1.6 * cfg.shake_linear_amplitude
    assert np.abs(d[:, :2]).max() < 0.001
    assert np.abs(rv[:, 0]).max() > 0.8 * cfg.shake_angular_amplitude
    assert np.ptp(rv[:, 0]) > 1.6 * cfg.shake_angular_amplitude
    assert np.abs(rv[:, 1:]).max() < 0.01
    # the grasp frame of the start is the grasp, lifted: the recording is in the caller's world
    np.testing.assert_allclose(start[:3, :3], T[:3, :3], atol=0.02)
    np.testing.assert_allclose(start[:3, 3], T[:3, 3] + [0, 0, cfg.lift_height], atol=0.003)
    assert r.object_in_gripper


def test_the_world_x_shake_is_unchanged_by_default():
    cfg = GraspTrialCfg(shake=True)
    assert cfg.shake_mode == "world_x" and not cfg.control_every_step
    assert not (cfg.close_early_exit or cfg.drop_early_exit)


# --- ACRONYM's measurements ------------------------------------------------------------------

def test_a_firm_centred_grasp_is_in_the_gripper_and_barely_moves(box):
    r = GraspEvaluator(*box, trial_cfg=GraspTrialCfg.dataset(fast=False)).evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert r.success and r.object_in_gripper and r.left_contact and r.right_contact
    assert r.motion_closing_linear < 0.005 and r.motion_closing_angular < math.radians(3)
    assert 0 < r.motion_shaking_linear < 0.002 and r.motion_shaking_angular < math.radians(1)
    assert r.drift_position < 0.003


def test_a_slippery_heavy_object_moves_in_the_shake_or_leaves_the_hand(box):
    """friction 0.05, 0.6 kg: 2 x 0.05 x 70 N = 7 N of grip for 5.9 N of weight (1.2 x), which
    a lift carries but a shake with 0.64 g on top of gravity does not."""
    T = grasp([0, 0, 0.1])[None]
    cfg = GraspTrialCfg.dataset(fast=False, friction=0.05, object_mass=0.6)
    r = GraspEvaluator(*box, trial_cfg=cfg).evaluate(T, [0.05])[0]
    assert not r.success and r.outcome in ("slipped", "dropped")
    assert r.motion_shaking_linear > cfg.max_drift_position or not r.object_in_gripper
    calm = GraspEvaluator(*box, trial_cfg=cfg.copy(shake=False)).evaluate(T, [0.05])[0]
    assert calm.success  # the same grasp without the shake holds


def test_motions_without_a_shake_are_zero_and_drift_spans_the_shake(box):
    """No shake: motion_shaking_* are 0, drift_* what the lift and hold moved it.  A grasp that
    holds through the lift and slips in the shake (1 kg box, 9 N per pad): its drift is the
    shake's motion (the object sat still before), beyond the success limit."""
    T = grasp([0, 0, 0.1])[None]
    plain = GraspEvaluator(*box, trial_cfg=GraspTrialCfg()).evaluate(T, [0.05])[0]
    assert plain.success and plain.object_in_gripper
    assert plain.motion_shaking_linear == 0.0 and plain.motion_shaking_angular == 0.0
    assert 0 < plain.motion_closing_linear < 0.005 and plain.drift_position < 0.003
    d = plain.to_dict()
    assert {"object_in_gripper", "motion_closing_linear", "motion_closing_angular", "motion_shaking_linear",
            "motion_shaking_angular"} <= set(d)

    cfg = GraspTrialCfg.dataset(fast=False, object_mass=1.0, finger_force=9.0)
    calm = GraspEvaluator(*box, trial_cfg=cfg.copy(shake=False)).evaluate(T, [0.05])[0]
    assert calm.success and calm.drift_position < 0.002
    r = GraspEvaluator(*box, trial_cfg=cfg).evaluate(T, [0.05])[0]
    assert not r.success
    assert r.motion_shaking_linear > cfg.max_drift_position
    assert r.drift_position == pytest.approx(r.motion_shaking_linear, abs=0.003)


def test_a_missed_grasp_has_its_closing_motion_and_no_object_in_the_gripper(box):
    """A miss was closed but never shaken: its dataset shaking motions are NaN (not measured),
    its closing motion is measured (nothing touched the object)."""
    from sim_eval.dataset.build import measured_motions

    cfg = GraspTrialCfg.dataset()
    r = GraspEvaluator(*box, trial_cfg=cfg).evaluate(grasp([0, 0.15, 0.1])[None], [0.05])[0]
    assert r.outcome == "missed" and not r.object_in_gripper
    m = measured_motions(r, cfg.shake)
    assert math.isnan(m["motion_shaking_linear"]) and math.isnan(m["motion_shaking_angular"])
    assert m["motion_closing_linear"] == r.motion_closing_linear < 0.001  # nothing touched it


# --- the fast preset -------------------------------------------------------------------------

#: docs/design.md, "The trial" and "Datasets" (trial protocol), written out: what both dataset presets run
DOCUMENTED_PROTOCOL = {
    "timestep": 0.002, "cone": "elliptic", "impratio": 10.0, "condim": 4, "contact_timeconst": 0.005,
    "noslip_iterations": 5,  # "the noslip passes stay" in the fast preset
    "close_duration": 0.4, "close_settle_duration": 0.2, "lift_height": 0.10,
    "shake": True, "shake_mode": "grasp", "control_every_step": True,  # the grasp-frame shake, targets every step
    "shake_linear_amplitude": 0.01, "shake_linear_frequency": 4.0, "shake_linear_duration": 0.5,  # 1 cm, 4 Hz, 0.5 s
    "shake_angular_amplitude": 0.1, "shake_angular_frequency": 4.0, "shake_angular_duration": 0.5,  # 0.1 rad, 4 Hz
    "shake_angular_delay": 0.0, "shake_settle_duration": 0.1,  # together, then 0.1 s at rest
    "max_drift_position": 0.02, "max_drift_angle": math.radians(20.0), "max_speed": 50.0, "max_spin": 1000.0,
}
#: the reference: "the original 2 ms / 10-step settings and full phases"
DOCUMENTED_REFERENCE = {"chunk_steps": 10, "close_early_exit": False, "drop_early_exit": False,
                        "lift_duration": 0.5, "hold_duration": 0.4}
#: the fast preset: the close ended once settled, lift/hold/shake once the object has left the hand,
#: a shorter lift and hold (0.3 s, 0.1 s)
DOCUMENTED_FAST = {"chunk_steps": 10, "close_early_exit": True, "drop_early_exit": True,
                   "lift_duration": 0.3, "hold_duration": 0.1}


def test_the_dataset_presets_are_the_documented_protocol(box):
    """Both presets hold docs/design.md's numbers (written out above, not read from the dicts
    that build them), and a recorded trial of a grasp that holds runs its phases for as long as
    they say: lift 0.5 / 0.3 s, hold 0.4 / 0.1 s, shake and settle 0.6 s, close at least 0.4 s in
    the reference."""
    ref, fast = GraspTrialCfg.dataset(fast=False), GraspTrialCfg.dataset()
    for k, v in {**DOCUMENTED_PROTOCOL, **DOCUMENTED_REFERENCE}.items():
        assert getattr(ref, k) == v, k
    for k, v in {**DOCUMENTED_PROTOCOL, **DOCUMENTED_FAST}.items():
        assert getattr(fast, k) == v, k
    plain = GraspTrialCfg()
    assert not plain.shake and plain.shake_mode == "world_x" and not plain.control_every_step  # the original trial
    assert not plain.close_early_exit and not plain.drop_early_exit
    assert GraspTrialCfg.dataset(friction=0.3).friction == 0.3
    chunk = 10 * 0.002
    for cfg, lift, hold in ((ref, 0.5, 0.4), (fast, 0.3, 0.1)):
        r = GraspEvaluator(*box, trial_cfg=cfg).evaluate(grasp([0, 0, 0.1])[None], [0.05], record=True)[0]
        assert r.outcome == "success"
        phase = r.trajectory["phase"]
        seconds = {name: np.sum(phase == PHASES.index(name)) * chunk for name in ("lift", "hold", "shake")}
        assert seconds == pytest.approx({"lift": lift, "hold": hold, "shake": 0.5 + 0.1}, abs=1e-9)
        if cfg is ref:
            assert np.sum(phase == PHASES.index("close")) * chunk >= 0.4 - 1e-9
        assert r.steps == pytest.approx(r.sim_time / 0.002, abs=1)  # 2 ms steps
    with pytest.raises(ConfigError):
        GraspTrialCfg(shake_mode="sideways")
    with pytest.raises(ConfigError):
        GraspTrialCfg(chunk_steps=0)


def _known_grasps(box):
    """(label, trial_cfg extras, pose, open length): the box grasps of test_trial.py and two
    marginal ones."""
    return [
        ("firm", {}, grasp([0, 0, 0.1]), 0.05),
        ("off to the side", {}, grasp([0, 0.15, 0.1]), 0.05),
        ("inside", {}, grasp([0, 0, 0.06]), 0.02),
        ("through the floor", {}, grasp([0, 0, 0.005]), 0.05),
        ("1 kg, 8 N", {"object_mass": 1.0, "finger_force": 8.0}, grasp([0, 0, 0.1]), 0.05),
        ("1 kg, 20 N", {"object_mass": 1.0, "finger_force": 20.0}, grasp([0, 0, 0.1]), 0.05),
        ("slick", {"friction": 0.02, "object_mass": 1.0}, grasp([0, 0, 0.1]), 0.05),
        ("tilted", {}, grasp([0, 0.01, 0.1], z=(0, math.sin(0.3), -math.cos(0.3))), 0.05),
    ]


def test_fast_and_reference_give_the_same_outcomes_on_known_grasps(box):
    expected = {"firm": "success", "off to the side": "missed", "inside": "collision_at_start",
                "through the floor": "collision_at_start", "1 kg, 20 N": "success", "tilted": "success"}
    for label, extra, T, w in _known_grasps(box):
        ref = GraspEvaluator(*box, trial_cfg=GraspTrialCfg.dataset(fast=False, **extra)).evaluate(T[None], [w])[0]
        fast = GraspEvaluator(*box, trial_cfg=GraspTrialCfg.dataset(**extra)).evaluate(T[None], [w])[0]
        assert fast.success == ref.success, (label, ref.outcome, fast.outcome)
        if label in expected:
            assert ref.outcome == fast.outcome == expected[label], (label, ref.outcome, fast.outcome)
            assert fast.object_in_gripper == ref.object_in_gripper == (ref.outcome == "success"), label
        else:
            assert ref.outcome in ("slipped", "dropped") and fast.outcome in ("slipped", "dropped"), label
        if label == "slick":  # out of the hand during the lift: the fast trial stops there
            assert fast.outcome == "dropped" and fast.sim_time < ref.sim_time


def test_fast_and_reference_agree_on_generated_mug_grasps():
    import pybullet_data

    v, f = load_mesh(Path(pybullet_data.getDataPath()) / "objects" / "mug.obj")
    grip = load_gripper("franka_hand")
    ref = GraspEvaluator(v, f, gripper=grip, trial_cfg=GraspTrialCfg.dataset(fast=False))
    fast = GraspEvaluator(v, f, gripper=grip, trial_cfg=GraspTrialCfg.dataset(), hulls=ref.hulls)
    gen = GraspGenerator(v, f, gripper_collision_cfg=grip.collision_cfg(), hulls=ref.hulls)
    gen.generate()
    ok, P, W, _ = gen.get_valid_grasp_poses(ref.object_pose, [0, 0, -1])
    assert ok and P.shape[0] >= 5
    a, b = ref.evaluate(P[:5], W[:5]), fast.evaluate(P[:5], W[:5])
    assert [r.outcome for r in a] == [r.outcome for r in b]
    assert sum(r.success for r in a) >= 4


def test_recording_does_not_change_a_dataset_trial(cylinder):
    T = grasp([0.012, 0, 0.05], x=(0, 1, 0), z=(-1, 0, 0))[None]  # turned, stepped one by one
    ev = GraspEvaluator(*cylinder, trial_cfg=GraspTrialCfg.dataset())
    plain, rec = ev.evaluate(T, [0.065])[0], ev.evaluate(T, [0.065], record=True)[0]
    assert _strip(plain) == _strip(rec)
    assert rec.trajectory["t"].shape[0] == rec.trajectory["gripper"].shape[0]


# --- mount joints -----------------------------------------------------------------------------

def test_mount_joint_path_stays_near_the_current_joints():
    """A top grasp has roll ±180°: rotating it about its closing axis crosses ±pi, where the
    plain Euler angles jump by 2 pi; the path stays continuous and reaches every pose."""
    T = grasp([0.1, 0.0, 0.2], x=(math.cos(0.4), math.sin(0.4), 0))
    q0 = mount_joint_values(T)
    assert abs(abs(q0[3]) - math.pi) < 1e-6
    thetas = np.linspace(-0.2, 0.2, 41)
    poses = np.tile(T, (len(thetas), 1, 1))
    poses[:, :3, :3] = T[:3, :3] @ Rotation.from_rotvec(np.outer(thetas, [1, 0, 0])).as_matrix()
    q = mount_joint_path(poses, q0)
    assert np.abs(np.diff(q[:, 3:], axis=0)).max() < 0.05
    assert np.abs(q[:, 3:] - q0[3:]).max() < 0.3
    plain = np.array([mount_joint_values(p) for p in poses])
    assert np.abs(np.diff(plain[:, 3:], axis=0)).max() > 6  # what the servo would have been given
    for qq, p in zip(q, poses):
        R = Rotation.from_euler("XYZ", qq[3:]).as_matrix()
        np.testing.assert_allclose(R, p[:3, :3], atol=1e-9)
        np.testing.assert_allclose(qq[:3], p[:3, 3])
