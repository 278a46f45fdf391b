"""Dataset files: ``DIR/<object>.h5`` in ACRONYM's layout plus graspkit's own groups, and a
GraspGen-style JSON beside it (docs/design.md, "Datasets").

ACRONYM keys (their meaning kept): ``grasps/transforms (N, 4, 4)`` the gripper's file frame in the
object's mesh frame (``GripperDescription.files``: for the Franka, the hand base as ACRONYM,
GraspGen and Contact-GraspNet store it); ``grasps/qualities/flex/object_in_gripper (N,)`` and
``object_motion_during_{closing,shaking}_{linear,angular} (N,)`` (NaN where the trial did not
reach that phase: see ``sim_eval.dataset.build.measured_motions``); ``object/{file, scale, mass,
density, friction, com, inertia, volume}`` as MuJoCo simulated the object (``mass = density x
volume``, the hulls' volume; ``com`` and the full ``inertia`` tensor about it in the mesh frame),
with the mesh's own ``object/{mesh_volume, mesh_com, mesh_inertia}`` beside them (NaN for an
open mesh); ``gripper/{type, configuration}`` as the gripper's file frame names them (the
Franka: ``panda``, ``[0.04]``, the open finger joint as ACRONYM writes it).  graspkit's own (``graspkit/...``): the grasp (TCP) frames, outcome,
success, robustness, object pose index and the object poses, approach direction, open length,
cost, lift, depth and lateral offsets (how far the hand was moved back along the approach and
slid along the pads' width) and the sampler cone of each grasp, the collision-rejected set, the
gripper description (yaml + sha256) and the record.
``object/file`` (and the JSON's ``object.file``) is relative to the dataset's object root
(``dataset.json``'s ``object_root``: the folder the inputs have in common, or the one the user
gives), so the dataset folder can move and a reader joins the path to its own object root.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from sim_eval.dataset.build import MOTION_KEYS

__all__ = ["frame_note", "file_frames", "write_object_h5", "read_object_h5", "write_graspgen_json", "ACRONYM_KEYS"]

def frame_note(gripper) -> str:
    """What ``transforms`` means in a file of ``gripper``'s grasps (written into every file)."""
    f = gripper.files
    return (f"grasps/transforms: the gripper's file frame ({f.convention}: {f.note or 'see its gripper.yaml'}) in the "
            "object's mesh frame; graspkit/grasp_frames: the grasp frame (x closing axis, z approach, origin between "
            "the pads) in the same frame; world = object_poses[pose_index] @ transform")


ACRONYM_KEYS = (
    "grasps/transforms", "grasps/qualities/flex/object_in_gripper",
    "grasps/qualities/flex/object_motion_during_closing_linear",
    "grasps/qualities/flex/object_motion_during_closing_angular",
    "grasps/qualities/flex/object_motion_during_shaking_linear",
    "grasps/qualities/flex/object_motion_during_shaking_angular",
    "object/file", "object/scale", "object/mass", "object/density", "object/friction", "object/com",
    "object/inertia", "object/volume", "gripper/type", "gripper/configuration",
)


def _relative(path: str, root: Path) -> str:
    """``path`` relative to the dataset's object root ``root`` (``..`` where it lies outside),
    absolute only where no relative path exists (another drive)."""
    try:
        return Path(os.path.relpath(Path(path).resolve(), root.resolve())).as_posix()
    except ValueError:
        return str(Path(path).resolve())


def file_frames(grasp_frames: np.ndarray, open_lengths: np.ndarray, gripper) -> np.ndarray:
    """The gripper's file frame (``gripper.files``) for each grasp frame at its open length."""
    G = np.asarray(grasp_frames, np.float64).reshape(-1, 4, 4)
    if not len(G):
        return np.zeros((0, 4, 4))
    return gripper.file_transforms(G, np.clip(open_lengths, *gripper.opening_range))


