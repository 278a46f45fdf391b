"""``GraspGenerator``: mesh in, ranked collision-free parallel-jaw grasp poses out.

Holds the configuration and the caches (antipodal pairs on disk and in memory, the convex
hulls through :class:`GripperCollisionChecker`) and calls the pure steps:
sampling → frames → collision → ranking.

All of it runs in the object frame, relative to a local origin near the mesh
(:func:`~graspkit.frames.local_origin`; float32 keeps ~0.06 mm at 1 km, and differences of
such positions much less), and the finished poses are moved to the world in float64, so an
object 1 km away (mesh or pose) gets the same grasps as at the origin.
"""
from __future__ import annotations

import hashlib
import logging
import math
import time
from typing import Any

import numpy as np
import torch

from .arrays import as_direction, as_tensor, check_rigid, device_of
from .cache import CacheContentError, cache_key, cache_path, cached_npz, load_npz, require_array, save_npz
from .collision import GripperCollisionCfg, GripperCollisionChecker
from .config import check_angle, check_int, check_positive, configclass
from .errors import ConfigError, InputError, StateError
from .frames import deviated_directions, grasp_frames, local_origin, poses_to_world
from .mesh import largest_connected_faces, mesh_hash, region_faces, validate_mesh
from .ranking import fast_nms, grasp_cost
from .sampling import AntipodalSampler, AntipodalSamplerCfg, SamplingStats

log = logging.getLogger(__name__)

__all__ = ["GraspGeneratorCfg", "GraspGenerator", "PAIRS_CACHE_VERSION"]

PAIRS_CACHE_VERSION = 2  # 2: pairs relative to a local origin, with sampling stats; validated on load
ANNOTATION_CACHE_VERSION = 1
OBJECT_PARTS = ("center", "top", "bottom")


@configclass
class GraspGeneratorCfg:
    """Settings of :class:`GraspGenerator` (metres, radians)."""

    viser_port: int = 15531
    """Port of the annotation page (``annotate()``)."""
    use_largest_connected_component: bool = False
    """Reduce a selected region to its largest connected component before sampling."""
    antipodal_sampler_cfg: AntipodalSamplerCfg = AntipodalSamplerCfg()
    max_deviation_angle: float = math.pi / 12
    """Pairs are used when their axis is within this of perpendicular to the approach; the
    grasp's z stays within this of the requested approach."""
    n_deviated_approach_directions: int = 4
    """Extra approach directions, tilted by ``max_deviation_angle / 2`` around the requested one."""
    n_top_grasps: int = 50
    """At most this many poses from ``get_valid_grasp_poses``."""
    is_filter_ground_collision: bool = True
    """Drop poses whose gripper boxes reach below the object's lowest point."""
    angle_cost_weight: float = 0.2
    width_cost_weight: float = 0.2
    distance_cost_weight: float = 0.6
    """Seed cost: deviation from the approach, opening, distance of the grasp centre to the
    centroid (or to the top/bottom, see ``object_part``)."""
    collision_threshold: float = 0.0
    """Clearance (m) the gripper boxes must keep from the object's hulls."""
    nms_distance: float = 0.01
    """Two grasps closer than this (centres) and ``nms_angle`` (rotation) are duplicates."""
    nms_angle: float = math.pi / 12
    viser_host: str = "127.0.0.1"
    """Interface of the annotation server; widen explicitly (e.g. 0.0.0.0) if you must."""

    def __post_init__(self):
        if isinstance(self.viser_port, bool) or not isinstance(self.viser_port, int) or not 0 < self.viser_port < 65536:
            raise ConfigError(f"GraspGeneratorCfg.viser_port must be an int in 1..65535, got {self.viser_port!r}")
        if not isinstance(self.antipodal_sampler_cfg, AntipodalSamplerCfg):
            raise ConfigError("GraspGeneratorCfg.antipodal_sampler_cfg must be an AntipodalSamplerCfg")
        check_angle(self, "max_deviation_angle", "nms_angle")
        check_int(self, "n_deviated_approach_directions", minimum=0)
        check_int(self, "n_top_grasps", minimum=1)
        check_positive(self, "angle_cost_weight", "width_cost_weight", "distance_cost_weight", allow_zero=True)
        check_positive(self, "nms_distance", allow_zero=True)
        if self.angle_cost_weight + self.width_cost_weight + self.distance_cost_weight <= 0:
            raise ConfigError("GraspGeneratorCfg: at least one cost weight must be > 0")


