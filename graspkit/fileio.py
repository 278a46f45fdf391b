"""Atomic file writes: a temporary file in the destination folder, then ``os.replace``.

A reader never sees a half-written file, and a process killed mid-write leaves the old file (or
none) plus at most one hidden temporary file named ``.<name>.<pid>.<random>.tmp``.  The file gets
the mode a plain ``open(path, "w")`` would give it (``0o666`` less the umask), not the ``0o600``
of ``tempfile.mkstemp``.  ``graspkit``
and ``sim_eval`` write through these helpers; ``assembly`` keeps its own copy
(``assembly/xmlio.py``) because the packages must not import each other (docs/design.md).
"""
from __future__ import annotations

import io
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["check_out_dir", "atomic_write_bytes", "atomic_write_text", "atomic_write_json", "atomic_write_npz",
           "temp_name_pattern", "remove_own_temp_files", "current_umask"]


def current_umask() -> int:
    """The process's umask.  Read from ``/proc/self/status`` where there is one (Linux), which
    changes nothing; elsewhere set and restored with ``os.umask`` (another thread creating a file
    in between would get ``0o022``)."""
    try:
        with open("/proc/self/status", "rb") as fh:
            for line in fh:
                if line.startswith(b"Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _tmp_prefix(path: Path) -> str:
    return f".{path.name}.{os.getpid()}."


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (parent folders are created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(path), suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())  # mkstemp's 0o600 would survive the rename
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """``obj`` as indented JSON (NaN and infinities are refused: they are not JSON)."""
    return atomic_write_bytes(path, (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode())


def atomic_write_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    """Arrays as an uncompressed ``.npz`` (loadable with ``allow_pickle=False``)."""
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return atomic_write_bytes(path, buf.getvalue())


def temp_name_pattern(names: tuple[str, ...], pid: int | None = None) -> re.Pattern:
    """The temporary files :func:`atomic_write_bytes` makes for the file ``names`` (by process
    ``pid``, or any process)."""
    alt = "|".join(re.escape(n) for n in names)
    who = str(int(pid)) if pid is not None else r"\d+"
    return re.compile(rf"^\.({alt})\.{who}\.[A-Za-z0-9_]+\.tmp$")


def remove_own_temp_files(folder: str | os.PathLike, names: tuple[str, ...], pid: int | None = None) -> int:
    """Delete, in ``folder`` only (not below it), the temporary files that an atomic write of
    one of ``names`` by process ``pid`` (None: by any process) left behind; nothing else is
    touched.  Returns how many were removed."""
    folder = Path(folder)
    if not folder.is_dir() or folder.is_symlink():
        return 0
    pat = temp_name_pattern(names, pid)
    n = 0
    for entry in os.scandir(folder):
        if entry.is_file(follow_symlinks=False) and pat.match(entry.name):
            try:
                os.unlink(entry.path)
                n += 1
            except OSError:  # pragma: no cover - raced with another process
                pass
    return n


def check_out_dir(out: str | os.PathLike, what: str = "--out") -> Path:
    """``out`` as a Path when it is a folder or can be made one (nothing is created);
    :class:`~graspkit.errors.InputError` when it or a parent is a file, or the nearest existing
    folder is not writable, so a command can fail before any work."""
    from .errors import InputError

    out = Path(out).expanduser()
    for p in (out, *out.parents):
        if p.exists():
            if not p.is_dir():
                raise InputError(f"{what} {str(out)!r}: {str(p)!r} exists and is not a folder; "
                                 "give a folder (it is created when missing)")
            if not os.access(p, os.W_OK | os.X_OK):
                raise InputError(f"{what} {str(out)!r}: folder {str(p)!r} is not writable")
            break
    return out
