"""One object's grasp dataset: candidates from every approach direction, a covering selection,
physics labels (close, lift, shake), optional robustness re-runs.

Pure pieces (:func:`fibonacci_directions`, :func:`select_covering`, :func:`perturbation_draws`)
work on arrays; :func:`build_object_dataset` strings them together for one mesh and returns
plain arrays and a JSON-able record (the driver writes them, see ``sim_eval.dataset.io``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
import math
import time
from typing import Any, Sequence

import numpy as np

from graspkit.config import check_int, check_positive, configclass
from graspkit.errors import ConfigError, InputError

from sim_eval.physics.perturb import perturbation_draws, perturbed_poses

log = logging.getLogger(__name__)

__all__ = ["DatasetCfg", "DatasetPlan", "plan_object_dataset", "run_dataset_trials", "finish_object_dataset",
           "plan_evaluator", "fibonacci_directions", "select_covering", "perturbation_draws", "perturbed_poses", "stable_object_poses",
           "build_object_dataset", "hull_volume_error", "depth_draws", "lateral_draws", "moved_back", "repeat_rows",
           "measured_motions", "object_physics", "MOTION_KEYS"]


@configclass
class DatasetCfg:
    """Settings of a dataset (docs/design.md, "Datasets"); every default with its reason."""

    grasps_per_object: int = 2000
    """Labelled grasps per object (ACRONYM has ~2,000 per object)."""
    n_directions: int = 64
    """Approach directions, a Fibonacci set over the sphere, each with the generator's 15 deg
    cone: 64 put 95 % of all directions inside a cone, none farther than 19 deg from one (32:
    55 % and 27 deg; 96: all within 16 deg, at 1.5x the candidate time)."""
    max_upward: float = 0.7
    """Directions whose approach points up by more than this (z component) put the palm below
    the support plane: left out (the generator's ground check drops the rest)."""
    stable_poses: int = 0
    """0: the object rests on the floor in its given orientation; k > 0: in each of its k most
    likely stable poses (trimesh), the grasps shared evenly between the (pose, direction) groups
    (:func:`select_covering`), not in proportion to a pose's probability (recorded as
    ``object_pose_probability``)."""
    robustness: int = 0
    """Perturbed re-runs per grasp (0: none); the fraction that held is stored."""
    pose_noise_position: float = 0.003
    """Std of the grasp position noise (m): a calibrated robot's hand-eye and tracking error."""
    pose_noise_angle: float = math.radians(3.0)
    """Std of the grasp orientation noise (rad), about a random axis."""
    friction_range: tuple[float, float] = (0.7, 1.3)
    """Pad-object friction scaled uniformly in this range (materials and dust)."""
    mass_range: tuple[float, float] = (0.7, 1.3)
    """Object mass (and inertia) scaled uniformly in this range (density unknown to +-30 %)."""
    keep_collision: bool = True
    """Also store up to ``grasps_per_object`` candidates the collision check rejected, labelled
    ``collision`` in a separate group (never mixed with the simulated ones)."""
    n_sample: int = 6000
    """Rays of the antipodal sampler: ~4-5k pairs cover an object's surface for 2,000 grasps, and
    candidate generation over 64 directions costs ~0.15 s per direction (20,000 rays: ~0.5 s)."""
    pair_angle: float = math.radians(15.0)
    """Half-angle (rad) of the antipodal sampler's cone (the generator's default, 15 deg)."""
    wide_pair_angle: float = math.radians(40.0)
    """An object with fewer candidates than ``grasps_per_object`` also gets the pairs of a cone
    this wide (3 x ``n_sample`` more rays; 0 turns it off).  Round and low parts need it: on a
    3 cm rod lying on the floor the surface leans past 15 deg except near its equator, where
    the fingertips would reach through the floor, so the 15 deg cone gives no candidate at all
    (random_urdfs 000 and 950, pybullet's teddy); 40 deg is just past atan(0.8) = 38.7 deg,
    the pads' friction cone: flat pads find the tangent contact in sim and the trial labels the
    grasp, slips included."""
    depth_jitter: float = 0.75
    """Grasps moved back along their approach by U(0, ``depth_jitter`` x the box model's finger
    length) (Franka: up to 35 mm; 0 turns it off), so that the dataset also holds grasps caught
    by the fingertips and the ones that miss: the boundary a learned model needs (the
    generator's own grasps, pads centred on the contacts, nearly all hold).  Moving back stays
    on the approach path the trial checks (``pregrasp_distance``, 5 cm)."""
    repeat_lateral: float = 0.5
    """A candidate used again (object short of candidates) is also slid along the pads' width
    (grasp y) by U(-1, 1) x ``repeat_lateral`` x the finger's width (Franka: up to 1 cm): on a
    rod a grasp 1 cm along it is another grasp, on a small part it may miss; the trial labels
    either.  First uses keep their place."""
    depth_jitter_fraction: float = 0.5
    """Share of the selected grasps that are moved back (seeded choice); the rest keep the
    generator's depth.  When an object has fewer candidates than ``grasps_per_object``, the
    candidates are used again, each extra use moved back by a fresh draw, up to the count."""
    seed: int = 0
    """Seeds the sampler, the selection and the perturbations: a dataset is reproducible."""
    refine_hulls: int = 48
    """When no collision-free candidate is found with the gripper's hull count, the object is
    decomposed again with this many hulls and a tighter CoACD threshold (thin walls that 16 hulls
    over-cover, e.g. a bowl); the hull-vs-mesh volume error of both is reported."""

    def __post_init__(self):
        check_int(self, "grasps_per_object", "n_directions")
        check_int(self, "stable_poses", "robustness", "n_sample", "refine_hulls", minimum=0)
        check_positive(self, "pose_noise_position", "pose_noise_angle", "wide_pair_angle", "depth_jitter",
                       "repeat_lateral", allow_zero=True)
        check_positive(self, "pair_angle")
        if not 0.0 <= self.depth_jitter_fraction <= 1.0:
            raise ConfigError(f"DatasetCfg.depth_jitter_fraction must be in [0, 1], got {self.depth_jitter_fraction}")
        for name in ("pair_angle", "wide_pair_angle"):
            if getattr(self, name) >= math.pi / 2:
                raise ConfigError(f"DatasetCfg.{name} must be below pi/2 (90 deg), got {getattr(self, name)}")
        for name in ("friction_range", "mass_range"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi):
                raise ConfigError(f"DatasetCfg.{name} must be (low, high) with 0 < low <= high, got {(lo, hi)}")
        if not -1.0 <= self.max_upward <= 1.0:
            raise ConfigError(f"DatasetCfg.max_upward must be in [-1, 1], got {self.max_upward}")


def fibonacci_directions(n: int) -> np.ndarray:
    """``(n, 3)`` unit vectors spread evenly over the sphere (a Fibonacci lattice; the first
    points straight down, the approach from above)."""
    k = np.arange(n, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * k / n  # +1 .. -1
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return -d  # approach directions: the first ones come from above (pointing down)


def select_covering(features: np.ndarray, groups: np.ndarray, n: int, first: np.ndarray | None = None) -> np.ndarray:
    """Indices of ``n`` rows of ``features (M, F)`` that cover them: the quota is shared evenly
    between ``groups (M,)`` (approach directions; a group with fewer rows gives its unused
    quota to the others), and inside a group farthest-point sampling starts from its ``first``
    row (the best-ranked) and adds the row farthest from those taken.  Deterministic."""
    M = len(features)
    if n >= M:
        return np.arange(M)
    labels = np.unique(groups)
    members = {g: np.nonzero(groups == g)[0] for g in labels}
    quota = {g: 0 for g in labels}
    left, open_groups = n, [g for g in labels]
    while left > 0 and open_groups:  # even shares, capped by each group's size
        share = max(1, left // len(open_groups))
        for g in list(open_groups):
            take = min(share, len(members[g]) - quota[g], left)
            quota[g] += take
            left -= take
            if quota[g] == len(members[g]):
                open_groups.remove(g)
            if left == 0:
                break
    out = []
    for g in labels:
        idx = members[g]
        q = quota[g]
        if q == 0:
            continue
        if q >= len(idx):
            out.append(idx)
            continue
        X = features[idx]
        start = 0 if first is None else int(np.argmin(first[idx]))
        chosen = [start]
        dist = np.linalg.norm(X - X[start], axis=1)
        for _ in range(q - 1):
            j = int(np.argmax(dist))
            chosen.append(j)
            dist = np.minimum(dist, np.linalg.norm(X - X[j], axis=1))
        out.append(idx[np.array(chosen)])
    return np.sort(np.concatenate(out))


def repeat_rows(pick: np.ndarray, extra: int, groups: np.ndarray | None = None, seed: int = 0) -> np.ndarray:
    """``(extra,)`` rows of ``pick`` used again, spread over ``groups (len(pick),)`` (the (pose,
    direction) group of each row; None: one group) as :func:`select_covering` shares its quota:
    round-robin, one row of every group per round, the groups in a seeded order, so every group
    gets the same number of repeats (within 1) whatever its size; each group goes through its own
    rows in a seeded order, again and again, so its rows are used equally (within 1) and a partial
    round draws from its cones and ranks alike.  Seeded by ``seed``."""
    pick = np.asarray(pick, np.int64)
    if extra <= 0 or not len(pick):
        return np.zeros(0, np.int64)
    g = np.zeros(len(pick), np.int64) if groups is None else np.asarray(groups).reshape(-1)
    if len(g) != len(pick):
        raise InputError(f"repeat_rows: {len(g)} group labels for {len(pick)} rows")
    rng = np.random.default_rng([seed, 0x4E9E])
    labels = np.unique(g)
    queues = [pick[g == lab] for lab in labels]
    queues = [q[rng.permutation(len(q))] for q in queues]
    order = rng.permutation(len(labels))
    rounds = -(-extra // len(labels))
    out = np.array([queues[k][r % len(queues[k])] for r in range(rounds) for k in order], np.int64)
    return out[:extra]


def depth_draws(pick: np.ndarray, n: int, cfg: DatasetCfg, finger_length: float,
                groups: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, depth)``: the selected candidate rows ``pick``, then, when they are fewer than
    ``n``, rows used again up to ``n`` (only with ``depth_jitter`` on: a repeat is a new grasp
    only at a new depth), spread over ``groups`` (:func:`repeat_rows`); and per row how far (m)
    the hand is moved back along its approach: 0, or for ``depth_jitter_fraction`` of the first
    uses and for every repeat U(0, ``depth_jitter`` x ``finger_length``), seeded by ``cfg.seed``."""
    pick = np.asarray(pick, np.int64)
    limit = cfg.depth_jitter * finger_length
    if limit <= 0 or not len(pick):
        return pick, np.zeros(len(pick))
    rng = np.random.default_rng([cfg.seed, 0xDE97])
    extra = max(0, n - len(pick))
    rows = np.concatenate([pick, repeat_rows(pick, extra, groups, cfg.seed)])
    moved = np.concatenate([rng.random(len(pick)) < cfg.depth_jitter_fraction, np.ones(extra, bool)])
    depth = np.where(moved, rng.uniform(0.0, limit, len(rows)), 0.0)
    return rows, depth


def lateral_draws(n_first: int, n: int, cfg: DatasetCfg, finger_width: float) -> np.ndarray:
    """``(n,)`` slides (m) along the pads' width (grasp y): 0 for the first ``n_first`` rows (first
    uses), U(-1, 1) x ``repeat_lateral`` x ``finger_width`` for the repeats after them; seeded."""
    out = np.zeros(n)
    if n > n_first and cfg.repeat_lateral > 0:
        rng = np.random.default_rng([cfg.seed, 0x1A7E])
        out[n_first:] = rng.uniform(-1.0, 1.0, n - n_first) * cfg.repeat_lateral * finger_width
    return out


def moved_back(poses: np.ndarray, depth: np.ndarray, lateral: np.ndarray | None = None) -> np.ndarray:
    """``poses (n, 4, 4)`` moved by ``depth (n,)`` m against their approach axis (z) and by
    ``lateral (n,)`` m along their y axis (the pads' width)."""
    P = np.array(poses, np.float64, copy=True)
    P[:, :3, 3] -= np.asarray(depth, np.float64)[:, None] * P[:, :3, 2]
    if lateral is not None:
        P[:, :3, 3] += np.asarray(lateral, np.float64)[:, None] * P[:, :3, 1]
    return P


def stable_object_poses(vertices: np.ndarray, faces: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` most likely resting poses of the object on a floor at z = 0 (trimesh's
    quasi-static estimate): ``(poses (k', 4, 4), probabilities (k',))``, k' <= k."""
    import trimesh

    mesh = trimesh.Trimesh(np.asarray(vertices, np.float64), np.asarray(faces), process=False)
    T, p = trimesh.poses.compute_stable_poses(mesh, n_samples=1, threshold=0.0)
    T, p = np.asarray(T)[:k], np.asarray(p)[:k]
    for i in range(len(T)):  # rest on z = 0 exactly (trimesh puts the lowest point there, up to rounding)
        z = (np.asarray(vertices) @ T[i, :3, :3].T + T[i, :3, 3])[:, 2].min()
        T[i, 2, 3] -= z
    return T, p


def hull_volume_error(vertices: np.ndarray, faces: np.ndarray, hulls) -> float | None:
    """(hull volume - mesh volume) / mesh volume (overlaps counted twice), None for a mesh
    that encloses no volume (open or inconsistent)."""
    mesh = _closed_mesh(vertices, faces)
    if mesh is None:
        return None
    return (_hull_volume(hulls) - float(mesh.volume)) / float(mesh.volume)


def _closed_mesh(vertices, faces):
    """The mesh as an outward-wound trimesh when it encloses a volume (repeated vertices welded,
    every edge shared by two faces, consistent winding, non-zero volume), else None."""
    import trimesh

    from graspkit.mesh import weld_vertices

    mesh = trimesh.Trimesh(*weld_vertices(vertices, faces), process=False)
    if not (mesh.is_watertight and mesh.is_winding_consistent) or not abs(float(mesh.volume)) > 0:
        return None
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _hull_volume(hulls) -> float:
    """Total volume (m^3) of the hulls, overlaps counted twice (as the simulated solid counts them)."""
    import trimesh

    return float(sum(abs(float(trimesh.Trimesh(np.asarray(v, np.float64), np.asarray(f), process=False).volume))
                     for v, f in hulls))


def _features(P: np.ndarray, scale: float) -> np.ndarray:
    """Selection features of world grasp poses: the grasp centre (in object sizes) and the
    approach axis; the closing axis up to sign (a grasp and its flip are the same grasp)."""
    x = P[:, :3, 0] * np.sign(P[:, :3, 0] @ np.array([0.577, 0.578, 0.576]))[:, None]
    return np.concatenate([P[:, :3, 3] / scale, 0.5 * P[:, :3, 2], 0.25 * x], axis=1)


@dataclass
class DatasetPlan:
    """One object's dataset before its trials (:func:`plan_object_dataset`): what the trials need
    and what :func:`finish_object_dataset` turns their results into.  Picklable: a scheduler may
    hand it to other processes, which run slices of its trials (:func:`run_dataset_trials`)."""

    V: np.ndarray
    F: np.ndarray
    gripper: Any  # GripperDescription
    cfg: DatasetCfg
    trial_cfg: Any  # GraspTrialCfg
    obj_poses: np.ndarray  # (k, 4, 4) the object's resting poses
    dirs: np.ndarray  # (D, 3) approach directions
    hulls: list
    cand: dict  # candidate arrays: P, W, C, dir, pose, cone (None when there is none)
    coll: dict  # colliding candidates: P, W, dir, pose
    pick: np.ndarray  # (N,) candidate index of each grasp
    depth: np.ndarray  # (N,) moved back along -z (m)
    lateral: np.ndarray  # (N,) moved along y (m)
    n_first: int  # distinct candidates picked
    P: np.ndarray  # (N, 4, 4) the grasps (world)
    W: np.ndarray  # (N,) open lengths
    draws: dict  # robustness perturbations per grasp: offset (N, K, 3), rotvec (N, K, 3), scales (N, K, 2)
    record: dict
    timings: dict
    scale: float

    @property
    def n_candidates(self) -> int:
        return 0 if self.cand["P"] is None else len(self.cand["P"])

    def pose_of(self, idx: np.ndarray) -> np.ndarray:
        """The object pose index of grasps ``idx``."""
        return self.cand["pose"][self.pick[idx]] if self.n_candidates else np.zeros(len(idx), int)


def _dataset_candidates(V, F, grip, cfg: DatasetCfg, obj_poses, dirs, usable, free: bool, timings: dict,
                        sampling: dict, hull_count: int | None = None, coacd_params: dict | None = None):
    """``(hulls, candidates, colliding)``: the generator's candidates of the pair cone from every
    usable direction in every object pose, and of the wide cone where they are fewer than N."""
    import torch

    from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg
    from graspkit.convex import ConvexCollisionChecker

    t = time.perf_counter()
    gcfg = grip.collision_cfg()
    if hull_count is not None:
        gcfg = gcfg.replace(max_decomposition_hulls=hull_count)
    hulls = ConvexCollisionChecker(V, F, gcfg.max_decomposition_hulls, coacd_params=coacd_params,
                                   max_hull_vertices=gcfg.max_hull_vertices,
                                   max_coacd_faces=gcfg.decomposition_max_faces).hulls
    timings["decomposition"] = timings.get("decomposition", 0.0) + time.perf_counter() - t
    rows = {k: [] for k in ("P", "W", "C", "dir", "pose", "cone")}
    coll = {"P": [], "W": [], "dir": [], "pose": []}
    cones = [cfg.pair_angle] + ([cfg.wide_pair_angle] if cfg.wide_pair_angle > 0 else [])
    for tier, angle in enumerate(cones):
        if tier and sum(len(w) for w in rows["W"]) >= cfg.grasps_per_object:
            break  # enough from the pair cone
        t = time.perf_counter()
        gen_cfg = GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(
            n_sample=cfg.n_sample * (1 + 2 * tier), max_length=grip.max_opening, max_angle=angle, seed=cfg.seed + tier),
            is_filter_ground_collision=not free)
        gen = GraspGenerator(V, F, gen_cfg, gripper_collision_cfg=gcfg, hulls=hulls)
        gen.generate()
        if gen.last_stats is not None:
            sampling[f"{math.degrees(angle):g}"] = {"pairs": int(gen.last_stats.n_pairs),
                                                    "explain": gen.last_stats.explain(gen.cfg.antipodal_sampler_cfg)}
        timings["sampling"] = timings.get("sampling", 0.0) + time.perf_counter() - t
        t = time.perf_counter()
        for pi, T in enumerate(obj_poses):
            for di in np.nonzero(usable)[0]:
                c = gen.candidate_poses(torch.as_tensor(T), dirs[di].tolist(), include_colliding=cfg.keep_collision)
                n = int(c["poses"].shape[0])
                if n:
                    rows["P"].append(c["poses"].cpu().double().numpy())
                    rows["W"].append(c["open_lengths"].cpu().double().numpy())
                    rows["C"].append(c["costs"].cpu().double().numpy())
                    rows["dir"].append(np.full(n, di))
                    rows["pose"].append(np.full(n, pi))
                    rows["cone"].append(np.full(n, angle))
                if cfg.keep_collision and int(c["colliding_poses"].shape[0]):
                    m = int(c["colliding_poses"].shape[0])
                    coll["P"].append(c["colliding_poses"].cpu().double().numpy())
                    coll["W"].append(c["colliding_open_lengths"].cpu().double().numpy())
                    coll["dir"].append(np.full(m, di))
                    coll["pose"].append(np.full(m, pi))
        timings["candidates"] = timings.get("candidates", 0.0) + time.perf_counter() - t
    cat = {k: (np.concatenate(v) if v else None) for k, v in rows.items()}
    cc = {k: (np.concatenate(v) if v else None) for k, v in coll.items()}
    return hulls, cat, cc


def _object_poses(V, F, cfg: DatasetCfg, object_pose) -> tuple[np.ndarray, np.ndarray, str]:
    from sim_eval.physics.evaluator import resting_pose

    if object_pose is not None:
        return np.asarray(object_pose, np.float64)[None], np.ones(1), "given"
    if cfg.stable_poses > 0:
        obj_poses, pose_prob = stable_object_poses(V, F, cfg.stable_poses)
        return obj_poses, pose_prob, "stable"
    return resting_pose(V)[None], np.ones(1), "given"


def plan_object_dataset(vertices: Any, faces: Any, gripper, cfg: DatasetCfg | None = None, trial_cfg=None,
                        object_pose: Any = None) -> DatasetPlan:
    """Everything of one object's dataset but its trials: the object's poses, the candidates
    (decomposition, sampling, the wide cone, finer hulls where none is free), the selection of
    ``cfg.grasps_per_object`` grasps covering directions and surface, their depth and lateral
    offsets, and the robustness perturbations of each (seeded as one run draws them)."""
    from graspkit.gripper import GripperDescription, load_gripper
    from graspkit.mesh import weld_vertices

    from sim_eval.physics.config import GraspTrialCfg

    cfg = DatasetCfg() if cfg is None else cfg
    grip = gripper if isinstance(gripper, GripperDescription) else load_gripper(gripper)
    trial_cfg = GraspTrialCfg.dataset() if trial_cfg is None else trial_cfg
    timings: dict[str, float] = {}
    # a triangle soup (STL read without welding) gets its shared corners: its topology checks
    # (closed or open, pieces, volume) are then the surface's; a mesh without repeats is unchanged
    V, F = weld_vertices(np.asarray(vertices.cpu() if hasattr(vertices, "cpu") else vertices, np.float64),
                         np.asarray(faces.cpu() if hasattr(faces, "cpu") else faces, np.int64))
    scale = float(np.linalg.norm(V.max(0) - V.min(0))) / 2 or 1.0
    obj_poses, pose_prob, pose_kind = _object_poses(V, F, cfg, object_pose)
    dirs = fibonacci_directions(cfg.n_directions)
    free = getattr(trial_cfg, "support", "floor") == "free"  # no support plane: the whole sphere, no ground check
    usable = np.ones(len(dirs), bool) if free else dirs[:, 2] <= cfg.max_upward
    box = grip.collision_cfg()  # the gripper's box model (collision check, finger size for the offsets)
    sampling: dict[str, dict] = {}  # per sampler cone: pairs found, and why rays gave none (the sampler's words)
    hulls, cand, coll = _dataset_candidates(V, F, grip, cfg, obj_poses, dirs, usable, free, timings, sampling)
    hull_error = hull_volume_error(V, F, hulls)
    refined = None
    if cand["P"] is None and cfg.refine_hulls > len(hulls):
        from graspkit.convex import COACD_PARAMS

        finer = dict(COACD_PARAMS, threshold=min(0.02, COACD_PARAMS.get("threshold", 0.03)))
        log.info("no collision-free candidate with %d hulls; decomposing again with %d hulls (threshold %.3f)",
                 len(hulls), cfg.refine_hulls, finer["threshold"])
        hulls2, cand2, coll2 = _dataset_candidates(V, F, grip, cfg, obj_poses, dirs, usable, free, timings, sampling,
                                                   cfg.refine_hulls, finer)
        refined = {"hulls_before": len(hulls), "hull_error_before": hull_error, "hulls": len(hulls2),
                   "hull_error": hull_volume_error(V, F, hulls2), "found": cand2["P"] is not None}
        if cand2["P"] is not None:
            hulls, cand, coll = hulls2, cand2, coll2
            hull_error = refined["hull_error"]
    n_candidates = 0 if cand["P"] is None else len(cand["P"])
    record: dict[str, Any] = {
        "object_poses": obj_poses.tolist(), "object_pose_kind": pose_kind, "object_pose_probability": pose_prob.tolist(),
        "directions": dirs.tolist(), "directions_usable": usable.tolist(), "n_candidates": n_candidates,
        "n_hulls": len(hulls), "hull_error": hull_error, "refined": refined,
        "candidates_by_cone_deg": ({f"{math.degrees(a):g}": int(c) for a, c in zip(*np.unique(cand["cone"], return_counts=True))}
                                   if n_candidates else {}),
        "depth_jitter_m": cfg.depth_jitter * box.finger_length,
        "sampling": sampling, "pieces": _pieces(V, F),
    }
    # select, the quota shared evenly between (pose, direction) groups, covering directions and surface
    t = time.perf_counter()
    if n_candidates:
        groups = cand["pose"] * len(dirs) + cand["dir"]
        pick = select_covering(_features(cand["P"], scale), groups, cfg.grasps_per_object, first=cand["C"])
    else:
        pick = np.zeros(0, int)
    n_first = len(pick)
    # repeats shared between the same (pose, direction) groups as the first uses
    pick, depth = depth_draws(pick, cfg.grasps_per_object, cfg, box.finger_length,
                              groups=cand["pose"][pick] * len(dirs) + cand["dir"][pick] if n_candidates else None)
    lateral = lateral_draws(n_first, len(pick), cfg, box.y_thickness)
    timings["selection"] = time.perf_counter() - t
    P = moved_back(cand["P"][pick], depth, lateral) if n_candidates else np.zeros((0, 4, 4))
    W = np.clip(cand["W"][pick], 0.0, grip.max_opening) if n_candidates else np.zeros(0)
    plan = DatasetPlan(V, F, grip, cfg, trial_cfg, obj_poses, dirs, hulls, cand, coll, np.asarray(pick, int),
                       np.asarray(depth), np.asarray(lateral), int(n_first), P, W, {}, record, timings, scale)
    plan.draws = _robustness_draws(plan)
    return plan


def _robustness_draws(plan: DatasetPlan) -> dict:
    """Each grasp's K perturbations, drawn per object pose over its grasps in order (seeded)."""
    n, K = len(plan.P), plan.cfg.robustness
    out = {"offset": np.zeros((n, K, 3)), "rotvec": np.zeros((n, K, 3)), "scales": np.ones((n, K, 2))}
    if not K or not n:
        return out
    poses = plan.pose_of(np.arange(n))
    for pi in range(len(plan.obj_poses)):
        sel = np.nonzero(poses == pi)[0]
        if len(sel):
            d = perturbation_draws(len(sel), K, plan.cfg, seed=plan.cfg.seed * 1000003 + pi)
            for key in out:
                out[key][sel] = d[key]
    return out


def plan_evaluator(plan: DatasetPlan, pose_index: int):
    """The MuJoCo evaluator of ``plan``'s object in its pose ``pose_index`` (its own floor contact)."""
    from sim_eval.physics.evaluator import GraspEvaluator

    return GraspEvaluator(plan.V, plan.F, gripper=plan.gripper, object_pose=plan.obj_poses[pose_index],
                          trial_cfg=plan.trial_cfg, hulls=plan.hulls)


def run_dataset_trials(plan: DatasetPlan, indices: Any = None, workers: int = 1, progress=None,
                       evaluators: dict | None = None) -> dict:
    """The trials of ``plan``'s grasps ``indices`` (default all; one evaluator per object pose,
    kept in ``evaluators`` when given): ``{"indices", "results" (TrialResult each), "robustness"
    (fraction of the K perturbed re-runs that held, NaN without), "trials", "seconds"}``.  Every
    trial starts from a reset state, so any split of the grasps gives the same results."""
    t0 = time.perf_counter()
    idx = np.arange(len(plan.P)) if indices is None else np.asarray(indices, int)
    evaluators = {} if evaluators is None else evaluators
    K = plan.cfg.robustness
    results: list = [None] * len(idx)
    robust = np.full(len(idx), np.nan)
    trials = 0
    total = len(idx) * (1 + K)
    poses = plan.pose_of(idx)
    for pi in range(len(plan.obj_poses)):
        local = np.nonzero(poses == pi)[0]
        if not len(local):
            continue
        sel = idx[local]
        if pi not in evaluators:
            evaluators[pi] = plan_evaluator(plan, pi)
        ev = evaluators[pi]
        for j, r in zip(local, ev.evaluate(plan.P[sel], plan.W[sel], workers=workers)):
            results[j] = r
        trials += len(sel)
        if progress is not None:
            progress(trials, total)
        if K:
            PP = perturbed_poses(np.repeat(plan.P[sel], K, axis=0), plan.draws["offset"][sel].reshape(-1, 3),
                                 plan.draws["rotvec"][sel].reshape(-1, 3))
            rr = ev.evaluate(PP, np.repeat(plan.W[sel], K), workers=workers, scales=plan.draws["scales"][sel].reshape(-1, 2))
            trials += len(rr)
            robust[local] = np.array([r.success for r in rr], float).reshape(len(sel), K).mean(1)
            if progress is not None:
                progress(trials, total)
    return {"indices": idx, "results": results, "robustness": robust, "trials": trials,
            "seconds": time.perf_counter() - t0}


def finish_object_dataset(plan: DatasetPlan, parts: Sequence[dict], physics: dict | None = None,
                          started: float | None = None) -> tuple[dict, dict]:
    """``(record, arrays)`` of ``plan`` from its trials' ``parts`` (:func:`run_dataset_trials`
    results covering every grasp once, in any order); ``physics``: :func:`object_physics` when
    already measured (else from a fresh evaluator)."""
    cfg, trial_cfg, P, cand, pick = plan.cfg, plan.trial_cfg, plan.P, plan.cand, plan.pick
    results: list = [None] * len(P)
    robust = np.full(len(P), np.nan)
    trials_run, sim_s = 0, 0.0
    for part in parts:
        for i, r, rb in zip(part["indices"], part["results"], part["robustness"]):
            results[i], robust[i] = r, rb
        trials_run += part["trials"]
        sim_s += part["seconds"]
    if any(r is None for r in results):
        raise ValueError(f"finish_object_dataset: {sum(r is None for r in results)} grasp(s) have no trial result")
    timings = dict(plan.timings, simulation=sim_s)
    timings["total"] = (time.perf_counter() - started) if started is not None else sum(timings.values())
    physics = object_physics(plan.V, plan.F, plan_evaluator(plan, 0)) if physics is None else physics
    n_candidates = plan.n_candidates
    arrays = _label_arrays(P, plan.W, cand, pick, results, robust, plan.obj_poses, plan.dirs, n_candidates,
                           trial_cfg.shake, trial_cfg)
    arrays["depth_offset"] = plan.depth
    arrays["lateral_offset"] = plan.lateral
    record = dict(plan.record)
    record["distinct_candidates"] = int(plan.n_first)
    arrays["pair_cone"] = cand["cone"][pick] if n_candidates else np.zeros(0)
    arrays.update(_collision_arrays(plan))
    succ = arrays["success"]
    dir_pos = np.unique(arrays["direction_index"][succ]) if len(succ) else np.zeros(0, int)
    record.update({
        "physics": physics, "support": getattr(trial_cfg, "support", "floor"), "trials": int(trials_run),
        "grasps": int(len(P)), "positives": int(succ.sum()),
        "negatives": int(len(P) - succ.sum()), "object_in_gripper": int(arrays["object_in_gripper"].sum()),
        "marginal": int(marginal_labels(arrays["margin"], arrays["robustness"]).sum()),
        "directions_with_candidates": int(len(np.unique(cand["dir"]))) if n_candidates else 0,
        "directions_with_positives": int(len(dir_pos)),
        "outcomes": {o: int(c) for o, c in zip(*np.unique(arrays["outcome"], return_counts=True))} if len(P) else {},
        "robustness_histogram": (np.histogram(robust[np.isfinite(robust)], bins=10, range=(0, 1))[0].tolist()
                                 if cfg.robustness and len(P) else None),
        "timings": {k: round(v, 4) for k, v in timings.items()},
        "trials_per_s": round(trials_run / timings["simulation"], 2) if timings["simulation"] > 0 and trials_run else None,
    })
    return record, arrays


def _collision_arrays(plan: DatasetPlan) -> dict:
    """Up to N of the candidates the collision check rejected, covering directions and surface."""
    coll, dirs = plan.coll, plan.dirs
    if not plan.cfg.keep_collision or coll["P"] is None:
        return {}
    k = min(len(coll["P"]), plan.cfg.grasps_per_object)
    cpick = select_covering(_features(coll["P"], plan.scale), coll["pose"] * len(dirs) + coll["dir"], k)
    return {"collision_transforms": _object_frame(coll["P"][cpick], plan.obj_poses[coll["pose"][cpick]]),
            "collision_open_length": np.clip(coll["W"][cpick], 0.0, plan.gripper.max_opening),
            "collision_direction_index": coll["dir"][cpick].astype(np.int32),
            "collision_pose_index": coll["pose"][cpick].astype(np.int32)}


def build_object_dataset(vertices: Any, faces: Any, gripper, cfg: DatasetCfg | None = None, trial_cfg=None,
                         object_pose: Any = None, workers: int = 1, progress=None) -> tuple[dict, dict]:
    """The dataset of one object: ``(record, arrays)``.

    Candidates: the generator's collision-free grasps from each of ``cfg.n_directions``
    approach directions (minus the ones from below the support plane), with the object at rest
    in its given pose (or in each stable pose).  ``cfg.grasps_per_object`` of them are chosen to
    cover directions and surface (:func:`select_covering`), simulated with ``trial_cfg``
    (default: the dataset trial protocol, shake included) and kept with their outcome: failures
    are negatives.  ``progress(done, total)`` is called as trials finish.  The three steps,
    :func:`plan_object_dataset`, :func:`run_dataset_trials` and :func:`finish_object_dataset`,
    can run in different processes (``graspkit dataset`` spreads the trials over its workers)."""
    t_start = time.perf_counter()
    plan = plan_object_dataset(vertices, faces, gripper, cfg, trial_cfg, object_pose)
    evaluators: dict = {}
    part = run_dataset_trials(plan, workers=workers, progress=progress, evaluators=evaluators)
    physics = object_physics(plan.V, plan.F, evaluators[0] if 0 in evaluators else plan_evaluator(plan, 0))
    return finish_object_dataset(plan, [part], physics, started=t_start)


def _pieces(V: np.ndarray, F: np.ndarray) -> int:
    """Connected pieces of the mesh (a grasp holds one piece: many small ones are hard to grasp)."""
    import trimesh

    return int(trimesh.Trimesh(V, F, process=False).body_count)


def _object_frame(P: np.ndarray, T_obj: np.ndarray) -> np.ndarray:
    """World grasp poses ``P (n, 4, 4)`` in the object's mesh frame (``T_obj (n, 4, 4)``)."""
    return np.linalg.inv(T_obj) @ P


#: the motions a trial measures, by their ``arrays`` names (h5: ``object_motion_during_*``)
MOTION_KEYS = ("motion_closing_linear", "motion_closing_angular", "motion_shaking_linear", "motion_shaking_angular")
#: outcomes whose trial ran the close to its end (unstable: only when the trial says so)
_CLOSED = ("success", "slipped", "dropped", "missed")
#: outcomes whose trial ran the whole lift, hold and shake with the object in the hand: the trial
#: stops only when the object leaves the hand (``dropped``), and both end with a finger on it
_SHAKEN = ("success", "slipped")


def measured_motions(result, shake: bool) -> dict[str, float]:
    """The object's motion in the hand during the close and the shake as the trial ``result``
    measured it (:data:`MOTION_KEYS`, m and rad), NaN where it was not measured: a trial's
    defaults are 0, which a dataset must not pass off as "did not move".  ``shake``: the trial
    configuration's.  Closing: measured once the close ran to its end (every outcome but
    ``collision_at_start``, which never closed, and ``unstable``).  Shaking: measured when the
    shake ran with the object in the hand (``success``, ``slipped``); never for ``missed``,
    ``collision_at_start``, ``unstable`` or ``dropped`` (dropped in the lift or hold, or lying
    on the floor through the shake).  A result that says itself (``closing_measured``,
    ``shaking_measured``) is taken at its word."""
    closed = getattr(result, "closing_measured", None)
    if closed is None:
        closed = result.outcome in _CLOSED
    shaken = getattr(result, "shaking_measured", None)
    if shaken is None:
        shaken = bool(shake) and result.outcome in _SHAKEN
    out = {}
    for key in MOTION_KEYS:
        ok = shaken if "shaking" in key else closed
        out[key] = float(getattr(result, key)) if ok else math.nan
    return out


def marginal_labels(margin: np.ndarray, robustness: np.ndarray) -> np.ndarray:
    """(N,) True where a label is marginal: its margin within ``MARGINAL`` of the thresholds, or
    some but not all of its perturbed re-runs held."""
    from sim_eval.physics.trial import MARGINAL

    m, r = np.asarray(margin, np.float64), np.asarray(robustness, np.float64)
    return (np.isfinite(m) & (np.abs(m) < MARGINAL)) | (np.isfinite(r) & (r > 0) & (r < 1))


def _label_arrays(P, W, cand, pick, results, robust, obj_poses, dirs, n_candidates, shake,
                  trial_cfg=None) -> dict[str, np.ndarray]:
    from sim_eval.physics.trial import label_margins

    def field(name, default=0.0, dtype=np.float64):
        return np.array([getattr(r, name, default) for r in results], dtype=dtype)

    motions = [measured_motions(r, shake) for r in results]

    pose_idx = cand["pose"][pick].astype(np.int32) if n_candidates else np.zeros(0, np.int32)
    dir_idx = cand["dir"][pick].astype(np.int32) if n_candidates else np.zeros(0, np.int32)
    return {
        "transforms": _object_frame(P, obj_poses[pose_idx]) if len(P) else np.zeros((0, 4, 4)),
        "world_transforms": P,
        "open_length": np.asarray(W, np.float64),
        "cost": cand["C"][pick] if n_candidates else np.zeros(0),
        "pose_index": pose_idx,
        "direction_index": dir_idx,
        "approach": dirs[dir_idx] if len(dir_idx) else np.zeros((0, 3)),
        "outcome": np.array([r.outcome for r in results], dtype="U24"),
        "success": np.array([r.success for r in results], bool),
        "lift_height": field("lift_height"),
        "object_in_gripper": np.array([getattr(r, "object_in_gripper", r.success) for r in results], bool),
        **{k: np.array([m[k] for m in motions], np.float64) for k in MOTION_KEYS},
        "robustness": robust,
        "margin": label_margins(results, trial_cfg) if trial_cfg is not None else np.full(len(results), np.nan),
    }


def object_physics(V, F, ev) -> dict:
    """The object as MuJoCo simulated it, read back from the compiled model of the evaluator
    ``ev``, in the object's mesh frame (the object body's frame: its hulls are geoms at their
    mesh-frame coordinates): ``mass`` (kg), ``com`` (m), ``inertia`` (3 x 3, kg m^2, about the
    centre of mass: R diag(I) R^T of the body's principal moments I and axes R), ``volume`` (m^3:
    the hulls', overlaps counted twice: the solid the mass is spread over), ``density``
    (kg/m^3, the density MuJoCo's mass came from: the configured one, or mass / volume when the
    trial sets the mass) and ``friction``; and the mesh's own ``mesh_volume``, ``mesh_com``,
    ``mesh_inertia`` (about its centre of mass, at ``density``) where the mesh is closed (None
    where it is open: a surface has no volume).  ``mass = density x volume``."""
    import mujoco

    model, b = ev.model, int(ev.index.object_body)
    mass = float(model.body_mass[b])
    com = np.array(model.body_ipos[b], np.float64) + getattr(ev, "body_in_mesh", 0.0)  # body frame -> mesh frame
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(model.body_iquat[b], np.float64))
    R = R.reshape(3, 3)
    inertia = R @ np.diag(np.asarray(model.body_inertia[b], np.float64)) @ R.T
    inertia = 0.5 * (inertia + inertia.T)  # symmetric to the last bit
    volume = _hull_volume(ev.hulls)
    cfg = ev.trial_cfg
    density = float(cfg.object_density) if cfg.object_mass is None else mass / volume
    out = {"mass": mass, "density": density, "friction": float(cfg.friction), "com": com.tolist(),
           "inertia": inertia.tolist(), "volume": volume, "mass_from": "density" if cfg.object_mass is None else "mass",
           "mesh_volume": None, "mesh_com": None, "mesh_inertia": None}
    mesh = _closed_mesh(V, F)
    if mesh is not None:
        mesh.density = density
        out.update(mesh_volume=float(mesh.volume), mesh_com=np.asarray(mesh.center_mass, np.float64).tolist(),
                   mesh_inertia=np.asarray(mesh.moment_inertia, np.float64).tolist())
    return out