class GraspGenerator:
    """Antipodal grasp generator for a parallel-jaw gripper (API of EmbodiChain's ``pg_grasp``).

    ``vertices (V, 3)`` and ``triangles (F, 3)`` are the object mesh in its own frame (torch or
    numpy).  ``hulls`` (list of ``(vertices, faces)``) skips the convex decomposition;
    ``use_cache=False`` keeps everything in memory.
    """

    def __init__(
        self,
        vertices: Any,
        triangles: Any,
        cfg: GraspGeneratorCfg | None = None,
        gripper_collision_cfg: GripperCollisionCfg | None = None,
        hulls: Any = None,
        use_cache: bool = True,
    ):
        self.cfg = GraspGeneratorCfg() if cfg is None else cfg
        self.gripper_collision_cfg = GripperCollisionCfg() if gripper_collision_cfg is None else gripper_collision_cfg
        if not isinstance(self.cfg, GraspGeneratorCfg):
            raise TypeError(f"cfg must be a GraspGeneratorCfg, got {type(self.cfg).__name__}")
        if not isinstance(self.gripper_collision_cfg, GripperCollisionCfg):
            raise TypeError(f"gripper_collision_cfg must be a GripperCollisionCfg, got {type(self.gripper_collision_cfg).__name__}")
        self.device = device_of(vertices)
        self.vertices, self.triangles = validate_mesh(vertices, triangles, warn=False)  # load_mesh warned
        self.vertices = self.vertices.to(self.device)
        self.triangles = self.triangles.to(self.device)
        self.use_cache = use_cache
        self._hulls = hulls
        self._checker: GripperCollisionChecker | None = None
        self._pairs: torch.Tensor | None = None
        self._mesh_hash = mesh_hash(self.vertices, self.triangles)
        self._origin = local_origin(self.vertices)  # (3,) float64: where the object-frame work is centred
        self._local_memo: list[tuple[torch.Tensor, torch.Tensor]] = []  # (object-frame pairs, local pairs)
        v = self.vertices.double()
        tri = v[self.triangles]
        area = 0.5 * torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).norm(dim=1)
        self._centroid64 = (tri.mean(dim=1) * area[:, None]).sum(0) / area.sum()
        self.centroid = self._centroid64.float()
        self.radius = float((v - self._centroid64).norm(dim=1).max())
        self.last_stats: SamplingStats | None = None
        self.timings: dict[str, float] = {}
        self.last_from_cache = False
        self.last_from_annotation = False
        self.last_annotation = None

    # --- pairs ----------------------------------------------------------------------------

    @property
    def antipodal_pairs(self) -> torch.Tensor | None:
        """The pairs of the last ``generate()``/``annotate()`` (object frame), or None."""
        return self._pairs

    def pairs_cache_key(self, face_ids: np.ndarray | None) -> str:
        params = {
            "sampler": self.cfg.antipodal_sampler_cfg.to_dict(),
            "faces": None if face_ids is None else hashlib.sha256(np.ascontiguousarray(face_ids, np.int64).tobytes()).hexdigest(),
            "largest_cc": bool(self.cfg.use_largest_connected_component) if face_ids is not None else False,
        }
        return cache_key(self._mesh_hash, params, PAIRS_CACHE_VERSION)

    def generate(self, vertex_indices: Any = None, face_indices: Any = None, use_annotation: bool = False) -> torch.Tensor:
        """Sample antipodal pairs ``(N, 2, 3)`` on the whole mesh or on a region (given by
        ``vertex_indices`` or ``face_indices``, not both); cached on disk by mesh, settings and
        region.

        ``use_annotation=True`` (off by default: results never depend on hidden state) makes a
        whole-mesh call return the pairs confirmed with :meth:`annotate` (``graspkit
        annotate``) for the same mesh and sampler settings, when there are any, and say so
        (``last_from_annotation`` is then True; logged at info level); :meth:`clear_annotation`
        deletes them.

        With ``seed=None`` (a fresh random stream each call) the pairs are neither read from
        nor written to the cache.  A cache file is validated (shapes, dtypes, finite, within
        the mesh's bounds, sampling counts) and recomputed with a warning when it fails.
        ``last_stats`` holds the :class:`~graspkit.sampling.SamplingStats`; when no pair is
        found the warning says why (no opposing surface, too wide, too narrow, friction cone)."""
        if vertex_indices is not None and face_indices is not None:
            raise ValueError("generate(): give vertex_indices or face_indices, not both")
        self.last_from_annotation = False
        if vertex_indices is None and face_indices is None and use_annotation and self.use_cache:
            annotated = self.load_annotation()
            if annotated is not None:
                self._pairs = torch.from_numpy(annotated["pairs"]).to(self.device)
                self.last_from_cache = self.last_from_annotation = True
                self.last_stats = None
                log.info(
                    "generate(use_annotation=True): using %d annotated antipodal pairs (%d selected faces) "
                    "from %s, confirmed with annotate() for this mesh and sampler settings",
                    self._pairs.shape[0], annotated["face_ids"].size, self.annotation_cache_path(),
                )
                return self._pairs
            log.info("generate(use_annotation=True): no annotation for this mesh and sampler settings; "
                     "sampling the whole mesh")
        pairs, cached, stats = self.sample_pairs(vertex_indices, face_indices)
        self.last_from_cache = cached
        self._pairs = pairs
        self.last_stats = stats
        if self._pairs.shape[0] == 0:
            log.warning("no antipodal pairs found: %s", self.last_stats.explain(self.cfg.antipodal_sampler_cfg))
        log.info("%d antipodal pairs (%s)", self._pairs.shape[0], "cache" if cached else "sampled")
        return self._pairs

    def sample_pairs(self, vertex_indices: Any = None, face_indices: Any = None):
        """The antipodal pairs ``(N, 2, 3)`` of the whole mesh or of a region, from the cache or
        sampled, without changing this generator's current pairs; returns ``(pairs, cached,
        stats)``.  :meth:`generate` is this plus remembering the result."""
        if vertex_indices is not None and face_indices is not None:
            raise ValueError("give vertex_indices or face_indices, not both")
        face_ids = None
        nv, nf = self.vertices.shape[0], self.triangles.shape[0]
        if vertex_indices is not None:
            vi = as_tensor(vertex_indices, "vertex_indices", (None,), dtype=torch.int64).cpu().numpy()
            if vi.size == 0 or vi.min() < 0 or vi.max() >= nv:
                raise InputError(f"vertex_indices must be non-empty and in [0, {nv - 1}]")
            face_ids = region_faces(self.triangles.cpu().numpy(), vi, None)
            if face_ids.size == 0:
                raise InputError("vertex_indices select no whole face: select all three vertices of at least one face")
        elif face_indices is not None:
            fi = as_tensor(face_indices, "face_indices", (None,), dtype=torch.int64).cpu().numpy()
            if fi.size == 0 or fi.min() < 0 or fi.max() >= nf:
                raise InputError(f"face_indices must be non-empty and in [0, {nf - 1}]")
            face_ids = np.unique(fi)
        if face_ids is not None and self.cfg.use_largest_connected_component:
            face_ids = largest_connected_faces(self.triangles.cpu().numpy(), face_ids)
        t0 = time.perf_counter()
        sampler = AntipodalSampler(self.cfg.antipodal_sampler_cfg)
        origin = self._origin
        # an unseeded sampler draws a fresh stream each call: its pairs are not reusable
        use_cache = self.use_cache and self.cfg.antipodal_sampler_cfg.seed is not None
        if self.use_cache and not use_cache:
            log.debug("generate(): seed=None, so the pairs are sampled afresh and not cached")

        def compute() -> dict[str, np.ndarray]:
            pairs, stats = sampler.sample_local(self.vertices.cpu(), self.triangles.cpu(), face_indices=face_ids, origin=origin)
            return {"pairs": pairs.numpy().astype(np.float32), "origin": origin, "stats": stats.to_array()}

        lo = self.vertices.double().amin(0).cpu().numpy() - origin
        hi = self.vertices.double().amax(0).cpu().numpy() - origin
        pad = 0.01 * float(np.linalg.norm(hi - lo)) + 1e-6

        def check(d: dict) -> None:
            pairs = require_array(d, "pairs", "f", (None, 2, 3))
            stats = require_array(d, "stats", "iu", (len(SamplingStats.__dataclass_fields__),))
            if not np.array_equal(require_array(d, "origin", "f", (3,)), origin):
                raise CacheContentError("stored for another local origin")
            if stats.min() < 0 or int(stats[-1]) != pairs.shape[0]:
                raise CacheContentError("sampling counts do not match the pairs")
            if pairs.size and bool((pairs < lo - pad).any() or (pairs > hi + pad).any()):
                raise CacheContentError("pairs lie outside the mesh's bounding box")

        data, cached = cached_npz("pairs", self.pairs_cache_key(face_ids), compute, check, use_cache)
        local = torch.from_numpy(np.ascontiguousarray(data["pairs"], np.float32)).to(self.device)
        pairs = self._remember_local(local)
        self.timings["generate"] = time.perf_counter() - t0
        return pairs, cached, SamplingStats.from_array(data["stats"])

    def use_pairs(self, pairs: Any) -> torch.Tensor:
        """Make ``pairs (N, 2, 3)`` (object frame) the current antipodal pairs, as if
        :meth:`generate` had returned them (the annotator's confirmed selection)."""
        self._pairs = as_tensor(pairs, "pairs", (None, 2, 3), device=self.device)
        return self._pairs

    def _remember_local(self, local: torch.Tensor) -> torch.Tensor:
        """Object-frame pairs (float32) of ``local`` pairs, remembering the exact local ones."""
        obj = local if not np.any(self._origin) else (local.double() + torch.as_tensor(self._origin, device=local.device)).float()
        self._local_memo = [(obj, local)] + self._local_memo[:3]
        return obj

    def _local_pairs(self) -> torch.Tensor:
        """The current pairs relative to the local origin (exact when they came from generate())."""
        pairs = self._require_pairs()
        for obj, local in self._local_memo:
            if obj is pairs:
                return local
        local = pairs if not np.any(self._origin) else (
            pairs.double() - torch.as_tensor(self._origin, device=pairs.device)).float()
        self._local_memo = [(pairs, local)] + self._local_memo[:3]
        return local

    def annotate(self, timeout: float | None = None, hold_preview: float | None = None, approach_direction: Any = (0.0, 0.0, -1.0)) -> torch.Tensor:
        """Pick the grasp region by hand in the browser; returns its antipodal pairs ``(N, 2, 3)``.

        Serves a viser page on ``cfg.viser_host:cfg.viser_port`` (127.0.0.1:15531 by default)
        with the mesh, "Rect Select Region" (drag a rectangle: the faces whose vertices project
        inside it are selected, reduced to their largest connected component when
        ``cfg.use_largest_connected_component``, and their pairs sampled and drawn) and "Confirm
        Selection".  Confirming stores the pairs for ``get_grasp_poses`` (like ``generate()``;
        they share the disk cache of ``generate(face_indices=<selected faces>)``), saves them as
        this mesh's annotation for later whole-mesh ``generate()`` calls, and previews the top
        grasps for ``approach_direction`` (object at the identity pose).  The call returns when
        "Done" is clicked or the page is closed (or after ``hold_preview`` seconds of preview).

        Raises :class:`~graspkit.errors.AnnotationError` when the port is in use, or when
        ``timeout`` seconds pass or Ctrl-C arrives before a selection is confirmed; the server
        is stopped and the port freed on every way out.  Details of the session are in
        ``last_annotation`` (an :class:`graspkit.annotate.AnnotationResult`).
        """
        from .annotate import run_annotation

        result = run_annotation(self, timeout=timeout, hold_preview=hold_preview, approach_direction=approach_direction)
        self.last_annotation = result
        return self.use_pairs(result.pairs)

    def annotation_cache_key(self) -> str:
        """Key of this mesh's annotation entry: mesh hash and sampler settings."""
        params = {"sampler": self.cfg.antipodal_sampler_cfg.to_dict(), "kind": "annotation"}
        return cache_key(self._mesh_hash, params, ANNOTATION_CACHE_VERSION)

    def annotation_cache_path(self):
        """Path of the annotation entry (``$GRASPKIT_CACHE_DIR/annotation/<key>.npz``)."""
        return cache_path("annotation", self.annotation_cache_key())

    def save_annotation(self, pairs: Any, face_ids: Any) -> None:
        """Store confirmed pairs and their faces as this mesh's annotation (no-op without cache)."""
        if not self.use_cache:
            return
        arrays = {
            "pairs": np.ascontiguousarray(torch.as_tensor(pairs).detach().cpu().numpy(), dtype=np.float32),
            "face_ids": np.ascontiguousarray(np.asarray(face_ids), dtype=np.int64),
        }
        try:
            save_npz(self.annotation_cache_path(), arrays)
        except OSError as exc:
            log.error("could not write the annotation %s: %s", self.annotation_cache_path(), exc)

    def load_annotation(self) -> dict[str, np.ndarray] | None:
        """The stored annotation (``pairs``, ``face_ids``) of this mesh and settings, or None."""
        data = load_npz(self.annotation_cache_path())
        if data is None:
            return None
        nf = self.triangles.shape[0]
        try:
            p = require_array(data, "pairs", "f", (None, 2, 3))
            fi = require_array(data, "face_ids", "iu", (None,))
            if fi.size and (fi.min() < 0 or fi.max() >= nf):
                raise CacheContentError(f"face ids out of range [0, {nf - 1}]")
        except CacheContentError as exc:
            log.warning("annotation file %s has unusable contents (%s); ignoring it", self.annotation_cache_path(), exc)
            return None
        return {"pairs": p.astype(np.float32), "face_ids": fi.astype(np.int64)}

    def clear_annotation(self) -> bool:
        """Delete this mesh's stored annotation; True when there was one."""
        try:
            self.annotation_cache_path().unlink()
            return True
        except FileNotFoundError:
            return False

    # --- collision ------------------------------------------------------------------------

    @property
    def collision_checker(self) -> GripperCollisionChecker:
        """The box-model checker on the object's convex hulls (decomposed on first use)."""
        if self._checker is None:
            t0 = time.perf_counter()
            self._checker = GripperCollisionChecker(
                self.vertices, self.triangles, self.gripper_collision_cfg, hulls=self._hulls,
                use_cache=self.use_cache,
            )
            self.timings["decomposition"] = time.perf_counter() - t0
        return self._checker

    @property
    def hulls(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The object's convex hulls (object frame), as used by the collision check."""
        return self.collision_checker.hulls

    # --- poses ----------------------------------------------------------------------------

    def _require_pairs(self) -> torch.Tensor:
        if self._pairs is None:
            raise StateError("no antipodal pairs: call generate() (or annotate()) before asking for grasp poses")
        return self._pairs

    def _object_pose64(self, object_pose: Any) -> torch.Tensor:
        """The object pose as a float64 rigid (4, 4) (float64 input keeps its digits)."""
        T = as_tensor(object_pose, "object_pose", (4, 4), dtype=torch.float64, device=self.device)
        check_rigid(T.unsqueeze(0), "object_pose")
        return T

    def candidate_poses(
        self, object_pose: Any, approach_direction: Any, object_part: str = "center", include_colliding: bool = False
    ) -> dict[str, torch.Tensor]:
        """All collision-free candidate grasps, sorted by cost (best first).

        Returns a dict of ``poses (M, 4, 4)`` (world), ``open_lengths (M,)``, ``costs (M,)``,
        ``pair_index (M,)`` and the count ``n_checked`` of poses that went through the
        collision check; with ``include_colliding`` also the rejected ones,
        ``colliding_poses (K, 4, 4)`` (world) and ``colliding_open_lengths (K,)``.
        """
        c = self._candidates(object_pose, approach_direction, object_part, include_colliding)
        c.pop("local_poses")
        return c

    def _candidates(self, object_pose: Any, approach_direction: Any, object_part: str = "center",
                    include_colliding: bool = False) -> dict[str, torch.Tensor]:
        """:meth:`candidate_poses` plus ``local_poses``: the same poses in the object frame
        relative to the local origin (for NMS and the dual-arm split, exact far away)."""
        if object_part not in OBJECT_PARTS:
            raise ValueError(f"object_part must be one of {OBJECT_PARTS}, got {object_part!r}")
        pairs = self._local_pairs()
        T = self._object_pose64(object_pose)
        a = as_direction(approach_direction, "approach_direction", device=self.device)
        cfg, gcfg = self.cfg, self.gripper_collision_cfg
        t0 = time.perf_counter()
        R = T[:3, :3]
        o = torch.as_tensor(self._origin, dtype=torch.float64, device=self.device)
        # directions are made in the world (as requested), everything else in the object frame
        dirs = deviated_directions(a, cfg.n_deviated_approach_directions, cfg.max_deviation_angle / 2)
        dirs_obj = (dirs.double() @ R).float()
        a_obj = (a.double() @ R).float()
        poses, widths, pidx, _ = grasp_frames(pairs, dirs_obj, cfg.max_deviation_angle)
        keep = (poses[:, :3, 2] @ a_obj >= math.cos(cfg.max_deviation_angle) - 1e-6) & (widths < gcfg.max_open_length)
        poses, widths, pidx = poses[keep], widths[keep], pidx[keep]
        t1 = time.perf_counter()
        obj_poses = poses.double()
        obj_poses[:, :3, 3] += o
        colliding, _ = self.collision_checker.query_in_object_frame(
            R, obj_poses, widths, collision_threshold=cfg.collision_threshold,
            is_filter_ground_collision=cfg.is_filter_ground_collision,
        )
        t2 = time.perf_counter()
        n_checked = poses.shape[0]
        free = ~colliding
        rejected = (poses[colliding], widths[colliding]) if include_colliding else None
        poses, widths, pidx = poses[free], widths[free], pidx[free]
        target = self._centroid64.to(self.device)
        if object_part != "center":
            z = self.vertices.double() @ R[2]  # world heights relative to the object's position
            lifted = R @ target
            lifted[2] = z.max() if object_part == "top" else z.min()
            target = R.T @ lifted
        costs = grasp_cost(
            poses, widths, a_obj, (target - o).float(), cfg.max_deviation_angle, gcfg.max_open_length, self.radius,
            (cfg.angle_cost_weight, cfg.width_cost_weight, cfg.distance_cost_weight),
        )
        order = torch.argsort(costs, stable=True)
        local = poses[order]
        self.timings.update(frames=t1 - t0, collision=t2 - t1, ranking=time.perf_counter() - t2)
        self.last_n_checked = n_checked
        out = {
            "poses": poses_to_world(T, local, self._origin), "open_lengths": widths[order], "costs": costs[order],
            "pair_index": pidx[order], "n_checked": torch.tensor(n_checked), "local_poses": local,
        }
        if rejected is not None:
            out["colliding_poses"] = poses_to_world(T, rejected[0], self._origin)
            out["colliding_open_lengths"] = rejected[1]
        return out

    def get_grasp_poses(
        self, object_pose: Any, approach_direction: Any, visualize_collision: bool = False, visualize_pose: bool = False
    ) -> tuple[bool, torch.Tensor, float]:
        """The best collision-free grasp: ``(is_success, pose (4, 4) world, open_length)``;
        ``(False, identity, 0.0)`` when there is none."""
        c = self._candidates(object_pose, approach_direction)
        if visualize_collision or visualize_pose:
            from . import visualize

            if visualize_collision:
                visualize.log_collision_model(self, object_pose)
            if visualize_pose and c["poses"].shape[0]:
                visualize.log_grasps(self, c["poses"][:1], c["open_lengths"][:1], c["costs"][:1])
        if c["poses"].shape[0] == 0:
            log.info("no collision-free grasp for approach %s", as_direction(approach_direction, "approach_direction").tolist())
            return False, torch.eye(4, device=self.device), 0.0
        return True, c["poses"][0], float(c["open_lengths"][0])

    def _top(self, c: dict[str, torch.Tensor], mask: torch.Tensor | None = None):
        poses, local, widths, costs = c["poses"], c["local_poses"], c["open_lengths"], c["costs"]
        if mask is not None:
            poses, local, widths, costs = poses[mask], local[mask], widths[mask], costs[mask]
        if poses.shape[0] == 0:
            empty = torch.zeros((0, 4, 4), device=self.device)
            return False, empty, torch.zeros(0, device=self.device), torch.zeros(0, device=self.device)
        keep = fast_nms(  # rigid-invariant: run on the local poses, exact far from the origin
            local, costs, self.cfg.nms_distance, self.cfg.nms_angle,
            max_candidates=max(2000, 20 * self.cfg.n_top_grasps), max_keep=self.cfg.n_top_grasps,
        )
        return True, poses[keep], widths[keep], costs[keep]

    def get_valid_grasp_poses(
        self, object_pose: Any, approach_direction: Any, object_part: str = "center"
    ) -> tuple[bool, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Up to ``n_top_grasps`` collision-free grasps, best first, near-duplicates removed:
        ``(is_success, poses (K, 4, 4), open_lengths (K,), costs (K,))``.  ``object_part``
        ``"center"`` prefers grasps near the centroid, ``"top"``/``"bottom"`` near the
        object's highest/lowest point (world z) above/below it."""
        return self._top(self._candidates(object_pose, approach_direction, object_part))

    def get_dual_arm_valid_grasp_poses(
        self, object_pose: Any, approach_direction: Any, left_to_right_arm_direction: Any, middle_empty_ratio: float = 0.4
    ) -> dict[str, tuple[bool, torch.Tensor, torch.Tensor, torch.Tensor]]:
        """Grasps for two arms: the object's extent along ``left_to_right_arm_direction`` is
        split into a left part, an empty middle band (``middle_empty_ratio`` of the extent)
        and a right part; each side gets its own ranked list like ``get_valid_grasp_poses``."""
        if not 0.0 <= float(middle_empty_ratio) < 1.0:
            raise ValueError(f"middle_empty_ratio must be in [0, 1), got {middle_empty_ratio!r}")
        d = as_direction(left_to_right_arm_direction, "left_to_right_arm_direction", device=self.device).double()
        T = self._object_pose64(object_pose)
        c = self._candidates(T, approach_direction)
        # positions along d relative to the object's position, in float64 (exact far away)
        R, o = T[:3, :3], torch.as_tensor(self._origin, dtype=torch.float64, device=self.device)
        s_obj = (self.vertices.double() @ R.T) @ d
        lo, hi = float(s_obj.min()), float(s_obj.max())
        mid, half = (lo + hi) / 2, middle_empty_ratio * (hi - lo) / 2
        s = ((c["local_poses"][:, :3, 3].double() + o) @ R.T) @ d
        return {"left": self._top(c, s < mid - half), "right": self._top(c, s > mid + half)}
