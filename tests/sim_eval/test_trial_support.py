"""Trials relative to the object (5 m, 1 km away: the same outcomes), poses out of the mount's
reach refused, free-floating trials (``support="free"``), and a close that lasts until the jaws
have settled, whatever the opening (issue J, sections 1 and 2)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from graspkit import InputError, load_mesh
from graspkit.gripper import load_gripper
from sim_eval import GraspEvaluator, GraspTrialCfg

from test_trial import grasp  # a grasp frame at a centre, closing along x, approaching along z

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"  # 5 x 8 x 12 cm (x, y, z), standing on its 5 x 8 cm face


@pytest.fixture(scope="module")
def box():
    return load_mesh(BOX)


@pytest.fixture(scope="module")
def hulls(box):
    return GraspEvaluator(*box).hulls


GRASPS = np.stack([grasp([0, 0, 0.1]),                       # across the 5 cm side from above: holds
                   grasp([0, 0.15, 0.1]),                    # beside the box: missed
                   grasp([0, 0, 0.1]),                       # across the 5 cm side, opened wide (8 cm)
                   grasp([0, -0.08, 0.06], z=(0, 1, 0))])    # from the side, 8 cm short of the box: missed
WIDTHS = np.array([0.05, 0.05, 0.08, 0.05])


@pytest.mark.parametrize("support", ["floor", "free"])
def test_an_object_far_from_the_origin_gets_the_outcomes_it_gets_at_the_origin(box, hulls, support):
    cfg = GraspTrialCfg(support=support)
    here = GraspEvaluator(*box, trial_cfg=cfg, hulls=hulls)
    ref = here.evaluate(GRASPS, WIDTHS)
    assert [r.outcome for r in ref] == ["success", "missed", "success", "missed"]
    for offset in ([5.0, 0.0, 0.0], [1000.0, -700.0, 300.0 if support == "free" else 0.0]):
        T = here.object_pose.copy()
        T[:3, 3] += offset
        there = GraspEvaluator(*box, object_pose=T, trial_cfg=cfg, hulls=hulls)
        G = GRASPS.copy()
        G[:, :3, 3] += offset
        got = there.evaluate(G, WIDTHS)
        assert [r.outcome for r in got] == [r.outcome for r in ref], offset
        for a, b in zip(got, ref):
            assert a.lift_height == pytest.approx(b.lift_height, abs=1e-6)
            assert a.drift_position == pytest.approx(b.drift_position, abs=1e-6)
            assert a.steps == b.steps


def test_a_recorded_trial_far_away_is_recorded_where_it_happened(box, hulls):
    T = GraspEvaluator(*box, hulls=hulls).object_pose.copy()
    T[:3, 3] += [5.0, 2.0, 0.0]
    ev = GraspEvaluator(*box, object_pose=T, hulls=hulls)
    G = GRASPS[:1].copy()
    G[:, :3, 3] += [5.0, 2.0, 0.0]
    r = ev.evaluate(G, WIDTHS[:1], record=True)[0]
    assert r.outcome == "success"
    obj = r.trajectory["object"]
    np.testing.assert_allclose(obj[0, :3], T[:3, 3], atol=1e-3)  # the object starts where it was put
    assert obj[-1, 2] - obj[0, 2] == pytest.approx(0.1, abs=5e-3)  # and ends 10 cm up
    np.testing.assert_allclose(r.trajectory["gripper"][:, :2].mean(axis=0), [5.0, 2.0], atol=0.02)


def test_a_pose_the_mount_cannot_reach_is_refused(box, hulls):
    ev = GraspEvaluator(*box, hulls=hulls)
    far = grasp([0.0, 2.5, 0.1])
    with pytest.raises(InputError, match=r"poses\[1\] is 2\.50 m from the object.*floating mount reaches"):
        ev.evaluate(np.stack([GRASPS[0], far]), [0.05, 0.05])
    T = ev.object_pose.copy()
    T[:3, 3] += [1000.0, 0.0, 0.0]
    there = GraspEvaluator(*box, object_pose=T, hulls=hulls)
    with pytest.raises(InputError, match="from the object"):  # a grasp given at the origin, object 1 km away
        there.evaluate(GRASPS[:1], [0.05])


def test_free_support_judges_grasps_from_below(box, hulls):
    below = grasp([0.0, 0.0, 0.02], z=(0, 0, 1))  # palm under the box, fingers across its 5 cm side at 2 cm
    on_floor = GraspEvaluator(*box, hulls=hulls).evaluate(below[None], [0.05])[0]
    assert on_floor.outcome == "collision_at_start"  # the hand is in the floor
    free = GraspEvaluator(*box, hulls=hulls, trial_cfg=GraspTrialCfg(support="free"))
    r = free.evaluate(below[None], [0.05])[0]
    assert r.outcome == "success" and r.lift_height == pytest.approx(0.1, abs=5e-3)


def test_free_support_lets_the_object_go_once_closed(box, hulls):
    """Held in place only until the fingers have closed: a grip too weak for a 3 kg box drops it
    (it falls, there is no floor), while the same trial on the floor leaves it standing."""
    weak = dict(object_mass=3.0, finger_force=5.0)
    free = GraspEvaluator(*box, hulls=hulls, trial_cfg=GraspTrialCfg(support="free", **weak)).evaluate(GRASPS[:1], [0.05])[0]
    assert free.outcome in ("dropped", "slipped") and free.lift_height < -0.05  # fell below where it was held
    floor = GraspEvaluator(*box, hulls=hulls, trial_cfg=GraspTrialCfg(**weak)).evaluate(GRASPS[:1], [0.05])[0]
    assert floor.outcome in ("dropped", "slipped") and floor.lift_height > -0.005  # it stays on the floor


def test_a_wide_opening_closes_until_the_jaws_settle(box, hulls):
    """Across the 5 cm side from the Franka's full 8 cm opening: 3 cm of travel at 0.1 m/s; a
    fixed 0.1 s close would end with the fingers in the air (missed)."""
    g = load_gripper("franka_hand")
    for cfg in (GraspTrialCfg(), GraspTrialCfg(close_duration=0.1), GraspTrialCfg.dataset()):
        ev = GraspEvaluator(*box, gripper=g, hulls=hulls, trial_cfg=cfg)
        r = ev.evaluate(GRASPS[2:3], [g.max_opening])[0]
        assert r.outcome == "success", cfg
        closed = ev._runner.last_steps["close"] * cfg.timestep
        assert closed >= (g.max_opening - 0.05) / 0.1 - 0.02  # it really ran until the fingers met the box
    missed = GraspEvaluator(*box, gripper=g, hulls=hulls, trial_cfg=GraspTrialCfg(close_duration=0.1))
    r = missed.evaluate(GRASPS[1:2], [g.max_opening])[0]  # beside the box: closes fully on nothing
    assert r.outcome == "missed"
    travel = (g.max_opening + g.collision_cfg().open_check_margin) / 0.1
    assert missed._runner.last_steps["close"] * 0.002 <= travel + 0.2 + 0.03  # bounded by travel + settling


def test_a_free_floating_dataset_covers_the_whole_sphere(tmp_path):
    """dataset --support free: directions from below get candidates and labels too (on a floor
    they are left out), and the files say which support labelled them."""
    import shutil

    from graspkit_cli.main import main
    from sim_eval.dataset import read_object_h5

    shutil.copy(BOX, tmp_path / "box.obj")
    common = ["--grasps-per-object", "40", "--directions", "16", "--n-sample", "3000", "--gripper", "parallel_jaw", "-q"]
    assert main(["dataset", str(tmp_path / "box.obj"), *common, "--support", "free", "--out", str(tmp_path / "free")]) == 0
    assert main(["dataset", str(tmp_path / "box.obj"), *common, "--out", str(tmp_path / "floor")]) == 0
    free, floor = read_object_h5(tmp_path / "free" / "box.h5"), read_object_h5(tmp_path / "floor" / "box.h5")
    assert free["record"]["support"] == "free" and floor["record"]["support"] == "floor"
    up_free = free["graspkit/approach"][:, 2] > 0.7  # approach pointing up: the palm below the object
    assert up_free.any() and free["graspkit/success"][up_free].any()
    assert not (floor["graspkit/approach"][:, 2] > 0.7).any()


def test_label_margins_say_how_close_a_trial_came_to_its_thresholds():
    from sim_eval.dataset.build import marginal_labels
    from sim_eval.physics.trial import TrialResult, label_margins

    cfg = GraspTrialCfg()  # 2 cm, 20 deg, 80 % of the 10 cm lift
    rs = [TrialResult("success", True, lift_height=0.1, drift_position=0.0, drift_angle=0.0),
          TrialResult("success", True, lift_height=0.1, drift_position=0.015, drift_angle=0.0),
          TrialResult("slipped", False, lift_height=0.1, drift_position=0.03, drift_angle=0.0),
          TrialResult("success", True, lift_height=0.09, drift_position=0.0, drift_angle=np.radians(10)),
          TrialResult("dropped", False), TrialResult("missed", False), TrialResult("collision_at_start", False)]
    m = label_margins(rs, cfg)
    np.testing.assert_allclose(m[:5], [1.0, 0.25, -0.5, 0.5, -1.0], atol=1e-12)  # 4th: 1 cm short of 2 allowed
    assert np.isnan(m[5:]).all()
    robust = np.array([1.0, np.nan, 0.5, np.nan, 0.0, np.nan, np.nan])
    np.testing.assert_array_equal(marginal_labels(m, robust), [False, False, True, False, False, False, False])
    np.testing.assert_array_equal(marginal_labels(np.array([0.2, -0.1]), np.array([np.nan, 1.0])), [True, True])


@pytest.mark.parametrize("mass", [0.2, 3.0])
def test_a_free_object_floats_weightless_and_the_first_finger_pushes_it(box, hulls, mass):
    """``support="free"``: the object is weightless until the fingers have closed, not welded in
    place. The Franka's fingers (coupled, 8 cm open) centred 1 cm off the box's middle along the
    closing axis: the +x finger meets the box after 0.5 cm, the -x one after 2.5 cm, so the box
    is pushed 1 cm along -x until both touch; it neither sinks nor rises meanwhile, whatever it
    weighs (a weld would hold a heavy box where it is and let a light one go).  Untouched, it
    does not move at all."""
    g = load_gripper("franka_hand")
    ev = GraspEvaluator(*box, gripper=g, hulls=hulls, trial_cfg=GraspTrialCfg(support="free", object_mass=mass))
    r = ev.evaluate(grasp([-0.01, 0.0, 0.1])[None], [g.max_opening], record=True)[0]
    assert r.outcome == "success", r.detail
    t = r.trajectory
    closing = np.nonzero(np.asarray(t["phase"]) == 1)[0]

    def middle(k):  # the box's middle (mesh frame: 0, 0, 6 cm) in the world
        pose = np.asarray(t["object"])[k]
        w, x, y, z = pose[3:7]
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        return pose[:3] + R @ [0.0, 0.0, 0.06]

    start, end = middle(closing[0]), middle(closing[-1])
    assert start == pytest.approx([0.0, 0.0, 0.06], abs=1e-4)
    beside = ev.evaluate(grasp([0.0, 0.3, 0.1])[None], [g.max_opening], record=True)[0]  # touches nothing
    assert beside.outcome == "missed"
    assert np.abs(np.asarray(beside.trajectory["object"])[:, :3]).max() < 1e-6  # ... and the box stays put
    assert end[0] == pytest.approx(-0.010, abs=1e-3)  # centred between the fingers (a weld: 0.4 mm for 3 kg)
    # weightless: falling, it would have dropped ~0.3 m in the 0.25 s before both fingers held it;
    # the finger meshes' slanted faces, pushing the box near its top, move it a few mm (measured: 1 mm across, 3-6 mm down)
    assert abs(end[1]) < 3e-3 and abs(end[2] - 0.06) < 8e-3
