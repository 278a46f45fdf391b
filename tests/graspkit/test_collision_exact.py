"""The box-model check against an exact box-vs-convex reference (python-fcl).

Issue A: on >= 2000 random poses near >= 3 objects (one with a thin handle), false "free"
<= 0.5 % for penetrations deeper than 1 mm.  fcl and our checker see the same hulls (the
checker's contract); the reference builds the gripper boxes itself from docs/design.md's formula
(``design_boxes``), and is itself checked on a case worked out by hand.
"""
from __future__ import annotations

import sys
from pathlib import Path

import fcl  # noqa: F401  (the dev extra installs it: the exact reference)
import numpy as np
import pybullet_data
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from benchmarks.exact_reference import agreement, design_boxes, fcl_penetration  # noqa: E402
from graspkit import GripperCollisionCfg, GripperCollisionChecker, load_mesh  # noqa: E402
from graspkit.collision import gripper_boxes  # noqa: E402
from graspkit.gripper import load_gripper  # noqa: E402

DATA = Path(pybullet_data.getDataPath())
ROOT = Path(__file__).resolve().parents[2]
OBJECTS = [
    ("pybullet mug, thin handle", DATA / "objects" / "mug.obj", 1.0),
    ("pybullet duck", DATA / "duck_vhacd.obj", 0.05),
    ("project l_bracket", ROOT / "data" / "objects" / "l_bracket.obj", 1.0),
]


@pytest.fixture(scope="module")
def checkers():
    out = {}
    for name, path, scale in OBJECTS:
        v, f = load_mesh(path, scale=scale)
        out[name] = (v, f, GripperCollisionChecker(v, f))
    return out


def _cube(half: float):
    import trimesh

    c = trimesh.creation.box([2 * half] * 3)
    return np.asarray(c.vertices, np.float64), np.asarray(c.faces, np.int64)


def test_reference_on_a_hand_worked_case():
    """A 4 cm cube at the origin, grasp frame at its centre (default box model: margin 1 cm,
    fingers 1 cm thick and 8 cm long, palm top at z = -4 cm).  Open 2.6 cm: w/2 = 1.8 cm, each
    finger's inner face is 2 mm inside the cube's ±2 cm faces; open 3.2 cm: 1 mm clear."""
    cfg = GripperCollisionCfg()
    hull = [_cube(0.02)]
    T = np.eye(4, dtype=np.float32)[None]
    deep = fcl_penetration(hull, T, np.array([0.026]), cfg)
    free = fcl_penetration(hull, T, np.array([0.032]), cfg)
    assert deep[0] == pytest.approx(0.002, abs=1e-4)
    assert free[0] == 0.0
    chk = GripperCollisionChecker(*hull[0], cfg, hulls=hull)
    hit, dist = chk.query(np.eye(4), np.repeat(T, 2, 0), np.array([0.026, 0.032]), is_filter_ground_collision=False)
    assert hit.tolist() == [True, False]
    assert dist.tolist() == pytest.approx([-0.002, 0.001], abs=1e-6)


@pytest.mark.parametrize("gripper", [None, "franka_hand", "parallel_jaw"])
def test_checker_boxes_follow_the_design_formula(gripper):
    """The code under test places the same boxes as docs/design.md's formula written out in the
    reference (default config and the Franka hand's real palm footprint)."""
    cfg = GripperCollisionCfg() if gripper is None else load_gripper(gripper).collision_cfg()
    widths = [0.0, 0.013, 0.05, cfg.max_open_length]
    centres, half = gripper_boxes(torch.tensor(widths, dtype=torch.float64), cfg)
    for i, w in enumerate(widths):
        for k, (centre, size) in enumerate(design_boxes(w, cfg)):
            np.testing.assert_allclose(centres[i, k].numpy(), centre, atol=1e-12)
            np.testing.assert_allclose(2 * half[k].numpy(), size, atol=1e-12)
    if gripper == "franka_hand":  # the palm's own footprint, not docs/design.md's default palm
        assert design_boxes(0.0, cfg)[2][1].tolist() == pytest.approx([0.204, 0.063, 0.0919])


def _total(results):
    tot = {k: sum(r[k] for r in results) for k in ("n_poses", "n_deep_truth", "n_free_truth", "false_free", "false_collision")}
    tot["false_free_rate"] = tot["false_free"] / max(1, tot["n_deep_truth"])
    tot["false_collision_rate"] = tot["false_collision"] / max(1, tot["n_free_truth"])
    return tot


def test_false_free_below_half_percent(checkers):
    rng = np.random.default_rng(0)
    results = [agreement(c, 2000, rng) for _, _, c in checkers.values()]
    tot = _total(results)
    print("default checker vs fcl:", tot)
    assert tot["n_poses"] >= 2000 * 3
    assert tot["n_deep_truth"] > 1000 and tot["n_free_truth"] > 300  # both classes are present
    assert tot["false_free_rate"] <= 0.005
    assert tot["false_collision_rate"] < 0.2


def test_full_edge_refinement_is_nearly_exact(checkers):
    rng = np.random.default_rng(1)
    results = []
    for v, f, c in checkers.values():
        exact = GripperCollisionChecker(v, f, hulls=c.hulls, edge_refine_depth=float("inf"))
        results.append(agreement(exact, 700, rng))
    tot = _total(results)
    print("edge_refine_depth=inf vs fcl:", tot)
    assert tot["false_free"] == 0
    assert tot["false_collision_rate"] < 0.03


def test_without_edge_axes_near_misses_are_called_colliding(checkers):
    """The edge refinement matters: turning it off makes more false collisions, never false frees."""
    rng_a, rng_b = np.random.default_rng(2), np.random.default_rng(2)
    v, f, c = checkers["project l_bracket"]
    off = GripperCollisionChecker(v, f, hulls=c.hulls, edge_refine_depth=0.0)
    a_off = agreement(off, 1000, rng_a)
    a_on = agreement(GripperCollisionChecker(v, f, hulls=c.hulls, edge_refine_depth=float("inf")), 1000, rng_b)
    assert a_off["false_free"] == 0 and a_on["false_free"] == 0
    assert a_on["false_collision"] < a_off["false_collision"]
