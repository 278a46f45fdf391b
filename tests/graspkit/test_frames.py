"""Grasp frames (docs/design.md): x along the contacts, z the approach, y = z × x, origin at the midpoint."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from graspkit import AntipodalSampler, AntipodalSamplerCfg
from graspkit.frames import deviated_directions, grasp_frames, pair_axes


def _random_pairs(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    a = torch.rand((n, 3), generator=g) * 0.1
    b = a + torch.nn.functional.normalize(torch.randn((n, 3), generator=g), dim=1) * (0.01 + 0.08 * torch.rand((n, 1), generator=g))
    return torch.stack([a, b], dim=1)


def _check_frames(poses, widths, pi, di, pairs, dirs, max_dev):
    R = poses[:, :3, :3].double()
    eye = torch.eye(3, dtype=torch.float64)
    assert torch.allclose(R.transpose(1, 2) @ R, eye.expand_as(R), atol=1e-5)
    assert torch.allclose(torch.linalg.det(R), torch.ones(R.shape[0], dtype=torch.float64), atol=1e-5)
    x, y, z = R[:, :, 0], R[:, :, 1], R[:, :, 2]
    assert torch.allclose(torch.linalg.cross(z, x), y, atol=1e-5)  # y = z × x
    p = pairs[pi].double()
    contact_dir = torch.nn.functional.normalize(p[:, 1] - p[:, 0], dim=1)
    assert torch.allclose(x, contact_dir, atol=1e-5)  # x from contact 0 to contact 1
    assert torch.allclose(poses[:, :3, 3].double(), p.mean(dim=1), atol=1e-6)
    assert torch.allclose(widths.double(), (p[:, 1] - p[:, 0]).norm(dim=1), atol=1e-6)
    cos = (z * dirs[di].double()).sum(dim=1)
    assert bool((cos >= math.cos(max_dev) - 1e-5).all())
    assert torch.equal(poses[:, 3], torch.tensor([0.0, 0.0, 0.0, 1.0]).expand(poses.shape[0], 4))


def test_frames_on_random_pairs():
    pairs = _random_pairs(3000)
    dirs = deviated_directions(torch.tensor([0.0, 0.0, -1.0]), 4, math.pi / 24)
    max_dev = math.pi / 12
    poses, widths, pi, di = grasp_frames(pairs, dirs, max_dev)
    assert poses.shape[0] > 100
    assert poses.dtype == torch.float32
    _check_frames(poses, widths, pi, di, pairs, dirs, max_dev)


def test_selection_is_exactly_the_pairs_near_perpendicular():
    pairs = _random_pairs(2000, seed=1)
    d = torch.tensor([[0.0, 0.0, -1.0]])
    max_dev = math.pi / 12
    poses, widths, pi, di = grasp_frames(pairs, d, max_dev)
    axis, _, _ = pair_axes(pairs)
    expect = torch.nonzero(axis[:, 2].abs() <= math.sin(max_dev) + 1e-7).reshape(-1)
    assert torch.equal(torch.sort(pi).values, expect)
    assert bool((di == 0).all())
    # a pair along the approach gives no frame
    along = torch.tensor([[[0.0, 0.0, 0.0], [0.0, 0.0, 0.05]]])
    assert grasp_frames(along, d, max_dev)[0].shape[0] == 0


def test_perpendicular_pair_gets_exact_approach():
    pairs = torch.tensor([[[0.0, -0.02, 0.05], [0.0, 0.02, 0.05]]])
    poses, widths, _, _ = grasp_frames(pairs, torch.tensor([[0.0, 0.0, -1.0]]), math.pi / 12)
    # x = (0, 1, 0), z = (0, 0, -1), y = z × x = (1, 0, 0)
    assert torch.allclose(poses[0][:3, 0], torch.tensor([0.0, 1.0, 0.0]))
    assert torch.allclose(poses[0][:3, 1], torch.tensor([1.0, 0.0, 0.0]))
    assert torch.allclose(poses[0][:3, 2], torch.tensor([0.0, 0.0, -1.0]))
    assert torch.allclose(poses[0][:3, 3], torch.tensor([0.0, 0.0, 0.05]))
    assert float(widths[0]) == pytest.approx(0.04)


def test_frames_from_sampled_pairs_on_the_box(box_mesh):
    pairs = AntipodalSampler(AntipodalSamplerCfg(n_sample=2000)).sample(*box_mesh)
    a = torch.tensor([0.0, 0.0, -1.0])
    dirs = deviated_directions(a, 4, math.pi / 24)
    poses, widths, pi, di = grasp_frames(pairs, dirs, math.pi / 12)
    assert poses.shape[0] > pairs.shape[0]  # several directions per pair
    _check_frames(poses, widths, pi, di, pairs, dirs, math.pi / 12)
    # the box's pairs are horizontal, so z is within 15 + 7.5 degrees of straight down
    assert bool((poses[:, :3, 2] @ a >= math.cos(math.pi / 12 + math.pi / 24) - 1e-5).all())


@pytest.mark.parametrize("approach", [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.3, -0.5, 0.8], [0.95, 0.1, 0.0]])
@pytest.mark.parametrize("n", [1, 4, 7])
def test_deviated_directions(approach, n):
    a = torch.tensor(approach)
    angle = 0.2
    d = deviated_directions(a, n, angle)
    assert d.shape == (n + 1, 3)
    assert torch.allclose(d.norm(dim=1), torch.ones(n + 1), atol=1e-6)
    a_unit = a / a.norm()
    assert torch.allclose(d[0], a_unit, atol=1e-6)
    ang = torch.arccos((d[1:] @ a_unit).clamp(-1, 1))
    assert torch.allclose(ang, torch.full((n,), angle), atol=1e-4)
    if n > 1:  # evenly spread around the approach: the tilts cancel
        tilt = d[1:] - math.cos(angle) * a_unit
        assert float(tilt.sum(dim=0).norm()) < 1e-5
        assert len({tuple(np.round(v, 5)) for v in d[1:].tolist()}) == n


def test_deviated_directions_zero():
    d = deviated_directions(torch.tensor([0.0, 2.0, 0.0]), 0, 0.3)
    assert d.shape == (1, 3) and torch.allclose(d[0], torch.tensor([0.0, 1.0, 0.0]))
