"""Convex decomposition (CoACD, cached) and point/mesh queries against the convex hulls.

A hull is stored as its vertices and its face planes ``n·x <= d`` (outward unit ``n``).
The signed distance of a point to a hull is ``max_f (n_f·x - d_f)``: exact inside (negative,
the depth to the nearest face), a lower bound of the true distance outside.  The union of
hulls takes the minimum over hulls.

Memory and time stay bounded for big meshes: every hull is reduced to at most
``max_hull_vertices`` (:data:`HULL_MAX_VERTICES`) vertices by :func:`simplify_hull`, an outer
approximation by supporting planes (it contains the original hull, so the collision check
never reports a colliding pose as free), and hull arrays are stored relative to a
:func:`~graspkit.frames.local_origin` near the object so that float32 keeps its precision
far from the world origin.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import torch

from .arrays import as_tensor, device_of
from .cache import CacheContentError, cache_key, cached_npz, require_array
from .config import check_int, configclass
from .errors import DecompositionError, InputError
from .frames import local_origin
from .mesh import mesh_hash, validate_mesh

log = logging.getLogger(__name__)

__all__ = [
    "COACD_PARAMS",
    "HULL_CACHE_VERSION",
    "HULL_MAX_VERTICES",
    "LARGE_MESH_FACES",
    "ConvexCollisionCheckerCfg",
    "ConvexCollisionChecker",
    "HullSet",
    "check_coacd_params",
    "decompose",
    "hull_planes",
    "points_signed_distance",
    "presimplify",
    "simplify_hull",
]

HULL_CACHE_VERSION = 2  # 2: hulls capped at max_hull_vertices, stored relative to a local origin, validated on load

#: Default cap on the vertices of one hull (:func:`simplify_hull`).  No hull of the shipped
#: or pybullet test objects has more (the teddy's largest VHACD piece has 172), so they are
#: used as they are; a convex 300k-face sphere becomes ~256 vertices, ~130 planes.
HULL_MAX_VERTICES = 256

#: Meshes with more faces than this to give to CoACD get a warning that it takes a while.
LARGE_MESH_FACES = 20000

#: CoACD settings, tuned on this project's 2-core machine.  CoACD's defaults
#: (preprocessing on, resolution 2000, 150 MCTS iterations, depth 3) take ~47 s on pybullet's
#: mug; these take ~2 s with the same hull count and full surface coverage:
COACD_PARAMS: dict[str, Any] = {
    "threshold": 0.03,  # concavity tolerance (default 0.05): with 32 hulls the project mug's hulls
    #   are within 5 % of its volume (0.05: +15 %); 16 hulls stay ~+20 % on thin walls either way
    "preprocess_mode": "off",  # CoACD's voxel remesh thickens thin walls (pybullet's mug: +70 %
    #   hull volume at resolution 20) and costs 8-14 s; the cutter works on its open handle as is
    "preprocess_resolution": 30,  # used only if a caller turns preprocessing on
    "resolution": 1000,  # surface samples for the concavity metric (default 2000)
    "mcts_nodes": 10,  # cutting-plane search: fewer nodes/iterations, shallower
    "mcts_iterations": 30,
    "mcts_max_depth": 2,
    "merge": True,  # merge hulls down to max_convex_hull
    "decimate": True,  # cap vertices per hull: keeps the collision check fast
    "max_ch_vertex": 48,
    "seed": 0,  # deterministic
}


@configclass
class ConvexCollisionCheckerCfg:
    """Settings of :meth:`ConvexCollisionChecker.query`."""

    collision_threshold: float = 0.0
    """A point closer than this (metres; negative distances are inside) collides."""
    n_query_mesh_samples: int = 4096
    """Points sampled on the query mesh's surface (its vertices are always added)."""
    debug: bool = False
    """Log per-query statistics at debug level."""

    def __post_init__(self):
        if not isinstance(self.collision_threshold, (int, float)) or isinstance(self.collision_threshold, bool):
            raise InputError(f"collision_threshold must be a number, got {self.collision_threshold!r}")
        check_int(self, "n_query_mesh_samples", minimum=1)


# --- decomposition ----------------------------------------------------------------------------

