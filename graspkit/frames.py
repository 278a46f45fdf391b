"""Grasp frames from contact pairs and approach directions.

Grasp frame (DESIGN.md): x = closing axis (through the two contacts), z = approach (palm →
object along the fingers), y = z × x, origin = midpoint of the contacts.  All functions are
pure, batched and stay on the inputs' device.
"""
from __future__ import annotations

import math

import torch

__all__ = ["deviated_directions", "grasp_frames", "pair_axes"]


def pair_axes(pairs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Unit closing axes ``(N, 3)``, widths ``(N,)`` and centres ``(N, 3)`` of pairs ``(N, 2, 3)``."""
    diff = pairs[:, 1] - pairs[:, 0]
    width = diff.norm(dim=1)
    axis = diff / width.clamp_min(1e-12).unsqueeze(1)
    return axis, width, pairs.mean(dim=1)


def deviated_directions(approach: torch.Tensor, n: int, angle: float) -> torch.Tensor:
    """The unit ``approach`` (3,) followed by ``n`` directions tilted from it by ``angle``
    (radians), evenly spaced around it: ``(n + 1, 3)``."""
    a = approach / approach.norm()
    if n <= 0:
        return a.unsqueeze(0)
    helper = torch.tensor([1.0, 0.0, 0.0], dtype=a.dtype, device=a.device)
    if abs(float(a[0])) > 0.9:
        helper = torch.tensor([0.0, 1.0, 0.0], dtype=a.dtype, device=a.device)
    u = torch.linalg.cross(a, helper)
    u = u / u.norm()
    w = torch.linalg.cross(a, u)
    phi = torch.arange(n, dtype=a.dtype, device=a.device) * (2 * math.pi / n)
    tilt = math.cos(angle) * a + math.sin(angle) * (torch.cos(phi)[:, None] * u + torch.sin(phi)[:, None] * w)
    return torch.cat([a.unsqueeze(0), tilt / tilt.norm(dim=1, keepdim=True)], dim=0)


def grasp_frames(
    pairs: torch.Tensor, directions: torch.Tensor, max_deviation_angle: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Grasp poses for every (pair, direction) whose axis is within ``max_deviation_angle`` of
    perpendicular to the direction.

    ``pairs`` (N, 2, 3), ``directions`` (D, 3) unit.  Returns ``(poses (M, 4, 4), open_lengths
    (M,), pair_index (M,), direction_index (M,))``.  The frame's z is the direction projected
    onto the plane normal to the axis, so it deviates from the direction by at most
    ``max_deviation_angle``; x points from contact 0 to contact 1.
    """
    axis, width, centre = pair_axes(pairs)
    cosines = axis @ directions.T  # (N, D)
    ok = cosines.abs() <= math.sin(max_deviation_angle) + 1e-7
    pi, di = torch.nonzero(ok, as_tuple=True)
    x = axis[pi]
    a = directions[di]
    z = a - cosines[pi, di].unsqueeze(1) * x
    z = z / z.norm(dim=1, keepdim=True).clamp_min(1e-12)
    y = torch.linalg.cross(z, x)
    poses = torch.zeros((pi.numel(), 4, 4), dtype=pairs.dtype, device=pairs.device)
    poses[:, :3, 0] = x
    poses[:, :3, 1] = y
    poses[:, :3, 2] = z
    poses[:, :3, 3] = centre[pi]
    poses[:, 3, 3] = 1.0
    return poses, width[pi], pi, di