def write_object_h5(path: Path, root: Path, obj: dict, record: dict, arrays: dict, gripper) -> Path:
    """Write one object's dataset atomically (a temporary file renamed into place)."""
    import h5py

    str_dt = h5py.string_dtype()
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    phys = record["physics"]
    G = arrays["transforms"]
    try:
        with h5py.File(tmp, "w") as f:
            f["grasps/transforms"] = file_frames(G, arrays["open_length"], gripper)
            q = "grasps/qualities/flex/"
            f[q + "object_in_gripper"] = arrays["object_in_gripper"].astype(np.int8)
            f[q + "object_motion_during_closing_linear"] = arrays["motion_closing_linear"]
            f[q + "object_motion_during_closing_angular"] = arrays["motion_closing_angular"]
            f[q + "object_motion_during_shaking_linear"] = arrays["motion_shaking_linear"]
            f[q + "object_motion_during_shaking_angular"] = arrays["motion_shaking_angular"]
            f.create_dataset("object/file", data=_relative(obj["path"], root), dtype=str_dt)
            f["object/scale"] = np.asarray(obj["scale"], np.float64)
            f["object/mass"] = phys["mass"]
            f["object/density"] = _or_nan(phys["density"], ())
            f["object/friction"] = phys["friction"]
            f["object/com"] = np.asarray(phys["com"], np.float64)
            f["object/inertia"] = np.asarray(phys["inertia"], np.float64)
            f["object/volume"] = _or_nan(phys["volume"], ())
            f["object/mesh_volume"] = _or_nan(phys.get("mesh_volume"), ())
            f["object/mesh_com"] = _or_nan(phys.get("mesh_com"), (3,))
            f["object/mesh_inertia"] = _or_nan(phys.get("mesh_inertia"), (3, 3))
            f.create_dataset("gripper/type", data=gripper.files.gripper_type, dtype=str_dt)
            f["gripper/configuration"] = np.asarray(gripper.files.configuration, np.float64)
            f.create_dataset("gripper/name", data=gripper.name, dtype=str_dt)
            g = "graspkit/"
            f[g + "grasp_frames"] = G
            f.create_dataset(g + "outcome", data=np.array(arrays["outcome"], dtype=object), dtype=str_dt)
            for key in ("success", "robustness", "margin", "open_length", "cost", "lift_height", "pose_index",
                        "direction_index", "approach", "depth_offset", "lateral_offset", "pair_cone"):
                f[g + key] = arrays[key]
            f[g + "object_poses"] = np.asarray(record["object_poses"], np.float64)
            f[g + "object_pose_probability"] = np.asarray(record["object_pose_probability"], np.float64)
            f[g + "directions"] = np.asarray(record["directions"], np.float64)
            if "collision_transforms" in arrays:
                f[g + "collision/grasp_frames"] = arrays["collision_transforms"]
                f[g + "collision/open_length"] = arrays["collision_open_length"]
                f[g + "collision/direction_index"] = arrays["collision_direction_index"]
                f[g + "collision/pose_index"] = arrays["collision_pose_index"]
                f.create_dataset(g + "collision/outcome", data=np.array(["collision"] * len(arrays["collision_open_length"]),
                                                                          dtype=object), dtype=str_dt)
            f.create_dataset(g + "gripper_yaml", data=gripper.yaml_text, dtype=str_dt)
            f.create_dataset(g + "gripper_sha256", data=gripper.digest, dtype=str_dt)
            f.create_dataset(g + "record", data=json.dumps(record, default=json_default), dtype=str_dt)
            f.attrs["frames"] = frame_note(gripper)
            f.attrs["file_frame"] = gripper.files.convention
            f.attrs["object_pose_kind"] = record["object_pose_kind"]
            f.attrs["key"] = record.get("key", "")
            f.attrs["source"] = "graspkit dataset (MuJoCo close, lift, hold, shake trials)"
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _or_nan(value, shape: tuple) -> np.ndarray:
    """``value`` as float64, or NaN of ``shape`` where it is None (not measured, not defined)."""
    return np.full(shape, np.nan) if value is None else np.asarray(value, np.float64).reshape(shape)


def _nullable(values) -> list:
    """Floats for JSON, None (null) for NaN: JSON has no NaN."""
    return [float(x) if np.isfinite(x) else None for x in np.asarray(values, np.float64)]


def json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def read_object_h5(path: str | os.PathLike) -> dict[str, Any]:
    """Every dataset of an object's h5 file, by its key (strings decoded), and ``record``."""
    import h5py

    out: dict[str, Any] = {}
    with h5py.File(path, "r") as f:
        def visit(name, node):
            if isinstance(node, h5py.Dataset):
                v = node[()]
                if isinstance(v, bytes):
                    v = v.decode()
                elif isinstance(v, np.ndarray) and v.dtype == object:
                    v = np.array([x.decode() if isinstance(x, bytes) else x for x in v])
                out[name] = v
        f.visititems(visit)
        out["attrs"] = dict(f.attrs)
    out["record"] = json.loads(out["graspkit/record"])
    return out


def write_graspgen_json(path: Path, root: Path, obj: dict, arrays: dict, gripper) -> Path:
    """The same grasps as a GraspGen-style JSON (frame convention written in it)."""
    from graspkit.fileio import atomic_write_json

    G = arrays["transforms"]
    return atomic_write_json(path, {
        "frame_convention": (f"transforms: 4x4 poses of the gripper's file frame ({gripper.files.convention}) in the "
                             "object's mesh frame; grasp_frames: the grasp frame, x = closing axis, z = approach "
                             "(palm to object), origin midway between the pads, at open_length"),
        "file_frame": gripper.files.convention,
        "object": {"file": _relative(obj["path"], root), "scale": obj["scale"]},
        "gripper": {"name": gripper.name, "width": gripper.max_opening, "description": gripper.yaml_text,
                    "sha256": gripper.digest},
        "grasps": {"transforms": file_frames(G, arrays["open_length"], gripper).tolist(),
                   "grasp_frames": np.asarray(G).tolist(),
                   "object_in_gripper": [bool(x) for x in arrays["object_in_gripper"]],
                   "success": [bool(x) for x in arrays["success"]],
                   "outcome": [str(x) for x in arrays["outcome"]],
                   "open_length": np.asarray(arrays["open_length"]).tolist(),
                   "depth_offset": np.asarray(arrays["depth_offset"]).tolist(),
                   "lateral_offset": np.asarray(arrays["lateral_offset"]).tolist(),
                   **{f"object_motion_during_{k[len('motion_'):]}": _nullable(arrays[k]) for k in MOTION_KEYS},
                   "robustness": _nullable(arrays["robustness"]), "margin": _nullable(arrays["margin"])},
    })
