"""graspkit.ranking on hand-built inputs: grasp_cost against hand-computed values,
rotation_distance against known angles (and scipy), fast_nms against a brute-force greedy
reference written out here."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from graspkit.ranking import fast_nms, grasp_cost, rotation_distance

FLIP_Z = np.diag([-1.0, -1.0, 1.0])  # a half turn about the grasp's own approach axis


def rot(axis: str, angle: float) -> np.ndarray:
    return Rotation.from_euler(axis, angle).as_matrix()


def pose(R=np.eye(3), t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def t64(x) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x), dtype=torch.float64)


# --- grasp_cost ---------------------------------------------------------------------------

def test_grasp_cost_hand_computed():
    approach = t64([0.0, 0.0, -1.0])
    target = t64([0.1, 0.0, 0.2])
    down = rot("x", math.pi)  # z = (0, 0, -1): along the approach
    poses = t64([
        pose(down, (0.1, 0.0, 0.2)),  # on target, along the approach, 4 of 8 cm open
        pose(down @ rot("x", math.pi / 12), (0.1, 0.03, 0.2)),  # tilted 15 deg, 3 cm off
        pose(down @ rot("y", math.pi / 24), (0.1, 0.0, 0.26)),  # tilted 7.5 deg, 6 cm off
        pose(np.eye(3), (0.1, 0.0, 0.2)),  # z = +z: opposite to the approach (180 deg)
    ])
    widths = t64([0.04, 0.08, 0.0, 0.02])
    cost = grasp_cost(poses, widths, approach, target, max_deviation_angle=math.pi / 12, max_open_length=0.08,
                      object_radius=0.06, weights=(0.2, 0.3, 0.5))
    expected = [
        0.2 * 0.0 + 0.3 * 0.5 + 0.5 * 0.0,
        0.2 * 1.0 + 0.3 * 1.0 + 0.5 * 0.5,
        0.2 * 0.5 + 0.3 * 0.0 + 0.5 * 1.0,
        0.2 * 12.0 + 0.3 * 0.25 + 0.5 * 0.0,
    ]
    assert cost.shape == (4,)
    np.testing.assert_allclose(cost.numpy(), expected, rtol=0, atol=1e-9)


def test_grasp_cost_weights_select_their_term():
    approach = t64([0.0, 1.0, 0.0])
    poses = t64([pose(rot("x", -math.pi / 2) @ rot("x", math.pi / 6), (0.0, 0.0, 0.05))])  # z tilted 30 deg off +y
    np.testing.assert_allclose(rot("x", -math.pi / 2)[:, 2], [0, 1, 0], atol=1e-12)
    args = (t64([0.02]), approach, t64([0.0, 0.0, 0.0]), math.pi / 6, 0.1, 0.1)
    assert float(grasp_cost(poses, *args, weights=(1.0, 0.0, 0.0))) == pytest.approx(1.0, abs=1e-9)
    assert float(grasp_cost(poses, *args, weights=(0.0, 1.0, 0.0))) == pytest.approx(0.2, abs=1e-12)
    assert float(grasp_cost(poses, *args, weights=(0.0, 0.0, 1.0))) == pytest.approx(0.5, abs=1e-12)


# --- rotation_distance ------------------------------------------------------------------------

@pytest.mark.parametrize("axis", ["x", "y", "z"])
@pytest.mark.parametrize("angle", [0.0, 0.1, 1.0, math.pi / 2, 3.0])
def test_rotation_distance_known_angles(axis, angle):
    d = rotation_distance(t64([np.eye(3)]), t64([rot(axis, angle)]), symmetric=False)
    assert d.shape == (1, 1)
    assert float(d) == pytest.approx(angle, abs=1e-6)


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.2, math.pi / 2, 2.5, math.pi])
def test_rotation_distance_symmetric_about_the_approach_axis(angle):
    """A half turn about z is the same parallel-jaw grasp: Rz(a) is min(a, pi - a) from I;
    about x (or y) the flipped rotation is pi away, so the angle stays a."""
    I = t64([np.eye(3)])
    assert float(rotation_distance(I, t64([rot("z", angle)]))) == pytest.approx(min(angle, math.pi - angle), abs=1e-6)
    assert float(rotation_distance(I, t64([rot("x", angle)]))) == pytest.approx(angle, abs=1e-6)
    assert float(rotation_distance(I, t64([rot("y", angle)]))) == pytest.approx(angle, abs=1e-6)


def test_rotation_distance_flip_is_about_the_grasp_axis_not_the_world_axis():
    R = Rotation.random(20, random_state=3).as_matrix()
    own = R @ FLIP_Z  # turned about each grasp's own z
    world = FLIP_Z @ R  # turned about the world z
    np.testing.assert_allclose(np.diag(rotation_distance(t64(R), t64(own)).numpy()), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.diag(rotation_distance(t64(R), t64(own), symmetric=False).numpy()), math.pi, atol=1e-6)
    expected = [min(Rotation.from_matrix(a.T @ b).magnitude(), Rotation.from_matrix(a.T @ b @ FLIP_Z).magnitude())
                for a, b in zip(R, world)]
    got = np.diag(rotation_distance(t64(R), t64(world)).numpy())
    np.testing.assert_allclose(got, expected, atol=1e-6)
    assert got.max() > 0.5  # the world-z turn is a different grasp


def test_rotation_distance_pairwise_matches_scipy():
    A = Rotation.random(5, random_state=1).as_matrix()
    B = Rotation.random(7, random_state=2).as_matrix()
    plain = np.array([[Rotation.from_matrix(a.T @ b).magnitude() for b in B] for a in A])
    flipped = np.array([[Rotation.from_matrix(a.T @ b @ FLIP_Z).magnitude() for b in B] for a in A])
    d = rotation_distance(t64(A), t64(B), symmetric=False)
    assert d.shape == (5, 7)
    np.testing.assert_allclose(d.numpy(), plain, atol=1e-6)
    np.testing.assert_allclose(rotation_distance(t64(A), t64(B)).numpy(), np.minimum(plain, flipped), atol=1e-6)
    # float32 (what the generator passes): within a milliradian away from 0 and pi
    d32 = rotation_distance(torch.as_tensor(A, dtype=torch.float32), torch.as_tensor(B, dtype=torch.float32))
    np.testing.assert_allclose(d32.numpy(), np.minimum(plain, flipped), atol=1e-3)


# --- fast_nms -------------------------------------------------------------------------------

def brute_force_nms(P: np.ndarray, costs: np.ndarray, distance: float, angle: float, max_keep=None) -> list[int]:
    """Greedy NMS, O(n^2), float64: walk the poses by cost (ties: lower index first) and keep a
    pose unless an already kept one is closer than ``distance`` and ``angle`` (a half turn
    about the grasp's z counts as the same grasp)."""
    kept: list[int] = []
    for i in sorted(range(len(P)), key=lambda k: (costs[k], k)):
        if max_keep is not None and len(kept) >= max_keep:
            break
        dup = False
        for k in kept:
            if np.linalg.norm(P[i, :3, 3] - P[k, :3, 3]) >= distance:
                continue
            rel = P[k, :3, :3].T @ P[i, :3, :3]
            a = min(Rotation.from_matrix(rel).magnitude(), Rotation.from_matrix(rel @ FLIP_Z).magnitude())
            if a < angle:
                dup = True
                break
        if not dup:
            kept.append(i)
    return kept


def test_fast_nms_hand_built_poses():
    """Known outcome with distance 1 cm and angle 15 deg.

    0 best; 1 is 5 mm from 0, same rotation: dropped; 2 is 5 mm from 0 but turned 90 deg about
    z: kept; 3 is 0 turned a half turn about z: the same grasp, dropped; 4 is 8 mm from 1 and
    14 mm from 0: 1 was dropped, so 4 stays (greedy over *kept* poses); 5 is 2 cm away: kept;
    6 is 9 mm from 5 and turned 10 deg: dropped."""
    P = np.stack([
        pose(np.eye(3), (0.0, 0.0, 0.0)),
        pose(np.eye(3), (0.005, 0.0, 0.0)),
        pose(rot("z", math.pi / 2), (0.0, 0.005, 0.0)),
        pose(rot("z", math.pi), (0.0, 0.0, 0.0)),
        pose(np.eye(3), (0.013, 0.0, 0.0)),
        pose(np.eye(3), (0.0, 0.0, 0.02)),
        pose(rot("x", math.radians(10)), (0.0, 0.009, 0.02)),
    ])
    costs = np.array([0.1, 0.2, 0.3, 0.15, 0.4, 0.5, 0.6])
    keep = fast_nms(t64(P).float(), t64(costs).float(), distance=0.01, angle=math.pi / 12)
    assert keep.dtype == torch.long
    assert keep.tolist() == [0, 2, 4, 5]
    assert brute_force_nms(P, costs, 0.01, math.pi / 12) == [0, 2, 4, 5]
    # max_keep stops early, best first; max_candidates only looks at the best ones
    assert fast_nms(t64(P), t64(costs), 0.01, math.pi / 12, max_keep=2).tolist() == [0, 2]
    assert fast_nms(t64(P), t64(costs), 0.01, math.pi / 12, max_candidates=3).tolist() == [0]
    # equal costs: the lower index first (stable)
    assert fast_nms(t64(P[:2]), t64([0.5, 0.5]), 0.01, math.pi / 12).tolist() == [0]
    assert fast_nms(t64(P[[1, 0]]), t64([0.5, 0.5]), 0.01, math.pi / 12).tolist() == [0]
    # zero thresholds suppress nothing
    assert sorted(fast_nms(t64(P), t64(costs), 0.0, 0.0).tolist()) == list(range(len(P)))


def _random_poses(n: int, seed: int) -> np.ndarray:
    """Poses in a 2 cm cube around three base orientations (so duplicates exist), with random
    half turns about z (equal grasps written differently)."""
    rng = np.random.default_rng(seed)
    base = Rotation.random(3, random_state=seed).as_matrix()
    jitter = Rotation.from_rotvec(rng.normal(scale=0.1, size=(n, 3))).as_matrix()
    R = base[rng.integers(0, 3, n)] @ jitter
    R[rng.random(n) < 0.5] @= FLIP_Z
    P = np.tile(np.eye(4), (n, 1, 1))
    P[:, :3, :3] = R
    P[:, :3, 3] = rng.uniform(-0.01, 0.01, size=(n, 3))
    return P


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fast_nms_matches_brute_force(seed):
    n, distance, angle = 300, 0.01, math.pi / 12
    P = _random_poses(n, seed)
    costs = np.random.default_rng(seed + 10).random(n)
    ref = brute_force_nms(P, costs, distance, angle)
    assert 5 < len(ref) < n // 2  # duplicates were suppressed, distinct grasps were kept
    got = fast_nms(torch.as_tensor(P, dtype=torch.float32), torch.as_tensor(costs, dtype=torch.float32), distance, angle)
    assert got.tolist() == ref
    got_k = fast_nms(t64(P), t64(costs), distance, angle, max_keep=5)
    assert got_k.tolist() == brute_force_nms(P, costs, distance, angle, max_keep=5)


def test_fast_nms_empty_input():
    """Issue 9: no poses (and nothing to keep) returns an empty index tensor, never raises."""
    empty, no_cost = torch.zeros((0, 4, 4)), torch.zeros(0)
    for kw in ({}, {"max_keep": 10}, {"max_keep": 0}, {"max_candidates": 0, "max_keep": 5}):
        keep = fast_nms(empty, no_cost, 0.01, 0.2, **kw)
        assert keep.shape == (0,) and keep.dtype == torch.long, kw
    P = t64(_random_poses(4, 0))
    assert fast_nms(P, t64([0.1, 0.2, 0.3, 0.4]), 0.01, 0.2, max_keep=0).shape == (0,)
