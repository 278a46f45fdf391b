"""Grasp files from anywhere, read into one form for ``graspkit label``.

Formats (told apart by their content, not only the suffix):

* ACRONYM h5: ``grasps/transforms (N, 4, 4)`` (the gripper's file frame in the object's mesh
  frame: for the Franka, the hand base, z = approach, x = closing axis), the label
  ``grasps/qualities/flex/object_in_gripper`` when present, ``object/file`` (a path relative to
  a mesh root) and ``object/scale``.  Grasps are given at the gripper's full opening.
* GraspGen JSON: ``object.file``, ``object.scale``, ``grasps.transforms`` (the same frame) and
  ``grasps.object_in_gripper``.
* The object's ``mass`` and ``friction`` where a file states them (ACRONYM's ``object/mass`` and
  ``object/friction``; ``object.mass``/``object.friction`` in JSON): the simulator that wrote the
  labels used them, so ``graspkit label`` does too unless told not to.
* graspkit's own dataset h5 / JSON (they hold ACRONYM's/GraspGen's keys, plus each grasp's
  grasp frame and open length: those are used) and a batch's ``grasps.npz`` (grasp frames in
  the world, beside its ``results.json``: mesh, scale and the object's pose).

Every array is checked (shape, finite, rigid to 1e-3: float32 files) and every failure is an
:class:`~graspkit.errors.InputError` naming the file.  The mesh: ``mesh`` when given, else the
file's ``object/file`` as an absolute path, under ``mesh_root``, or beside the grasp file.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.errors import InputError

__all__ = ["GRASP_FILE_SUFFIXES", "GraspSet", "read_grasp_file", "rigid_problem"]

GRASP_FILE_SUFFIXES = (".h5", ".hdf5", ".json", ".npz")


@dataclass
class GraspSet:
    """The grasps of one file, in the object's mesh frame.

    ``transforms (N, 4, 4)``: poses of the gripper's file frame (None when the file holds grasp
    frames only); ``grasp_frames (N, 4, 4)``: grasp frames (pad middle, x = closing axis, z =
    approach) when the file has them; ``open_lengths (N,)`` when it has them (else the gripper's
    full opening is used); ``input_label (N,)`` 1/0 (NaN: none) with ``label_name``;
    ``mass`` (kg) and ``friction`` the file states for its object (ACRONYM's ``object/mass``,
    ``object/friction``; None: not stated)."""

    source: Path
    fmt: str
    mesh: Path
    mesh_ref: str  # object/file as the input wrote it (or the mesh path given)
    scale: Any
    transforms: np.ndarray | None
    grasp_frames: np.ndarray | None
    open_lengths: np.ndarray | None
    input_label: np.ndarray
    label_name: str
    mass: float | None = None
    friction: float | None = None

    def __len__(self) -> int:
        return len(self.input_label)


def rigid_problem(T: np.ndarray, atol: float = 1e-3) -> str | None:
    """What is wrong with ``T`` as (N, 4, 4) finite rigid transforms (None: nothing)."""
    T = np.asarray(T)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        return f"shape {T.shape} is not (N, 4, 4)"
    if T.dtype.kind not in "fiu":
        return f"dtype {T.dtype} is not numeric"
    from sim_eval.records.outputs import rigid_defects

    T = T.astype(np.float64)
    finite, rigid, err, det = rigid_defects(T, ortho_atol=atol, det_atol=atol, bottom_atol=atol)
    bad = ~finite
    if bad.any():
        return f"transform {int(np.argmax(bad))} holds NaN or infinite values ({int(bad.sum())} of {len(T)})"
    bad = ~rigid
    if bad.any():
        i = int(np.argmax(bad))
        return (f"transform {i} is not rigid (rotation off orthonormal by {err[i]:.2g}, det {det[i]:.3f}, "
                f"last row {np.round(T[i, 3], 3).tolist()}; {int(bad.sum())} of {len(T)})")
    return None


def _fail(path: Path, problem: str) -> InputError:
    return InputError(f"grasp file {str(path)!r}: {problem}")


def _transforms(path: Path, value: Any, key: str) -> np.ndarray:
    try:
        T = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise _fail(path, f"{key} is not an array of 4x4 matrices ({exc})") from None
    problem = rigid_problem(T)
    if problem:
        raise _fail(path, f"{key}: {problem}")
    return T


def _labels(path: Path, value: Any, n: int, key: str) -> np.ndarray:
    if value is None:
        return np.full(n, np.nan)
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise _fail(path, f"{key} is not a list of labels") from None
    if a.shape != (n,):
        raise _fail(path, f"{key} holds {a.size} labels for {n} grasps")
    if not np.isin(a[np.isfinite(a)], (0.0, 1.0)).all():
        raise _fail(path, f"{key} holds values other than 0/1 (true/false)")
    return a


def _scale(path: Path, value: Any) -> Any:
    try:
        s = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise _fail(path, f"object scale {value!r} is not a number") from None
    if s.size not in (1, 3) or not np.isfinite(s).all() or (s <= 0).any():
        raise _fail(path, f"object scale {value!r} must be 1 or 3 positive numbers")
    return float(s[0]) if s.size == 1 else tuple(float(x) for x in s)


def _physical(path: Path, value: Any, key: str) -> float | None:
    """A stated positive number (mass, friction); None where the file leaves it out or holds
    NaN (our own files write NaN for what they did not measure)."""
    if value is None:
        return None
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise _fail(path, f"{key} {value!r} is not a number") from None
    if a.size != 1:
        raise _fail(path, f"{key} holds {a.size} values, not one number")
    x = float(a[0])
    if np.isnan(x):
        return None
    if not np.isfinite(x) or x <= 0:
        raise _fail(path, f"{key} is {x!r}; it must be a positive number")
    return x


def _find_mesh(path: Path, ref: str, mesh_root: str | os.PathLike | None) -> Path:
    from graspkit.paths import path_problem

    if not isinstance(ref, str) or not ref:
        raise _fail(path, "names no object mesh (object/file); give --mesh FILE")
    tried = []
    p = Path(ref)
    candidates = [p] if p.is_absolute() else []
    if mesh_root is not None:
        candidates.append(Path(mesh_root) / p if not p.is_absolute() else Path(mesh_root) / p.name)
    if not p.is_absolute():
        candidates.append(path.parent / p)
    for c in candidates:
        tried.append(str(c))
        if path_problem(c) is None:
            return c
    hint = "give --mesh-root DIR (the folder object/file is relative to) or --mesh FILE"
    raise _fail(path, f"its object mesh {ref!r} was not found (tried {', '.join(tried)}); {hint}")


def _read_h5(path: Path, mesh_root, mesh) -> GraspSet:
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise _fail(path, f"is not a readable HDF5 file ({exc})") from None
    with f:
        if "grasps/transforms" not in f:
            raise _fail(path, "has no grasps/transforms (not an ACRONYM-layout file)")

        def get(key):
            if key not in f:
                return None
            v = f[key][()]
            return v.decode() if isinstance(v, bytes) else v

        T = _transforms(path, get("grasps/transforms"), "grasps/transforms")
        n = len(T)
        own = "graspkit/grasp_frames" in f and "graspkit/open_length" in f
        G = _transforms(path, get("graspkit/grasp_frames"), "graspkit/grasp_frames") if own else None
        W = np.asarray(get("graspkit/open_length"), np.float64).reshape(-1) if own else None
        if own and (len(G) != n or W.shape != (n,) or not np.isfinite(W).all()):
            raise _fail(path, "graspkit/grasp_frames or graspkit/open_length do not match grasps/transforms")
        label_key = "grasps/qualities/flex/object_in_gripper"
        labels = _labels(path, get(label_key), n, label_key)
        ref = get("object/file")
        scale = _scale(path, get("object/scale") if "object/scale" in f else 1.0)
        mass = _physical(path, get("object/mass"), "object/mass")
        friction = _physical(path, get("object/friction"), "object/friction")
    ref = ref if isinstance(ref, str) else None
    mesh_path = Path(mesh) if mesh is not None else _find_mesh(path, ref, mesh_root)
    return GraspSet(path, "graspkit_h5" if own else "acronym", mesh_path, ref or str(mesh), scale, T, G, W, labels,
                    "object_in_gripper", mass, friction)


def _read_json(path: Path, mesh_root, mesh) -> GraspSet:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise _fail(path, f"is not a readable JSON file ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("grasps"), dict) or "transforms" not in data["grasps"]:
        raise _fail(path, "has no grasps.transforms (not a GraspGen-style file)")
    grasps, obj = data["grasps"], data.get("object") if isinstance(data.get("object"), dict) else {}
    T = _transforms(path, grasps["transforms"], "grasps.transforms")
    n = len(T)
    G = W = None
    if "grasp_frames" in grasps and "open_length" in grasps:  # graspkit's own JSON
        G = _transforms(path, grasps["grasp_frames"], "grasps.grasp_frames")
        W = np.asarray(grasps["open_length"], np.float64).reshape(-1)
        if len(G) != n or W.shape != (n,) or not np.isfinite(W).all():
            raise _fail(path, "grasps.grasp_frames or grasps.open_length do not match grasps.transforms")
    labels = _labels(path, grasps.get("object_in_gripper"), n, "grasps.object_in_gripper")
    ref = obj.get("file")
    scale = _scale(path, obj.get("scale", 1.0))
    mass = _physical(path, obj.get("mass"), "object.mass")
    friction = _physical(path, obj.get("friction"), "object.friction")
    mesh_path = Path(mesh) if mesh is not None else _find_mesh(path, ref, mesh_root)
    return GraspSet(path, "graspkit_json" if G is not None else "graspgen", mesh_path, ref or str(mesh), scale, T,
                    G, W, labels, "object_in_gripper", mass, friction)


def _read_npz(path: Path, mesh_root, mesh) -> GraspSet:
    from sim_eval.records.outputs import OutputFileError, read_grasps, read_record

    try:
        rec = read_record(path.parent)
        if rec is None:
            raise _fail(path, "has no results.json beside it (a batch's objects/<name>/grasps.npz is expected)")
        tried = read_grasps(path.parent, rec)
    except OutputFileError as exc:
        raise _fail(path, str(exc)) from None
    T_obj = np.asarray(tried.object_pose, np.float64)
    G = np.linalg.inv(T_obj) @ np.asarray(tried.poses, np.float64)  # world -> the object's mesh frame
    W = np.asarray(tried.open_lengths, np.float64)
    labels = np.asarray([1.0 if s else 0.0 for s in tried.success])
    mesh_path = Path(mesh) if mesh is not None else _find_mesh(path, rec.get("mesh"), mesh_root)
    return GraspSet(path, "graspkit_npz", mesh_path, str(rec.get("mesh")), rec.get("scale", 1.0), None, G, W, labels,
                    "success")


def read_grasp_file(path: str | os.PathLike, mesh_root: str | os.PathLike | None = None,
                    mesh: str | os.PathLike | None = None, scale: Any = None) -> GraspSet:
    """One grasp file as a :class:`GraspSet` (see the module docstring); ``mesh``/``scale``
    override the file's object."""
    from graspkit.paths import require_file

    path = require_file(path, "grasp file", error=InputError)
    suffix = path.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        gs = _read_h5(path, mesh_root, mesh)
    elif suffix == ".json":
        gs = _read_json(path, mesh_root, mesh)
    elif suffix == ".npz":
        gs = _read_npz(path, mesh_root, mesh)
    else:
        raise _fail(path, f"has suffix {suffix or '(none)'}; give ACRONYM .h5, GraspGen .json or graspkit .npz files")
    if scale is not None:
        gs.scale = _scale(path, scale)
    return gs
