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

__all__ = ["load_mesh", "validate_mesh", "mesh_hash", "face_normals", "MAX_PLAUSIBLE_EXTENT", "orient_components",
           "sample_surface", "region_faces", "largest_connected_faces", "weld_vertices"]


def load_mesh(path: str | os.PathLike, scale: float | tuple = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Read a mesh file (obj, stl, ply, off, glb, …) with trimesh; scenes are concatenated.

    ``scale`` (scalar or per-axis 3-tuple) multiplies the vertices, e.g. 0.001 for millimetres.
    Returns ``(vertices (V, 3) float32, triangles (F, 3) int64)`` after :func:`validate_mesh`.
    Vertices that the file repeats exactly (an STL is a triangle soup: three vertices of its own
    per triangle) are welded into one (:func:`weld_vertices`), so a closed STL is read as closed.
    Warns (once, naming the file) for a mesh that is probably in millimetres or not
    watertight; the classes that take the arrays (``GraspGenerator``, ``GraspEvaluator``)
    validate them without repeating the warnings (call :func:`validate_mesh` for arrays made
    elsewhere).
    """
    import trimesh

    from .paths import path_problem

    path = Path(path)
    problem = path_problem(path)
    if problem is not None:
        raise MeshError(f"mesh file {str(path)!r} {problem}")
    scale_arr = np.asarray(scale, dtype=np.float64).reshape(-1)
    if scale_arr.size not in (1, 3) or not np.all(np.isfinite(scale_arr)) or np.any(scale_arr <= 0):
        raise MeshError(f"scale for {str(path)!r} must be a positive number or 3 positive numbers, got {scale!r}")
    try:
        raw = trimesh.load(str(path), process=False, skip_materials=True)
    except Exception as exc:
        raise MeshError(f"cannot read mesh file {str(path)!r}: {type(exc).__name__}: {exc}") from exc
    loaded = _as_trimesh(raw, path)
    vertices, faces = np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int64)
    if np.isfinite(vertices).all():  # validate_mesh names NaN/inf vertices
        n = len(vertices)
        vertices, faces = weld_vertices(vertices, faces)
        if len(vertices) < n:
            log.debug("%s: %d repeated vertices welded (%d -> %d)", path, n - len(vertices), n, len(vertices))
    return validate_mesh(vertices * scale_arr, faces, name=str(path))


def weld_vertices(vertices: Any, faces: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (V', 3) float64, faces (F, 3) int64)`` with vertices that are exactly equal
    (every coordinate the same float; -0.0 equals 0.0) merged into one, kept at its first
    occurrence, in the order of first occurrences; the faces re-indexed, their order and
    winding kept.  Nothing else is merged (no tolerance: distinct vertices stay distinct, however
    close), unreferenced vertices are kept, and a mesh without repeated vertices comes back
    unchanged.  A triangle soup (STL: three vertices per triangle) gets its shared corners back,
    so its topology (watertightness, connected pieces, volume) is that of the surface."""
    V = np.asarray(_np(vertices), dtype=np.float64).reshape(-1, 3)
    F = np.asarray(_np(faces), dtype=np.int64)
    if len(V) < 2:
        return V, F
    rows = np.ascontiguousarray(V + 0.0).view(np.dtype((np.void, 24))).ravel()  # + 0.0: -0.0 -> 0.0; a row's bytes
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    if len(first) == len(V):
        return V, F
    order = np.argsort(first, kind="stable")  # unique rows in the order they first appear
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    return V[first[order]], rank[inverse.reshape(-1)][F]


def _as_trimesh(loaded: Any, path: Path):
    """One Trimesh from what trimesh read, or a MeshError that says what the file holds."""
    import trimesh

    if isinstance(loaded, trimesh.Scene):
        geoms = list(loaded.dump()) if loaded.geometry else []
        meshes = [g for g in geoms if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if meshes:
            return meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
        loaded = geoms[0] if geoms else loaded
    if isinstance(loaded, trimesh.Trimesh) and len(loaded.faces):
        return loaded
    if isinstance(loaded, trimesh.PointCloud) or (hasattr(loaded, "vertices") and len(getattr(loaded, "vertices", [])) > 0):
        n = len(loaded.vertices)
        raise MeshError(f"{str(path)!r} holds {n} points and no triangles (a point cloud?); "
                        "give a triangle mesh (reconstruct a surface first, e.g. with open3d's Poisson reconstruction)")
    if hasattr(loaded, "entities"):  # trimesh.path: lines, not faces
        raise MeshError(f"{str(path)!r} holds lines or curves, not triangles; give a triangle mesh")
    head = path.read_bytes()[:16]
    raise MeshError(f"{str(path)!r} is not a mesh file trimesh can read as {path.suffix or 'an unknown format'} "
                    f"(no vertices or faces found; it starts with {head!r}); check the file and its extension "
                    "(obj, stl, ply, off, glb, gltf, dae)")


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
                "%s: largest extent is %.3g m (> %.1f m); is the mesh in millimetres? Scale it by 0.001 "
                "(--scale 0.001 on the command line, load_mesh(..., scale=0.001) in Python)",
                name, extent, MAX_PLAUSIBLE_EXTENT,
            )
        if not _is_watertight(weld_vertices(vn, fn)[1]):  # repeated vertices (a soup) are one vertex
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


# --- topology and surface sampling (numpy, shared by sampling, convex, selection, generator) ---

def orient_components(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flip the winding of connected components with negative signed volume.

    Vertices that coincide count as one for connectivity.  Returns ``(faces (F, 3) int64, labels (F,) int64)`` where ``labels`` is each face's
    connected component (by shared vertices).  Components that enclose no volume keep
    their winding.
    """
    import scipy.sparse
    import scipy.sparse.csgraph

    # vertices at the same position are one vertex for connectivity (OBJ files repeat them)
    scale = max(float(np.ptp(vertices, axis=0).max()), 1e-12)
    _, canon = np.unique(np.round(vertices / scale, 9), axis=0, return_inverse=True)
    canon = canon.reshape(-1)
    nv = int(canon.max()) + 1
    nf = faces.shape[0]
    rows = np.repeat(np.arange(nf), 3)
    graph = scipy.sparse.coo_matrix(
        (np.ones(rows.size), (rows, canon[faces].reshape(-1) + nf)), shape=(nf + nv, nf + nv)
    )
    _, lab = scipy.sparse.csgraph.connected_components(graph, directed=False)
    labels = lab[:nf]
    _, labels = np.unique(labels, return_inverse=True)
    tri = vertices[faces].astype(np.float64)
    det = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    vol = np.bincount(labels, weights=det)
    flip = vol[labels] < 0
    out = faces.copy()
    out[flip] = out[flip][:, [0, 2, 1]]
    return out, labels.astype(np.int64)


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator, face_ids: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniformly by area on the faces (optionally only ``face_ids``).

    Returns ``(points (n, 3) float64, face index (n,) int64)``.
    """
    tri = vertices[faces].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if face_ids is not None:
        mask = np.zeros(faces.shape[0], bool)
        mask[face_ids] = True
        area = np.where(mask, area, 0.0)
    total = area.sum()
    if total <= 0:
        raise InputError("the faces to sample have zero total area")
    cdf = np.cumsum(area / total)
    fid = np.minimum(np.searchsorted(cdf, rng.random(n), side="right"), faces.shape[0] - 1)
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    a, b, c = 1 - s, s * (1 - r2), s * r2
    t = tri[fid]
    pts = a[:, None] * t[:, 0] + b[:, None] * t[:, 1] + c[:, None] * t[:, 2]
    return pts, fid.astype(np.int64)



def region_faces(triangles: np.ndarray, vertex_indices: np.ndarray | None, face_indices: np.ndarray | None) -> np.ndarray:
    """Face ids of a region given by vertices (faces with all three vertices selected) or faces."""
    if face_indices is not None:
        return np.unique(face_indices)
    sel = np.zeros(int(triangles.max()) + 1, bool)
    sel[vertex_indices] = True
    return np.nonzero(sel[triangles].all(axis=1))[0]


def largest_connected_faces(triangles: np.ndarray, face_ids: np.ndarray) -> np.ndarray:
    """The subset of ``face_ids`` forming the largest component (faces sharing vertices)."""
    import scipy.sparse
    import scipy.sparse.csgraph

    if face_ids.size == 0:
        return face_ids
    f = triangles[face_ids]
    n = face_ids.size
    nv = int(triangles.max()) + 1
    rows = np.repeat(np.arange(n), 3)
    g = scipy.sparse.coo_matrix((np.ones(rows.size), (rows, f.reshape(-1) + n)), shape=(n + nv, n + nv))
    _, lab = scipy.sparse.csgraph.connected_components(g, directed=False)
    lab = lab[:n]
    best = np.bincount(lab).argmax()
    return face_ids[lab == best]


def _np(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)
