"""Grasp frames from contact pairs and approach directions.

Grasp frame (docs/design.md): x = closing axis (through the two contacts), z = approach (palm →
object along the fingers), y = z × x, origin = midpoint of the contacts.  All functions are
pure, batched and stay on the inputs' device.

Far from the origin float32 keeps too few digits (its spacing is 61 µm at 1 km, and
differences of two such positions lose more), so the generator builds frames from contacts
relative to a :func:`local_origin` near the object and only moves the finished poses to
the world frame in float64 (:func:`poses_to_world`).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

__all__ = ["deviated_directions", "grasp_frames", "local_origin", "pair_axes", "poses_to_world"]


def local_origin(points: Any) -> np.ndarray:
    """A point ``(3,)`` float64 near ``points (N, 3)`` to measure them from: their bounding-box
    centre rounded to a multiple of ``4 s``, ``s`` the power of two >= their extent.

    It is exactly 0 for points within two extents of the origin (so nearby meshes are
    computed as they are), and subtracting it from float32 coordinates is exact, so a mesh
    and the same mesh shifted by a multiple of ``4 s`` get the same local coordinates."""
    p = points.detach().cpu().double().numpy() if isinstance(points, torch.Tensor) else np.asarray(points, np.float64)
    p = p.reshape(-1, 3)
    if p.shape[0] == 0:
        return np.zeros(3)
    lo, hi = p.min(0), p.max(0)
    extent = float((hi - lo).max())
    step = 4.0 * 2.0 ** math.ceil(math.log2(max(extent, 1e-9)))
    return np.round(0.5 * (lo + hi) / step) * step


def poses_to_world(object_pose: torch.Tensor, local_poses: torch.Tensor, origin: np.ndarray | torch.Tensor) -> torch.Tensor:
    """World poses ``(M, 4, 4)`` float32 of poses ``(M, 4, 4)`` given in the object frame
    relative to ``origin (3,)``: ``object_pose (4, 4) @ [local translated by origin]``,
    computed in float64 and rounded once at the end."""
    T = object_pose.to(torch.float64)
    P = local_poses.to(torch.float64)
    o = torch.as_tensor(origin, dtype=torch.float64, device=P.device)
    R, t = T[:3, :3], T[:3, 3] + T[:3, :3] @ o
    out = torch.zeros_like(P)
    out[:, :3, :3] = R @ P[:, :3, :3]
    out[:, :3, 3] = P[:, :3, 3] @ R.T + t
    out[:, 3, 3] = 1.0
    return out.to(torch.float32)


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
