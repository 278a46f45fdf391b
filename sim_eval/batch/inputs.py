"""The objects of a batch: files, folders and globs expanded, scales read, safe unique names.

An object's name is the name of its output folder (``<out>/objects/<name>/``): made from the file
stem with every character outside ``[A-Za-z0-9._-]`` replaced by ``_``, leading dots and dashes
removed (so ``...obj`` cannot become ``..``), at most 80 characters, ``object`` when nothing is
left.  Two inputs with the same name (``a/mug.obj`` and ``b/mug.obj``) both get a suffix made
from a hash of their resolved path (``mug-1a2b3c4d``), so the name of an object does not depend on
which other objects are in the batch or in which order.
"""
from __future__ import annotations

import csv
import glob
import hashlib
import logging
import math
import os
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from graspkit.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["MESH_SUFFIXES", "INPUT_SUFFIXES", "BatchObject", "safe_name", "read_scales", "collect_inputs"]

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".dae")
INPUT_SUFFIXES = MESH_SUFFIXES + (".urdf",)
MAX_NAME = 80
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")


@dataclass
class BatchObject:
    """One object of a batch: its input file (absolute), scale, and its output folder name."""

    name: str
    path: str
    scale: float | tuple = 1.0


def safe_name(stem: str) -> str:
    """A folder name made from ``stem`` that cannot leave its parent folder (see the module)."""
    name = _UNSAFE.sub("_", stem).lstrip(".-")[:MAX_NAME].rstrip(".")
    return name or "object"


def _parse_scale(text: str, where: str) -> float | tuple:
    try:
        vals = [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{where}: scale {text!r} is not 1 or 3 numbers") from None
    if len(vals) not in (1, 3) or not all(math.isfinite(v) and v > 0 for v in vals):
        raise InputError(f"{where}: scale {text!r} must be 1 or 3 positive numbers")
    return vals[0] if len(vals) == 1 else tuple(vals)


def read_scales(path: str | os.PathLike) -> dict[str, float | tuple]:
    """Read a scales file: CSV with a header holding ``object`` (or ``file``/``name``/``mesh``)
    and ``scale`` columns; a scale is one number or three separated by spaces.  Keys are taken
    as written (a file name, a stem, or a path relative to the CSV's folder).  A file that is not
    UTF-8 text CSV raises :class:`~graspkit.errors.InputError` naming the file."""
    path = Path(path)
    if not path.is_file():
        from graspkit.paths import require_file

        require_file(path, "scales file")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"scales file {path}: not a UTF-8 text CSV file (byte {exc.start} is "
                         f"0x{exc.object[exc.start]:02x}); write it as 'object,scale' lines") from None
    if "\x00" in text:
        raise InputError(f"scales file {path}: holds NUL bytes, so it is not a text CSV file; "
                         "write it as 'object,scale' lines")
    try:
        rows = list(csv.DictReader(text.splitlines()))
    except csv.Error as exc:
        raise InputError(f"scales file {path}: not a valid CSV file ({exc})") from None
    out: dict[str, float | tuple] = {}
    for i, row in enumerate(rows, start=2):
        row = {(k or "").strip().lower(): (v or "").strip() if isinstance(v, str) else ""
               for k, v in row.items()}
        key = next((row[k] for k in ("object", "file", "name", "mesh") if row.get(k)), None)
        if key is None or "scale" not in row:
            raise InputError(f"{path}:{i}: a scales file needs the columns 'object' and 'scale' (got {sorted(row)})")
        out[key] = _parse_scale(row["scale"], f"{path}:{i}")
    return out


def _scale_for(file: Path, scales: dict[str, Any], base: Path | None) -> Any:
    keys = [str(file)]  # the most specific key first
    if base is not None:
        try:
            rel = file.relative_to(base)
            keys += [str(rel), str(rel.with_suffix(""))]
        except ValueError:
            pass
    keys += [file.name, file.stem]
    for k in keys:
        if k in scales:
            return scales[k]
    return None


def _folder_files(folder: Path) -> list[Path]:
    """Object files under ``folder`` (recursive, sorted): a folder that holds URDFs gives its
    URDFs (their meshes are not objects of their own); other folders give their meshes."""
    files: list[Path] = []
    for d, dirs, names in os.walk(folder):
        dirs.sort()
        names = sorted(n for n in names if not n.startswith("."))
        urdfs = [n for n in names if n.lower().endswith(".urdf")]
        pick = urdfs or [n for n in names if n.lower().endswith(MESH_SUFFIXES)]
        files += [Path(d) / n for n in pick]
    return files


def _object_stem(path: Path) -> str:
    name = path.name
    low = name.lower()
    for suf in INPUT_SUFFIXES:
        if low.endswith(suf) and len(name) > len(suf):
            return name[: -len(suf)]
    return path.stem or name


def collect_inputs(paths: Sequence[str], scale: float | tuple | None = None,
                   scales_file: str | os.PathLike | None = None) -> list[BatchObject]:
    """Expand files, folders and globs into the batch's objects, in input order, duplicates
    dropped, with safe unique folder names (see the module docstring).

    Scale of a mesh: its entry in ``scales_file``, else in a ``scales.csv`` of a folder given
    as input, else ``scale``, else 1.  A URDF's scale comes from the URDF.  A path that does not
    exist, or a glob that matches nothing, raises ``FileNotFoundError``."""
    global_scales = read_scales(scales_file) if scales_file else {}
    found: list[tuple[Path, Any]] = []
    for raw in paths:
        p = Path(raw).expanduser()
        if any(ch in raw for ch in "*?["):
            matches = sorted(Path(m) for m in glob.glob(str(p), recursive=True))
            if not matches:
                raise FileNotFoundError(f"input {raw!r} matches no file")
        elif not p.exists():
            raise FileNotFoundError(f"input {raw!r} does not exist (give mesh files, URDFs, folders or globs)")
        else:
            matches = [p]
        for q in matches:
            if q.is_dir():
                local = read_scales(q / "scales.csv") if (q / "scales.csv").is_file() else {}
                files = _folder_files(q)
                if not files:
                    log.warning("folder %s holds no mesh or URDF (%s)", q, ", ".join(INPUT_SUFFIXES))
                for f in files:
                    s = _scale_for(f, global_scales, None)
                    if s is None:
                        s = _scale_for(f, local, q)
                    found.append((f, s))
            elif q.is_file():
                found.append((q, _scale_for(q, global_scales, None)))
            else:  # a FIFO, a device, a socket: reading it could block or never end
                from graspkit.paths import path_problem

                if q == p:  # named by the user: say what it is
                    raise InputError(f"input {raw!r} {path_problem(q)}; give mesh files, URDFs, folders or globs")
                log.warning("%s %s; skipped", q, path_problem(q))
    unique: list[tuple[Path, Any]] = []
    seen: set[str] = set()
    for f, s in found:
        key = str(f.resolve())
        if key not in seen:
            seen.add(key)
            unique.append((Path(key), s))
    base = [safe_name(_object_stem(f)) for f, _ in unique]
    counts = Counter(n.lower() for n in base)  # case-insensitive file systems too
    objects: list[BatchObject] = []
    for (f, s), name in zip(unique, base):
        if counts[name.lower()] > 1:
            name = f"{name[:MAX_NAME - 9]}-{hashlib.sha256(str(f).encode()).hexdigest()[:8]}"
        objects.append(BatchObject(name, str(f), s if s is not None else (scale if scale is not None else 1.0)))
    return objects