def convex_components(vertices: np.ndarray, faces: np.ndarray, tol: float = 0.02) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[np.ndarray]]:
    """Split a mesh into connected components and find those that are already convex.

    Returns ``(hulls [(verts (V, 3) f64, faces (F, 3) i64)] of the convex closed components,
    face arrays of the others)``.  Meshes that are unions of convex pieces (pybullet's VHACD
    duck, teddy, random blobs) are their own best decomposition: their pieces are used as
    hulls as they are.  Each component is built from its own vertices only, so many small
    pieces cost O(V + F), not O(V · pieces).
    """
    import trimesh

    from .mesh import orient_components

    oriented, labels = orient_components(vertices, faces)
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(int(labels.max()) + 2))
    convex, rest = [], []
    for g in range(int(labels.max()) + 1):
        fid = order[bounds[g]: bounds[g + 1]]
        used, local = np.unique(oriented[fid], return_inverse=True)
        comp = trimesh.Trimesh(vertices[used], local.reshape(-1, 3), process=True)  # merges repeated vertices
        try:
            hull = comp.convex_hull
            ok = comp.is_watertight and hull.volume > 0 and abs(comp.volume - hull.volume) <= tol * hull.volume
        except Exception:
            ok = False
        if ok:
            convex.append((np.asarray(hull.vertices, np.float64), np.asarray(hull.faces, np.int64)))
        else:
            rest.append(oriented[np.sort(fid)])
    return convex, rest


def _compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices ``faces`` use, and the faces re-indexed to them."""
    used, local = np.unique(faces, return_inverse=True)
    return vertices[used], local.reshape(-1, 3).astype(np.int64)


def presimplify(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The mesh reduced to about ``max_faces`` faces by quadric edge collapse (open3d's
    ``simplify_quadric_decimation``), to speed up CoACD on big meshes; unchanged when it has
    no more faces than that.  Returns ``(verts (V, 3) f64, faces (F, 3) i64)``."""
    if faces.shape[0] <= max_faces:
        return vertices, faces
    import open3d as o3d

    v, f = _compact(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32)))
    s = m.simplify_quadric_decimation(target_number_of_triangles=int(max_faces))
    s.remove_degenerate_triangles()
    s.remove_unreferenced_vertices()
    sv, sf = np.asarray(s.vertices, np.float64), np.asarray(s.triangles, np.int64)
    if sf.shape[0] < 4:
        raise DecompositionError(
            f"pre-simplifying {faces.shape[0]} faces to {max_faces} left {sf.shape[0]} faces; raise max_coacd_faces"
        )
    log.info("pre-simplified %d faces to %d for CoACD", faces.shape[0], sf.shape[0])
    return sv, sf


def _run_coacd(vertices: np.ndarray, faces: np.ndarray, p: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    import coacd

    coacd.set_log_level("error")
    try:
        parts = coacd.run_coacd(coacd.Mesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64)), **p)
    except Exception as exc:
        raise DecompositionError(f"CoACD failed on the mesh ({len(vertices)} vertices, {len(faces)} faces): {exc}") from exc
    return [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in parts if len(v) >= 4 and len(f) >= 4]


