"""On-disk caches (antipodal pairs, convex hulls) as ``.npz`` files.

A key is a sha256 of the mesh bytes, the parameters that change the result and a format
version.  Files are written to a temp file and renamed (atomic), read with
``allow_pickle=False``; a file that fails to load is logged and recomputed.
Root: ``$GRASPKIT_CACHE_DIR``, default ``~/.cache/graspkit``.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["cache_dir", "cache_key", "cache_path", "load_npz", "save_npz", "cached_npz"]


def cache_dir(kind: str | None = None) -> Path:
    """The cache root (``$GRASPKIT_CACHE_DIR`` or ``~/.cache/graspkit``), or a subfolder."""
    root = os.environ.get("GRASPKIT_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "graspkit")
    path = Path(root)
    return path / kind if kind else path


def cache_key(mesh_hash: str, params: dict, version: int) -> str:
    """sha256 over the mesh hash, the JSON of ``params`` (sorted keys) and ``version``."""
    blob = json.dumps({"mesh": mesh_hash, "params": params, "version": version}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:40]


def cache_path(kind: str, key: str) -> Path:
    return cache_dir(kind) / f"{key}.npz"


def load_npz(path: Path) -> dict[str, np.ndarray] | None:
    """Arrays of a cache file, or None when it is missing or unreadable (then logged)."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except Exception as exc:
        log.warning("cache file %s is unreadable (%s: %s); recomputing", path, type(exc).__name__, exc)
        return None


def save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write arrays atomically: temp file in the same folder, then ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.stem + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def cached_npz(
    kind: str,
    key: str,
    compute: Callable[[], dict[str, np.ndarray]],
    check: Callable[[dict[str, np.ndarray]], bool] | None = None,
    use_cache: bool = True,
) -> tuple[dict[str, np.ndarray], bool]:
    """Load ``kind/key.npz`` or compute and store it; returns ``(arrays, was_cached)``.

    ``check`` may reject a loaded file (missing keys, wrong shapes): it is then recomputed.
    """
    path = cache_path(kind, key)
    if use_cache:
        data = load_npz(path)
        if data is not None:
            if check is None or _safe_check(check, data):
                log.debug("cache hit %s", path)
                return data, True
            log.warning("cache file %s has unexpected contents; recomputing", path)
    data = compute()
    if use_cache:
        try:
            save_npz(path, data)
        except OSError as exc:
            log.warning("could not write cache file %s: %s", path, exc)
    return data, False


def _safe_check(check: Callable[[dict], bool], data: dict) -> bool:
    try:
        return bool(check(data))
    except Exception:
        return False
