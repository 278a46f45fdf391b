"""The box-model check against an exact box-vs-convex reference (python-fcl).

Issue A: on >= 2000 random poses near >= 3 objects (one with a thin handle), false "free"
<= 0.5 % for penetrations deeper than 1 mm.  fcl and our checker see the same hulls.
"""
from __future__ import annotations

import sys
from pathlib import Path

import fcl  # noqa: F401  (the dev extra installs it: the exact reference)
import numpy as np
import pybullet_data
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from benchmarks.exact_reference import agreement  # noqa: E402
from graspkit import GripperCollisionChecker, load_mesh  # noqa: E402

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
