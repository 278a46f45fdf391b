"""Validating readers of a batch folder's own files (``graspkit evaluate PATH... --out DIR``).

Everything that reads a batch back (``graspkit export``, ``graspkit review``) goes through here,
so one damaged object is told apart from the rest of the batch: a file that cannot be read, or
holds something ``graspkit evaluate`` does not write, is an :class:`OutputFileError` naming the
file and the problem, and the caller skips that object.  What is checked:

* ``batch.json``: a JSON object whose ``objects`` is a list of objects with a string ``name``;
* ``objects/<name>/results.json``: a JSON object; ``status`` ``"ok"`` (also when absent: older
  records) or ``"error"`` with ``error`` ``{"type": str, "message": str}``; an ``ok`` record has a
  ``mesh`` (a path), a positive finite ``scale`` (one number or three), a ``gripper`` name,
  ``object_pose`` (a finite rigid 4x4), ``counts`` with ``trials`` (+ ``unreachable``, with an
  arm) equal to the number of ``trials``, each trial with its ``rank`` (its index), a known ``outcome``, a finite
  ``open_length`` >= 0, a finite ``cost`` and a finite rigid ``pose``; ``best_rank`` None or a
  successful trial's index; ``top_k_precision`` None or in [0, 1]; numeric ``timings``;
* ``objects/<name>/grasps.npz`` (of an ``ok`` record): a readable ``.npz`` without pickles with
  ``poses`` (N, 4, 4) finite and rigid, ``open_lengths`` (N,) finite and >= 0, ``costs`` (N,)
  finite, ``success`` (N,) bool, ``outcomes`` (N,) known outcome names agreeing with
  ``success``, ``object_pose`` (4, 4) finite and rigid; N the record's number of trials, and the
  poses, open lengths and outcomes the record's (the two files are of one run).

Rigid: rotation orthonormal within :data:`RIGID_ATOL` (the poses are stored as float32),
determinant +1, last row ``0 0 0 1``.
"""
from __future__ import annotations

import json
import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.errors import InputError

from sim_eval.physics.config import OUTCOMES

__all__ = ["OutputFileError", "TriedGrasps", "ObjectOutputs", "RIGID_ATOL", "rigid_defects", "read_batch_index", "read_record",
           "record_problem", "read_grasps", "read_object"]

RIGID_ATOL = 1e-3  # |R R^T - I| allowed (as graspkit.arrays.check_rigid)
RERUN_HINT = "run `graspkit evaluate` again for this object"


class OutputFileError(InputError):
    """A batch output file that cannot be read or is not what ``graspkit evaluate`` writes.
    ``path`` is the file, ``problem`` what is wrong with it (the message says both)."""

    def __init__(self, path: str | Path, problem: str):
        self.path, self.problem = Path(path), problem
        super().__init__(f"{path}: {problem}")


@dataclass(frozen=True)
class TriedGrasps:
    """An object's tried grasps, from its grasps.npz (checked)."""

    poses: np.ndarray  # (N, 4, 4) float64: world-frame grasp frames
    open_lengths: np.ndarray  # (N,) float64, m
    costs: np.ndarray  # (N,) float64
    success: np.ndarray  # (N,) bool
    outcomes: tuple[str, ...]  # (N,) names of sim_eval.physics.config.OUTCOMES
    object_pose: np.ndarray  # (4, 4) float64: the object's world pose in the trials

    def __len__(self) -> int:
        return int(self.poses.shape[0])


@dataclass(frozen=True)
class ObjectOutputs:
    """One object of a batch folder: its record (None: not run yet, no results.json) and, for
    an evaluated object when asked for, its tried grasps."""

    name: str
    folder: Path
    record: dict | None
    grasps: TriedGrasps | None

    @property
    def status(self) -> str:
        """``"not run"``, ``"ok"`` or ``"error"`` (failed in the batch)."""
        return "not run" if self.record is None else self.record.get("status", "ok")


