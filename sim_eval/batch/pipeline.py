"""One object through the whole pipeline: mesh → hulls → pairs → ranked grasps → trials.

``run_object`` is the unit of work of ``graspkit evaluate``, ``graspkit demo`` and the batch
runner: it returns a JSON-able record (settings, timings, counts, every tried grasp) and the
arrays worth keeping (``grasps.npz``).  Logging to Rerun happens only when asked, after the
math, from the returned data.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["ObjectJob", "run_object", "load_object", "load_obstacles", "generator_cfg"]

RECORD_VERSION = 2  # 2: the gripper.yaml copy (gripper_yaml), its file and digest


@dataclass
class ObjectJob:
    """What to run for one object."""

    mesh: str  # a mesh file, or a single-object URDF (mesh and scale are read from it)
    scale: float | tuple = 1.0
    gripper: str = "franka_hand"
    top_k: int = 10
    workers: int = 1
    approach: tuple = (0.0, 0.0, -1.0)
    n_sample: int = 20000
    name: str | None = None
    record: bool = False  # keep decimated trajectories (for Rerun)
    settings: dict = field(default_factory=dict)
    robot: str | None = None  # the arm in the loop: a robot URDF with this gripper in it (the gripper's root_link)
    robot_base: tuple | None = None  # (x, y, z, yaw) of the robot's base, the object resting at the origin
    robot_seed: tuple | None = None  # the IK seed (the arm's joints)
    reach_weight: float = 1.0  # weight of the arm's reachability cost in the ranking (sim_eval.arm.rank)
    obstacles: tuple = ()  # mesh files of static obstacles, in the world of the object resting at the origin

    @property
    def object_name(self) -> str:
        return self.name or Path(self.mesh).stem


def load_object(mesh: str | Path, scale: Any = 1.0):
    """``(vertices, triangles, scale)`` of a mesh file or of a URDF's collision mesh."""
    from graspkit import load_mesh

    path = Path(mesh)
    if path.suffix.lower() == ".urdf":
        from sim_eval.assets import load_urdf_object

        v, f, s, _ = load_urdf_object(path)
        return v, f, s
    v, f = load_mesh(path, scale=scale)
    return v, f, scale


def load_obstacles(paths, gripper) -> list:
    """Static obstacles ``(hulls, identity)`` of mesh files in the world frame: each one's convex
    decomposition (CoACD, cached as an object's is)."""
    from graspkit import load_mesh
    from graspkit.convex import ConvexCollisionChecker

    out = []
    for p in paths:
        v, f = load_mesh(p)
        out.append((ConvexCollisionChecker(v, f, gripper.collision_cfg().max_decomposition_hulls).hulls, np.eye(4)))
    return out


def generator_cfg(n_sample: int, gripper):
    """The generator configuration of a pipeline run: ``n_sample`` rays, pairs up to the
    gripper's largest opening, the rest default."""
    from graspkit import AntipodalSamplerCfg, GraspGeneratorCfg

    return GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=n_sample, max_length=gripper.max_opening))


def _arm_outputs(record: dict, arrays: dict, ev, job: ObjectJob, results, arm_rank: dict, ranking) -> None:
    """What the arm adds to a run's record and arrays: per trial its place in the generator's
    ranking and its reachability cost, the arm's joints and the hand root's simulated pose, counts."""
    for i, tr in enumerate(record["trials"]):
        rc = float(arm_rank["reach_cost"][i])
        tr.update(generator_rank=int(arm_rank["generator_rank"][i]), generator_cost=float(arm_rank["generator_cost"][i]),
                  reach_cost=rc if np.isfinite(rc) else None)
    J = len(ev.arm.joint_names)
    arrays["arm_joint_names"] = np.array(ev.arm.joint_names, dtype=np.str_)
    arrays["arm_joints"] = np.array([r.arm_joints for r in results], np.float64).reshape(-1, J)
    arrays["root_link_poses"] = np.array([r.root_link_pose for r in results], np.float64).reshape(-1, 4, 4)
    arrays["generator_ranks"] = arm_rank["generator_rank"].astype(np.int64)
    arrays["reach_costs"] = arm_rank["reach_cost"].astype(np.float32)
    unreachable = int(sum(r.outcome == "unreachable" for r in results))
    record["counts"]["unreachable"] = unreachable  # kept in "trials" (the list), never simulated
    record["robot"] = {"urdf": str(job.robot), "base": list(map(float, job.robot_base or (0, 0, 0, 0))),
                       "seed": ev.robot_seed.tolist(), "joints": list(ev.arm.joint_names), "unreachable": unreachable,
                       "assessed": int(len(ranking.order)), "reach_weight": ranking.weight}


