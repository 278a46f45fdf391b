"""graspkit dataset (issue G): directions, selection, stable poses, robustness and the files,
on real MuJoCo, CoACD (convex inputs: kept as they are) and h5py."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspkit import load_mesh
from sim_eval import GraspEvaluator, GraspTrialCfg
from sim_eval.dataset import ACRONYM_KEYS, DatasetCfg, fibonacci_directions, read_object_h5, select_covering
from sim_eval.dataset.build import (build_object_dataset, depth_draws, lateral_draws, moved_back, perturbation_draws, perturbed_poses,
                                   stable_object_poses)
from mujoco_reference import assert_same_frames, root_link_in_mesh_frame
from test_trial import grasp

ROOT = Path(__file__).resolve().parents[2]
# ACRONYM's Franka hand base (z = approach, x = closing axis, at the flange), written from its
# published convention: pybullet's panda_hand turned +90 deg about z
ACRONYM_BASE_IN_PANDA_HAND = np.array([[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                                       [0.0, 0.0, 0.0, 1.0]])


def test_fibonacci_directions_cover_the_sphere():
    d = fibonacci_directions(64)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert d[0, 2] < -0.95  # the first approach comes from straight above
    rng = np.random.default_rng(0)
    probe = rng.normal(size=(5000, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    gap = np.degrees(np.arccos(np.clip((probe @ d.T).max(1), -1, 1)))
    assert gap.max() < 20.0 and np.mean(gap <= 15.0) > 0.9  # the generator's 15 deg cones cover 90 %+
    assert np.linalg.norm(d.mean(0)) < 0.05  # evenly spread


def test_select_covering_shares_the_quota_and_spreads_inside_a_group():
    rng = np.random.default_rng(1)
    X = rng.uniform(size=(153, 2))
    groups = np.array([0] * 100 + [1] * 3 + [2] * 50)
    first = np.arange(153, dtype=float)
    pick = select_covering(X, groups, 30, first=first)
    counts = np.bincount(groups[pick], minlength=3)
    assert counts.tolist() == [14, 3, 13] or counts.tolist() == [13, 3, 14]  # the small group keeps all it has
    assert 0 in pick and 103 in pick  # each group starts from its best-ranked row
    again = select_covering(X, groups, 30, first=first)
    np.testing.assert_array_equal(pick, again)
    # farthest-point: the 14 rows of group 0 spread more than 14 random ones
    g0 = X[pick[groups[pick] == 0]]
    spread = np.min([np.linalg.norm(a - b) for i, a in enumerate(g0) for b in g0[i + 1:]])
    rnd = X[rng.choice(100, len(g0), replace=False)]
    spread_rnd = np.min([np.linalg.norm(a - b) for i, a in enumerate(rnd) for b in rnd[i + 1:]])
    assert spread > spread_rnd


def test_stable_poses_of_a_box_are_its_six_faces():
    v, f = load_mesh(ROOT / "data" / "objects" / "box.obj")  # 5 x 8 x 12 cm
    T, p = stable_object_poses(v.double().numpy(), f.numpy(), 10)
    assert len(T) == 6 and p.sum() == pytest.approx(1.0, abs=1e-6)
    heights = []
    for Ti in T:
        w = v.double().numpy() @ Ti[:3, :3].T + Ti[:3, 3]
        assert w[:, 2].min() == pytest.approx(0.0, abs=1e-9)
        heights.append(round(float(np.ptp(w[:, 2])), 4))
    assert sorted(heights) == [0.05, 0.05, 0.08, 0.08, 0.12, 0.12]


@pytest.fixture(scope="module")
def box():
    return load_mesh(ROOT / "data" / "objects" / "box.obj")


def test_a_perturbed_rerun_with_zero_noise_equals_the_nominal_trial(box):
    ev = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(shake=True))
    P = np.stack([grasp([0, 0, 0.1]), grasp([0, 0.02, 0.09])])
    nominal = ev.evaluate(P, [0.05, 0.05])
    same = ev.evaluate(perturbed_poses(P, np.zeros((2, 3)), np.zeros((2, 3))), [0.05, 0.05], scales=np.ones((2, 2)))
    strip = [{k: v for k, v in r.to_dict().items() if k != "wall_time"} for r in nominal]
    assert strip == [{k: v for k, v in r.to_dict().items() if k != "wall_time"} for r in same]
    # a scaled trial leaves the model as it was
    ev.evaluate(P[:1], [0.05], scales=[[0.2, 3.0]])
    assert {k: v for k, v in ev.evaluate(P[:1], [0.05])[0].to_dict().items() if k != "wall_time"} == strip[0]


def test_a_scaled_rerun_is_the_trial_of_an_object_built_with_that_friction_and_mass(box):
    """Robustness scales (friction of pads and object, object mass and inertia) change the compiled
    model in place; each scaled trial gets the outcome and measurements of a scene built from the
    start with ``friction x f`` and ``object_mass x m``, to a micrometre, and the first one's
    (x0.1, x2: 2 x 0.08 x 70 N of friction for 19.6 N of weight) drops the box the nominal trial holds."""
    cfg = GraspTrialCfg(shake=True, object_mass=1.0)
    ev = GraspEvaluator(*box, trial_cfg=cfg)
    P = np.stack([grasp([0, 0, 0.1]), grasp([0, 0.03, 0.1])])
    scales = np.array([[0.1, 2.0], [1.2, 0.8]])
    nominal = ev.evaluate(P, [0.05, 0.05])
    scaled = ev.evaluate(P, [0.05, 0.05], scales=scales)
    assert [r.outcome for r in nominal] == ["success", "success"]
    assert [r.outcome for r in scaled] == ["dropped", "success"]
    for i, (f, m) in enumerate(scales):
        built = GraspEvaluator(*box, trial_cfg=cfg.replace(friction=0.8 * f, object_mass=1.0 * m), hulls=ev.hulls)
        ref = built.evaluate(P[i:i + 1], [0.05])[0]
        assert scaled[i].outcome == ref.outcome and scaled[i].steps == ref.steps, i
        for key in ("lift_height", "drift_position", "drift_angle", "motion_closing_linear", "motion_shaking_linear",
                    "motion_shaking_angular"):
            assert getattr(scaled[i], key) == pytest.approx(getattr(ref, key), abs=1e-6), (i, key)


@pytest.mark.parametrize("cfg", [DatasetCfg(), DatasetCfg(pose_noise_position=0.005, pose_noise_angle=math.radians(7.0),
                                                 friction_range=(0.4, 0.9), mass_range=(1.1, 1.6))])
def test_robustness_perturbations_have_the_configured_statistics(cfg):
    """40,000 perturbed poses of a tilted grasp, measured back in the grasp's own frame (not read
    off the draws): offsets with mean 0 and the configured std along each grasp axis, rotations
    about uniformly spread axes with angles of RMS ``pose_noise_angle`` (a normal angle about a
    random axis: mean |angle| = sigma sqrt(2/pi)), friction and mass factors uniform over their
    ranges; the same seed gives the same draws, another seed others."""
    n, k = 400, 100
    d = perturbation_draws(n, k, cfg, seed=7)
    P = grasp([0.3, -0.2, 0.1], x=(0, 1, 0), z=(np.sin(0.4), 0, -np.cos(0.4)))
    PP = perturbed_poses(np.repeat(P[None], n * k, 0), d["offset"].reshape(-1, 3), d["rotvec"].reshape(-1, 3))
    local = np.linalg.inv(P)[None] @ PP  # each perturbation in the grasp frame
    offset = local[:, :3, 3]
    N = len(offset)
    sigma = cfg.pose_noise_position
    assert np.all(np.abs(offset.mean(axis=0)) < 5 * sigma / np.sqrt(N))
    np.testing.assert_allclose(offset.std(axis=0), sigma, rtol=0.03)
    cos = np.clip((np.trace(local[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1, 1)
    angle = np.arccos(cos)
    np.testing.assert_allclose(np.sqrt(np.mean(angle ** 2)), cfg.pose_noise_angle, rtol=0.03)
    np.testing.assert_allclose(angle.mean(), cfg.pose_noise_angle * np.sqrt(2 / np.pi), rtol=0.03)
    R = local[:, :3, :3]
    axis = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    assert np.all(np.abs(axis.mean(axis=0)) < 0.03)  # no preferred axis
    np.testing.assert_allclose(np.mean(axis ** 2, axis=0), 1 / 3, atol=0.01)
    for j, (lo, hi) in enumerate((cfg.friction_range, cfg.mass_range)):
        x = d["scales"][..., j].ravel()
        assert lo <= x.min() < lo + 0.01 * (hi - lo) and hi - 0.01 * (hi - lo) < x.max() <= hi
        assert x.mean() == pytest.approx((lo + hi) / 2, abs=5 * (hi - lo) / np.sqrt(12 * N))
        assert x.std() == pytest.approx((hi - lo) / np.sqrt(12), rel=0.03)
    again = perturbation_draws(n, k, cfg, seed=7)
    other = perturbation_draws(n, k, cfg, seed=8)
    for key in ("offset", "rotvec", "scales"):
        np.testing.assert_array_equal(d[key], again[key])
        assert not np.any(d[key] == other[key])


def test_a_centred_box_grasp_is_more_robust_than_one_at_its_edge(box):
    """Pose noise 3 mm / 3 deg, friction and mass x0.7..1.3, 12 re-runs each: a grasp with the pads
    on the middle of the 1 kg box holds more often than one whose pads catch only its top 3 mm."""
    ev = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(shake=True, object_mass=1.0))
    K = 12
    d = perturbation_draws(2, K, DatasetCfg(), seed=1)
    robust = []
    for i, z in enumerate((0.1, 0.141)):
        PP = perturbed_poses(np.repeat(grasp([0, 0, z])[None], K, 0), d["offset"][i], d["rotvec"][i])
        robust.append(np.mean([r.success for r in ev.evaluate(PP, np.full(K, 0.05), scales=d["scales"][i])]))
    assert robust[0] > robust[1] and robust[0] >= 0.8


def _box_obj(path: Path, size) -> Path:
    m = trimesh.creation.box(extents=size)
    m.apply_translation([0, 0, size[2] / 2])
    m.export(path)
    return path


def test_dataset_of_a_box_and_of_an_ungraspable_ball(tmp_path, capsys):
    """Positives close across the box's narrow side (and its 7.6 cm side: the Franka opens 8 cm),
    never across its 10 cm height; a 20 cm ball has no graspable region and is in the summary as such.  The h5 files read back with every ACRONYM key and agree with
    the record; --resume recomputes nothing."""
    from graspkit_cli.main import main

    objs = tmp_path / "objs"
    objs.mkdir()
    _box_obj(objs / "slab.obj", (0.04, 0.076, 0.10))
    trimesh.creation.icosphere(subdivisions=3, radius=0.1).export(objs / "ball.obj")
    out = tmp_path / "ds"
    args = ["dataset", str(objs), "--grasps-per-object", "60", "--directions", "16", "--n-sample", "4000",
            "--workers", "2", "--out", str(out), "-q"]
    assert main(args) == 1  # the ball has no confirmed grasp
    assert "ball: no confirmed grasp (no collision-free grasp from any direction)" in capsys.readouterr().err
    summary = (out / "dataset_summary.md").read_text()
    assert "**ball**: no collision-free grasp from any direction" in summary
    ball_line = next(line for line in summary.splitlines() if line.startswith("- **ball**"))
    assert "15 deg cone: 0 pairs" in ball_line and "40 deg cone: 0 pairs" in ball_line  # both cones tried
    assert "wider than the gripper opens" in ball_line  # the sampler's reason, in its words
    index = json.loads((out / "dataset.json").read_text())
    assert [o["name"] for o in index["objects"]] == ["ball", "slab"] and all(o["status"] == "ok" for o in index["objects"])
    d = read_object_h5(out / "slab.h5")
    for key in ACRONYM_KEYS:
        assert key in d, key
    rec = d["record"]
    n = rec["grasps"]
    assert n == 60 and len(d["grasps/transforms"]) == n and d["object/file"] == "slab.obj"  # relative to the object root
    success = d["graspkit/success"]
    np.testing.assert_array_equal(success, d["graspkit/outcome"] == "success")
    assert rec["positives"] == int(success.sum()) > 0 and rec["negatives"] == n - rec["positives"]
    np.testing.assert_array_equal(d["grasps/qualities/flex/object_in_gripper"].astype(bool) >= success, True)
    # frames: the ACRONYM transform is the Franka's hand base where MuJoCo puts panda_hand when the
    # hand stands at the grasp (world = object_poses[pose_index] @ grasp frame), for every 6th grasp
    from graspkit.gripper import load_gripper

    g = load_gripper("franka_hand")
    some = np.arange(0, n, 6)
    world = d["graspkit/object_poses"][d["graspkit/pose_index"][some]] @ d["graspkit/grasp_frames"][some]
    ev = GraspEvaluator(*load_mesh(objs / "slab.obj"), gripper=g, object_pose=d["graspkit/object_poses"][0],
                        trial_cfg=GraspTrialCfg.dataset())
    panda_hand = root_link_in_mesh_frame(ev, world, d["graspkit/open_length"][some])
    assert_same_frames(d["grasps/transforms"][some], panda_hand @ ACRONYM_BASE_IN_PANDA_HAND)
    assert_same_frames(np.asarray(json.loads((out / "slab.json").read_text())["grasps"]["transforms"])[some],
                       panda_hand @ ACRONYM_BASE_IN_PANDA_HAND)
    assert d["gripper/type"] == "panda" and d["attrs"]["file_frame"] == "acronym"
    assert json.loads((out / "dataset.json").read_text())["object_root"] == str(objs.resolve())
    closing = d["graspkit/grasp_frames"][:, :3, 0]
    narrow = np.abs(closing[:, 0]) > np.cos(np.radians(25))
    wide = np.abs(closing[:, 1]) > np.cos(np.radians(25))
    assert np.all(narrow | wide)  # the 10 cm height is beyond the gripper: no grasp closes across it
    assert np.sum(narrow & success) >= 10  # positives across the narrow side
    # depth jitter: half the grasps moved back along their approach; the ones moved far fail more
    depth = d["graspkit/depth_offset"]
    limit = 0.75 * g.collision_cfg().finger_length
    assert np.all((depth >= 0) & (depth <= limit)) and 20 <= np.sum(depth > 0) <= 40
    assert rec["negatives"] > 0 and success[depth == 0].mean() > success[depth > limit / 2].mean()
    np.testing.assert_allclose(d["graspkit/pair_cone"], np.radians(15.0))  # enough candidates: no wide cone
    # the rejected candidates: a separate set, labelled, never mixed with the simulated ones
    assert len(d["graspkit/collision/grasp_frames"]) == 60 and set(d["graspkit/collision/outcome"]) == {"collision"}
    assert d["gripper/configuration"][0] * 2 == pytest.approx(g.max_opening)
    ball = read_object_h5(out / "ball.h5")
    assert ball["record"]["grasps"] == 0 and ball["record"]["n_candidates"] == 0
    exported = tmp_path / "exported"
    assert main(["export", str(out), "--format", "acronym", "--out", str(exported), "-q"]) == 0
    assert sorted(p.name for p in exported.iterdir()) == ["ball.h5", "slab.h5"]  # the ball too, with 0 grasps
    assert (exported / "slab.h5").read_bytes() == (out / "slab.h5").read_bytes()
    stamp = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    assert main(args + ["--resume"]) == 1
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")} == stamp


def test_a_linkage_dataset_holds_the_root_link_where_mujoco_puts_it(tmp_path):
    """The Robotiq 2F-85's pads move 14 mm along the approach as it closes, so a grasp's root-link
    frame depends on its opening.  The h5, the JSON and the exported copy hold, per grasp, the
    root link (with the grasp frame's axes: the file frame of a gripper without one of its own)
    where MuJoCo has the hand's base_link when the hand stands at that grasp, within 1 mm and
    1e-3 rad; the widest opening's TCP would put it more than 2 mm off for every grasp."""
    from graspkit.gripper import load_gripper
    from graspkit_cli.main import main

    objs = tmp_path / "objs"
    objs.mkdir()
    _box_obj(objs / "slab.obj", (0.04, 0.076, 0.10))
    out = tmp_path / "ds"
    assert main(["dataset", str(objs), "--gripper", "robotiq_2f_85", "--grasps-per-object", "10", "--directions", "8",
                 "--n-sample", "3000", "--out", str(out), "-q"]) == 0
    d = read_object_h5(out / "slab.h5")
    g = load_gripper("robotiq_2f_85")
    n = d["record"]["grasps"]
    assert n == 10 and d["attrs"]["file_frame"] == "graspkit_root_link" and d["gripper/name"] == "robotiq_2f_85"
    poses = d["graspkit/object_poses"][d["graspkit/pose_index"]]
    world, W = poses @ d["graspkit/grasp_frames"], d["graspkit/open_length"]
    ev = GraspEvaluator(*load_mesh(objs / "slab.obj"), gripper=g, object_pose=d["graspkit/object_poses"][0],
                        trial_cfg=GraspTrialCfg.dataset())
    base_link = root_link_in_mesh_frame(ev, world, W)
    axes = np.eye(4)
    axes[:3, :3] = g.tcp[:3, :3]  # the root link's origin, the grasp frame's axes
    assert_same_frames(d["grasps/transforms"], base_link @ axes)
    assert_same_frames(np.asarray(json.loads((out / "slab.json").read_text())["grasps"]["transforms"]), base_link @ axes)
    widest = np.linalg.inv(poses) @ world @ np.linalg.inv(g.tcp)
    assert np.linalg.norm(widest[:, :3, 3] - base_link[:, :3, 3], axis=1).min() > 0.002
    exported = tmp_path / "exported"
    assert main(["export", str(out), "--format", "acronym", "--out", str(exported), "-q"]) == 0
    assert_same_frames(read_object_h5(exported / "slab.h5")["grasps/transforms"], base_link @ axes)


def test_a_dataset_in_stable_poses_rests_the_box_on_its_faces(tmp_path):
    """``--stable-poses 3`` on a 4 x 6 x 10 cm box (graspable by the Franka in each: lying flat,
    across its 6 cm side): the h5's object poses are trimesh's three most likely stable poses,
    each resting a face on the floor (on its 6 x 10 cm faces, then on a 4 x 10 cm one: 4, 4, 6 cm
    high); every pose gets grasps, each grasp's approach (in the world, through its pose) within
    the generator's 15 deg of its direction, and the files' root-link frames are in the mesh frame
    of the turned box, as MuJoCo has them."""
    from graspkit.gripper import load_gripper
    from graspkit_cli.main import main

    objs = tmp_path / "objs"
    objs.mkdir()
    _box_obj(objs / "box.obj", (0.04, 0.06, 0.10))
    out = tmp_path / "ds"
    assert main(["dataset", str(objs), "--stable-poses", "3", "--grasps-per-object", "24", "--directions", "8",
                 "--n-sample", "3000", "--no-collision-set", "--out", str(out), "-q"]) == 0
    d = read_object_h5(out / "box.h5")
    T = d["graspkit/object_poses"]
    assert d["attrs"]["object_pose_kind"] == "stable" and T.shape == (3, 4, 4)
    v, f = load_mesh(objs / "box.obj")
    v = v.double().numpy()
    mesh = trimesh.Trimesh(v, f.numpy(), process=False)
    ref, prob = trimesh.poses.compute_stable_poses(mesh, n_samples=1, threshold=0.0)
    np.testing.assert_allclose(d["graspkit/object_pose_probability"], prob[:3], atol=1e-12)
    heights = []
    for Ti, Ri in zip(T, ref[:3]):
        np.testing.assert_allclose(Ti[:3, :3], Ri[:3, :3], atol=1e-12)  # trimesh's orientation
        np.testing.assert_allclose(np.abs(Ti[:3, :3]).round(9).sum(axis=0), 1.0)  # a box face down: axes to axes
        w = v @ Ti[:3, :3].T + Ti[:3, 3]
        assert w[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # on the floor
        heights.append(round(float(np.ptp(w[:, 2])), 4))
    assert heights == [0.04, 0.04, 0.06]
    idx = d["graspkit/pose_index"]
    assert d["record"]["grasps"] == 24 and set(idx.tolist()) == {0, 1, 2}
    approach = np.einsum("nij,nj->ni", T[idx][:, :3, :3], d["graspkit/grasp_frames"][:, :3, 2])
    cos = np.einsum("ni,ni->n", approach, d["graspkit/approach"])
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() <= 15.0 + 1e-6
    g = load_gripper("franka_hand")
    for k in range(3):
        some = np.nonzero(idx == k)[0][:2]
        ev = GraspEvaluator(*load_mesh(objs / "box.obj"), gripper=g, object_pose=T[k], trial_cfg=GraspTrialCfg.dataset())
        hand = root_link_in_mesh_frame(ev, T[k] @ d["graspkit/grasp_frames"][some], d["graspkit/open_length"][some])
        assert_same_frames(d["grasps/transforms"][some], hand @ ACRONYM_BASE_IN_PANDA_HAND)


def test_resume_runs_an_object_again_when_a_setting_changed(tmp_path, capsys):
    """``--resume`` skips an object made with the same settings, and makes it again when a
    dataset setting (the seed), a trial setting (the support) or the object's scale changed;
    the new file holds the new settings and is then skipped in turn."""
    from graspkit_cli.main import main

    objs = tmp_path / "objs"
    objs.mkdir()
    _box_obj(objs / "slab.obj", (0.04, 0.06, 0.08))
    out = tmp_path / "ds"
    base = ["dataset", str(objs), "--grasps-per-object", "4", "--directions", "4", "--n-sample", "2000",
            "--no-collision-set", "--out", str(out)]  # not -q: the run says what it skipped

    def run(*extra) -> tuple[bool, dict, dict]:
        """(whether the object was skipped, its h5, dataset.json)"""
        def stamp():
            st = (out / "slab.h5").stat()
            return st.st_ino, st.st_mtime_ns  # a rewrite renames a new file into place

        before = stamp() if (out / "slab.h5").exists() else None
        capsys.readouterr()
        assert main(base + ["--resume", *extra]) == 0
        skipped = "resume: 1 object(s) already complete, skipped" in capsys.readouterr().err
        assert skipped == (stamp() == before)  # skipped: the file untouched
        return skipped, read_object_h5(out / "slab.h5"), json.loads((out / "dataset.json").read_text())

    skipped, first, _ = run()
    assert not skipped  # nothing to resume from
    assert run()[0]  # same settings
    for extra, check in ((["--seed", "1"], lambda h5, index: index["dataset_cfg"]["seed"] == 1),
                         (["--support", "free"], lambda h5, index: h5["record"]["support"] == "free"
                          and index["trial_cfg"]["support"] == "free"),
                         (["--scale", "0.9"], lambda h5, index: h5["object/scale"] == pytest.approx(0.9))):
        skipped, h5, index = run(*extra)
        assert not skipped, extra
        assert h5["attrs"]["key"] != first["attrs"]["key"] and check(h5, index), extra
        assert run(*extra)[0], extra  # and now that file is complete for these settings


def test_confirm_best_grasp_can_ask_for_robustness(box):
    from graspkit import GraspGenerator
    from graspkit.gripper import load_gripper
    from sim_eval import confirm_best_grasp, grasp_robustness

    ev = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(shake=True))
    gen = GraspGenerator(*box, gripper_collision_cfg=load_gripper("franka_hand").collision_cfg(), hulls=ev.hulls)
    c = confirm_best_grasp(gen, ev, ev.object_pose, [0, 0, -1], max_trials=3, min_robustness=0.5, robustness_trials=4)
    assert c.success and c.robustness is not None and c.robustness >= 0.5
    assert c.robustness == grasp_robustness(ev, c.pose, c.open_length, 4, seed=c.rank)  # seeded: the same again
    strict = confirm_best_grasp(gen, ev, ev.object_pose, [0, 0, -1], max_trials=2, min_robustness=1.0,
                                robustness_trials=4)
    assert strict.success and strict.rank == 0 and strict.robustness == 1.0  # the box's best grasp holds every re-run
    # a 1 kg box squeezed with 11 N per pad: the top two grasps hold, but not under friction and mass x0.7..1.3
    weak = GraspEvaluator(*box, trial_cfg=GraspTrialCfg(object_mass=1.0, finger_force=11.0), hulls=ev.hulls)
    refused = confirm_best_grasp(gen, weak, weak.object_pose, [0, 0, -1], max_trials=2, min_robustness=1.0,
                                 robustness_trials=8)
    assert not refused.success and refused.pose is None and refused.robustness is None
    assert refused.reason == "none of the top 2 held with robustness >= 1 (success, success)"


@pytest.mark.parametrize("bad", [dict(min_robustness=1.5), dict(min_robustness=-0.1), dict(max_trials=0),
                                 dict(max_trials=True), dict(robustness_trials=0), dict(robustness_trials=2.0)])
def test_confirm_best_grasp_refuses_bad_settings_with_a_typed_error(box, bad):
    from graspkit import GraspGenerator
    from graspkit.errors import GraspkitError, InputError
    from graspkit.gripper import load_gripper
    from sim_eval import confirm_best_grasp

    gen = GraspGenerator(*box, gripper_collision_cfg=load_gripper("franka_hand").collision_cfg())
    with pytest.raises(InputError, match=next(iter(bad))) as info:
        confirm_best_grasp(gen, None, np.eye(4), [0, 0, -1], **bad)
    assert isinstance(info.value, GraspkitError) and isinstance(info.value, ValueError)
    assert gen.antipodal_pairs is None  # refused before any work


def test_depth_draws_use_rows_again_only_at_new_depths():
    cfg = DatasetCfg(depth_jitter=0.5, depth_jitter_fraction=0.5, seed=3)
    rows, depth = depth_draws(np.array([4, 7, 9]), 10, cfg, finger_length=0.04)
    assert rows[:3].tolist() == [4, 7, 9] and sorted(np.bincount(rows[3:])[[4, 7, 9]]) == [2, 2, 3]  # used in turn
    assert np.all(depth[3:] > 0) and np.all(depth <= 0.02)  # every repeat moved, within 0.5 x 4 cm
    again = depth_draws(np.array([4, 7, 9]), 10, cfg, finger_length=0.04)
    np.testing.assert_array_equal(depth, again[1])  # seeded
    rows, depth = depth_draws(np.array([4, 7, 9]), 10, cfg.replace(depth_jitter=0.0), finger_length=0.04)
    assert rows.tolist() == [4, 7, 9] and np.all(depth == 0)  # no jitter: no repeats (they would be the same grasp)
    rows, depth = depth_draws(np.arange(2000), 2000, DatasetCfg(), finger_length=0.04)
    assert abs(np.mean(depth > 0) - 0.5) < 0.05
    P = grasp([0.01, 0.02, 0.1])[None]
    moved = moved_back(P, np.array([0.03]))
    np.testing.assert_allclose(moved[0, :3, 3], P[0, :3, 3] - 0.03 * P[0, :3, 2], atol=1e-15)
    np.testing.assert_array_equal(moved[0, :3, :3], P[0, :3, :3])
    slid = moved_back(P, np.array([0.03]), np.array([-0.004]))
    np.testing.assert_allclose(slid[0, :3, 3], P[0, :3, 3] - 0.03 * P[0, :3, 2] - 0.004 * P[0, :3, 1], atol=1e-15)
    lat = lateral_draws(3, 10, cfg, finger_width=0.02)  # first uses stay, repeats slide within +-0.5 x 2 cm
    assert np.all(lat[:3] == 0) and np.all(np.abs(lat[3:]) <= 0.01) and np.all(lat[3:] != 0)
    assert np.all(lateral_draws(3, 10, cfg.replace(repeat_lateral=0.0), 0.02) == 0)


def test_a_rod_lying_on_the_floor_needs_the_wide_pair_cone(tmp_path):
    """A 3 cm rod lying on the floor: its side leans past 15 deg except near the equator, where the
    fingertips of a grasp from above reach through the floor and side grasps hit it: the 15 deg
    cone gives no collision-free candidate.  The 40 deg cone does, and the sim confirms them."""
    rod = trimesh.creation.cylinder(radius=0.015, height=0.12, sections=48)
    rod.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    rod.apply_translation([0, 0, 0.015])
    v, f = np.asarray(rod.vertices), np.asarray(rod.faces)
    cfg = DatasetCfg(grasps_per_object=40, n_directions=16, n_sample=3000, keep_collision=False)
    narrow_only, _ = build_object_dataset(v, f, "franka_hand", cfg.replace(wide_pair_angle=0.0, depth_jitter=0.0))
    assert narrow_only["n_candidates"] == 0 and narrow_only["grasps"] == 0
    rec, arr = build_object_dataset(v, f, "franka_hand", cfg, workers=2)
    assert rec["candidates_by_cone_deg"].get("40", 0) > 0 and rec["positives"] > 0
    np.testing.assert_allclose(arr["pair_cone"], np.radians(40.0))
    # fewer candidates than asked: used again, each repeat at its own depth and place along the rod
    assert rec["distinct_candidates"] == rec["n_candidates"] < rec["grasps"] == 40
    assert len(np.unique(arr["world_transforms"].reshape(40, -1).round(6), axis=0)) == 40  # 40 different poses
    assert np.all(arr["lateral_offset"][: rec["distinct_candidates"]] == 0)
    G = arr["world_transforms"][arr["success"]]
    assert np.all(np.abs(G[:, 1, 0]) < np.sin(np.radians(40)))  # they close across the rod, not along it


@pytest.mark.parametrize("bad", [dict(pair_angle=0.0), dict(pair_angle=np.pi / 2), dict(wide_pair_angle=2.0),
                                 dict(wide_pair_angle=-0.1), dict(depth_jitter=-0.5), dict(depth_jitter_fraction=1.5),
                                 dict(depth_jitter_fraction=-0.1), dict(repeat_lateral=-1.0)])
def test_bad_sampling_and_depth_settings_are_refused(bad):
    from graspkit.errors import ConfigError

    with pytest.raises(ConfigError, match=next(iter(bad))):
        DatasetCfg(**bad)
