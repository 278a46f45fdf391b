"""Convex decomposition (CoACD, cached) and point/mesh queries against the convex hulls.

A hull is stored as its vertices and its face planes ``n·x <= d`` (outward unit ``n``).
The signed distance of a point to a hull is ``max_f (n_f·x - d_f)``: exact inside (negative,
the depth to the nearest face), a lower bound of the true distance outside.  The union of
hulls takes the minimum over hulls.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import torch

from .arrays import as_tensor, device_of
from .cache import cache_key, cached_npz
from .config import check_int, check_positive, configclass
from .errors import DecompositionError, InputError
from .mesh import mesh_hash, validate_mesh

log = logging.getLogger(__name__)

__all__ = [
    "COACD_PARAMS",
    "HULL_CACHE_VERSION",
    "ConvexCollisionCheckerCfg",
    "ConvexCollisionChecker",
    "HullSet",
    "decompose",
    "hull_planes",
    "points_signed_distance",
]

HULL_CACHE_VERSION = 1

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

def convex_components(vertices: np.ndarray, faces: np.ndarray, tol: float = 0.02) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Split a mesh into connected components and find those that are already convex.

    Returns ``(hull vertex arrays of the convex closed components, face arrays of the others)``.
    Meshes that are unions of convex pieces (pybullet's VHACD duck, teddy, random blobs) are
    their own best decomposition: their pieces are used as hulls as they are.
    """
    import trimesh

    from .sampling import orient_components

    oriented, labels = orient_components(vertices, faces)
    convex, rest = [], []
    for g in range(int(labels.max()) + 1):
        fid = np.nonzero(labels == g)[0]
        comp = trimesh.Trimesh(vertices, oriented[fid], process=True)  # merges repeated vertices
        try:
            hull = comp.convex_hull
            ok = comp.is_watertight and hull.volume > 0 and abs(comp.volume - hull.volume) <= tol * hull.volume
        except Exception:
            ok = False
        if ok:
            convex.append(np.asarray(hull.vertices, np.float64))
        else:
            rest.append(oriented[fid])
    return convex, rest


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