def _hull_of(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    h = trimesh.convex.convex_hull(points)
    return np.asarray(h.vertices, np.float64), np.asarray(h.faces, np.int64)


def _support(points: np.ndarray, normals: np.ndarray, chunk: int = 1 << 22) -> np.ndarray:
    """``max_p n·p`` ``(K,)`` for normals ``(K, 3)``, in chunks of points (bounded memory)."""
    out = np.full(normals.shape[0], -np.inf)
    step = max(1, chunk // max(normals.shape[0], 1))
    for i in range(0, points.shape[0], step):
        np.maximum(out, (points[i: i + step] @ normals.T).max(axis=0), out=out)
    return out


def _polytope(normals: np.ndarray, offsets: np.ndarray, interior: np.ndarray, scale: float) -> np.ndarray:
    """Vertices ``(V, 3)`` of ``{x : n·x <= d}`` (bounded; ``interior`` strictly inside)."""
    from scipy.spatial import HalfspaceIntersection

    hs = HalfspaceIntersection(np.concatenate([normals, -offsets[:, None]], axis=1), interior)
    x = hs.intersections
    _, first = np.unique(np.round((x - interior) / (scale * 1e-9)), axis=0, return_index=True)
    return x[np.sort(first)]


def _candidate_planes(normals: np.ndarray, cells: int) -> np.ndarray:
    """Indices of at most ``6 cells²`` normals ``(F, 3)``, one per cell of a cube map (cube
    face of the largest component × ``cells × cells`` grid): a spread of directions."""
    a = np.abs(normals)
    ax = a.argmax(axis=1)
    r = np.arange(normals.shape[0])
    major = normals[r, ax]
    uv = np.stack([normals[r, (ax + 1) % 3], normals[r, (ax + 2) % 3]], 1) / np.maximum(np.abs(major), 1e-12)[:, None]
    iuv = np.clip(((uv + 1) * 0.5 * cells).astype(np.int64), 0, cells - 1)
    cell = ((ax * 2 + (major > 0)) * cells + iuv[:, 0]) * cells + iuv[:, 1]
    _, first = np.unique(cell, return_index=True)
    return np.sort(first)


def simplify_hull(
    verts: np.ndarray, faces: np.ndarray, max_vertices: int = HULL_MAX_VERTICES, cells: int = 32
) -> tuple[np.ndarray, np.ndarray]:
    """A convex polytope with at most ``max_vertices`` vertices that contains the convex hull
    ``(verts (V, 3), faces (F, 3))``: ``(verts, faces)``; the hull itself when it is small enough.

    Outer approximation by supporting planes of the hull, chosen greedily: start from the
    bounding box, then repeatedly cut the polytope's vertices that lie farthest outside the
    hull with the hull face plane they violate most (candidates: one face per cell of a
    ``cells``-grid cube map of normals), up to ``max_vertices // 2 + 2`` planes (a polytope with
    K facets has at most 2K - 4 vertices).  Every plane is moved out to the support of all
    ``verts``, so the result covers them whatever the rounding.  Memory is O(V + F).
    Volume error on a 327,680-face sphere with the default cap: about +2.6 %.
    """
    verts = np.asarray(verts, np.float64)
    faces = np.asarray(faces, np.int64)
    if verts.shape[0] <= max_vertices:
        return verts, faces
    if max_vertices < 8:
        raise InputError(f"max_hull_vertices must be >= 8 (the bounding box), got {max_vertices}")
    lo, hi = verts.min(0), verts.max(0)
    scale = float((hi - lo).max())
    interior = verts.mean(0)
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    good = norm > 1e-12 * scale**2
    n, base = n[good] / norm[good, None], tri[good, 0]
    d = np.einsum("ij,ij->i", n, base)
    flip = n @ interior > d  # outward: the interior point satisfies n·x <= d
    n[flip], d[flip] = -n[flip], -d[flip]
    cand = _candidate_planes(n, cells)
    cn, cd = n[cand], d[cand]
    K = max_vertices // 2 + 2
    N = np.concatenate([np.eye(3), -np.eye(3)])
    D = np.concatenate([hi, -lo])
    batch = max(1, K // 32)
    tol = 1e-9 * scale
    try:
        while len(N) < K:
            x = _polytope(N, D, interior, scale)
            viol = x @ cn.T - cd  # (<= 2K, <= 6 cells²): small
            worst, plane = viol.max(axis=1), viol.argmax(axis=1)
            new: list[int] = []
            for k in np.argsort(-worst):
                if worst[k] <= tol or len(new) >= min(batch, K - len(N)):
                    break
                if plane[k] not in new:
                    new.append(int(plane[k]))
            if not new:
                break  # the hull has no more distinct planes: exact
            N, D = np.concatenate([N, cn[new]]), np.concatenate([D, cd[new]])
        D = np.maximum(D, _support(verts, N))  # supporting planes of every vertex: a cover
        while True:
            out_v, out_f = _hull_of(_polytope(N, D, interior, scale))
            if out_v.shape[0] <= max_vertices or len(N) <= 6:
                break
            N, D = N[:-1], D[:-1]  # rounding made extra vertices: one plane fewer
    except Exception as exc:  # flat or degenerate hulls: fall back to a vertex subset
        log.warning("simplify_hull: no outer approximation (%s: %s); using the hull of %d of its %d vertices "
                    "(not a cover)", type(exc).__name__, exc, max_vertices, verts.shape[0])
        return _hull_of(verts[_farthest_points(verts, max_vertices)])
    return out_v, out_f


def _farthest_points(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` points chosen by farthest-point sampling (start: farthest from the mean)."""
    i = int(np.argmax(((points - points.mean(0)) ** 2).sum(1)))
    chosen = [i]
    dist = ((points - points[i]) ** 2).sum(1)
    for _ in range(min(k, points.shape[0]) - 1):
        i = int(np.argmax(dist))
        chosen.append(i)
        np.minimum(dist, ((points - points[i]) ** 2).sum(1), out=dist)
    return np.array(chosen, np.int64)


def check_hull_arrays(d: dict[str, np.ndarray], max_hull_vertices: int | None = None, bounds: tuple | None = None) -> None:
    """Raise :class:`~graspkit.cache.CacheContentError` unless ``d`` holds usable hulls:
    ``verts (V, 3)`` finite floats, ``faces (F, 3)`` integers, per-hull counts ``nv``/``nf``
    (>= 4 each, summing to V and F), every face index within its own hull's vertices, at
    most ``max_hull_vertices`` vertices per hull and vertices within ``bounds`` ((lo, hi))."""
    verts = require_array(d, "verts", "f", (None, 3))
    faces = require_array(d, "faces", "iu", (None, 3))
    nv = require_array(d, "nv", "iu", (None,)).astype(np.int64)
    nf = require_array(d, "nf", "iu", (None,)).astype(np.int64)
    if nv.size == 0 or nv.size != nf.size:
        raise CacheContentError(f"{nv.size} vertex counts and {nf.size} face counts")
    if nv.min() < 4 or nf.min() < 4:
        raise CacheContentError("a hull has fewer than 4 vertices or faces")
    if nv.sum() != verts.shape[0] or nf.sum() != faces.shape[0]:
        raise CacheContentError("per-hull counts do not add up to the arrays")
    if max_hull_vertices is not None and nv.max() > max_hull_vertices:
        raise CacheContentError(f"a hull has {int(nv.max())} vertices, more than max_hull_vertices={max_hull_vertices}")
    limit = np.repeat(nv, nf)[:, None]
    if faces.min() < 0 or bool((faces >= limit).any()):
        raise CacheContentError("face indices out of range of their hull's vertices")
    if bounds is not None:
        lo, hi = bounds
        if bool((verts < lo).any() or (verts > hi).any()):
            raise CacheContentError("hull vertices lie far outside the mesh's bounding box")


#: the CoACD settings a caller may change, with the values CoACD accepts (it hangs on some bad ones)
_COACD_RANGES = {"threshold": (0.01, 1.0), "preprocess_resolution": (10, 200), "resolution": (100, 20000),
                 "mcts_nodes": (1, 100), "mcts_iterations": (1, 1000), "mcts_max_depth": (1, 10),
                 "max_ch_vertex": (4, 512)}


def check_coacd_params(params: dict) -> dict:
    """``params`` if every key is a known CoACD setting with a value in its range, else
    :class:`InputError` (CoACD itself hangs on e.g. ``threshold=-1``)."""
    unknown = sorted(set(params) - set(COACD_PARAMS))
    if unknown:
        raise InputError(f"unknown CoACD settings {unknown}; known: {sorted(COACD_PARAMS)}")
    for k, val in params.items():
        if k in _COACD_RANGES:
            lo, hi = _COACD_RANGES[k]
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not lo <= val <= hi:
                raise InputError(f"CoACD setting {k}={val!r} must be a number in [{lo}, {hi}]")
        elif k == "preprocess_mode" and val not in ("auto", "on", "off"):
            raise InputError(f"CoACD setting preprocess_mode={val!r} must be 'auto', 'on' or 'off'")
        elif k in ("merge", "decimate") and not isinstance(val, bool):
            raise InputError(f"CoACD setting {k}={val!r} must be True or False")
        elif k == "seed" and (isinstance(val, bool) or not isinstance(val, int)):
            raise InputError(f"CoACD setting seed={val!r} must be an integer")
    return dict(params)


def decompose(
    vertices: np.ndarray,
    faces: np.ndarray,
    max_hulls: int,
    params: dict | None = None,
    use_cache: bool = True,
    max_hull_vertices: int = HULL_MAX_VERTICES,
    max_coacd_faces: int | None = None,
) -> tuple[list[tuple[np.ndarray, np.ndarray]], bool]:
    """Convex hulls of a mesh, cached on disk: ``([(verts (V,3) f64, faces (F,3) i64)], cached)``.

    Components that are already convex are kept as they are; CoACD (:data:`COACD_PARAMS`,
    updated by ``params``) decomposes the other components into the remaining hulls.  When
    the convex components alone use up ``max_hulls``, CoACD decomposes the whole mesh (with
    its manifold preprocessing) into at most ``max_hulls``.  Every hull is reduced to at
    most ``max_hull_vertices`` vertices (:func:`simplify_hull`).  ``max_coacd_faces`` first
    reduces what CoACD gets to about that many faces (:func:`presimplify`): CoACD's time grows
    with the face count (minutes for 100k+ faces).  The work runs relative to a local
    origin of the mesh (exact for far-away meshes); a cache file is validated
    (:func:`check_hull_arrays`) and recomputed when it fails.
    """
    if isinstance(max_hulls, bool) or not isinstance(max_hulls, int) or max_hulls < 1:
        raise InputError(f"max_decomposition_hulls must be an integer >= 1, got {max_hulls!r}")
    if isinstance(max_hull_vertices, bool) or not isinstance(max_hull_vertices, int) or max_hull_vertices < 8:
        raise InputError(f"max_hull_vertices must be an integer >= 8, got {max_hull_vertices!r}")
    if max_coacd_faces is not None and (
        isinstance(max_coacd_faces, bool) or not isinstance(max_coacd_faces, int) or max_coacd_faces < 100
    ):
        raise InputError(f"max_coacd_faces must be None or an integer >= 100, got {max_coacd_faces!r}")
    p = dict(COACD_PARAMS)
    p.update(check_coacd_params(params or {}))
    p["max_convex_hull"] = int(max_hulls)
    key_params = dict(p, max_hull_vertices=int(max_hull_vertices), max_coacd_faces=max_coacd_faces)
    key = cache_key(mesh_hash(vertices, faces), key_params, HULL_CACHE_VERSION)
    v64 = np.asarray(vertices, np.float64)
    origin = local_origin(v64)
    v = v64 - origin
    f = np.asarray(faces, np.int64)

    def coacd(cv: np.ndarray, cf: np.ndarray, q: dict) -> list[tuple[np.ndarray, np.ndarray]]:
        if max_coacd_faces is not None:
            cv, cf = presimplify(cv, cf, max_coacd_faces)
        if cf.shape[0] > LARGE_MESH_FACES:
            log.warning(
                "decomposing %d faces with CoACD, this may take a while (30-60 s per 100k faces on 2 cores); "
                "pre-simplify to speed it up: GripperCollisionCfg(decomposition_max_faces=20000), or "
                "graspkit.convex.presimplify / open3d's simplify_quadric_decimation on the mesh", cf.shape[0],
            )
        else:
            log.info("decomposing %d faces with CoACD", cf.shape[0])
        return _run_coacd(cv, cf, q)

    def compute() -> dict[str, np.ndarray]:
        t0 = time.perf_counter()
        convex, rest = convex_components(v, f)
        parts = list(convex)
        # CoACD cuts only what is not convex already: overlapping convex pieces given to it
        # make its cutter blow up (pybullet's teddy: > 20 GB), and they are hulls as they are.
        budget = max_hulls - len(parts)
        if rest and budget >= 1:
            parts += coacd(v, np.concatenate(rest), dict(p, max_convex_hull=budget))
        elif rest:
            parts = coacd(v, f, dict(p, preprocess_mode="on"))
        if not parts:
            raise DecompositionError("CoACD returned no usable hull; is the mesh degenerate or too thin?")
        n_big = sum(len(hv) > max_hull_vertices for hv, _ in parts)
        parts = [simplify_hull(hv, hf, max_hull_vertices) for hv, hf in parts]
        log.info(
            "convex decomposition: %d hulls (%d convex components, %d reduced to <= %d vertices) in %.2f s",
            len(parts), len(convex), n_big, max_hull_vertices, time.perf_counter() - t0,
        )
        return {
            "verts": np.concatenate([hv for hv, _ in parts]),
            "faces": np.concatenate([hf for _, hf in parts]),
            "nv": np.array([len(hv) for hv, _ in parts], np.int64),
            "nf": np.array([len(hf) for _, hf in parts], np.int64),
            "origin": origin,
        }

    lo, hi = v.min(0), v.max(0)
    pad = 0.1 * float(np.linalg.norm(hi - lo)) + 1e-9

    def check(d: dict) -> None:
        check_hull_arrays(d, max_hull_vertices, (lo - pad, hi + pad))
        if not np.array_equal(require_array(d, "origin", "f", (3,)), origin):
            raise CacheContentError("stored for another local origin")

    data, cached = cached_npz("hulls", key, compute, check, use_cache=use_cache)
    vs = np.split(data["verts"].astype(np.float64) + origin, np.cumsum(data["nv"])[:-1])
    fs = np.split(data["faces"].astype(np.int64), np.cumsum(data["nf"])[:-1])
    return list(zip(vs, fs)), cached


def hull_planes(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normals ``(K, 3)`` and offsets ``(K,)`` of a convex hull's distinct face planes."""
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    good = norm > 1e-14 * max(float(np.ptp(verts, axis=0).max()), 1e-9) ** 2
    n = n[good] / norm[good, None]
    d = np.einsum("ij,ij->i", n, tri[good, 0])
    centre = verts.mean(0)
    flip = (n @ centre - d) > 0  # the centre must be inside: n·c <= d
    n[flip] *= -1
    d[flip] *= -1
    key = np.round(np.concatenate([n, d[:, None] / max(float(np.ptp(verts, axis=0).max()), 1e-9)], 1), 6)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    return n[first], d[first]


def edge_directions(verts: np.ndarray, faces: np.ndarray, max_dirs: int = 12, angle_tol: float = math.radians(5)) -> np.ndarray:
    """Up to ``max_dirs`` unit edge directions ``(E, 3)`` of a convex hull: the longest real
    edges first (diagonals of coplanar triangles ignored), skipping directions within
    ``angle_tol`` of one already taken.  Any axis is a sound separating-axis candidate, so
    keeping a few representative edge directions only costs missed separations, never a
    false "free"."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    fidx = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, fidx = e[order], fidx[order]
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    same = np.all(e[1:] == e[:-1], axis=1)
    first = np.nonzero(same)[0]  # rows i and i+1 are the two faces of one edge
    real = np.abs(np.einsum("ij,ij->i", n[fidx[first]], n[fidx[first + 1]])) < 1 - 1e-6
    edges = e[first[real]]
    d = verts[edges[:, 1]] - verts[edges[:, 0]]
    length = np.linalg.norm(d, axis=1)
    d = d[np.argsort(-length)] / np.maximum(np.sort(length)[::-1], 1e-30)[:, None]
    chosen: list[np.ndarray] = []
    cos_tol = math.cos(angle_tol)
    for u in d:  # a few hundred edges per hull at most, once per hull
        if all(abs(float(u @ c)) < cos_tol for c in chosen):
            chosen.append(u)
            if len(chosen) == max_dirs:
                break
    return np.array(chosen).reshape(-1, 3)


@dataclass
class HullSet:
    """Convex hulls as tensors, one entry per hull (lists, no padding), in coordinates relative
    to ``origin`` (object frame = local + origin; see :func:`~graspkit.frames.local_origin`)."""

    verts: list[torch.Tensor]  # (V_h, 3)
    normals: list[torch.Tensor]  # (F_h, 3) outward unit
    offsets: list[torch.Tensor]  # (F_h,)  n·x <= d inside
    pmin: list[torch.Tensor]  # (F_h,)  min over the hull's vertices of n·v
    centres: torch.Tensor  # (H, 3) bounding-sphere centres
    radii: torch.Tensor  # (H,)
    edge_dirs: list[torch.Tensor] | None = None  # (E_h, 3) distinct unit edge directions
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) float64, object frame

    @classmethod
    def from_hulls(cls, hulls: Sequence[tuple[np.ndarray, np.ndarray]], device, origin: Any = None) -> "HullSet":
        """From ``[(verts (V, 3), faces (F, 3))]`` (object frame); ``origin`` (3,) defaults to a
        :func:`~graspkit.frames.local_origin` of all vertices.  Memory O(V + F) per hull
        (the projections of the vertices on the planes are taken in chunks)."""
        hulls = [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in hulls]
        if origin is None:
            origin = local_origin(np.concatenate([v for v, _ in hulls])) if hulls else np.zeros(3)
        origin = np.asarray(origin, np.float64).reshape(3)
        verts, normals, offsets, pmin, centres, radii, edges = [], [], [], [], [], [], []
        for v, f in hulls:
            v = v - origin
            n, d = hull_planes(v, f)
            edges.append(torch.as_tensor(edge_directions(v, f), dtype=torch.float32, device=device))
            lo, hi = v.min(0), v.max(0)
            c = 0.5 * (lo + hi)
            verts.append(torch.as_tensor(v, dtype=torch.float32, device=device))
            normals.append(torch.as_tensor(n, dtype=torch.float32, device=device))
            offsets.append(torch.as_tensor(d, dtype=torch.float32, device=device))
            pmin.append(torch.as_tensor(-_support(v, -n), dtype=torch.float32, device=device))
            centres.append(c)
            radii.append(np.linalg.norm(v - c, axis=1).max())
        return cls(
            verts, normals, offsets, pmin,
            torch.as_tensor(np.array(centres).reshape(-1, 3), dtype=torch.float32, device=device),
            torch.as_tensor(np.array(radii), dtype=torch.float32, device=device),
            edges, origin,
        )

    def __len__(self) -> int:
        return len(self.verts)

    def stacked_planes(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Planes padded to ``(H, Fmax, 3)`` and ``(H, Fmax)`` (padding repeats a real plane)."""
        fmax = max(int(n.shape[0]) for n in self.normals)
        N = torch.stack([torch.cat([n, n[:1].expand(fmax - n.shape[0], 3)]) for n in self.normals])
        D = torch.stack([torch.cat([d, d[:1].expand(fmax - d.shape[0])]) for d in self.offsets])
        return N, D


def to_local(x: Any, name: str, shape: tuple, origin: np.ndarray, device) -> torch.Tensor:
    """Points or translations ``x`` (object frame; float64 input keeps its precision) minus
    ``origin (3,)``, as float32 on ``device``."""
    wide = (isinstance(x, torch.Tensor) and x.dtype == torch.float64) or (isinstance(x, np.ndarray) and x.dtype == np.float64)
    t = as_tensor(x, name, shape, dtype=torch.float64 if wide else torch.float32, device=device)
    if not np.any(origin):
        return t.float()
    # float32 minus a nearby power-of-two grid point is exact (Sterbenz), float64 is exact enough
    return (t - torch.as_tensor(origin, dtype=t.dtype, device=t.device)).float()


def points_signed_distance(points: torch.Tensor, normals: torch.Tensor, offsets: torch.Tensor, chunk: int = 1 << 22) -> torch.Tensor:
    """Signed distance ``(..., )`` of points ``(..., 3)`` to the union of padded hull planes
    ``normals (H, F, 3)``, ``offsets (H, F)``: min over hulls of max over planes."""
    flat = points.reshape(-1, 3)
    H, F, _ = normals.shape
    W = normals.reshape(H * F, 3).T  # (3, H*F)
    out = torch.empty(flat.shape[0], dtype=flat.dtype, device=flat.device)
    step = max(1, chunk // (H * F))
    for i in range(0, flat.shape[0], step):  # chunks of points bound the memory, not a per-point loop
        s = flat[i: i + step] @ W - offsets.reshape(1, H * F)
        out[i: i + step] = s.reshape(-1, H, F).amax(dim=2).amin(dim=1)
    return out.reshape(points.shape[:-1])


# --- the checker ------------------------------------------------------------------------------

class ConvexCollisionChecker:
    """Collision queries against a mesh's CoACD convex hulls.

    ``hulls`` (list of ``(vertices, faces)``) skips the decomposition; otherwise it is computed
    with :data:`COACD_PARAMS` (override with ``coacd_params``) and cached on disk.  Hulls with
    more than ``max_hull_vertices`` vertices (given or decomposed) are reduced by
    :func:`simplify_hull`; ``max_coacd_faces`` pre-simplifies what CoACD gets (see
    :func:`decompose`).
    """

    def __init__(
        self,
        base_mesh_verts: Any,
        base_mesh_faces: Any,
        max_decomposition_hulls: int = 32,
        hulls: Sequence[tuple[Any, Any]] | None = None,
        coacd_params: dict | None = None,
        use_cache: bool = True,
        max_hull_vertices: int = HULL_MAX_VERTICES,
        max_coacd_faces: int | None = None,
    ):
        self.device = device_of(base_mesh_verts)
        v, f = validate_mesh(base_mesh_verts, base_mesh_faces, warn=False)
        self.max_decomposition_hulls = max_decomposition_hulls
        self.max_hull_vertices = max_hull_vertices
        t0 = time.perf_counter()
        if hulls is None:
            hull_list, self.from_cache = decompose(
                v.cpu().double().numpy(), f.cpu().numpy(), max_decomposition_hulls, coacd_params, use_cache,
                max_hull_vertices=max_hull_vertices, max_coacd_faces=max_coacd_faces,
            )
        else:
            if isinstance(max_hull_vertices, bool) or not isinstance(max_hull_vertices, int) or max_hull_vertices < 8:
                raise InputError(f"max_hull_vertices must be an integer >= 8, got {max_hull_vertices!r}")
            hull_list = []
            for i, (hv, hf) in enumerate(hulls):
                hv_t, hf_t = validate_mesh(hv, hf, name=f"hulls[{i}]", warn=False)
                # float64 input keeps its digits (validate_mesh rounds to float32)
                hv64 = hv.detach().cpu().double().numpy() if isinstance(hv, torch.Tensor) else np.asarray(hv, np.float64)
                hull_list.append((hv64, hf_t.cpu().numpy()))
            if not hull_list:
                raise InputError("hulls is empty: pass None to decompose the mesh, or at least one hull")
            big = [i for i, (hv, _) in enumerate(hull_list) if len(hv) > max_hull_vertices]
            if big:
                log.info("reducing %d given hulls to <= %d vertices each", len(big), max_hull_vertices)
                hull_list = [simplify_hull(hv, hf, max_hull_vertices) if i in big else (hv, hf) for i, (hv, hf) in enumerate(hull_list)]
            self.from_cache = False
        self.hulls: list[tuple[np.ndarray, np.ndarray]] = hull_list
        self.origin = local_origin(v)
        self.hull_set = HullSet.from_hulls(hull_list, self.device, origin=self.origin)
        self._normals, self._offsets = self.hull_set.stacked_planes()
        self.decomposition_time = time.perf_counter() - t0

    @property
    def planes(self) -> tuple[torch.Tensor, torch.Tensor]:
        """All hulls' face planes, ``n·x <= d`` relative to :attr:`origin`: ``(normals (H, K, 3),
        offsets (H, K))`` padded per hull (see :func:`points_signed_distance`)."""
        return self._normals, self._offsets

    def query_batch_points(self, batch_points: Any, collision_threshold: float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
        """``batch_points (B, P, 3)`` (object frame) → ``(is_collide (B, P) bool,
        signed_distance (B, P))``; negative inside a hull, colliding when below the threshold."""
        pts = to_local(batch_points, "batch_points", (None, None, 3), self.origin, self.device)
        sd = points_signed_distance(pts, self._normals, self._offsets)
        return sd < collision_threshold, sd

    def query(
        self,
        query_mesh_verts: Any,
        query_mesh_faces: Any,
        poses: Any,
        cfg: ConvexCollisionCheckerCfg | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Place the query mesh at each pose ``(B, 4, 4)`` (mesh frame → object frame) and test
        ``cfg.n_query_mesh_samples`` surface points plus its vertices against the hulls.

        Returns ``(is_colliding (B,) bool, max_penetration (B,) >= 0)``.
        """
        cfg = ConvexCollisionCheckerCfg() if cfg is None else cfg
        qv, qf = validate_mesh(query_mesh_verts, query_mesh_faces, name="query mesh", warn=False)
        P = as_tensor(poses, "poses", (None, 4, 4), device=self.device)
        t_local = to_local(
            poses[..., :3, 3] if isinstance(poses, (torch.Tensor, np.ndarray)) else P[:, :3, 3],
            "poses translation", (P.shape[0], 3), self.origin, self.device,
        )
        from .mesh import sample_surface

        rng = np.random.default_rng(0)
        pts, _ = sample_surface(qv.cpu().double().numpy(), qf.cpu().numpy(), cfg.n_query_mesh_samples, rng)
        pts = np.concatenate([pts, qv.cpu().double().numpy()])
        local = torch.as_tensor(pts, dtype=torch.float32, device=self.device)
        placed = local @ P[:, :3, :3].transpose(1, 2) + t_local[:, None]
        sd = points_signed_distance(placed, self._normals, self._offsets)
        hit = sd < cfg.collision_threshold
        pen = (-sd).clamp_min(0).amax(dim=1)
        colliding = hit.any(dim=1)
        if cfg.debug:
            log.debug("convex query: %d poses x %d points, %d colliding", P.shape[0], local.shape[0], int(colliding.sum()))
        return colliding, pen
