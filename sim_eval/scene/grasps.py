"""Grasps among neighbours: candidates checked against every object of the scene, labelled in
MuJoCo with the neighbours as free bodies, and the two finger contacts of each.

For each object of a settled scene: the generator's candidates from every approach direction
above the table (a Fibonacci set, ``max_upward`` as in datasets), with the box model checked
against the object's own hulls, the other objects' hulls (moved into its frame) and the table
(the generator's ground check: the table top is z = 0); ``grasps_per_object`` of them chosen to
cover directions and surface (:func:`~sim_eval.dataset.build.select_covering`); then one trial
each (:meth:`GraspTrialCfg.dataset` with support ``"floor"``) with the other objects present as
free bodies.  The label is whether the target ends in the hand (``object_in_gripper``), beside the
outcome and how far the neighbours were pushed.
"""
from __future__ import annotations

import logging
import math
import time
from typing import Sequence

import numpy as np

from sim_eval.scene.place import PlacedObject

log = logging.getLogger(__name__)

__all__ = ["neighbour_hulls", "scene_candidates", "contact_points", "label_scene_grasps"]

MOTIONS = ("motion_closing_linear", "motion_closing_angular", "motion_shaking_linear", "motion_shaking_angular")


def neighbour_hulls(objects: Sequence[PlacedObject], k: int) -> list:
    """The hulls of every object but ``k``, in object ``k``'s frame."""
    inv = np.linalg.inv(objects[k].pose)
    out = []
    for j, ob in enumerate(objects):
        if j == k:
            continue
        T = inv @ ob.pose
        out += [(hv @ T[:3, :3].T + T[:3, 3], hf) for hv, hf in ob.hulls]
    return out


def scene_candidates(objects: Sequence[PlacedObject], k: int, gripper, n: int, n_directions: int = 24,
                     max_upward: float = 0.7, n_sample: int = 3000, seed: int = 0, timings: dict | None = None,
                     pair_angle: float = math.radians(15.0), wide_pair_angle: float = math.radians(40.0)) -> dict:
    """Up to ``n`` collision-free candidates on object ``k`` among the others: ``{"P" (n, 4, 4)
    world grasp frames, "W" (n,) open lengths, "C" costs, "dir" direction index, "checked"}``.
    Pairs of the generator's 15 deg cone first; where they give fewer than ``n`` candidates, also
    those of a ``wide_pair_angle`` cone with 3 x the rays (as datasets do: a rod lying on the table
    has no 15 deg pair its fingertips can reach above the table)."""
    import torch

    from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg
    from sim_eval.dataset.build import _features, fibonacci_directions, select_covering

    timings = {} if timings is None else timings
    ob = objects[k]
    gcfg = gripper.collision_cfg()
    hulls = list(ob.hulls) + neighbour_hulls(objects, k)
    dirs = fibonacci_directions(n_directions)
    usable = np.nonzero(dirs[:, 2] <= max_upward)[0]
    T = torch.as_tensor(ob.pose)
    rows = {"P": [], "W": [], "C": [], "dir": []}
    checked = 0
    cones = [pair_angle] + ([wide_pair_angle] if wide_pair_angle > 0 else [])
    for tier, angle in enumerate(cones):
        if tier and sum(len(w) for w in rows["W"]) >= n:
            break
        t0 = time.perf_counter()
        gen_cfg = GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(
            n_sample=n_sample * (1 + 2 * tier), max_length=gripper.max_opening, max_angle=angle, seed=seed + tier),
            is_filter_ground_collision=True)
        gen = GraspGenerator(ob.vertices, ob.faces, gen_cfg, gripper_collision_cfg=gcfg, hulls=hulls)
        gen.generate()
        t1 = time.perf_counter()
        for di in usable:
            c = gen.candidate_poses(T, dirs[di].tolist())
            checked += int(c["n_checked"])
            m = int(c["poses"].shape[0])
            if m:
                rows["P"].append(c["poses"].cpu().double().numpy())
                rows["W"].append(c["open_lengths"].cpu().double().numpy())
                rows["C"].append(c["costs"].cpu().double().numpy() + tier)  # the narrow cone's first
                rows["dir"].append(np.full(m, di))
        timings["sampling"] = timings.get("sampling", 0.0) + t1 - t0
        timings["candidates"] = timings.get("candidates", 0.0) + time.perf_counter() - t1
    if not rows["P"]:
        return {"P": np.zeros((0, 4, 4)), "W": np.zeros(0), "C": np.zeros(0), "dir": np.zeros(0, int), "checked": checked}
    cat = {key: np.concatenate(v) for key, v in rows.items()}
    scale = float(np.linalg.norm(ob.vertices.max(0) - ob.vertices.min(0))) / 2 or 1.0
    pick = select_covering(_features(cat["P"], scale), cat["dir"], n, first=cat["C"])
    out = {key: v[pick] for key, v in cat.items()}
    out["W"] = np.clip(out["W"], 0.0, gripper.max_opening)
    out["checked"] = checked
    return out


