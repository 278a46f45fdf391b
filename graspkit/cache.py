"""On-disk caches (antipodal pairs, convex hulls) as ``.npz`` files.

A key is a sha256 of the mesh bytes, the parameters that change the result and a format
version.  Files are written to a temp file and renamed (atomic), read with
``allow_pickle=False``; a file that fails to load, or whose contents fail the caller's
validator (shapes, dtypes, NaN, indices out of range), is logged and recomputed.
Root: ``$GRASPKIT_CACHE_DIR``, default ``~/.cache/graspkit``.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

log = logging.getLogger(__name__)

__all__ = [
    "CacheContentError", "cache_dir", "cache_key", "cache_path", "load_npz", "save_npz", "cached_npz",
    "require_array",
]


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
    """Write arrays atomically (:func:`graspkit.fileio.atomic_write_npz`)."""
    from .fileio import atomic_write_npz

    atomic_write_npz(path, arrays)


class CacheContentError(ValueError):
    """A cache file was read but its contents are not usable (raised by validators)."""


def require_array(
    data: dict[str, np.ndarray],
    key: str,
    kind: str,
    shape: tuple[int | None, ...],
    finite: bool = True,
) -> np.ndarray:
    """``data[key]`` if it exists, has dtype kind in ``kind`` (numpy kinds: ``"f"`` float,
    ``"iu"`` integer), the given shape (``None``: any size) and, for floats, only finite
    values; otherwise :class:`CacheContentError` saying what is wrong."""
    if key not in data:
        raise CacheContentError(f"no array {key!r}")
    a = data[key]
    if a.dtype.kind not in kind:
        raise CacheContentError(f"{key!r} has dtype {a.dtype}, expected kind {kind!r}")
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        raise CacheContentError(f"{key!r} has shape {a.shape}, expected {shape}")
    if finite and a.dtype.kind == "f" and a.size and not np.isfinite(a).all():
        raise CacheContentError(f"{key!r} contains NaN or infinite values")
    return a


def cached_npz(
    kind: str,
    key: str,
    compute: Callable[[], dict[str, np.ndarray]],
    check: Callable[[dict[str, np.ndarray]], Any] | None = None,
    use_cache: bool = True,
) -> tuple[dict[str, np.ndarray], bool]:
    """Load ``kind/key.npz`` or compute and store it; returns ``(arrays, was_cached)``.

    ``check(arrays)`` validates a loaded file: it returns None/True when the contents are
    usable, or rejects them by returning False / a reason string or by raising (e.g.
    :class:`CacheContentError` from :func:`require_array`); a rejected file is logged with
    the reason and recomputed (and overwritten).  Freshly computed arrays that fail the
    check are returned but not written, so a bad result never poisons later runs.
    """
    path = cache_path(kind, key)
    if use_cache:
        data = load_npz(path)
        if data is not None:
            reason = _check_reason(check, data)
            if reason is None:
                log.debug("cache hit %s", path)
                return data, True
            log.warning("cache file %s has unusable contents (%s); recomputing", path, reason)
    data = compute()
    if use_cache:
        reason = _check_reason(check, data)
        if reason is not None:
            log.error("computed %s arrays fail their own check (%s); not caching them in %s", kind, reason, path)
            return data, False
        try:
            save_npz(path, data)
        except OSError as exc:
            log.warning("could not write cache file %s: %s", path, exc)
    return data, False


def _check_reason(check: Callable[[dict], Any] | None, data: dict) -> str | None:
    """None when ``check`` accepts ``data``, else why it does not."""
    if check is None:
        return None
    try:
        ok = check(data)
    except Exception as exc:  # a validator that trips over malformed contents rejects them
        return f"{type(exc).__name__}: {exc}" if not isinstance(exc, CacheContentError) else str(exc)
    if ok is None or ok is True:
        return None
    if isinstance(ok, str):
        return ok
    return "rejected by its validator" if not ok else None
