"""Loading and validating triangle meshes.

``load_mesh(path, scale)`` returns ``(vertices (V, 3) float32, triangles (F, 3) int64)``
tensors; :func:`validate_mesh` checks arrays that came from elsewhere.  Every problem is a
:class:`~graspkit.errors.MeshError` (a ``ValueError``) that names the input.
"""
from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .arrays import as_tensor
from .errors import InputError, MeshError

log = logging.getLogger(__name__)

#: Meshes whose largest extent exceeds this (metres) are probably in millimetres.
MAX_PLAUSIBLE_EXTENT = 2.0

__all__ = ["load_mesh", "validate_mesh", "mesh_hash", "face_normals", "MAX_PLAUSIBLE_EXTENT"]


def load_mesh(path: str | os.PathLike, scale: float | tuple = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Read a mesh file (obj, stl, ply, off, glb, …) with trimesh; scenes are concatenated.

    ``scale`` (scalar or per-axis 3-tuple) multiplies the vertices, e.g. 0.001 for millimetres.
    Returns ``(vertices (V, 3) float32, triangles (F, 3) int64)`` after :func:`validate_mesh`.
    """
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise MeshError(f"mesh file {str(path)!r} does not exist or is not a file")
    scale_arr = np.asarray(scale, dtype=np.float64).reshape(-1)
    if scale_arr.size not in (1, 3) or not np.all(np.isfinite(scale_arr)) or np.any(scale_arr <= 0):
        raise MeshError(f"scale for {str(path)!r} must be a positive number or 3 positive numbers, got {scale!r}")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False, skip_materials=True)
    except Exception as exc:
        raise MeshError(f"cannot read mesh file {str(path)!r}: {type(exc).__name__}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"{str(path)!r} holds no triangle mesh (got {type(loaded).__name__})")
    vertices = np.asarray(loaded.vertices, dtype=np.float64) * scale_arr
    faces = np.asarray(loaded.faces, dtype=np.int64)
    return validate_mesh(vertices, faces, name=str(path))


def validate_mesh(
    vertices: Any, triangles: Any, name: str = "mesh", warn: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    """Check and convert a mesh given as arrays.

    Raises :class:`MeshError` for: wrong shapes, empty mesh, NaN/inf, indices out of range,
    only degenerate faces.  Logs a warning for a non-watertight mesh and for extents over
    :data:`MAX_PLAUSIBLE_EXTENT` (millimetres?).  Degenerate faces among good ones are kept
    (they never get sampled: zero area).  Returns float32 vertices and int64 triangles on
    the vertices' device.
    """
    try:
        v = as_tensor(vertices, f"{name}: vertices", (None, 3), finite=False)
        f = as_tensor(triangles, f"{name}: triangles", (None, 3), dtype=torch.int64)
    except InputError as exc:
        raise MeshError(str(exc)) from exc
    if v.shape[0] == 0 or f.shape[0] == 0:
        raise MeshError(f"{name}: mesh is empty ({v.shape[0]} vertices, {f.shape[0]} faces)")
    if not bool(torch.isfinite(v).all()):
        raise MeshError(f"{name}: vertices contain NaN or infinite values")
    f = f.to(v.device)
    if int(f.min()) < 0 or int(f.max()) >= v.shape[0]:
        raise MeshError(
            f"{name}: face indices out of range [0, {v.shape[0] - 1}] "
            f"(min {int(f.min())}, max {int(f.max())})"
        )
    vn = v.detach().cpu().double().numpy()
    fn = f.cpu().numpy()
    tri = vn[fn]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    extent = float((vn.max(0) - vn.min(0)).max())
    if not np.any(area2 > 1e-12 * max(extent, 1e-12) ** 2):
        raise MeshError(f"{name}: all {fn.shape[0]} faces are degenerate (zero area)")
    if warn:
        if extent > MAX_PLAUSIBLE_EXTENT:
            log.warning(
                "%s: largest extent is %.3g m (> %.1f m); is the mesh in millimetres? "
                "pass scale=0.001", name, extent, MAX_PLAUSIBLE_EXTENT,
            )
        if not _is_watertight(fn):
            log.warning("%s: mesh is not watertight; contacts near holes may be missed", name)
    return v, f


def _is_watertight(faces: np.ndarray) -> bool:
    """Every undirected edge is shared by exactly two faces (by vertex index)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def mesh_hash(vertices: Any, triangles: Any) -> str:
    """sha256 of the mesh's float32 vertex bytes and int64 face bytes (cache key part)."""
    v = np.ascontiguousarray(_np(vertices), dtype=np.float32)
    f = np.ascontiguousarray(_np(triangles), dtype=np.int64)
    h = hashlib.sha256()
    h.update(np.asarray(v.shape, np.int64).tobytes())
    h.update(v.tobytes())
    h.update(f.tobytes())
    return h.hexdigest()


def face_normals(vertices: torch.Tensor, triangles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit face normals (F, 3) (from the winding) and face areas (F,)."""
    tri = vertices[triangles]
    cross = torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = cross.norm(dim=1)
    return cross / norm.clamp_min(1e-20).unsqueeze(1), 0.5 * norm


def _np(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)
