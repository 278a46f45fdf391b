"""Rerun logging for ``get_grasp_poses(visualize_*=True)``: a thin layer over computed arrays.

Nothing here opens a window.  When no Rerun recording is active (``rr.init(...)`` plus
``rr.save(path)`` or a viewer connection), each function logs an info message and returns.
"""
from __future__ import annotations

import logging
from typing import Any

import numpy as np
import torch

log = logging.getLogger(__name__)

__all__ = ["active_recording", "log_collision_model", "log_grasps", "box_model_corners"]


def active_recording():
    """The active Rerun recording, or None (also when rerun-sdk is not installed)."""
    try:
        import rerun as rr
    except ImportError:
        return None
    return rr.get_data_recording()


def box_model_corners(poses: torch.Tensor, open_lengths: torch.Tensor, cfg) -> tuple[np.ndarray, np.ndarray]:
    """World-frame box centres ``(B, 3, 3)`` (left finger, right finger, palm) and half sizes
    ``(3, 3)`` of the box model at ``poses (B, 4, 4)``; the boxes share each pose's rotation."""
    from .collision import gripper_boxes

    c, half = gripper_boxes(open_lengths, cfg)
    centres = torch.einsum("bij,bkj->bki", poses[:, :3, :3], c) + poses[:, None, :3, 3]
    return centres.cpu().numpy(), half.cpu().numpy()


def log_collision_model(generator: Any, object_pose: Any, entity: str = "graspkit") -> bool:
    """Log the object mesh and its convex hulls at ``object_pose``; False when not recording."""
    rec = active_recording()
    if rec is None:
        log.info("visualize_collision: no active Rerun recording; call rr.init(...) and rr.save(...) first")
        return False
    import rerun as rr

    T = torch.as_tensor(np.asarray(object_pose, dtype=np.float32)).cpu().numpy()
    v = generator.vertices.cpu().numpy() @ T[:3, :3].T + T[:3, 3]
    rr.log(f"{entity}/object/mesh", rr.Mesh3D(vertex_positions=v, triangle_indices=generator.triangles.cpu().numpy()))
    for i, (hv, hf) in enumerate(generator.hulls):
        rr.log(
            f"{entity}/object/hulls/{i}",
            rr.Mesh3D(vertex_positions=hv @ T[:3, :3].T + T[:3, 3], triangle_indices=hf),
        )
    return True


def log_grasps(generator: Any, poses: torch.Tensor, open_lengths: torch.Tensor, costs: torch.Tensor, entity: str = "graspkit") -> bool:
    """Log grasps as box-model markers (three boxes per grasp); False when not recording."""
    rec = active_recording()
    if rec is None:
        log.info("visualize_pose: no active Rerun recording; call rr.init(...) and rr.save(...) first")
        return False
    import rerun as rr
    from scipy.spatial.transform import Rotation

    centres, half = box_model_corners(poses, open_lengths, generator.gripper_collision_cfg)
    quats = Rotation.from_matrix(poses[:, :3, :3].cpu().numpy().astype(np.float64)).as_quat()  # x y z w
    B = poses.shape[0]
    rr.log(
        f"{entity}/grasps",
        rr.Boxes3D(
            centers=centres.reshape(-1, 3),
            half_sizes=np.tile(half, (B, 1)),
            quaternions=np.repeat(quats, 3, axis=0),
        ),
    )
    return True
