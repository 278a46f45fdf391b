"""Checks of a ``graspkit scene`` folder made without the project's code: the written meshes
placed with scene.json's poses (trimesh), penetration with FCL, depth and segmentation against
open3d ray casts, and Contact-GraspNet's loader and renderer re-implemented from its published
code (``np.load(allow_pickle=False)`` of every ``scene_contacts`` file; each mesh loaded with
trimesh, scaled, its vertex mean subtracted, posed by ``obj_transforms``).  Used by
``tests/sim_eval/test_scenes.py`` and ``benchmarks/bench_scenes.py``."""
from __future__ import annotations

import glob
import json
import os
from pathlib import Path

import numpy as np


def scene_record(out: Path, k: int) -> dict:
    return json.loads((Path(out) / f"scene_{k}" / "scene.json").read_text())


def placed_meshes(out: Path, rec: dict) -> list:
    """The scene's objects as trimesh meshes in its world (mesh file, scale, pose)."""
    import trimesh

    meshes = []
    for o in rec["objects"]:
        m = trimesh.load(Path(out) / o["file"], force="mesh")
        m.apply_scale(o["scale"])
        m.apply_transform(np.array(o["pose"]))
        meshes.append(m)
    return meshes


def penetration(meshes: list, table_height: float) -> dict:
    """The deepest an object's mesh reaches below the table top, the deepest pair contact (FCL),
    and the highest an object's lowest point floats above the table (m)."""
    from trimesh.collision import CollisionManager

    low = np.array([m.vertices[:, 2].min() - table_height for m in meshes])
    cm = CollisionManager()
    for i, m in enumerate(meshes):
        cm.add_object(str(i), m)
    _, contacts = cm.in_collision_internal(return_data=True)
    pair = max((c.depth for c in contacts), default=0.0)
    return {"table": float(max(0.0, -low.min())), "pair": float(pair), "float": float(max(0.0, low.max()))}


def _raycasting_scene(meshes: list):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    ids = [scene.add_triangles(o3d.core.Tensor(np.asarray(m.vertices, np.float32)),
                               o3d.core.Tensor(np.asarray(m.faces, np.uint32))) for m in meshes]
    return scene, ids


def camera_checks(out: Path, rec: dict, c: int) -> dict:
    """Camera ``c`` of a scene: its depth unprojected with its K and camera_pose, the distances
    (m) of the object pixels' points to the placed meshes (median, p95) and of the table pixels'
    points to the table plane, and the share of pixels whose segmentation is the object a ray
    through the pixel centre hits first (-1: none)."""
    import open3d as o3d

    cam = np.load(Path(out) / f"scene_{rec['scene']}" / f"camera_{c}.npz", allow_pickle=False)
    depth, K, T, seg = cam["depth"], cam["K"], cam["camera_pose"], cam["segmentation"]
    scene, ids = _raycasting_scene(placed_meshes(out, rec))
    v, u = np.nonzero(depth > 0)
    on_obj = seg[v, u] >= 0
    p_cam = np.linalg.inv(K) @ np.stack([u, v, np.ones_like(u)]).astype(np.float64) * depth[v, u]
    p = (T[:3, :3] @ p_cam).T + T[:3, 3]
    d_obj = scene.compute_distance(o3d.core.Tensor(p[on_obj].astype(np.float32))).numpy()
    d_table = np.abs(p[~on_obj, 2] - rec["table_height"])
    H, W = depth.shape
    uu, vv = np.meshgrid(np.arange(W), np.arange(H))
    dirs = (T[:3, :3] @ (np.linalg.inv(K) @ np.stack([uu.ravel(), vv.ravel(), np.ones(H * W)]))).T
    rays = np.concatenate([np.broadcast_to(T[:3, 3], dirs.shape), dirs], axis=1).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))["geometry_ids"].numpy().astype(np.int64)
    lut = np.full(max(ids) + 2, -1)
    lut[np.array(ids)] = np.arange(len(ids))
    ref = np.where(hit < len(lut) - 1, lut[np.clip(hit, 0, len(lut) - 2)], -1).reshape(H, W)
    return {"object_pixels": int(on_obj.sum()),
            "depth_median": float(np.median(d_obj)) if len(d_obj) else None,
            "depth_p95": float(np.percentile(d_obj, 95)) if len(d_obj) else None,
            "table_median": float(np.median(d_table)) if len(d_table) else None,
            "segmentation": float((ref == seg).mean()),
            "objects_seen": sorted(int(i) for i in np.unique(seg[seg >= 0])),
            "objects_visible": sorted(int(i) for i in np.unique(ref[ref >= 0]))}


def load_scene_contacts(root: Path) -> list[dict]:
    """Contact-GraspNet's loader: every file under ``scene_contacts``, without pickles; a file
    that fails to load is dropped, as its loader drops it."""
    out = []
    for path in sorted(glob.glob(os.path.join(root, "scene_contacts", "*"))):
        try:
            z = np.load(path, allow_pickle=False)
            out.append({key: z[key] for key in ("scene_contact_points", "obj_paths", "obj_transforms", "obj_scales",
                                                "grasp_transforms")})
        except Exception:
            pass
    return out


def cgn_scene_meshes(root: Path, contacts: dict) -> list:
    """Its renderer's scene: each mesh loaded, scaled, its vertex mean subtracted, posed."""
    import trimesh

    meshes = []
    for path, scale, T in zip(contacts["obj_paths"], contacts["obj_scales"], contacts["obj_transforms"]):
        m = trimesh.load(os.path.join(root, path))
        m.apply_scale(scale)
        m.vertices -= np.mean(m.vertices, 0)
        m.apply_transform(T)
        meshes.append(m)
    return meshes


def cgn_checks(root: Path, contacts: dict) -> dict:
    """A Contact-GraspNet scene read its way: the contacts' distance to its rendered surfaces
    (max, m), the worst angle between a contact baseline and its grasp's x (deg), the worst
    distance between a grasp base and the contact midpoint moved back 0.1034 m along z (m), and
    its objects' lowest point relative to its table top at z = 0.3 (m)."""
    import trimesh

    meshes = cgn_scene_meshes(root, contacts)
    union = trimesh.util.concatenate(meshes)
    C = contacts["scene_contact_points"]
    _, dist, _ = trimesh.proximity.closest_point(union, C.reshape(-1, 3))
    G = contacts["grasp_transforms"]
    x = C[:, 0] - C[:, 1]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    cos = np.clip(np.abs(np.einsum("ij,ij->i", x, G[:, :3, 0])), 0.0, 1.0)
    base = C.mean(axis=1) - 0.1034 * G[:, :3, 2]
    return {"grasps": int(len(G)), "contact_distance_max": float(dist.max()),
            "baseline_angle_max_deg": float(np.degrees(np.arccos(cos.min()))),
            "base_error_max": float(np.abs(G[:, :3, 3] - base).max()),
            "lowest_above_table": [float(m.vertices[:, 2].min() - 0.3) for m in meshes]}
