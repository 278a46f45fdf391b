"""Exact box-vs-convex reference (python-fcl, a test-only dependency) for the collision check.

``agreement(checker, n_poses, rng)`` draws random gripper poses near the object, asks fcl for
the penetration depth of each box-model box against each hull, and compares with
:class:`graspkit.GripperCollisionChecker` (ground filter off: fcl knows no ground).
The boxes are built here from docs/design.md's box-model formula (:func:`design_boxes`), not with
the code under test.
"""
from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation


def random_poses_near(vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator, noise: float = 0.02):
    """``n`` random grasp poses (4, 4) centred within ``noise`` of random surface points, random
    orientation, and random openings in [0, 0.08] m."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(1 << 31)))
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=int(rng.integers(1 << 31))).as_matrix()
    poses[:, :3, 3] = pts + rng.normal(scale=noise, size=(n, 3))
    widths = rng.uniform(0.0, 0.08, size=n)
    return poses.astype(np.float32), widths.astype(np.float32)


def design_boxes(open_length: float, cfg) -> list[tuple[np.ndarray, np.ndarray]]:
    """The three boxes of docs/design.md's gripper box model in the grasp frame, as ``(centre (3,),
    full size (3,))`` (left finger, right finger, palm), float64.

    With ``w = min(open_length + open_check_margin, max_open_length)``: finger boxes of size (x_thickness, y_thickness,
    finger_length) centred at x = ±(w/2 + x_thickness/2), z = 0; the palm box of size
    (root_x_width or max_open_length + 2·x_thickness, root_y_thickness or y_thickness,
    root_z_width) centred at z = -(finger_length + root_z_width)/2."""
    w = min(float(open_length) + float(cfg.open_check_margin), float(cfg.max_open_length))
    xt, yt, fl, rz = float(cfg.x_thickness), float(cfg.y_thickness), float(cfg.finger_length), float(cfg.root_z_width)
    palm_x = cfg.root_x_width if cfg.root_x_width is not None else cfg.max_open_length + 2 * xt
    palm_y = cfg.root_y_thickness if cfg.root_y_thickness is not None else yt
    finger = np.array([xt, yt, fl])
    return [
        (np.array([-(w / 2 + xt / 2), 0.0, 0.0]), finger),
        (np.array([+(w / 2 + xt / 2), 0.0, 0.0]), finger.copy()),
        (np.array([0.0, 0.0, -(fl + rz) / 2]), np.array([float(palm_x), float(palm_y), rz])),
    ]


def fcl_penetration(hulls, poses: np.ndarray, widths: np.ndarray, cfg) -> np.ndarray:
    """Deepest fcl penetration depth (m, 0 when free) of the box model at each pose (object frame)."""
    import fcl

    objs = []
    for v, f in hulls:
        faces = np.hstack([np.full((len(f), 1), 3), f]).astype(np.int64).ravel()
        objs.append(fcl.CollisionObject(fcl.Convex(np.asarray(v, np.float64), len(f), faces), fcl.Transform()))
    depth = np.zeros(len(poses))
    req = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
    for i, T in enumerate(poses.astype(np.float64)):
        R, t = T[:3, :3], T[:3, 3]
        for centre, size in design_boxes(float(widths[i]), cfg):
            box = fcl.CollisionObject(fcl.Box(*size), fcl.Transform(R, R @ centre + t))
            for o in objs:
                res = fcl.CollisionResult()
                if fcl.collide(box, o, req, res):
                    d = max([c.penetration_depth for c in res.contacts] or [1e-9])
                    depth[i] = max(depth[i], d, 1e-9)
    return depth


def agreement(checker, n_poses: int, rng: np.random.Generator, deep: float = 1e-3) -> dict:
    """Compare ``checker`` with fcl on ``n_poses`` random poses near its object (identity pose)."""
    mesh_v, mesh_f = [], []
    off = 0
    for hv, hf in checker.hulls:  # sample near the hull surfaces (the geometry being checked)
        mesh_v.append(hv)
        mesh_f.append(hf + off)
        off += len(hv)
    poses, widths = random_poses_near(np.concatenate(mesh_v), np.concatenate(mesh_f), n_poses, rng)
    ours, _ = checker.query(torch.eye(4), torch.as_tensor(poses), torch.as_tensor(widths), is_filter_ground_collision=False)
    ours = ours.numpy()
    depth = fcl_penetration(checker.hulls, poses, widths, checker.cfg)
    truth_deep = depth > deep
    truth_free = depth == 0
    return {
        "n_poses": int(n_poses),
        "n_deep_truth": int(truth_deep.sum()),
        "n_free_truth": int(truth_free.sum()),
        "false_free": int((truth_deep & ~ours).sum()),
        "false_free_rate": float((truth_deep & ~ours).sum() / max(1, truth_deep.sum())),
        "false_collision": int((truth_free & ours).sum()),
        "false_collision_rate": float((truth_free & ours).sum() / max(1, truth_free.sum())),
        "shallow_disagreements": int(((depth > 0) & (depth <= deep) & ~ours).sum()),
    }
