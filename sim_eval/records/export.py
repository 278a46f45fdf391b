"""Dataset export of a batch's sim-confirmed grasps (``graspkit export BATCH_DIR --format ... --out DIR``).

For every object of a batch folder whose results.json says ``"status": "ok"``, one file (an
object without any tried grasp gets one with zero grasps, so the export lists every object).
The batch's files are read through :mod:`sim_eval.records.outputs`, which checks them: an object whose
results.json or grasps.npz is damaged (unreadable, truncated, a missing array, poses that are
not finite rigid (N, 4, 4) transforms, ...) is skipped with the file and the problem, as are
objects that failed in the batch or have not run; the rest is exported.

* ``acronym``: ``OUT_DIR/<object>.h5`` as ACRONYM lays it out —
  ``grasps/transforms`` (N, 4, 4) float64, ``grasps/qualities/flex/object_in_gripper`` (N,)
  (1 = the grasp held in our MuJoCo trial, 0 otherwise), ``object/file`` (mesh path),
  ``object/scale``, ``gripper/type`` (gripper name), ``gripper/width`` (its maximum opening, m)
  and ``gripper/configuration`` with ACRONYM's meaning (the open finger joint values of the file,
  ``[w/2, w/2]``: readers take the width as ``2 * configuration[0]``).  Also kept:
  ``grasps/open_lengths`` (N,) (each grasp's open length, m), ``grasps/outcomes`` (our outcome
  names), ``grasps/costs``, ``grasps/grasp_frames`` (the grasp-centre frames in the object
  frame), ``object/pose`` (the object's world pose in the trials) and ``gripper/tcp`` (root link
  → grasp frame at the widest opening).

A dataset folder (``graspkit dataset``, with its ``dataset.json``) is exported too: its
``<object>.h5`` files are already in ACRONYM's layout and its ``<object>.json`` in GraspGen's;
they are copied.
* ``graspgen``: ``OUT_DIR/<object>.json`` with ``object`` {``file``, ``scale``}, ``gripper``
  {``name``, ``width``}, ``grasps`` {``transforms``, ``object_in_gripper``, ``open_lengths``,
  ``outcomes``}.

Frames: as in ACRONYM and GraspGen, a transform is the gripper's file frame (its root link, with
the axes of ``gripper.yaml``'s ``file_frame``, e.g. ACRONYM's Franka hand base, or the grasp
frame's) in the object's mesh frame: ``inv(object_pose) @ pose @ inv(tcp) @ files.pose``, where
``pose`` is our world-frame grasp frame (docs/design.md) and ``tcp`` the gripper's root link →
grasp frame transform at that grasp's open length (``GripperDescription.tcp_at``: a linkage's pads
move along the approach as they close).
"""
from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.fileio import atomic_write_json

from graspkit.errors import GraspkitError, InputError

from sim_eval.batch.inputs import safe_name
from sim_eval.records.outputs import OutputFileError, read_batch_index, read_grasps, read_object, record_problem

log = logging.getLogger(__name__)

__all__ = ["FORMATS", "export_batch", "object_grasps"]

FORMATS = ("acronym", "graspgen")


def _mesh_file(record: dict) -> str:
    """The mesh file of a record (a URDF's collision mesh for URDF inputs)."""
    mesh = record["mesh"]
    if str(mesh).lower().endswith(".urdf"):
        from sim_eval.assets import load_urdf_object

        return str(Path(load_urdf_object(mesh)[3]).resolve())
    return str(mesh)


