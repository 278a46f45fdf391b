"""Grasp cost and fast non-maximum suppression (pure, batched)."""
from __future__ import annotations

import math

import torch

__all__ = ["grasp_cost", "rotation_distance", "fast_nms"]


def grasp_cost(
    poses: torch.Tensor,
    open_lengths: torch.Tensor,
    approach: torch.Tensor,
    target: torch.Tensor,
    max_deviation_angle: float,
    max_open_length: float,
    object_radius: float,
    weights: tuple[float, float, float],
) -> torch.Tensor:
    """Cost ``(B,)`` (lower is better) = ``w_angle · angle(z, approach) / max_deviation_angle
    + w_width · open_length / max_open_length + w_dist · |centre - target| / object_radius``.
    Each term is about 0..1."""
    cos = (poses[:, :3, 2] @ approach).clamp(-1.0, 1.0)
    angle = torch.arccos(cos) / max(max_deviation_angle, 1e-9)
    width = open_lengths / max_open_length
    dist = (poses[:, :3, 3] - target).norm(dim=1) / max(object_radius, 1e-9)
    wa, ww, wd = weights
    return wa * angle + ww * width + wd * dist


def rotation_distance(Ra: torch.Tensor, Rb: torch.Tensor, symmetric: bool = True) -> torch.Tensor:
    """Pairwise rotation angles ``(A, B)`` between rotations ``(A, 3, 3)`` and ``(B, 3, 3)``.

    With ``symmetric`` a parallel-jaw grasp equals itself turned 180° about its approach
    axis (z): the smaller of the two angles is returned.
    """
    # trace(Ra^T Rb) = sum_ij Ra_ij Rb_ij
    tr = torch.einsum("aij,bij->ab", Ra, Rb)
    if symmetric:
        # Rb · diag(-1, -1, 1): flip the x and y columns
        flip = torch.einsum("aij,bij->ab", Ra[:, :, :2], Rb[:, :, :2])
        tr_flip = tr - 2 * flip
        tr = torch.maximum(tr, tr_flip)
    return torch.arccos(((tr - 1) / 2).clamp(-1.0, 1.0))


def fast_nms(poses: torch.Tensor, costs: torch.Tensor, distance: float, angle: float, max_candidates: int = 2000) -> torch.Tensor:
    """Indices (best first) of the poses that no better pose duplicates: a pose is dropped when a
    lower-cost one lies within ``distance`` (metres, centres) and ``angle`` (radians).

    Vectorised "fast NMS": one (M, M) comparison of the ``max_candidates`` best poses; a pose
    suppressed by a pose that is itself suppressed still counts as a duplicate.
    """
    order = torch.argsort(costs)[:max_candidates]
    P = poses[order]
    c = P[:, :3, 3]
    close = torch.cdist(c, c) < distance
    similar = close & (rotation_distance(P[:, :3, :3], P[:, :3, :3]) < angle)
    similar = torch.triu(similar, diagonal=1)  # [j, i]: j better than i
    dup = similar.any(dim=0)
    return order[~dup]
