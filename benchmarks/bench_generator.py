"""Speed and correctness figures of the grasp generator (issue A). Prints JSON.

Object: pybullet_data/objects/mug.obj (scale 1), default configs, identity object pose,
approach (0, 0, -1).  Cold figures use a fresh cache folder; warm ones the same folder again.
The dense baseline (every gripper surface point against every hull plane, the reference's
method) runs on a slice of the same candidate poses in the same process.
"""
from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _t(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> dict:
    import logging

    logging.disable(logging.WARNING)
    import pybullet_data
    import trimesh

    from benchmarks.exact_reference import agreement
    from graspkit import GraspGenerator, GripperCollisionChecker, load_mesh
    from graspkit.convex import decompose
    from graspkit.frames import deviated_directions, grasp_frames

    data = Path(pybullet_data.getDataPath())
    os.environ["GRASPKIT_CACHE_DIR"] = tempfile.mkdtemp(prefix="graspkit-bench-")
    v, f = load_mesh(data / "objects" / "mug.obj")
    out: dict = {"object": "pybullet_data/objects/mug.obj", "device": "cpu", "torch_threads": torch.get_num_threads()}

    # decomposition cold / warm (through the generator's checker: 16 hulls by default)
    gen = GraspGenerator(v, f)
    _, out["decomposition_cold_s"] = _t(lambda: gen.collision_checker)
    out["n_hulls"] = len(gen.hulls)
    gen_warm = GraspGenerator(v, f)
    _, out["decomposition_warm_s"] = _t(lambda: gen_warm.collision_checker)
    assert gen_warm.collision_checker.convex.from_cache

    _, out["generate_cold_s"] = _t(gen.generate)
    _, out["generate_warm_s"] = _t(gen_warm.generate)
    out["n_pairs"] = int(gen_warm.antipodal_pairs.shape[0])
    gen_warm.get_grasp_poses(torch.eye(4), [0, 0, -1])  # warm-up of torch kernels
    (ok, pose, width), out["get_grasp_poses_s"] = _t(lambda: gen_warm.get_grasp_poses(torch.eye(4), [0, 0, -1]))
    out["grasp_found"] = bool(ok)
    out["best_open_length"] = round(float(width), 4)
    out["warm_generate_plus_get_grasp_poses_s"] = out["generate_warm_s"] + out["get_grasp_poses_s"]
    out["timings_breakdown_s"] = {k: round(x, 4) for k, x in gen_warm.timings.items()}

    # collision stage alone on the same candidates, and the dense baseline
    cfg = gen_warm.cfg
    dirs = deviated_directions(torch.tensor([0.0, 0.0, -1.0]), cfg.n_deviated_approach_directions, cfg.max_deviation_angle / 2)
    poses, widths, _, _ = grasp_frames(gen_warm.antipodal_pairs, dirs, cfg.max_deviation_angle)
    checker = gen_warm.collision_checker
    checker.query(torch.eye(4), poses, widths)
    reps = []
    for _ in range(3):
        (fast_col, _), dt = _t(lambda: checker.query(torch.eye(4), poses, widths))
        reps.append(dt)
    out["n_candidate_poses"] = int(poses.shape[0])
    out["collision_s"] = min(reps)
    out["collision_poses_per_s"] = round(poses.shape[0] / min(reps))
    n_dense = min(2000, poses.shape[0])
    (dense_col, _), dt_dense = _t(lambda: checker.query_dense(torch.eye(4), poses[:n_dense], widths[:n_dense]))
    out["dense_baseline_poses"] = n_dense
    out["dense_baseline_poses_per_s"] = round(n_dense / dt_dense)
    out["speedup_vs_dense"] = round(out["collision_poses_per_s"] / out["dense_baseline_poses_per_s"], 1)
    out["dense_misses_vs_ours"] = int((fast_col[:n_dense] & ~dense_col).sum())
    out["dense_extra_vs_ours"] = int((~fast_col[:n_dense] & dense_col).sum())

    # hull coverage on a watertight mesh (the project mug) with the same CoACD settings
    pv, pf = load_mesh(ROOT / "data" / "objects" / "mug.obj")
    mesh = trimesh.Trimesh(pv.double().numpy(), pf.numpy())
    cover = {}
    for nh in (16, 32):
        (hulls, _), dt = _t(lambda: decompose(pv.double().numpy(), pf.numpy(), nh))
        vol = sum(trimesh.Trimesh(hv, hf).volume for hv, hf in hulls)
        cover[f"max_hulls_{nh}"] = {"hulls": len(hulls), "seconds": round(dt, 2), "hull_volume_over_mesh_volume": round(vol / mesh.volume, 3)}
    out["project_mug_hull_coverage"] = cover

    # agreement with the exact reference (python-fcl), default and full edge-axis refinement
    objects = [("pybullet mug (thin handle)", data / "objects" / "mug.obj", 1.0),
               ("pybullet duck", data / "duck_vhacd.obj", 0.05),
               ("project mug", ROOT / "data" / "objects" / "mug.obj", 1.0),
               ("project l_bracket", ROOT / "data" / "objects" / "l_bracket.obj", 1.0)]
    keys = ("n_poses", "n_deep_truth", "n_free_truth", "false_free", "false_collision")
    for mode, depth in (("default_edge_refine_depth_0.003", None), ("edge_refine_depth_inf", float("inf"))):
        rng = np.random.default_rng(0)
        agree = {}
        for name, path, scale in objects:
            ov, of = load_mesh(path, scale=scale)
            agree[name] = agreement(GripperCollisionChecker(ov, of, edge_refine_depth=depth), 2000, rng)
        tot = {k: sum(a[k] for a in agree.values()) for k in keys}
        tot["false_free_rate"] = tot["false_free"] / max(1, tot["n_deep_truth"])
        tot["false_collision_rate"] = tot["false_collision"] / max(1, tot["n_free_truth"])
        agree["total"] = tot
        out.setdefault("exact_agreement_fcl", {})[mode] = agree
    exact = GripperCollisionChecker(v, f, edge_refine_depth=float("inf"))  # its speed, same candidates
    exact.query(torch.eye(4), poses, widths)
    (exact_col, _), dt = _t(lambda: exact.query(torch.eye(4), poses, widths))
    out["collision_poses_per_s_edge_refine_inf"] = round(poses.shape[0] / dt)
    out["free_candidates_default_vs_inf"] = [int((~fast_col).sum()), int((~exact_col).sum())]
    tot = out["exact_agreement_fcl"]["default_edge_refine_depth_0.003"]["total"]
    for k, x in list(out.items()):
        if isinstance(x, float):
            out[k] = round(x, 4)
    out["targets"] = {
        "warm_generate_plus_get_grasp_poses_le_1s": out["warm_generate_plus_get_grasp_poses_s"] <= 1.0,
        "collision_ge_200k_poses_per_s": out["collision_poses_per_s"] >= 200_000,
        "first_decomposition_le_10s": out["decomposition_cold_s"] <= 10.0,
        "decomposition_from_cache_le_50ms": out["decomposition_warm_s"] <= 0.05,
        "false_free_le_0.5pct": tot["false_free_rate"] <= 0.005,
    }
    return out


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
