"""A batch folder on disk: where each file goes, the result key, and what ``--resume`` keeps.

Layout (``graspkit evaluate PATH... --out DIR``)::

    DIR/batch.json                       the batch: settings and the objects in input order
    DIR/summary.csv, summary.md, summary.png
    DIR/objects/<name>/results.json      run_object's record + "status", "error" and "key"
    DIR/objects/<name>/grasps.npz        the tried grasps (poses, open_lengths, costs, success, outcomes)
    DIR/objects/<name>/run.rrd           with --rerun
    DIR/objects/<name>/traceback.txt     where the object failed with an exception

Per-object folders live under ``objects/`` so that no object name (``summary.csv.obj``,
``batch.json.obj``) can collide with the batch's own files; names are made safe by
:func:`sim_eval.batch.inputs.safe_name`.

An object is complete for ``--resume`` when its results.json says ``"status": "ok"``, its
``"key"`` equals the key of the job now asked for, and its grasps.npz loads with the recorded
number of trials.  The key (:func:`result_key`) is a sha256 over the object file's content (a
URDF's and every mesh it names), the scale, the gripper description's digest (gripper.yaml and
its URDF), the approach, top_k, n_sample, the generator and trial configurations and the
package version: change any of them and the object is run again.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.fileio import atomic_write_bytes, atomic_write_json, atomic_write_npz

from sim_eval.batch.layout import BATCH_FILES, OBJECT_FILES, OBJECTS_DIR, object_dir

log = logging.getLogger(__name__)

__all__ = ["OBJECTS_DIR", "BATCH_FILES", "OBJECT_FILES", "RESULT_KEY_VERSION", "object_dir", "prepare_object_dir", "file_digest",
           "object_digest", "result_key", "load_results", "complete_record", "store_outcome"]

RESULT_KEY_VERSION = 3  # 3: records carry a copy of the gripper.yaml


def _real_dir(path: Path, what: str) -> None:
    """Make ``path`` a real folder: a symlink there is removed (the link, never what it points
    to) and replaced by a folder; a file or another kind of entry is refused."""
    from graspkit.errors import InputError

    if path.is_symlink():
        log.warning("%s %s is a symbolic link (to %s); replaced by a folder, the link's target is not touched",
                    what, path, os.readlink(path))
        path.unlink()
    elif path.exists() and not path.is_dir():
        raise InputError(f"{what} {str(path)!r} exists and is not a folder; move it away or choose another --out")
    path.mkdir(exist_ok=True)


def prepare_object_dir(out: Path, name: str) -> Path:
    """The folder of object ``name``, created as a real folder inside ``out/objects``: a symbolic
    link at ``out/objects`` or at the object's folder is replaced, never followed, so that no
    write or delete of the batch lands outside ``out`` (:class:`InputError` for a file in the way)."""
    from graspkit.errors import InputError

    out = Path(out)
    _real_dir(out / OBJECTS_DIR, "the batch's objects folder")
    d = object_dir(out, name)
    _real_dir(d, f"object folder of {name!r}")
    if d.resolve().parent != (out / OBJECTS_DIR).resolve():
        raise InputError(f"object folder {str(d)!r} resolves outside {str(out / OBJECTS_DIR)!r}")
    return d


def file_digest(path: str | os.PathLike, h=None) -> str:
    """sha256 of a file's bytes (read in 1 MiB blocks)."""
    h = h or hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def object_digest(path: str | os.PathLike) -> str:
    """sha256 of an object file; for a URDF, of the URDF and of every mesh file it names
    (in file order; a missing mesh counts as its name, the run then fails with the reason)."""
    path = Path(path)
    h = hashlib.sha256()
    file_digest(path, h)
    if path.suffix.lower() == ".urdf":
        from graspkit.errors import MeshError

        from sim_eval.assets import urdf_mesh_files

        try:
            meshes = urdf_mesh_files(path)
        except MeshError:  # the task reports why the URDF cannot be read
            meshes = []
        for name, mesh in meshes:
            h.update(name.encode())
            if mesh is not None and mesh.is_file():
                file_digest(mesh, h)
    return h.hexdigest()


def result_key(job: dict[str, Any]) -> str:
    """The key of a job's result (see the module docstring); ``job`` holds ``object_sha256``,
    ``scale``, ``gripper_sha256``, ``approach``, ``top_k``, ``n_sample`` and ``configs``."""
    from graspkit import __version__
    from sim_eval.physics.config import TRIAL_MODEL_VERSION

    scale = job["scale"] if np.isscalar(job["scale"]) else [float(s) for s in job["scale"]]
    payload = {"version": RESULT_KEY_VERSION, "graspkit": __version__, "model": TRIAL_MODEL_VERSION,
               "object": job["object_sha256"],
               "urdf_scale": str(job["mesh"]).lower().endswith(".urdf"), "scale": scale,
               "gripper": job["gripper_sha256"], "approach": [float(a) for a in job["approach"]],
               "top_k": int(job["top_k"]), "n_sample": int(job["n_sample"]), "configs": job["configs"]}
    if job.get("robot"):  # the arm in the loop: its files, where it stands, its IK seed and the ranking's weight
        payload["robot"] = {k: job.get(k) for k in ("robot_sha256", "robot_base", "robot_seed", "reach_weight")}
    if job.get("obstacles_sha256"):  # static obstacles: their files
        payload["obstacles"] = job["obstacles_sha256"]
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def load_results(obj_dir: Path) -> dict | None:
    """An object's results.json, or None when missing or unreadable."""
    try:
        rec = json.loads((Path(obj_dir) / "results.json").read_text())
    except (OSError, ValueError, RecursionError):
        return None
    return rec if isinstance(rec, dict) else None


def complete_record(obj_dir: Path, key: str, rerun: bool) -> dict | None:
    """The stored record when the object's result is complete for the job of ``key``: its
    results.json and grasps.npz pass the checks of every reader of batch outputs
    (:mod:`sim_eval.records.outputs`: valid fields, finite rigid poses, the npz agreeing with the record),
    and with ``rerun`` its recording is there; None otherwise (the object is run again)."""
    from sim_eval.records.outputs import OutputFileError, read_grasps, read_record

    try:
        rec = read_record(obj_dir)
        if not rec or rec.get("status") != "ok" or rec.get("key") != key:
            return None
        read_grasps(obj_dir, rec)
    except OutputFileError as exc:
        log.info("--resume runs %s again: %s", Path(obj_dir).name, exc)
        return None
    if rerun and not (Path(obj_dir) / "run.rrd").is_file():
        return None
    return rec


def store_outcome(obj_dir: Path, outcome: tuple, key: str) -> dict:
    """Write an object's outcome (``("ok", record, arrays)`` or ``("error", record, traceback)``);
    results.json last, as it marks the object complete.  Returns the stored record."""
    obj_dir = Path(obj_dir)
    if outcome[0] == "ok":
        _, record, arrays = outcome
        record["status"] = "ok"
        record["error"] = None
        atomic_write_npz(obj_dir / "grasps.npz", arrays)
        (obj_dir / "traceback.txt").unlink(missing_ok=True)
    else:
        record, tb = outcome[1], outcome[2]
        if tb:  # beside results.json, which stays the same whichever process ran it
            atomic_write_bytes(obj_dir / "traceback.txt", tb.encode())
        for stale in ("grasps.npz", "run.rrd"):
            (obj_dir / stale).unlink(missing_ok=True)
    record["key"] = key
    atomic_write_json(obj_dir / "results.json", record)
    return record