def contact_points(vertices: np.ndarray, faces: np.ndarray, pose: np.ndarray, grasps: np.ndarray,
                   open_lengths: np.ndarray, reach: float, pad_length: float = 0.0, pad_width: float = 0.0,
                   rows: int = 5, cols: int = 3) -> np.ndarray:
    """``(N, 2, 3)`` world points where the pads first touch the object as they close: from a
    ``rows x cols`` grid over each pad's face (``pad_length`` along the approach, ``pad_width``
    along grasp y, centred on the grasp frame), ``open_lengths / 2 + reach`` out on either side,
    rays along the closing axis toward the other pad (open3d ray casts on the placed mesh); the
    nearest hit of a pad's grid is its contact.  NaN where no ray of a pad hits the object before
    the grasp centre (a grasp that misses)."""
    import open3d as o3d

    V = np.asarray(vertices, np.float64) @ pose[:3, :3].T + pose[:3, 3]
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(np.asarray(faces, np.uint32)))
    G = np.asarray(grasps, np.float64).reshape(-1, 4, 4)
    if not len(G):
        return np.zeros((0, 2, 3))
    zs = np.linspace(-0.5, 0.5, rows) * pad_length if rows > 1 else np.zeros(1)
    ys = np.linspace(-0.5, 0.5, cols) * pad_width if cols > 1 else np.zeros(1)
    grid = np.array([(y, z) for z in zs for y in ys])  # (M, 2)
    o, x, y, z = G[:, :3, 3], G[:, :3, 0], G[:, :3, 1], G[:, :3, 2]
    faces_at = o[:, None] + grid[None, :, :1] * y[:, None] + grid[None, :, 1:] * z[:, None]  # (N, M, 3)
    half = 0.5 * np.asarray(open_lengths, np.float64)
    out = np.full((len(G), 2, 3), np.nan)
    for side, sign in ((0, 1.0), (1, -1.0)):
        start = faces_at + (sign * (half + reach))[:, None, None] * x[:, None]
        d = np.broadcast_to(-sign * x[:, None], start.shape)
        rays = np.concatenate([start, d], axis=-1).reshape(-1, 6).astype(np.float32)
        t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64).reshape(len(G), -1)
        t[~(t <= (half + reach)[:, None])] = np.inf  # past the grasp centre: not this pad's contact
        best = t.argmin(axis=1)
        tb = t[np.arange(len(G)), best]
        hit = np.isfinite(tb)
        pts = start[np.arange(len(G)), best] + tb[:, None] * d[np.arange(len(G)), best]
        out[hit, side] = pts[hit]
    return out


def label_scene_grasps(objects: Sequence[PlacedObject], k: int, gripper, cand: dict, trial_cfg,
                       workers: int = 1) -> dict:
    """Trials of object ``k``'s candidates with the other objects present: per grasp ``outcome``,
    ``success``, ``object_in_gripper``, ``neighbour_motion`` (m), ``lift_height`` and ACRONYM's motions."""
    from sim_eval.physics.evaluator import GraspEvaluator

    ob = objects[k]
    n = len(cand["P"])
    if not n:
        return {"outcome": np.zeros(0, "U24"), "success": np.zeros(0, bool), "object_in_gripper": np.zeros(0, bool),
                "neighbour_motion": np.zeros(0), "lift_height": np.zeros(0), "mass": math.nan,
                **{key: np.zeros(0) for key in MOTIONS}}
    others = [(o.hulls, o.pose) for j, o in enumerate(objects) if j != k]
    ev = GraspEvaluator(ob.vertices, ob.faces, gripper=gripper, object_pose=ob.pose, trial_cfg=trial_cfg,
                        hulls=ob.hulls, neighbours=others)
    res = ev.evaluate(cand["P"], cand["W"], workers=workers)

    def field(name, dtype=np.float64):
        return np.array([getattr(r, name) if getattr(r, name) is not None else np.nan for r in res], dtype)

    out = {"outcome": np.array([r.outcome for r in res], "U24"), "success": field("success", bool),
           "object_in_gripper": field("object_in_gripper", bool), "neighbour_motion": field("neighbour_motion"),
           "lift_height": field("lift_height"), "mass": float(ev.index.object_mass)}
    for key in MOTIONS:
        out[key] = field(key)
    return out
