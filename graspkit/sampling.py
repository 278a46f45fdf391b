"""Antipodal contact pairs by ray casting (open3d ``RaycastingScene``).

For each sampled surface point ``p`` (area-weighted, outward normal ``n``) a ray is cast
inward along ``-n`` perturbed uniformly (in solid angle) within a cone of half-angle
``max_angle``.  The ray is cast from outside the mesh's bounding box so that every crossing
before and after ``p`` is known; each crossing enters (+1) or leaves (-1) one closed piece of
the mesh, so the running sum is the number of pieces the ray is inside.  This handles meshes
that are unions of overlapping pieces (faces inside the body) and open meshes:

* ``p`` is an outer-surface contact only when the depth just before it is 0;
* the antipodal point ``q`` is the first crossing after ``p`` where the depth returns to 0,
  i.e. where the ray really leaves the body, so the segment ``p→q`` never leaves it;
* the pair is kept when ``min_length < |q - p| < max_length`` and the axis lies within
  ``max_angle`` of both surface normals (inside both friction cones).
"""
from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import torch

from .arrays import as_tensor, device_of
from .config import check_angle, check_int, check_positive, configclass
from .errors import ConfigError, InputError
from .mesh import validate_mesh

log = logging.getLogger(__name__)

#: An exit and an entry of one ray closer than ``2 * TIE_TOL`` times the bounding-box diagonal are taken
#: as simultaneous (entry first): a face shared by two touching pieces, or a slit a few
#: micrometres wide between them, is inside the body, not outer surface.
TIE_TOL = 1e-4

__all__ = [
    "AntipodalSamplerCfg",
    "AntipodalSampler",
    "sample_surface",
    "perturb_in_cone",
    "orient_components",
    "antipodal_pairs",
]


@configclass
class AntipodalSamplerCfg:
    """Settings of :class:`AntipodalSampler` (lengths in metres, angles in radians)."""

    n_sample: int = 20000
    """Number of surface points (rays) sampled."""
    max_angle: float = math.pi / 12
    """Half-angle of the ray perturbation cone and of the friction cone at both contacts."""
    max_length: float = 0.1
    """Pairs wider than this (usually the gripper's max opening) are dropped."""
    min_length: float = 0.001
    """Pairs narrower than this are dropped."""
    seed: int | None = 0
    """Seed of the sampler's random generator (None: a fresh random stream each call)."""

    def __post_init__(self):
        check_int(self, "n_sample", minimum=1)
        check_angle(self, "max_angle")
        check_positive(self, "max_length")
        check_positive(self, "min_length", allow_zero=True)
        if self.min_length >= self.max_length:
            raise ConfigError(
                f"AntipodalSamplerCfg: min_length ({self.min_length}) must be < max_length ({self.max_length})"
            )
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)):
            raise ConfigError(f"AntipodalSamplerCfg.seed must be an int or None, got {self.seed!r}")


# --- pure functions ---------------------------------------------------------------------------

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


