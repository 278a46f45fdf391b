"""Smoke test of the second engine behind ``benchmarks/bench_labels.py`` (issue J, item 5).

Real PyBullet (``benchmarks/pybullet_reference.py``) and real MuJoCo (``sim_eval``), no mocks:
on the project's box (50 x 80 x 120 mm), grasps any engine must get right agree in both: taken
across its narrow side from above they hold (``success``), closed beside the box they find
nothing (``missed``).  The bench's stratified sampling is checked on a small made-up table.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchmarks.bench_labels import class_name, stratified_sample  # noqa: E402
from benchmarks.pybullet_reference import PyBulletReference, RefSettings  # noqa: E402

BOX = ROOT / "data" / "objects" / "box.obj"


def top_grasp(x: float, y: float, z: float) -> np.ndarray:
    """Grasp frame approaching straight down (z = -world z), closing along world x (the box's
    50 mm side), its origin at (x, y, z)."""
    G = np.eye(4)
    G[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    G[:3, 3] = x, y, z
    return G


def test_reference_agrees_with_mujoco_on_obvious_grasps(tmp_path, monkeypatch):
    import trimesh

    from graspkit import load_mesh
    from graspkit.gripper import load_gripper
    from sim_eval import GraspEvaluator
    from sim_eval.physics.config import GraspTrialCfg

    monkeypatch.setenv("GRASPKIT_BENCH_CACHE", str(tmp_path / "bench-cache"))
    grip = load_gripper("franka_hand")
    # pads 2 cm below the top (the palm clears it by 3 mm), slid along the 80 mm side: they hold;
    # 9-12 cm beside the box (fingers, palm and box apart): nothing between the fingers
    good = [top_grasp(0.0, 0.0, 0.10), top_grasp(0.0, 0.015, 0.10), top_grasp(0.0, -0.01, 0.095)]
    bad = [top_grasp(0.0, 0.09, 0.10), top_grasp(0.0, -0.10, 0.06), top_grasp(0.12, 0.0, 0.10)]
    poses, width = np.stack(good + bad), np.full(6, 0.05)

    V, F = load_mesh(BOX)
    mj = GraspEvaluator(V, F, gripper=grip, trial_cfg=GraspTrialCfg.dataset()).evaluate(poses, width)
    mesh = trimesh.load(BOX, process=False, force="mesh")
    mesh.density = 400.0  # GraspTrialCfg.object_density
    with PyBulletReference(grip, RefSettings()) as ref:
        info = ref.set_object(BOX, 1.0, mesh.mass, mesh.center_mass, mesh.moment_inertia, 0.8, np.eye(4))
        pb = [ref.run(G, 0.05) for G in poses]
    assert info["n_hulls"] == 1 and info["method"] == "convex mesh"  # a convex mesh is its own decomposition

    got = [(m.outcome, p.outcome) for m, p in zip(mj, pb)]
    assert got[:3] == [("success", "success")] * 3, got
    assert got[3:] == [("missed", "missed")] * 3, got
    for p in pb[:3]:  # held firmly: lifted the full 10 cm, hardly moved in the hand
        assert p.lift_height > 0.095 and p.drift_position < 0.005, p
    for p in pb[3:]:
        assert p.fingers_after_close == 0 and p.steps > 0, p


def test_stratified_sample_is_seeded_and_capped():
    rng = np.random.default_rng(3)
    n = 40
    obj = {"gripper": "franka_hand", "success": rng.random(n) < 0.7,
           "depth": np.where(rng.random(n) < 0.5, 0.0, 0.01), "approach": np.zeros((n, 3))}
    obj["approach"][:, 2] = np.where(rng.random(n) < 0.5, -0.9, 0.0)
    a, available = stratified_sample([obj], 3, seed=0)
    b, _ = stratified_sample([obj], 3, seed=0)
    assert a == b and sum(available.values()) == n
    for cls, picks in a.items():
        assert len(picks) == min(3, available[cls])
        for _, gi in picks:
            assert class_name("franka_hand", obj["success"][gi], obj["depth"][gi], obj["approach"][gi, 2]) == cls
    assert class_name("franka_hand", True, 0.0, -0.71) == "franka_hand/positive/depth0/above"
    assert class_name("franka_hand", False, 0.002, -0.5) == "franka_hand/negative/back/side"


def test_reference_free_floating_judges_from_below_and_pushes_an_off_centre_box(tmp_path, monkeypatch):
    """The reference with ``support="free"`` (what ``bench_foreign_labels.py`` labels with): no
    floor, so a grasp from below holds; the object floats weightless until the fingers have
    closed, so an 8 cm close centred 1 cm off the box's middle pushes the box 1 cm and holds it
    (a fixed box would stop the coupled fingers with one of them in the air: ``missed``); and
    the reference's close runs until the jaws have settled, past the protocol's 0.4 s."""
    import trimesh

    from benchmarks.pybullet_reference import protocol_from_project
    from graspkit.gripper import load_gripper

    monkeypatch.setenv("GRASPKIT_BENCH_CACHE", str(tmp_path / "bench-cache"))
    grip = load_gripper("franka_hand")
    below = top_grasp(0.0, 0.0, 0.02)
    below[:3, 1:] *= -1  # approach up (+z), closing along x still
    poses = [below, top_grasp(-0.01, 0.0, 0.10)]
    mesh = trimesh.load(BOX, process=False, force="mesh")
    mesh.density = 400.0
    with PyBulletReference(grip, RefSettings(), protocol_from_project("free")) as ref:
        ref.set_object(BOX, 1.0, mesh.mass, mesh.center_mass, mesh.moment_inertia, 0.8, np.eye(4))
        r_below = ref.run(poses[0], 0.05)
        r_wide = ref.run(poses[1], 0.08, record=True)
    with PyBulletReference(grip, RefSettings()) as ref:  # on the floor the hand is in it
        ref.set_object(BOX, 1.0, mesh.mass, mesh.center_mass, mesh.moment_inertia, 0.8, np.eye(4))
        r_floor = ref.run(poses[0], 0.05)
    assert r_below.outcome == "success" and r_below.lift_height > 0.095, r_below
    assert r_floor.outcome == "collision_at_start", r_floor
    assert r_wide.outcome == "success" and r_wide.fingers_at_end == 2, r_wide
    tr = r_wide.extra["trace"]
    x_closed = [T[0, 3] + T[:3, :3][0] @ [0.0, 0.0, 0.06] for T, t in zip(tr["object"], tr["t"]) if abs(t - 0.6) < 1e-6]
    assert x_closed and x_closed[0] == pytest.approx(-0.01, abs=1.5e-3)  # centred between the fingers