def decompose(
    vertices: np.ndarray,
    faces: np.ndarray,
    max_hulls: int,
    params: dict | None = None,
    use_cache: bool = True,
) -> tuple[list[tuple[np.ndarray, np.ndarray]], bool]:
    """Convex hulls of a mesh, cached on disk: ``([(verts (V,3) f64, faces (F,3) i64)], cached)``.

    Components that are already convex are kept as they are; CoACD (:data:`COACD_PARAMS`,
    updated by ``params``) decomposes the other components into the remaining hulls.  When
    the convex components alone use up ``max_hulls``, CoACD decomposes the whole mesh (with
    its manifold preprocessing) into at most ``max_hulls``.
    """
    if isinstance(max_hulls, bool) or not isinstance(max_hulls, int) or max_hulls < 1:
        raise InputError(f"max_decomposition_hulls must be an integer >= 1, got {max_hulls!r}")
    p = dict(COACD_PARAMS)
    p.update(params or {})
    p["max_convex_hull"] = int(max_hulls)
    key = cache_key(mesh_hash(vertices, faces), p, HULL_CACHE_VERSION)

    def compute() -> dict[str, np.ndarray]:
        t0 = time.perf_counter()
        v = np.asarray(vertices, np.float64)
        f = np.asarray(faces, np.int64)
        convex, rest = convex_components(v, f)
        parts = [_hull_of(c) for c in convex]
        # CoACD cuts only what is not convex already: overlapping convex pieces given to it
        # make its cutter blow up (pybullet's teddy: > 20 GB), and they are hulls as they are.
        budget = max_hulls - len(parts)
        if rest and budget >= 1:
            parts += _run_coacd(v, np.concatenate(rest), dict(p, max_convex_hull=budget))
        elif rest:
            parts = _run_coacd(v, f, dict(p, preprocess_mode="on"))
        if not parts:
            raise DecompositionError("CoACD returned no usable hull; is the mesh degenerate or too thin?")
        log.info("convex decomposition: %d hulls (%d convex components) in %.2f s", len(parts), len(convex), time.perf_counter() - t0)
        return {
            "verts": np.concatenate([hv for hv, _ in parts]),
            "faces": np.concatenate([hf for _, hf in parts]),
            "nv": np.array([len(hv) for hv, _ in parts], np.int64),
            "nf": np.array([len(hf) for _, hf in parts], np.int64),
        }

    def check(d: dict) -> bool:
        return {"verts", "faces", "nv", "nf"} <= set(d) and d["nv"].sum() == len(d["verts"]) and d["nf"].sum() == len(d["faces"])

    data, cached = cached_npz("hulls", key, compute, check, use_cache=use_cache)
    vs = np.split(data["verts"], np.cumsum(data["nv"])[:-1])
    fs = np.split(data["faces"], np.cumsum(data["nf"])[:-1])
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
    """Convex hulls as tensors, one entry per hull (lists, no padding)."""

    verts: list[torch.Tensor]  # (V_h, 3)
    normals: list[torch.Tensor]  # (F_h, 3) outward unit
    offsets: list[torch.Tensor]  # (F_h,)  n·x <= d inside
    pmin: list[torch.Tensor]  # (F_h,)  min over the hull's vertices of n·v
    centres: torch.Tensor  # (H, 3) bounding-sphere centres
    radii: torch.Tensor  # (H,)
    edge_dirs: list[torch.Tensor] | None = None  # (E_h, 3) distinct unit edge directions

    @classmethod
    def from_hulls(cls, hulls: Sequence[tuple[np.ndarray, np.ndarray]], device) -> "HullSet":
        verts, normals, offsets, pmin, centres, radii, edges = [], [], [], [], [], [], []
        for v, f in hulls:
            v = np.asarray(v, np.float64)
            n, d = hull_planes(v, np.asarray(f, np.int64))
            edges.append(torch.as_tensor(edge_directions(v, np.asarray(f, np.int64)), dtype=torch.float32, device=device))
            lo, hi = v.min(0), v.max(0)
            c = 0.5 * (lo + hi)
            verts.append(torch.as_tensor(v, dtype=torch.float32, device=device))
            normals.append(torch.as_tensor(n, dtype=torch.float32, device=device))
            offsets.append(torch.as_tensor(d, dtype=torch.float32, device=device))
            pmin.append(torch.as_tensor((v @ n.T).min(0), dtype=torch.float32, device=device))
            centres.append(c)
            radii.append(np.linalg.norm(v - c, axis=1).max())
        return cls(
            verts, normals, offsets, pmin,
            torch.as_tensor(np.array(centres), dtype=torch.float32, device=device),
            torch.as_tensor(np.array(radii), dtype=torch.float32, device=device),
            edges,
        )

    def __len__(self) -> int:
        return len(self.verts)

    def stacked_planes(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Planes padded to ``(H, Fmax, 3)`` and ``(H, Fmax)`` (padding repeats a real plane)."""
        fmax = max(int(n.shape[0]) for n in self.normals)
        N = torch.stack([torch.cat([n, n[:1].expand(fmax - n.shape[0], 3)]) for n in self.normals])
        D = torch.stack([torch.cat([d, d[:1].expand(fmax - d.shape[0])]) for d in self.offsets])
        return N, D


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
    with :data:`COACD_PARAMS` (override with ``coacd_params``) and cached on disk.
    """

    def __init__(
        self,
        base_mesh_verts: Any,
        base_mesh_faces: Any,
        max_decomposition_hulls: int = 32,
        hulls: Sequence[tuple[Any, Any]] | None = None,
        coacd_params: dict | None = None,
        use_cache: bool = True,
    ):
        self.device = device_of(base_mesh_verts)
        v, f = validate_mesh(base_mesh_verts, base_mesh_faces, warn=False)
        self.max_decomposition_hulls = max_decomposition_hulls
        t0 = time.perf_counter()
        if hulls is None:
            hull_list, self.from_cache = decompose(
                v.cpu().double().numpy(), f.cpu().numpy(), max_decomposition_hulls, coacd_params, use_cache
            )
        else:
            hull_list = []
            for i, (hv, hf) in enumerate(hulls):
                hv_t, hf_t = validate_mesh(hv, hf, name=f"hulls[{i}]", warn=False)
                hull_list.append((hv_t.cpu().double().numpy(), hf_t.cpu().numpy()))
            if not hull_list:
                raise InputError("hulls is empty: pass None to decompose the mesh, or at least one hull")
            self.from_cache = False
        self.hulls: list[tuple[np.ndarray, np.ndarray]] = hull_list
        self.hull_set = HullSet.from_hulls(hull_list, self.device)
        self._normals, self._offsets = self.hull_set.stacked_planes()
        self.decomposition_time = time.perf_counter() - t0

    def query_batch_points(self, batch_points: Any, collision_threshold: float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
        """``batch_points (B, P, 3)`` (object frame) → ``(is_collide (B, P) bool,
        signed_distance (B, P))``; negative inside a hull, colliding when below the threshold."""
        pts = as_tensor(batch_points, "batch_points", (None, None, 3), device=self.device)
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
        from .sampling import sample_surface

        rng = np.random.default_rng(0)
        pts, _ = sample_surface(qv.cpu().double().numpy(), qf.cpu().numpy(), cfg.n_query_mesh_samples, rng)
        pts = np.concatenate([pts, qv.cpu().double().numpy()])
        local = torch.as_tensor(pts, dtype=torch.float32, device=self.device)
        world = local @ P[:, :3, :3].transpose(1, 2) + P[:, None, :3, 3]
        hit, sd = self.query_batch_points(world, cfg.collision_threshold)
        pen = (-sd).clamp_min(0).amax(dim=1)
        colliding = hit.any(dim=1)
        if cfg.debug:
            log.debug("convex query: %d poses x %d points, %d colliding", P.shape[0], local.shape[0], int(colliding.sum()))
        return colliding, pen