def perturb_in_cone(axis: np.ndarray, max_angle: float, rng: np.random.Generator) -> np.ndarray:
    """Unit vectors uniform (in solid angle) within ``max_angle`` of each unit ``axis`` (n, 3)."""
    n = axis.shape[0]
    cos_t = 1.0 - rng.random(n) * (1.0 - math.cos(max_angle))
    sin_t = np.sqrt(np.clip(1.0 - cos_t**2, 0.0, None))
    phi = rng.random(n) * 2.0 * math.pi
    helper = np.where(np.abs(axis[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(axis, u)
    d = cos_t[:, None] * axis + sin_t[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def antipodal_pairs(
    vertices: np.ndarray,
    faces: np.ndarray,
    cfg: AntipodalSamplerCfg,
    face_ids: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Antipodal pairs ``(N, 2, 3)`` float32: ``[:, 0]`` the far-side hit point, ``[:, 1]`` the
    sampled surface point (see module doc).  ``face_ids`` restricts where rays start;
    rays are always cast against the whole mesh.
    """
    import open3d as o3d

    rng = rng if rng is not None else np.random.default_rng(cfg.seed)
    v = np.asarray(vertices, np.float64)
    faces, labels = orient_components(v, np.asarray(faces, np.int64))
    tri = v[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fnorm = np.linalg.norm(fn, axis=1)
    fn = fn / np.maximum(fnorm, 1e-30)[:, None]

    pts, fid = sample_surface(v, faces, cfg.n_sample, rng, face_ids)
    d = perturb_in_cone(-fn[fid], cfg.max_angle, rng)

    # one geometry per connected component: crossings are de-duplicated per piece only
    scene = o3d.t.geometry.RaycastingScene()
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(labels.max() + 2))
    geom_faces = []
    for g in range(labels.max() + 1):
        ids = order[bounds[g]: bounds[g + 1]]
        geom_faces.append(ids)
        scene.add_triangles(
            o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(faces[ids].astype(np.uint32))
        )
    lo, hi = v.min(0), v.max(0)
    reach = float(np.linalg.norm(hi - lo)) * 1.05 + 1e-3
    origin = pts - d * reach
    rays = np.concatenate([origin, d], axis=1).astype(np.float32)
    ans = scene.list_intersections(o3d.core.Tensor(rays))
    ray = ans["ray_ids"].numpy().astype(np.int64)
    t = ans["t_hit"].numpy().astype(np.float64)
    gid = ans["geometry_ids"].numpy().astype(np.int64)
    pid = ans["primitive_ids"].numpy().astype(np.int64)
    if ray.size == 0:
        return np.zeros((0, 2, 3), np.float32)
    offsets = np.concatenate([[0], np.cumsum([len(g) for g in geom_faces])])
    all_ids = np.concatenate(geom_faces)
    face = all_ids[offsets[gid] + pid]
    sign = np.where(np.einsum("ij,ij->i", d[ray], fn[face]) < 0, 1, -1)

    # crossings at (nearly) the same distance: entries before exits, so that a face shared by
    # two touching pieces (leave one, enter the next) never reads as depth 0 (see TIE_TOL)
    tie = TIE_TOL * reach + 1e-7
    o = np.lexsort((t - sign * tie, ray))
    ray, t, gid, face, sign = ray[o], t[o], gid[o], face[o], sign[o]
    tol = 1e-6 * reach + 1e-7
    dup = np.zeros(ray.size, bool)
    dup[1:] = (ray[1:] == ray[:-1]) & (gid[1:] == gid[:-1]) & (sign[1:] == sign[:-1]) & (t[1:] - t[:-1] < tol)
    keep = ~dup
    ray, t, face, sign = ray[keep], t[keep], face[keep], sign[keep]

    csum = np.cumsum(sign)
    first = np.searchsorted(ray, np.arange(cfg.n_sample))
    base = np.concatenate([[0], csum])[first]  # depth offset at each ray's start
    depth_after = csum - base[ray]
    depth_before = depth_after - sign

    # the crossing at the sampled point itself: t ≈ reach (first such crossing per ray)
    own_tol = 1e-5 * reach + 1e-6
    own_mask = np.abs(t - reach) < own_tol
    idx = np.arange(ray.size)
    own_idx = np.full(cfg.n_sample, -1, np.int64)
    cand = idx[own_mask]
    uniq, pos = np.unique(ray[cand], return_index=True)
    own_idx[uniq] = cand[pos]
    has_own = own_idx >= 0
    ok = np.zeros(cfg.n_sample, bool)
    ok[has_own] = (depth_before[own_idx[has_own]] == 0) & (sign[own_idx[has_own]] == 1)

    after = (idx > own_idx[ray]) & ok[ray] & (depth_after == 0)
    ex = idx[after]
    uniq, pos = np.unique(ray[ex], return_index=True)
    exit_idx = np.full(cfg.n_sample, -1, np.int64)
    exit_idx[uniq] = ex[pos]
    ok &= exit_idx >= 0
    rid = np.nonzero(ok)[0]
    e = exit_idx[rid]
    width = t[e] - reach
    cos_exit = np.einsum("ij,ij->i", d[rid], fn[face[e]])
    good = (width > cfg.min_length) & (width < cfg.max_length) & (cos_exit >= math.cos(cfg.max_angle))
    rid, e = rid[good], e[good]
    q = origin[rid] + d[rid] * t[e][:, None]
    p = pts[rid]
    log.debug(
        "antipodal sampling: %d rays, %d outer contacts, %d pairs", cfg.n_sample, int(has_own.sum()), rid.size
    )
    return np.stack([q, p], axis=1).astype(np.float32)


# --- the class --------------------------------------------------------------------------------

class AntipodalSampler:
    """Samples antipodal contact pairs on a mesh (see :func:`antipodal_pairs`)."""

    def __init__(self, cfg: AntipodalSamplerCfg | None = None):
        cfg = AntipodalSamplerCfg() if cfg is None else cfg
        if not isinstance(cfg, AntipodalSamplerCfg):
            raise TypeError(f"cfg must be an AntipodalSamplerCfg, got {type(cfg).__name__}")
        self.cfg = cfg

    def sample(self, vertices: Any, faces: Any, face_indices: Any = None) -> torch.Tensor:
        """Pairs ``(N, 2, 3)`` float32 on the vertices' device: ``[:, 0]`` hit point on the far
        side, ``[:, 1]`` the sampled surface point.  ``face_indices`` (optional, (K,) int)
        restricts the sampled points to those faces.
        """
        device = device_of(vertices)
        v, f = validate_mesh(vertices, faces, warn=False)
        fids = None
        if face_indices is not None:
            fi = as_tensor(face_indices, "face_indices", (None,), dtype=torch.int64)
            if fi.numel() == 0:
                raise InputError("face_indices is empty: select at least one face")
            if int(fi.min()) < 0 or int(fi.max()) >= f.shape[0]:
                raise InputError(f"face_indices out of range [0, {f.shape[0] - 1}]")
            fids = fi.cpu().numpy()
        pairs = antipodal_pairs(v.cpu().numpy(), f.cpu().numpy(), self.cfg, face_ids=fids)
        return torch.from_numpy(pairs).to(device)
