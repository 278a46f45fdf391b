"""The files of a scene (layout in :mod:`sim_eval.scene.run`), written atomically.

Worlds: ``scene.json``, ``grasps.h5`` and the cameras share one world, the table top at
``z = table_height`` with the table centred on the origin.  ``scene_contacts/scene_<k>.npz`` is in
Contact-GraspNet's world, whose renderer puts the table top at z = 0.3; there ``obj_transforms``
is the pose of the mesh after scaling by ``obj_scales`` and subtracting the mean of its vertices
(what its loader does), and ``grasp_transforms`` the Franka base in the ACRONYM convention (x
closing, z approach, the pads' contact line at z = 0.1034 m): the contacts' midpoint moved back
0.1034 m along the grasp's approach, whatever the gripper (the network models the Franka).
"""
from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from graspkit.fileio import atomic_write_bytes, atomic_write_json, atomic_write_npz

__all__ = ["CGN_TABLE_Z", "ACRONYM_PAD_DEPTH", "write_mesh_obj", "cgn_object_transforms", "cgn_grasp_transforms",
           "write_scene_contacts", "write_grasps_h5", "write_camera", "depth_points", "read_scene_grasps"]

CGN_TABLE_Z = 0.3  # Contact-GraspNet's renderer: a 0.6 m table box centred on the origin
ACRONYM_PAD_DEPTH = 0.1034  # the Franka base to its pads' contact line (m), ACRONYM's convention


def write_mesh_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """A Wavefront OBJ of the mesh (metres), through trimesh's exporter."""
    import trimesh

    text = trimesh.exchange.obj.export_obj(trimesh.Trimesh(vertices, faces, process=False), include_normals=False,
                                           include_texture=False)
    return atomic_write_bytes(path, text.encode())


def cgn_object_transforms(poses: np.ndarray, mesh_means: np.ndarray, table_height: float) -> np.ndarray:
    """Contact-GraspNet's ``obj_transforms`` (K, 4, 4): each object's world pose ``poses``
    (table top at ``table_height``) applied after the loader's centring (``vertices - mean``)
    and moved to its world (table top at 0.3 m)."""
    P = np.asarray(poses, np.float64).reshape(-1, 4, 4).copy()
    P[:, :3, 3] += np.einsum("kij,kj->ki", P[:, :3, :3], np.asarray(mesh_means, np.float64))
    P[:, 2, 3] += CGN_TABLE_Z - table_height
    return P


def cgn_grasp_transforms(contacts: np.ndarray, grasp_frames: np.ndarray, table_height: float) -> np.ndarray:
    """``(N, 4, 4)`` Franka base poses in Contact-GraspNet's world: x along the contact baseline
    (its sign as the grasp frame's), z the grasp's approach made orthogonal to it, the contacts'
    midpoint at z = 0.1034 m."""
    C = np.asarray(contacts, np.float64).reshape(-1, 2, 3)
    G = np.asarray(grasp_frames, np.float64).reshape(-1, 4, 4)
    out = np.tile(np.eye(4), (len(C), 1, 1))
    if not len(C):
        return out
    x = C[:, 0] - C[:, 1]
    n = np.linalg.norm(x, axis=1, keepdims=True)
    x = np.where(n > 1e-9, x / np.maximum(n, 1e-12), G[:, :3, 0])
    x *= np.sign(np.einsum("ij,ij->i", x, G[:, :3, 0]) + 1e-12)[:, None]
    z = G[:, :3, 2] - np.einsum("ij,ij->i", G[:, :3, 2], x)[:, None] * x
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = np.cross(z, x)
    out[:, :3, 0], out[:, :3, 1], out[:, :3, 2] = x, y, z
    mid = C.mean(axis=1) + [0.0, 0.0, CGN_TABLE_Z - table_height]
    out[:, :3, 3] = mid - ACRONYM_PAD_DEPTH * z
    return out


def write_scene_contacts(path: Path, obj_paths: list[str], obj_transforms: np.ndarray, grasp_transforms: np.ndarray,
                         contacts: np.ndarray, table_height: float) -> Path:
    """Contact-GraspNet's ``scene_contacts`` file: ``obj_paths`` a unicode array (relative to the
    dataset root), ``obj_scales`` ones (the meshes are written in metres), ``obj_transforms``,
    ``grasp_transforms`` and ``scene_contact_points`` (N, 2, 3) in its world."""
    C = np.asarray(contacts, np.float64).reshape(-1, 2, 3).copy()
    C[:, :, 2] += CGN_TABLE_Z - table_height
    return atomic_write_npz(path, {
        "obj_paths": np.array(obj_paths, dtype=np.str_), "obj_scales": np.ones(len(obj_paths)),
        "obj_transforms": np.asarray(obj_transforms, np.float64), "grasp_transforms": np.asarray(grasp_transforms, np.float64),
        "scene_contact_points": C})


