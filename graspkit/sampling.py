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

Rays are cast in coordinates relative to a :func:`~graspkit.frames.local_origin` of the
mesh (float32 in open3d loses ~0.1 mm at 1 km from the origin); :class:`SamplingStats` counts
how many rays survive each step, so "no pairs" can be explained.
"""
from __future__ import annotations

import logging
import math
from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np
import torch

from .arrays import as_tensor, device_of
from .config import check_angle, check_int, check_positive, configclass
from .errors import ConfigError, InputError
from .frames import local_origin
from .mesh import orient_components, sample_surface, validate_mesh

log = logging.getLogger(__name__)

#: An exit and an entry of one ray closer than ``2 * TIE_TOL`` times the bounding-box diagonal are taken
#: as simultaneous (entry first): a face shared by two touching pieces, or a slit a few
#: micrometres wide between them, is inside the body, not outer surface.
TIE_TOL = 1e-4

__all__ = [
    "AntipodalSamplerCfg",
    "AntipodalSampler",
    "SamplingStats",
    "perturb_in_cone",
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


@dataclass(frozen=True)
class SamplingStats:
    """How many rays of one :func:`antipodal_pairs` call survive each step."""

    n_rays: int = 0
    n_outer: int = 0
    """rays whose sampled point is on the outer surface (entering the body from outside)"""
    n_exit: int = 0
    """of those, rays that leave the body again (an opposing surface exists)"""
    n_too_wide: int = 0
    """exits at >= max_length"""
    n_too_narrow: int = 0
    """exits at <= min_length"""
    n_pairs: int = 0
    """kept: length in range and inside both friction cones"""

    @property
    def n_out_of_cone(self) -> int:
        return self.n_exit - self.n_too_wide - self.n_too_narrow - self.n_pairs

    def to_array(self) -> np.ndarray:
        return np.array(astuple(self), np.int64)

    @classmethod
    def from_array(cls, a: np.ndarray) -> "SamplingStats":
        return cls(*(int(x) for x in np.asarray(a).reshape(-1)[: len(fields(cls))]))

    def explain(self, cfg: "AntipodalSamplerCfg") -> str:
        """Why these rays gave no (or few) pairs, in words, with the counts."""
        if self.n_rays == 0:
            return "no ray was cast"
        if self.n_outer == 0:
            return (f"none of the {self.n_rays} sampled points is on the outer surface (each lies inside another "
                    "piece of the mesh); is the mesh inside out or made of nested shells?")
        if self.n_exit == 0:
            return (f"no ray that enters the mesh leaves it again ({self.n_outer} of {self.n_rays} rays entered): "
                    "the mesh has no opposing surfaces and encloses no volume (a single triangle or an open "
                    "sheet); antipodal pairs need a closed surface or two facing surfaces")
        counts = (f"of {self.n_exit} rays that cross the body, {self.n_too_wide} are wider than max_length="
                  f"{cfg.max_length:.3g} m, {self.n_too_narrow} narrower than min_length={cfg.min_length:.3g} m and "
                  f"{self.n_out_of_cone} leave it outside the friction cone max_angle={cfg.max_angle:.3g} rad")
        worst = max((self.n_too_wide, "is the object wider than the gripper opens, or in millimetres (--scale 0.001, load_mesh(..., scale=0.001))?"),
                    (self.n_too_narrow, "is the object thinner than min_length?"),
                    (self.n_out_of_cone, "the opposing surfaces are not parallel enough; a larger max_angle accepts them"))
        return f"{counts}; {worst[1]}"


# --- pure functions ---------------------------------------------------------------------------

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
    origin: np.ndarray | None = None,
    return_stats: bool = False,
) -> np.ndarray | tuple[np.ndarray, SamplingStats]:
    """Antipodal pairs ``(N, 2, 3)`` float32: ``[:, 0]`` the far-side hit point, ``[:, 1]`` the
    sampled surface point (see module doc).  ``face_ids`` restricts where rays start;
    rays are always cast against the whole mesh.  The pairs are in the mesh's frame, or
    relative to ``origin (3,)`` when given (computed in float64, rounded once).  With
    ``return_stats`` returns ``(pairs, SamplingStats)``.
    """
    import open3d as o3d

    rng = rng if rng is not None else np.random.default_rng(cfg.seed)
    v_in = np.asarray(vertices, np.float64)
    o_cast = local_origin(v_in)  # rays are cast relative to this point (exact: a power-of-two grid)
    out_shift = o_cast - (np.zeros(3) if origin is None else np.asarray(origin, np.float64).reshape(3))
    v = v_in - o_cast
    faces, labels = orient_components(v, np.asarray(faces, np.int64))
    tri = v[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fnorm = np.linalg.norm(fn, axis=1)
    fn = fn / np.maximum(fnorm, 1e-30)[:, None]

    pts, fid = sample_surface(v, faces, cfg.n_sample, rng, face_ids)
    d = perturb_in_cone(-fn[fid], cfg.max_angle, rng)

    def result(pairs: np.ndarray, **counts: int):
        if not return_stats:
            return pairs
        return pairs, SamplingStats(n_rays=cfg.n_sample, n_pairs=pairs.shape[0], **counts)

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
    origin_rays = pts - d * reach
    rays = np.concatenate([origin_rays, d], axis=1).astype(np.float32)
    ans = scene.list_intersections(o3d.core.Tensor(rays))
    ray = ans["ray_ids"].numpy().astype(np.int64)
    t = ans["t_hit"].numpy().astype(np.float64)
    gid = ans["geometry_ids"].numpy().astype(np.int64)
    pid = ans["primitive_ids"].numpy().astype(np.int64)
    if ray.size == 0:
        return result(np.zeros((0, 2, 3), np.float32))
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
    n_outer = int(ok.sum())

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
    wide, narrow = width >= cfg.max_length, width <= cfg.min_length
    good = ~wide & ~narrow & (cos_exit >= math.cos(cfg.max_angle))
    rid, e = rid[good], e[good]
    q = origin_rays[rid] + d[rid] * t[e][:, None]
    p = pts[rid]
    log.debug(
        "antipodal sampling: %d rays, %d outer contacts, %d pairs", cfg.n_sample, int(has_own.sum()), rid.size
    )
    pairs = (np.stack([q, p], axis=1) + out_shift).astype(np.float32)
    return result(pairs, n_outer=n_outer, n_exit=int(width.size), n_too_wide=int(wide.sum()), n_too_narrow=int(narrow.sum()))


# --- the class --------------------------------------------------------------------------------

class AntipodalSampler:
    """Samples antipodal contact pairs on a mesh (see :func:`antipodal_pairs`)."""

    def __init__(self, cfg: AntipodalSamplerCfg | None = None):
        cfg = AntipodalSamplerCfg() if cfg is None else cfg
        if not isinstance(cfg, AntipodalSamplerCfg):
            raise TypeError(f"cfg must be an AntipodalSamplerCfg, got {type(cfg).__name__}")
        self.cfg = cfg
        self.last_stats: SamplingStats | None = None

    def sample(self, vertices: Any, faces: Any, face_indices: Any = None) -> torch.Tensor:
        """Pairs ``(N, 2, 3)`` float32 on the vertices' device: ``[:, 0]`` hit point on the far
        side, ``[:, 1]`` the sampled surface point.  ``face_indices`` (optional, (K,) int)
        restricts the sampled points to those faces.  ``last_stats`` then holds the
        :class:`SamplingStats` of the call.
        """
        pairs, self.last_stats = self.sample_local(vertices, faces, face_indices)
        return pairs

    def sample_local(
        self, vertices: Any, faces: Any, face_indices: Any = None, origin: np.ndarray | None = None
    ) -> tuple[torch.Tensor, SamplingStats]:
        """Like :meth:`sample`, with the pairs relative to ``origin (3,)`` (float64; default
        the mesh frame), and the :class:`SamplingStats`."""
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
        pairs, stats = antipodal_pairs(v.cpu().double().numpy(), f.cpu().numpy(), self.cfg, face_ids=fids, origin=origin, return_stats=True)
        return torch.from_numpy(pairs).to(device), stats