# --- small checks -------------------------------------------------------------------------------

def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _show(v: Any, n: int = 60) -> str:
    """A short representation of a bad value for a message."""
    text = repr(v)
    return text if len(text) <= n else text[:n] + "..."


def _type_name(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", type(None): "null", bool: "a boolean"}.get(
        type(v), "a number" if isinstance(v, (int, float)) else type(v).__name__)


def rigid_defects(T: np.ndarray, ortho_atol: float = RIGID_ATOL, det_atol: float | None = None,
                  bottom_atol: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The one check of stored poses, per matrix of float64 ``T (N, 4, 4)``: ``(finite, rigid,
    ortho, det)``.  ``finite``: no NaN or infinity; ``rigid``: finite, rotation orthonormal within
    ``ortho_atol`` (max of ``|R R^T - I|``), determinant within ``det_atol`` of +1 (None: not
    negative), last row 0 0 0 1 within ``bottom_atol``; ``ortho`` and ``det`` themselves.  Each
    reader words its own message (and its own tolerances: float32 files, our float64 ones)."""
    T = np.asarray(T, np.float64).reshape(-1, 4, 4)
    finite = np.isfinite(T).reshape(len(T), -1).all(axis=1)
    R = np.where(finite[:, None, None], T[:, :3, :3], 0.0)
    ortho = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2)) if len(T) else np.zeros(0)
    det = np.linalg.det(R) if len(T) else np.zeros(0)
    bottom = np.abs(np.where(finite[:, None], T[:, 3], 0.0) - [0.0, 0.0, 0.0, 1.0]).max(axis=1) if len(T) else np.zeros(0)
    det_ok = det >= 0 if det_atol is None else np.abs(det - 1.0) <= det_atol
    rigid = finite & (ortho <= ortho_atol) & det_ok & (bottom <= bottom_atol)
    return finite, rigid, ortho, det


def _rigid_problem(T: np.ndarray, what: str, indexed: bool = False) -> str | None:
    """Why (N, 4, 4) float64 ``T`` are not finite rigid transforms (None: they are); ``what``
    names them (``indexed``: followed by the index of the first bad one)."""
    def name(i: int) -> str:
        return f"{what} {i}" if indexed else what

    finite, rigid, ortho, det = rigid_defects(T)
    if not finite.all():
        return f"{name(int(np.flatnonzero(~finite)[0]))} is not finite (NaN or infinity)"
    bad = np.flatnonzero(~rigid)
    if bad.size:
        i = int(bad[0])
        return (f"{name(i)} is not a rigid transform (|R R^T - I| {ortho[i]:.2g}, det {det[i]:.3g}, "
                f"last row {np.round(T[i, 3], 6).tolist()})")
    return None


def _matrix(v: Any, what: str) -> np.ndarray | str:
    """A JSON 4x4 as float64, or why it is not one."""
    if not (isinstance(v, list) and len(v) == 4 and all(isinstance(r, list) and len(r) == 4 for r in v)):
        return f"{what} is {_show(v)}, not a 4x4 matrix"
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for r in v for x in r):
        return f"{what} holds a value that is not a number"
    T = np.asarray(v, np.float64)[None]
    return _rigid_problem(T, what) or T[0]


# --- batch.json ---------------------------------------------------------------------------------

def read_batch_index(batch_dir: str | Path) -> tuple[dict, list[str]]:
    """``(batch.json's content, object names in batch order)``; without a batch.json,
    ``({}, the folders of objects/*/results.json, sorted)``.  :class:`OutputFileError` when
    batch.json exists but cannot be read or lists no objects the way ``evaluate`` writes them."""
    from sim_eval.batch.layout import OBJECTS_DIR

    batch_dir = Path(batch_dir)
    path = batch_dir / "batch.json"
    if not path.exists():
        return {}, sorted(p.parent.name for p in (batch_dir / OBJECTS_DIR).glob("*/results.json"))
    data = _read_json(path, "the batch file of `graspkit evaluate`")
    objects = data.get("objects")
    if not isinstance(objects, list):
        raise OutputFileError(path, f"'objects' is {_type_name(objects)}, not the list of the batch's objects")
    names = []
    for i, o in enumerate(objects):
        if not isinstance(o, dict) or not isinstance(o.get("name"), str) or not o["name"]:
            raise OutputFileError(path, f"object {i} is {_show(o)}, not an object with a 'name'")
        names.append(o["name"])
    return data, names


def _read_json(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError) as exc:
        raise OutputFileError(path, f"cannot be read ({type(exc).__name__}: {exc})") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise OutputFileError(path, f"is not valid JSON ({exc}): truncated or overwritten? {RERUN_HINT}") from None
    if not isinstance(data, dict):
        raise OutputFileError(path, f"holds {_type_name(data)}, not {what} (a JSON object)")
    return data


# --- results.json -------------------------------------------------------------------------------

def read_record(obj_dir: str | Path) -> dict | None:
    """An object's results.json, checked (see the module docstring); None when there is none
    (the object has not run yet); :class:`OutputFileError` when it is unreadable or invalid."""
    path = Path(obj_dir) / "results.json"
    if not path.exists():
        return None
    try:
        rec = _read_json(path, "an object's record")
    except FileNotFoundError:  # removed between the two calls
        return None
    problem = record_problem(rec)
    if problem:
        raise OutputFileError(path, f"{problem}; {RERUN_HINT}")
    return rec


def record_problem(rec: dict) -> str | None:
    """Why a record is not what ``graspkit evaluate`` writes (None: it is)."""
    status = rec.get("status", "ok")
    if status not in ("ok", "error"):
        return f"'status' is {_show(status)}, not \"ok\" or \"error\""
    err = rec.get("error")
    for key in ("counts", "timings", "settings"):
        if key in rec and not isinstance(rec[key], dict):
            return f"{key!r} is {_type_name(rec[key])} ({_show(rec[key])}), not an object"
    if status == "error":
        if not (isinstance(err, dict) and isinstance(err.get("type"), str) and isinstance(err.get("message"), str)):
            return (f"'error' is {_type_name(err)} ({_show(err)}), not an object with the failure's 'type' and "
                    "'message'")
        return None
    if err is not None:
        return f"'status' is \"ok\" but 'error' is {_show(err)}"
    mesh = rec.get("mesh")
    if not isinstance(mesh, str) or not mesh:
        return "no 'mesh' (the object file)" if mesh is None else f"'mesh' is {_type_name(mesh)}, not a file path"
    scale = rec.get("scale")
    if not ((_is_number(scale) and scale > 0) or (isinstance(scale, list) and len(scale) == 3
                                                  and all(_is_number(s) and s > 0 for s in scale))):
        return f"'scale' is {_show(scale)}, not a positive number or three of them"
    if not isinstance(rec.get("gripper"), str) or not rec["gripper"]:
        return f"'gripper' is {_show(rec.get('gripper'))}, not a gripper name"
    for key in ("gripper_file", "gripper_yaml", "gripper_sha256"):
        if rec.get(key) is not None and not isinstance(rec[key], str):
            return f"{key!r} is {_type_name(rec[key])}, not a string"
    pose = _matrix(rec.get("object_pose"), "'object_pose'")
    if isinstance(pose, str):
        return pose
    counts = rec.get("counts")
    if not isinstance(counts, dict):
        return "no 'counts'"
    for key, v in counts.items():
        if v is not None and not _is_count(v):
            return f"counts.{key} is {_show(v)}, not a count"
    trials = rec.get("trials")
    if not isinstance(trials, list):
        return f"'trials' is {_type_name(trials)}, not the list of tried grasps"
    # with an arm the list also holds the unreachable grasps (counts.unreachable), never simulated
    if not _is_count(counts.get("trials")) or counts["trials"] + (counts.get("unreachable") or 0) != len(trials):
        return (f"counts.trials is {_show(counts.get('trials'))} (+ {counts.get('unreachable', 0)} unreachable) but "
                f"{len(trials)} trials are listed")
    for i, tr in enumerate(trials):
        problem = _trial_problem(i, tr)
        if problem:
            return problem
    best = rec.get("best_rank")
    if best is not None and not (_is_count(best) and best < len(trials) and trials[best]["outcome"] == "success"):
        return f"'best_rank' is {_show(best)}, not the index of a successful trial"
    prec = rec.get("top_k_precision")
    if prec is not None and not (_is_number(prec) and 0.0 <= prec <= 1.0):
        return f"'top_k_precision' is {_show(prec)}, not a fraction"
    if rec.get("top1_outcome") is not None and rec["top1_outcome"] not in OUTCOMES:
        return f"'top1_outcome' is {_show(rec['top1_outcome'])}, not one of {OUTCOMES}"
    for key, v in (rec.get("timings") or {}).items():
        if not _is_number(v):
            return f"timings.{key} is {_show(v)}, not a number of seconds"
    return None


def _trial_problem(i: int, tr: Any) -> str | None:
    if not isinstance(tr, dict):
        return f"trial {i} is {_type_name(tr)}, not an object"
    if tr.get("rank") != i or isinstance(tr.get("rank"), bool):
        return f"trial {i} has rank {_show(tr.get('rank'))}, not {i}"
    if tr.get("outcome") not in OUTCOMES:
        return f"trial {i}'s outcome is {_show(tr.get('outcome'))}, not one of {OUTCOMES}"
    w = tr.get("open_length")
    if not (_is_number(w) and w >= 0):
        return f"trial {i}'s open_length is {_show(w)}, not a finite length >= 0"
    if not _is_number(tr.get("cost")):
        return f"trial {i}'s cost is {_show(tr.get('cost'))}, not a finite number"
    pose = _matrix(tr.get("pose"), f"trial {i}'s pose")
    return pose if isinstance(pose, str) else None


# --- grasps.npz ---------------------------------------------------------------------------------

_NPZ_ERRORS = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error)


def read_grasps(obj_dir: str | Path, record: dict | None = None) -> TriedGrasps:
    """An object's grasps.npz, checked (see the module docstring) and, with ``record`` (its
    checked ``ok`` results.json), compared with it; :class:`OutputFileError` otherwise."""
    path = Path(obj_dir) / "grasps.npz"
    if not path.is_file():
        raise OutputFileError(path, "is missing (results.json says the object was evaluated); " + RERUN_HINT)
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            need = ("poses", "open_lengths", "costs", "success", "outcomes", "object_pose")
            missing = [k for k in need if k not in files]
            if missing:
                raise OutputFileError(path, f"has no {', '.join(repr(k) for k in missing)} array "
                                            f"(it holds {sorted(files)}); {RERUN_HINT}")
            arrays = {k: z[k] for k in need}
    except OutputFileError:
        raise
    except _NPZ_ERRORS as exc:
        raise OutputFileError(path, f"is not a readable .npz archive ({type(exc).__name__}: {exc}): truncated or "
                                    f"overwritten? {RERUN_HINT}") from None
    problem = _grasps_problem(arrays)
    if problem is None and record is not None:
        problem = _disagreement(arrays, record)
    if problem:
        raise OutputFileError(path, f"{problem}; {RERUN_HINT}")
    return TriedGrasps(poses=arrays["poses"].astype(np.float64), open_lengths=arrays["open_lengths"].astype(np.float64),
                       costs=arrays["costs"].astype(np.float64), success=arrays["success"].astype(bool),
                       outcomes=tuple(str(o) for o in arrays["outcomes"]),
                       object_pose=arrays["object_pose"].astype(np.float64))


def _grasps_problem(a: dict[str, np.ndarray]) -> str | None:
    poses = a["poses"]
    if poses.dtype.kind != "f" or poses.ndim != 3 or poses.shape[1:] != (4, 4):
        return f"'poses' is {poses.dtype} {poses.shape}, not (N, 4, 4) floats"
    n = poses.shape[0]
    for key, kind, what in (("open_lengths", "f", "floats"), ("costs", "f", "floats"), ("success", "b", "booleans"),
                            ("outcomes", "U", "strings")):
        v = a[key]
        if v.dtype.kind != kind or v.shape != (n,):
            return f"{key!r} is {v.dtype} {v.shape}, not ({n},) {what} (one per pose)"
    obj = a["object_pose"]
    if obj.dtype.kind != "f" or obj.shape != (4, 4):
        return f"'object_pose' is {obj.dtype} {obj.shape}, not (4, 4) floats"
    problem = _rigid_problem(poses.astype(np.float64), "pose", indexed=True) if n else None
    if problem:
        return problem
    problem = _rigid_problem(obj.astype(np.float64)[None], "'object_pose'")
    if problem:
        return problem
    w = a["open_lengths"]
    if not np.isfinite(w).all() or (w < 0).any():
        i = int(np.flatnonzero(~np.isfinite(w) | (w < 0))[0])
        return f"open length {i} is {w[i]}, not a finite length >= 0"
    if not np.isfinite(a["costs"]).all():
        return f"cost {int(np.flatnonzero(~np.isfinite(a['costs']))[0])} is not finite"
    unknown = sorted({str(o) for o in a["outcomes"]} - set(OUTCOMES))
    if unknown:
        return f"'outcomes' holds {unknown}, not outcomes of {OUTCOMES}"
    if not np.array_equal(a["success"], a["outcomes"] == "success"):
        return "'success' disagrees with 'outcomes' (success is the outcome \"success\")"
    return None


def _disagreement(a: dict[str, np.ndarray], rec: dict) -> str | None:
    """Why grasps.npz is not of the same run as its checked ``ok`` record (None: it is)."""
    trials = rec["trials"]
    n = a["poses"].shape[0]
    if n != len(trials):
        return f"holds {n} grasps but results.json lists {len(trials)} trials"
    if not n:
        return None
    if not np.allclose(a["poses"], np.array([t["pose"] for t in trials], np.float64), atol=1e-5):
        return "'poses' are not the poses of results.json's trials"
    if not np.allclose(a["open_lengths"], [t["open_length"] for t in trials], atol=1e-6):
        return "'open_lengths' are not the open lengths of results.json's trials"
    if [str(o) for o in a["outcomes"]] != [t["outcome"] for t in trials]:
        return "'outcomes' are not the outcomes of results.json's trials"
    return None


# --- one object ---------------------------------------------------------------------------------

def read_object(batch_dir: str | Path, name: str, grasps: bool = True) -> ObjectOutputs:
    """Object ``name`` of the batch folder ``batch_dir``: its checked record and (``grasps``,
    for an evaluated object) its checked tried grasps.  :class:`OutputFileError` naming the
    file and the problem when any of them is damaged, or when ``name`` is no safe object
    folder name (``batch.json`` edited by hand: the object is not read)."""
    from sim_eval.batch.inputs import safe_name
    from sim_eval.batch.layout import object_dir

    if safe_name(name) != name:
        raise OutputFileError(Path(batch_dir) / "batch.json", f"object name {_show(name)} is not a safe folder name "
                                                              "(edited by hand?); the object is not read")
    folder = object_dir(Path(batch_dir), name)
    record = read_record(folder)
    tried = None
    if grasps and record is not None and record.get("status", "ok") == "ok":
        tried = read_grasps(folder, record)
    return ObjectOutputs(name=name, folder=folder, record=record, grasps=tried)
