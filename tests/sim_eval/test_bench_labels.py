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

pytest.importorskip("pybullet")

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
    from sim_eval.config import GraspTrialCfg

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
