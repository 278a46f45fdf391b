"""Grasp cost and fast non-maximum suppression (pure, batched)."""
from __future__ import annotations

import numpy as np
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


def fast_nms(
    poses: torch.Tensor, costs: torch.Tensor, distance: float, angle: float, max_candidates: int = 2000,
    max_keep: int | None = None,
) -> torch.Tensor:
    """Indices (best first) of the poses kept by greedy non-maximum suppression: a pose is
    dropped when a better *kept* pose lies within ``distance`` (metres, centres) and ``angle``
    (radians).

    The similarity of the ``max_candidates`` best poses is one vectorised (M, M) comparison;
    the greedy pass over it stops after ``max_keep`` poses.  (Suppressing a pose because a
    pose that was itself suppressed is close to it, as "fast NMS" does, would wipe out whole
    chains of distinct grasps in densely sampled regions.)
    """
    order = torch.argsort(costs, stable=True)[:max_candidates]
    limit = order.numel() if max_keep is None else min(order.numel(), max(0, int(max_keep)))
    if limit == 0:  # no pose, or nothing to keep: np.argmax below needs a candidate
        return order[:0]
    P = poses[order]
    c = P[:, :3, 3]
    close = torch.cdist(c, c) < distance
    similar = (close & (rotation_distance(P[:, :3, :3], P[:, :3, :3]) < angle)).cpu().numpy()
    alive = np.ones(similar.shape[0], bool)
    kept: list[int] = []
    while len(kept) < limit:  # one pass per kept pose (<= max_keep), not per candidate
        i = int(np.argmax(alive))
        if not alive[i]:
            break
        kept.append(i)
        alive &= ~similar[i]  # similar[i, i] is True: i itself leaves too
        alive[i] = False
    return order[torch.as_tensor(kept, dtype=torch.long, device=order.device)]