def _gripper_of(record: dict):
    """The gripper a record was made with: the copy of its gripper.yaml stored in the record
    (what the trials used, even if the file has changed or gone since), else - for records
    older than the copy - the recorded yaml file checked against the recorded digest, else the
    shipped gripper of that name."""
    from graspkit.errors import GripperError
    from graspkit.gripper import gripper_from_copy, load_gripper

    source = record.get("gripper_file")
    if record.get("gripper_yaml"):
        return gripper_from_copy(record["gripper_yaml"], source or "gripper.yaml")
    if not source:
        return load_gripper(record["gripper"])
    if not Path(source).is_file():
        raise GripperError(f"the batch used the gripper description {source}, which no longer exists and the "
                           "results hold no copy of it; run the batch again")
    grip = load_gripper(source)
    if record.get("gripper_sha256") and grip.digest != record["gripper_sha256"]:
        raise GripperError(f"the gripper description {source} (or its URDF) changed after the batch ran; "
                           "its TCP may differ, so the grasps cannot be exported with it: run the batch again")
    return grip


def object_grasps(obj_dir: Path, record: dict) -> dict[str, Any]:
    """The exported quantities of one object of a batch (from its grasps.npz and record, both
    checked: :class:`sim_eval.records.outputs.OutputFileError` names a damaged file)."""
    obj_dir = Path(obj_dir)
    problem = record_problem(record)
    if problem:
        raise OutputFileError(obj_dir / "results.json", problem)
    tried = read_grasps(obj_dir, record)
    poses, widths, success = tried.poses, tried.open_lengths, tried.success
    outcomes, costs, object_pose = list(tried.outcomes), tried.costs, tried.object_pose
    from sim_eval.dataset.io import file_frames, frame_note

    grip = _gripper_of(record)
    tcp = np.asarray(grip.tcp, np.float64)
    inv_obj = np.linalg.inv(object_pose)
    frames = inv_obj[None] @ poses
    transforms = file_frames(frames, widths, grip)
    scale = record["scale"]
    if isinstance(scale, list) and len(set(scale)) == 1:
        scale = scale[0]
    return {"transforms": transforms, "grasp_frames": frames, "object_in_gripper": success.astype(np.float64),
            "outcomes": outcomes, "costs": costs, "open_lengths": widths, "object_pose": object_pose, "tcp": tcp,
            "mesh_file": _mesh_file(record), "scale": scale, "gripper": grip.name, "width": float(grip.max_opening),
            "gripper_yaml": grip.yaml_text, "gripper_sha256": record.get("gripper_sha256") or grip.digest,
            "gripper_type": grip.files.gripper_type, "configuration": grip.files.configuration,
            "frames": frame_note(grip), "file_frame": grip.files.convention}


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
            f["gripper/type"] = g["gripper_type"]
            f["gripper/name"] = g["gripper"]
            f["gripper/width"] = g["width"]
            f["gripper/configuration"] = np.asarray(g["configuration"], np.float64)
            f["grasps/open_lengths"] = g["open_lengths"]
            f["gripper/tcp"] = g["tcp"]
            f["gripper/description"] = g["gripper_yaml"]  # the gripper.yaml the trials used
            f["gripper/sha256"] = g["gripper_sha256"]
            f.attrs["frames"] = g["frames"]
            f.attrs["source"] = "graspkit evaluate (MuJoCo close-and-lift trials)"
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_graspgen(path: Path, g: dict) -> None:
    atomic_write_json(path, {
        "frame_convention": g["frames"], "file_frame": g["file_frame"],
        "object": {"file": g["mesh_file"], "scale": g["scale"]},
        "gripper": {"name": g["gripper"], "width": g["width"], "description": g["gripper_yaml"],
                    "sha256": g["gripper_sha256"]},
        "grasps": {"transforms": g["transforms"].tolist(), "grasp_frames": np.asarray(g["grasp_frames"]).tolist(),
                   "object_in_gripper": [bool(x) for x in g["object_in_gripper"]],
                   "open_lengths": g["open_lengths"].tolist(), "outcomes": g["outcomes"]},
    })