def write_grasps_h5(path: Path, arrays: dict, record: dict, gripper) -> Path:
    """``grasps.h5``: ``grasps/transforms`` (N, 4, 4, world, the gripper's declared file frame),
    ``grasps/object_index``, ``grasps/qualities/flex/object_in_gripper`` and ACRONYM's motions,
    ``graspkit/*`` (grasp frames, open length, outcome, neighbour motion, contact points, the
    gripper's description, the scene's record)."""
    import h5py

    from sim_eval.dataset.io import json_default

    str_dt = h5py.string_dtype()
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        f["grasps/transforms"] = np.asarray(arrays["transforms"], np.float64).reshape(-1, 4, 4)
        f["grasps/object_index"] = np.asarray(arrays["object_index"], np.int64)
        q = "grasps/qualities/flex/"
        f[q + "object_in_gripper"] = np.asarray(arrays["object_in_gripper"], np.int8)
        for key in ("motion_closing_linear", "motion_closing_angular", "motion_shaking_linear", "motion_shaking_angular"):
            f[q + key.replace("motion_", "object_motion_during_")] = np.asarray(arrays[key], np.float64)
        g = "graspkit/"
        f[g + "grasp_frames"] = np.asarray(arrays["grasp_frames"], np.float64).reshape(-1, 4, 4)
        f[g + "open_length"] = np.asarray(arrays["open_length"], np.float64)
        f.create_dataset(g + "outcome", data=np.array(arrays["outcome"], dtype=object), dtype=str_dt)
        f[g + "neighbour_motion"] = np.asarray(arrays["neighbour_motion"], np.float64)
        f[g + "lift_height"] = np.asarray(arrays["lift_height"], np.float64)
        f[g + "contact_points"] = np.asarray(arrays["contact_points"], np.float64).reshape(-1, 2, 3)
        f.create_dataset(g + "gripper_yaml", data=gripper.yaml_text, dtype=str_dt)
        f.create_dataset(g + "record", data=json.dumps(record, default=json_default), dtype=str_dt)
        files = gripper.files
        f.attrs["frames"] = (f"grasps/transforms: the gripper's file frame ({files.convention}: "
                             f"{files.note or 'see its gripper.yaml'}) in the scene's world (table top at z = "
                             f"{record['table_height']:g} m); graspkit/grasp_frames: the grasp frame (x closing, z approach, "
                             "origin between the pads) in the same world; graspkit/contact_points: the two finger contacts")
        f.attrs["key"] = record["key"]
    return atomic_write_bytes(path, buf.getvalue())


def read_scene_grasps(path: Path) -> dict:
    """The arrays of a ``grasps.h5`` and its record (for ``--resume`` and tests)."""
    import h5py

    with h5py.File(path, "r") as f:
        out = {"transforms": f["grasps/transforms"][()], "object_index": f["grasps/object_index"][()],
               "object_in_gripper": f["grasps/qualities/flex/object_in_gripper"][()],
               "grasp_frames": f["graspkit/grasp_frames"][()], "open_length": f["graspkit/open_length"][()],
               "outcome": np.array([s.decode() if isinstance(s, bytes) else s for s in f["graspkit/outcome"][()]]),
               "neighbour_motion": f["graspkit/neighbour_motion"][()],
               "contact_points": f["graspkit/contact_points"][()],
               "record": json.loads(f["graspkit/record"][()]), "key": f.attrs.get("key")}
    return out


def depth_points(depth: np.ndarray, K: np.ndarray, camera_pose: np.ndarray, segmentation: np.ndarray):
    """The camera's partial point cloud: world points ``(M, 3)`` float32 of every pixel with a
    depth (``p = R d K^-1 [u, v, 1] + t``, u the column, v the row) and their object index ``(M,)``
    (-1: the table)."""
    v, u = np.nonzero(depth > 0)
    d = depth[v, u].astype(np.float64)
    cam = np.linalg.solve(K, np.stack([u, v, np.ones_like(u)]).astype(np.float64)) * d
    pts = (camera_pose[:3, :3] @ cam).T + camera_pose[:3, 3]
    return pts.astype(np.float32), segmentation[v, u].astype(np.int32)


def write_camera(path: Path, view: dict, point_cloud: bool = False) -> Path:
    """``camera_<c>.npz``: depth (H, W) float32 m along the optical axis (0: nothing), K (3, 3),
    camera_pose (4, 4; OpenCV: x right, y down, z forward), segmentation (H, W) int32 (object
    index, -1 table and background), rgb (H, W, 3) uint8; with ``point_cloud`` also ``points``
    (M, 3) world and ``points_object`` (M,) (:func:`depth_points`)."""
    arrays = {k: view[k] for k in ("depth", "K", "camera_pose", "segmentation", "rgb")}
    if point_cloud:
        arrays["points"], arrays["points_object"] = depth_points(view["depth"], view["K"], view["camera_pose"],
                                                                  view["segmentation"])
    return atomic_write_npz(path, arrays)


def write_json(path: Path, obj) -> Path:
    return atomic_write_json(path, obj)


def remove_quietly(path: Path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