def run_object(job: ObjectJob) -> tuple[dict, dict[str, np.ndarray], dict]:
    """Run ``job``; returns ``(record, arrays, extras)``.  ``extras`` holds what a logger needs
    (mesh, hulls, pairs, trial trajectories) and is not meant for disk."""
    from graspkit import GraspGenerator
    from graspkit.gripper import load_gripper

    from sim_eval.physics.evaluator import GraspEvaluator

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    v, f, scale = load_object(job.mesh, job.scale)
    timings["load"] = time.perf_counter() - t0
    grip = load_gripper(job.gripper)
    t = time.perf_counter()
    obstacles = load_obstacles(job.obstacles, grip)
    ev = GraspEvaluator(v, f, gripper=grip, robot=job.robot, robot_base=job.robot_base, robot_seed=job.robot_seed,
                        obstacles=obstacles)
    timings["decomposition_and_compile"] = time.perf_counter() - t
    timings["compile"] = ev.compile_time
    cfg = generator_cfg(job.n_sample, grip)
    gen = GraspGenerator(v, f, cfg, gripper_collision_cfg=grip.collision_cfg(), hulls=ev.hulls)
    t = time.perf_counter()
    pairs = gen.generate()
    timings["sampling"] = time.perf_counter() - t
    t = time.perf_counter()
    ok, poses, widths, costs = gen.get_valid_grasp_poses(ev.object_pose, list(job.approach))
    timings["collision_and_ranking"] = time.perf_counter() - t
    k = min(job.top_k, int(poses.shape[0]))
    P, W, C = poses[:k].cpu().numpy(), widths[:k].cpu().numpy(), costs[:k].cpu().numpy()
    t = time.perf_counter()
    if ev.arm is None:
        results = ev.evaluate(P, W, workers=job.workers, record=job.record) if k else []
    else:  # the arm ranks the first 5 x top_k: the top-k budget goes to the best it reaches, unreachable ones kept
        from sim_eval.arm.rank import arm_trials

        Pa, Wa, Ca = poses.cpu().numpy(), widths.cpu().numpy(), costs.cpu().numpy()
        order, results, ranking = arm_trials(ev, Pa, Wa, Ca, job.top_k, workers=job.workers, record=job.record,
                                             weight=job.reach_weight)
        P, W = Pa[order], Wa[order]
        C = np.where(ranking.reachable[order], ranking.cost[order], Ca[order])  # the combined cost where reachable
        arm_rank = {"generator_rank": order, "generator_cost": Ca[order], "reach_cost": ranking.reach_cost[order]}
        k = len(results)
    timings["simulation"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    best = next((i for i, r in enumerate(results) if r.success), None)
    # with an arm, the top-1 and the precision are the reachable grasps' (the unreachable ones had no trial)
    reached = [r for r in results if r.outcome != "unreachable"] if ev.arm is not None else results
    succ = np.array([r.success for r in results], bool)
    record = {
        "version": RECORD_VERSION,
        "object": job.object_name,
        "mesh": str(Path(job.mesh).resolve()),
        "scale": scale if np.isscalar(scale) else list(map(float, scale)),
        "gripper": grip.name,
        "gripper_file": str(grip.source),
        "gripper_sha256": grip.digest,
        "gripper_yaml": grip.yaml_text,  # the description as the trials used it
        "approach": list(map(float, job.approach)),
        "object_pose": ev.object_pose.tolist(),
        "settings": {"top_k": job.top_k, "n_sample": job.n_sample, "workers": job.workers,
                     "generator": cfg.to_dict(), "trial": ev.trial_cfg.to_dict(), **job.settings},
        "counts": {"pairs": int(pairs.shape[0]), "collision_free_poses": int(poses.shape[0]),
                   "candidates_checked": int(getattr(gen, "last_n_checked", 0)), "trials": len(reached),
                   "successes": int(succ.sum())},
        "top1_outcome": reached[0].outcome if reached else None,
        "top_k_precision": float(np.mean([r.success for r in reached])) if reached else None,
        "best_rank": best,
        "timings": {key: round(val, 4) for key, val in timings.items()},
        "trials": [
            {"rank": i, "cost": float(C[i]), "open_length": float(W[i]), "pose": P[i].tolist(), **r.to_dict()}
            for i, r in enumerate(results)
        ],
    }
    if job.obstacles:
        record["obstacles"] = [str(Path(o).resolve()) for o in job.obstacles]
    arrays = {
        "poses": P.astype(np.float32), "open_lengths": W.astype(np.float32), "costs": C.astype(np.float32),
        "success": succ, "outcomes": np.array([r.outcome for r in results], dtype="U24"),
        "object_pose": ev.object_pose.astype(np.float64),
        "gripper_yaml": np.array(grip.yaml_text), "gripper_sha256": np.array(grip.digest),
    }
    if ev.arm is not None:
        _arm_outputs(record, arrays, ev, job, results, arm_rank, ranking)
    extras = {"vertices": ev.vertices, "triangles": ev.triangles, "hulls": ev.hulls, "pairs": pairs.cpu().numpy(),
              "object_pose": ev.object_pose, "results": results, "gripper": grip,
              "obstacles": obstacles, "all_poses": poses.cpu().numpy(), "all_widths": widths.cpu().numpy(),
              "all_costs": costs.cpu().numpy()}
    return record, arrays, extras
