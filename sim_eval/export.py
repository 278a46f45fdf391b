"""Dataset export of a batch's sim-confirmed grasps (``graspkit export OUT_DIR --format ...``).

For every object of a batch folder whose results.json says ``"status": "ok"`` and that has at
least one tried grasp, one file:

* ``acronym``: ``OUT_DIR/<object>.h5`` as ACRONYM lays it out —
  ``grasps/transforms`` (N, 4, 4) float64, ``grasps/qualities/flex/object_in_gripper`` (N,)
  (1 = the grasp held in our MuJoCo trial, 0 otherwise), ``object/file`` (mesh path),
  ``object/scale``, ``gripper/type`` (gripper name), ``gripper/width`` (its maximum opening, m)
  and ``gripper/configuration`` (N,) (each grasp's open length, m).  Also kept:
  ``grasps/outcomes`` (our outcome names), ``grasps/costs``, ``grasps/grasp_frames`` (the
  grasp-centre frames in the object frame), ``object/pose`` (the object's world pose in the
  trials) and ``gripper/tcp`` (root link → grasp frame).
* ``graspgen``: ``OUT_DIR/<object>.json`` with ``object`` {``file``, ``scale``}, ``gripper``
  {``name``, ``width``}, ``grasps`` {``transforms``, ``object_in_gripper``, ``open_lengths``,
  ``outcomes``}.

Frames: as in ACRONYM and GraspGen, a transform is the gripper's root link (the hand base, as
``gripper.yaml`` names it) in the object's mesh frame: ``inv(object_pose) @ pose @ inv(tcp)``,
where ``pose`` is our world-frame grasp frame (DESIGN.md) and ``tcp`` the gripper's root link →
grasp frame transform.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .batch import atomic_write_json, load_results

__all__ = ["FORMATS", "export_batch", "object_grasps"]

FORMATS = ("acronym", "graspgen")


def _mesh_file(record: dict) -> str:
    """The mesh file of a record (a URDF's collision mesh for URDF inputs)."""
    mesh = record["mesh"]
    if str(mesh).lower().endswith(".urdf"):
        from .assets import load_urdf_object

        return str(Path(load_urdf_object(mesh)[3]).resolve())
    return str(mesh)


def object_grasps(obj_dir: Path, record: dict) -> dict[str, Any]:
    """The exported quantities of one object of a batch (from its grasps.npz and record)."""
    from graspkit.gripper import load_gripper

    with np.load(obj_dir / "grasps.npz", allow_pickle=False) as z:
        poses = z["poses"].astype(np.float64)
        widths = z["open_lengths"].astype(np.float64)
        success = z["success"].astype(bool)
        outcomes = [str(o) for o in z["outcomes"]]
        costs = z["costs"].astype(np.float64)
        object_pose = z["object_pose"].astype(np.float64)
    grip = load_gripper(record["gripper"])
    tcp = np.asarray(grip.tcp, np.float64)
    inv_obj = np.linalg.inv(object_pose)
    frames = inv_obj[None] @ poses
    transforms = frames @ np.linalg.inv(tcp)[None]
    scale = record["scale"]
    if isinstance(scale, list) and len(set(scale)) == 1:
        scale = scale[0]
    return {"transforms": transforms, "grasp_frames": frames, "object_in_gripper": success.astype(np.float64),
            "outcomes": outcomes, "costs": costs, "open_lengths": widths, "object_pose": object_pose, "tcp": tcp,
            "mesh_file": _mesh_file(record), "scale": scale, "gripper": grip.name, "width": float(grip.max_opening)}


def _write_acronym(path: Path, g: dict) -> None:
    import h5py

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            f["grasps/transforms"] = g["transforms"]
            f["grasps/qualities/flex/object_in_gripper"] = g["object_in_gripper"]
            f["grasps/grasp_frames"] = g["grasp_frames"]
            f["grasps/costs"] = g["costs"]
            f.create_dataset("grasps/outcomes", data=np.array(g["outcomes"], dtype=object),
                             dtype=h5py.string_dtype())
            f["object/file"] = g["mesh_file"]
            f["object/scale"] = np.asarray(g["scale"], np.float64)
            f["object/pose"] = g["object_pose"]
            f["gripper/type"] = g["gripper"]
            f["gripper/width"] = g["width"]
            f["gripper/configuration"] = g["open_lengths"]
            f["gripper/tcp"] = g["tcp"]
            f.attrs["frames"] = "transforms: gripper root link in the object mesh frame (ACRONYM convention)"
            f.attrs["source"] = "graspkit evaluate (MuJoCo close-and-lift trials)"
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_graspgen(path: Path, g: dict) -> None:
    atomic_write_json(path, {
        "object": {"file": g["mesh_file"], "scale": g["scale"]},
        "gripper": {"name": g["gripper"], "width": g["width"]},
        "grasps": {"transforms": g["transforms"].tolist(),
                   "object_in_gripper": [bool(x) for x in g["object_in_gripper"]],
                   "open_lengths": g["open_lengths"].tolist(), "outcomes": g["outcomes"]},
    })


def export_batch(batch_dir: str | os.PathLike, out_dir: str | os.PathLike, fmt: str) -> dict:
    """Export every complete object of ``batch_dir`` to ``out_dir`` in ``fmt``; returns
    ``{"written": [paths], "skipped": {object: reason}}``."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    batch_dir, out_dir = Path(batch_dir), Path(out_dir)
    if not batch_dir.is_dir():
        raise FileNotFoundError(f"batch folder {str(batch_dir)!r} does not exist; run `graspkit evaluate ... --out DIR` "
                                "first and pass --from DIR")
    batch = batch_dir / "batch.json"
    if batch.is_file():
        names = [o["name"] for o in json.loads(batch.read_text())["objects"]]
    else:
        names = sorted(p.parent.name for p in batch_dir.glob("*/results.json"))
    if not names:
        raise FileNotFoundError(f"{str(batch_dir)!r} holds no batch results (no batch.json, no */results.json)")
    written: list[str] = []
    skipped: dict[str, str] = {}
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in names:
        rec = load_results(batch_dir / name)
        if rec is None:
            skipped[name] = "no results.json (not run yet?)"
            continue
        if rec.get("status", "ok") != "ok":
            skipped[name] = f"failed in the batch: {rec.get('error', {}).get('message', '?')}"
            continue
        if not rec.get("counts", {}).get("trials"):
            skipped[name] = "no grasp was tried (no collision-free grasp)"
            continue
        g = object_grasps(batch_dir / name, rec)
        if fmt == "acronym":
            path = out_dir / f"{name}.h5"
            _write_acronym(path, g)
        else:
            path = out_dir / f"{name}.json"
            _write_graspgen(path, g)
        written.append(str(path))
    return {"written": written, "skipped": skipped}
