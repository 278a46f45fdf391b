"""``GraspGenerator``: mesh in, ranked collision-free parallel-jaw grasp poses out.

Holds the configuration and the caches (antipodal pairs on disk and in memory, the convex
hulls through :class:`GripperCollisionChecker`) and calls the pure steps:
sampling → frames → collision → ranking.
"""
from __future__ import annotations

import hashlib
import logging
import math
import time
from typing import Any

import numpy as np
import torch

from .arrays import as_direction, as_pose, as_tensor, device_of
from .cache import cache_key, cache_path, cached_npz, load_npz, save_npz
from .collision import GripperCollisionCfg, GripperCollisionChecker
from .config import check_angle, check_int, check_positive, configclass
from .errors import ConfigError, InputError
from .frames import deviated_directions, grasp_frames
from .mesh import mesh_hash, validate_mesh
from .ranking import fast_nms, grasp_cost
from .sampling import AntipodalSampler, AntipodalSamplerCfg

log = logging.getLogger(__name__)

__all__ = ["GraspGeneratorCfg", "GraspGenerator", "PAIRS_CACHE_VERSION", "largest_connected_faces", "region_faces"]

PAIRS_CACHE_VERSION = 1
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
        self.vertices, self.triangles = validate_mesh(vertices, triangles)
        self.vertices = self.vertices.to(self.device)
        self.triangles = self.triangles.to(self.device)
        self.use_cache = use_cache
        self._hulls = hulls
        self._checker: GripperCollisionChecker | None = None
        self._pairs: torch.Tensor | None = None
        self._mesh_hash = mesh_hash(self.vertices, self.triangles)
        v = self.vertices.double()
        tri = v[self.triangles]
        area = 0.5 * torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).norm(dim=1)
        self.centroid = ((tri.mean(dim=1) * area[:, None]).sum(0) / area.sum()).float()
        self.radius = float((self.vertices - self.centroid).norm(dim=1).max())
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

    def generate(self, vertex_indices: Any = None, face_indices: Any = None, use_annotation: bool = True) -> torch.Tensor:
        """Sample antipodal pairs ``(N, 2, 3)`` on the whole mesh or on a region (given by
        ``vertex_indices`` or ``face_indices``, not both); cached on disk by mesh, settings and
        region.

        A whole-mesh call (no region) first looks for pairs confirmed with :meth:`annotate`
        (``graspkit annotate``) for the same mesh and sampler settings and returns those
        instead, with a warning saying so (``last_from_annotation`` is then True);
        ``use_annotation=False`` ignores them, :meth:`clear_annotation` deletes them."""
        if vertex_indices is not None and face_indices is not None:
            raise ValueError("generate(): give vertex_indices or face_indices, not both")
        self.last_from_annotation = False
        if vertex_indices is None and face_indices is None and use_annotation and self.use_cache:
            annotated = self.load_annotation()
            if annotated is not None:
                self._pairs = torch.from_numpy(annotated["pairs"]).to(self.device)
                self.last_from_cache = self.last_from_annotation = True
                log.warning(
                    "generate(): using %d annotated antipodal pairs (%d selected faces) from %s, confirmed "
                    "with annotate() for this mesh and sampler settings; generate(use_annotation=False) "
                    "samples the whole mesh instead",
                    self._pairs.shape[0], annotated["face_ids"].size, self.annotation_cache_path(),
                )
                return self._pairs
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

        def compute() -> dict[str, np.ndarray]:
            pairs = sampler.sample(self.vertices.cpu(), self.triangles.cpu(), face_indices=face_ids)
            return {"pairs": pairs.numpy().astype(np.float32)}

        def check(d):
            return d["pairs"].ndim == 3 and d["pairs"].shape[1:] == (2, 3)

        data, cached = cached_npz("pairs", self.pairs_cache_key(face_ids), compute, check, self.use_cache)
        self.last_from_cache = cached
        self._pairs = torch.from_numpy(data["pairs"]).to(self.device)
        self.timings["generate"] = time.perf_counter() - t0
        if self._pairs.shape[0] == 0:
            log.warning("no antipodal pairs found; is the object wider than max_length=%.3g m?", self.cfg.antipodal_sampler_cfg.max_length)
        log.info("%d antipodal pairs (%s)", self._pairs.shape[0], "cache" if cached else "sampled")
        return self._pairs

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
        self._pairs = result.pairs
        return self._pairs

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
        p, fi = data.get("pairs"), data.get("face_ids")
        nf = self.triangles.shape[0]
        if (
            p is None or fi is None or p.ndim != 3 or p.shape[1:] != (2, 3) or fi.ndim != 1
            or (fi.size and (fi.min() < 0 or fi.max() >= nf))
        ):
            log.warning("annotation file %s has unexpected contents; ignoring it", self.annotation_cache_path())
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
            raise RuntimeError("no antipodal pairs: call generate() (or annotate()) before asking for grasp poses")
        return self._pairs

    def candidate_poses(
        self, object_pose: Any, approach_direction: Any, object_part: str = "center"
    ) -> dict[str, torch.Tensor]:
        """All collision-free candidate grasps, sorted by cost (best first).

        Returns a dict of ``poses (M, 4, 4)``, ``open_lengths (M,)``, ``costs (M,)``,
        ``pair_index (M,)`` and the count ``n_checked`` of poses that went through the
        collision check.
        """
        if object_part not in OBJECT_PARTS:
            raise ValueError(f"object_part must be one of {OBJECT_PARTS}, got {object_part!r}")
        pairs = self._require_pairs()
        T = as_pose(object_pose, "object_pose", device=self.device)
        a = as_direction(approach_direction, "approach_direction", device=self.device)
        cfg, gcfg = self.cfg, self.gripper_collision_cfg
        t0 = time.perf_counter()
        R, t = T[:3, :3], T[:3, 3]
        world_pairs = pairs @ R.T + t
        dirs = deviated_directions(a, cfg.n_deviated_approach_directions, cfg.max_deviation_angle / 2)
        poses, widths, pidx, _ = grasp_frames(world_pairs, dirs, cfg.max_deviation_angle)
        keep = (poses[:, :3, 2] @ a >= math.cos(cfg.max_deviation_angle) - 1e-6) & (widths < gcfg.max_open_length)
        poses, widths, pidx = poses[keep], widths[keep], pidx[keep]
        t1 = time.perf_counter()
        colliding, _ = self.collision_checker.query(
            T, poses, widths, collision_threshold=cfg.collision_threshold,
            is_filter_ground_collision=cfg.is_filter_ground_collision,
        )
        t2 = time.perf_counter()
        n_checked = poses.shape[0]
        free = ~colliding
        poses, widths, pidx = poses[free], widths[free], pidx[free]
        centroid = self.centroid.to(self.device) @ R.T + t
        target = centroid.clone()
        if object_part != "center":
            z = (self.vertices @ R.T + t)[:, 2]
            target[2] = z.max() if object_part == "top" else z.min()
        costs = grasp_cost(
            poses, widths, a, target, cfg.max_deviation_angle, gcfg.max_open_length, self.radius,
            (cfg.angle_cost_weight, cfg.width_cost_weight, cfg.distance_cost_weight),
        )
        order = torch.argsort(costs, stable=True)
        self.timings.update(frames=t1 - t0, collision=t2 - t1, ranking=time.perf_counter() - t2)
        self.last_n_checked = n_checked
        return {
            "poses": poses[order], "open_lengths": widths[order], "costs": costs[order],
            "pair_index": pidx[order], "n_checked": torch.tensor(n_checked),
        }

    def get_grasp_poses(
        self, object_pose: Any, approach_direction: Any, visualize_collision: bool = False, visualize_pose: bool = False
    ) -> tuple[bool, torch.Tensor, float]:
        """The best collision-free grasp: ``(is_success, pose (4, 4) world, open_length)``;
        ``(False, identity, 0.0)`` when there is none."""
        c = self.candidate_poses(object_pose, approach_direction)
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
        poses, widths, costs = c["poses"], c["open_lengths"], c["costs"]
        if mask is not None:
            poses, widths, costs = poses[mask], widths[mask], costs[mask]
        if poses.shape[0] == 0:
            empty = torch.zeros((0, 4, 4), device=self.device)
            return False, empty, torch.zeros(0, device=self.device), torch.zeros(0, device=self.device)
        keep = fast_nms(
            poses, costs, self.cfg.nms_distance, self.cfg.nms_angle,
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
        return self._top(self.candidate_poses(object_pose, approach_direction, object_part))

    def get_dual_arm_valid_grasp_poses(
        self, object_pose: Any, approach_direction: Any, left_to_right_arm_direction: Any, middle_empty_ratio: float = 0.4
    ) -> dict[str, tuple[bool, torch.Tensor, torch.Tensor, torch.Tensor]]:
        """Grasps for two arms: the object's extent along ``left_to_right_arm_direction`` is
        split into a left part, an empty middle band (``middle_empty_ratio`` of the extent)
        and a right part; each side gets its own ranked list like ``get_valid_grasp_poses``."""
        if not 0.0 <= float(middle_empty_ratio) < 1.0:
            raise ValueError(f"middle_empty_ratio must be in [0, 1), got {middle_empty_ratio!r}")
        d = as_direction(left_to_right_arm_direction, "left_to_right_arm_direction", device=self.device)
        T = as_pose(object_pose, "object_pose", device=self.device)
        c = self.candidate_poses(T, approach_direction)
        s_obj = (self.vertices @ T[:3, :3].T + T[:3, 3]) @ d
        lo, hi = float(s_obj.min()), float(s_obj.max())
        mid, half = (lo + hi) / 2, middle_empty_ratio * (hi - lo) / 2
        s = c["poses"][:, :3, 3] @ d
        return {"left": self._top(c, s < mid - half), "right": self._top(c, s > mid + half)}