def export_batch(batch_dir: str | os.PathLike, out_dir: str | os.PathLike, fmt: str) -> dict:
    """Export every complete object of ``batch_dir`` to ``out_dir`` in ``fmt``; returns
    ``{"written": [paths], "skipped": {object: reason}}``."""
    if fmt not in FORMATS:
        raise InputError(f"format must be one of {FORMATS}, got {fmt!r}")
    batch_dir, out_dir = Path(batch_dir), Path(out_dir)
    if not batch_dir.is_dir():
        raise FileNotFoundError(f"batch folder {str(batch_dir)!r} does not exist; run `graspkit evaluate ... --out DIR` "
                                "first and pass it with --from")
    from graspkit.fileio import check_out_dir

    out_dir = check_out_dir(out_dir)
    if (batch_dir / "dataset.json").is_file():
        return _export_dataset(batch_dir, out_dir, fmt)
    _, names = read_batch_index(batch_dir)  # a damaged batch.json: OutputFileError (an InputError)
    if not names:
        raise FileNotFoundError(f"{str(batch_dir)!r} holds no batch results (no batch.json, no objects/*/results.json)")
    written: list[str] = []
    skipped: dict[str, str] = {}
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in names:
        try:
            obj = read_object(batch_dir, name)  # both files checked
        except OutputFileError as exc:
            skipped[name] = str(exc)
            log.info("skipped %s: %s", name, exc)
            continue
        if obj.record is None:
            skipped[name] = f"no {obj.folder / 'results.json'} (not run yet?)"
            continue
        if obj.status != "ok":
            err = obj.record["error"]
            skipped[name] = f"failed in the batch: {err['type']}: {err['message']}"
            continue
        try:
            g = object_grasps(obj.folder, obj.record)
        except GraspkitError as exc:  # the gripper or the mesh the record names
            skipped[name] = str(exc)
            log.info("skipped %s: %s", name, exc)
            continue
        if fmt == "acronym":
            path = out_dir / f"{name}.h5"
            _write_acronym(path, g)
        else:
            path = out_dir / f"{name}.json"
            _write_graspgen(path, g)
        written.append(str(path))
    return {"written": written, "skipped": skipped}


def _export_dataset(root: Path, out_dir: Path, fmt: str) -> dict:
    """Copy a dataset folder's per-object files of ``fmt`` (they are in that layout already)."""
    import shutil

    index_file = root / "dataset.json"
    try:
        index = json.loads(index_file.read_text())
        objects = index["objects"]
    except (OSError, ValueError, KeyError, TypeError, RecursionError) as exc:
        raise InputError(f"{index_file}: not a dataset index of `graspkit dataset` "
                         f"({type(exc).__name__}: {exc})") from None
    if not isinstance(objects, list):
        raise InputError(f"{index_file}: 'objects' is not a list: not a dataset index of `graspkit dataset`")
    written: list[str] = []
    skipped: dict[str, str] = {}
    out_dir.mkdir(parents=True, exist_ok=True)
    for i, o in enumerate(objects):
        if not isinstance(o, dict) or not isinstance(o.get("name"), str):
            skipped[f"#{i}"] = f"{index_file}: object {i} is {str(o)[:60]!r}, not an object with a 'name'"
            continue
        name = o["name"]
        if safe_name(name) != name:
            skipped[name] = f"{index_file}: {name!r} is not a safe object name (edited by hand?)"
            continue
        if o.get("status") != "ok":
            err = o.get("error")
            why = (f"{err.get('type', '?')}: {err.get('message', '?')}" if isinstance(err, dict)
                   else f"{index_file} says status {o.get('status')!r}, error {str(err)[:60]!r}")
            skipped[name] = f"failed in the dataset: {why}"
            continue
        src = root / f"{name}.{'h5' if fmt == 'acronym' else 'json'}"
        if not src.is_file():
            skipped[name] = f"{src.name} is missing"
            continue
        dst = out_dir / src.name
        if dst.resolve() == src.resolve():
            written.append(str(dst))
            continue
        tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
        try:
            shutil.copyfile(src, tmp)
            os.replace(tmp, dst)
        finally:
            if tmp.exists():
                tmp.unlink()
        written.append(str(dst))
    return {"written": written, "skipped": skipped}
