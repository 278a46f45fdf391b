"""The CUDA path: inputs on a CUDA device give results on that device, equal to the CPU's.

Marked ``cuda``; skipped with the reason "needs CUDA" where torch has no CUDA device
(``-m 'not cuda'`` deselects them).  The comparisons are written as ``check_*(device)`` so
they also run against the CPU reference on any machine (``DEVICE`` below).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg, GripperCollisionChecker, load_mesh
from graspkit.ranking import fast_nms, grasp_cost, rotation_distance

pytestmark = [
    pytest.mark.cuda,
    pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA"),
]

BOX = Path(__file__).resolve().parents[1] / "data" / "objects" / "box.obj"
DOWN = [0.0, 0.0, -1.0]


def _poses(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    P = np.tile(np.eye(4), (n, 1, 1))
    P[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    P[:, :3, 3] = rng.uniform([-0.15, -0.15, 0.0], [0.15, 0.15, 0.3], size=(n, 3))
    return torch.as_tensor(P, dtype=torch.float32), torch.as_tensor(rng.uniform(0.0, 0.08, n), dtype=torch.float32)


def check_generator(device: str) -> None:
    v, f = load_mesh(BOX)
    cfg = GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=3000, seed=0))
    cpu = GraspGenerator(v, f, cfg=cfg)
    dev = GraspGenerator(v.to(device), f.to(device), cfg=cfg)
    pc, pd = cpu.generate(), dev.generate()
    assert pd.device.type == torch.device(device).type
    assert torch.equal(pc, pd.cpu())
    okc, Pc, Wc, Cc = cpu.get_valid_grasp_poses(torch.eye(4), DOWN)
    okd, Pd, Wd, Cd = dev.get_valid_grasp_poses(torch.eye(4, device=device), DOWN)
    assert okc and okd
    assert {t.device.type for t in (Pd, Wd, Cd)} == {torch.device(device).type}
    assert Pd.shape == Pc.shape
    # the same grasps (near-equal costs may be ordered differently by float rounding)
    torch.testing.assert_close(Cd.cpu(), Cc, atol=1e-5, rtol=0)
    gap = (Pd.cpu()[:, None] - Pc[None]).abs().flatten(2).amax(dim=2)  # (K, K)
    match = gap.argmin(dim=1)
    assert float(gap.amin(dim=1).max()) < 1e-5
    assert sorted(match.tolist()) == list(range(Pc.shape[0]))
    torch.testing.assert_close(Wd.cpu(), Wc[match], atol=1e-6, rtol=0)
    ok, pose, width = dev.get_grasp_poses(np.eye(4), DOWN)  # numpy pose: results still on the mesh's device
    assert ok and pose.device.type == torch.device(device).type


def check_collision(device: str) -> None:
    v, f = load_mesh(BOX)
    cpu = GripperCollisionChecker(v, f)
    dev = GripperCollisionChecker(v.to(device), f.to(device), hulls=cpu.hulls)
    P, W = _poses(4000, 0)
    hit_c, dist_c = cpu.query(torch.eye(4), P, W)
    hit_d, dist_d = dev.query(torch.eye(4, device=device), P.to(device), W.to(device))
    assert hit_d.device.type == torch.device(device).type
    assert 0.1 < float(hit_c.float().mean()) < 0.9  # both outcomes present
    close = (dist_c.abs() < 1e-5)  # float rounding may flip poses that just touch
    assert bool((hit_d.cpu() == hit_c)[~close].all())
    torch.testing.assert_close(dist_d.cpu(), dist_c, atol=1e-5, rtol=0)


def check_ranking(device: str) -> None:
    P, W = _poses(500, 1)
    P[:, :3, 3] *= 0.1  # crowd the centres so NMS suppresses
    costs = grasp_cost(P, W, torch.tensor(DOWN), torch.zeros(3), math.pi / 12, 0.08, 0.1, (0.2, 0.2, 0.6))
    costs_d = grasp_cost(P.to(device), W.to(device), torch.tensor(DOWN, device=device), torch.zeros(3, device=device),
                         math.pi / 12, 0.08, 0.1, (0.2, 0.2, 0.6))
    assert costs_d.device.type == torch.device(device).type
    torch.testing.assert_close(costs_d.cpu(), costs, atol=1e-5, rtol=0)
    R = P[:, :3, :3]
    torch.testing.assert_close(rotation_distance(R[:50].to(device), R.to(device)).cpu(), rotation_distance(R[:50], R),
                               atol=1e-4, rtol=0)
    keep = fast_nms(P, costs, 0.01, math.pi / 12, max_keep=40)
    keep_d = fast_nms(P.to(device), costs.to(device), 0.01, math.pi / 12, max_keep=40)
    assert keep_d.device.type == torch.device(device).type
    assert 5 < keep.numel() and keep_d.cpu().tolist() == keep.tolist()
    empty = fast_nms(torch.zeros((0, 4, 4), device=device), torch.zeros(0, device=device), 0.01, 0.2, max_keep=5)
    assert empty.shape == (0,) and empty.device.type == torch.device(device).type


DEVICE = "cuda"


def test_generator_on_cuda_matches_cpu():
    check_generator(DEVICE)


def test_collision_check_on_cuda_matches_cpu():
    check_collision(DEVICE)


def test_ranking_on_cuda_matches_cpu():
    check_ranking(DEVICE)
