"""Quality and speed of sim-confirmed grasps (issue C, sections 3 and 4). Prints JSON.

Objects: the six project meshes (data/objects), pybullet_data's objects/mug.obj (scale 1),
duck_vhacd.obj (0.05), teddy2_VHACD_CHs.obj (0.1) and a fixed list of 20 random_urdfs (every
50th, scale from their URDFs).  Gripper franka_hand, approach (0, 0, -1), object at rest on the
floor (GraspEvaluator's default object pose, also given to the generator).  For each object the
generator's top grasps (``get_valid_grasp_poses``, n_top_grasps = 50 by default) run in sim.

Quality per object: top-1 success, top-10 precision (successes among the first min(10, n)),
ROC-AUC of -cost as a score of sim success (None with one class only).  Totals: top-1 success
rate over the objects with any success in their list (target >= 0.95), mean top-10 precision
(target >= 0.90), AUC of all trials pooled and the mean of the per-object AUCs.
Speed: on pybullet's mug, the same grasps with workers=1 and workers=2 (trials/s, identical
results?), sim steps/s, model compile time per object with hulls cached.

Hulls and antipodal pairs are cached under $GRASPKIT_CACHE_DIR (default ~/.cache/graspkit), so
a second run measures warm figures.  Usage:
    python benchmarks/bench_sim.py [--quick] [--out FILE]
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from benchmarks.bench_common import emit, machine  # noqa: E402

PROJECT_OBJECTS = ("mug", "bottle", "box", "cylinder", "bowl", "l_bracket")
#: pybullet_data meshes loaded directly: name -> (path inside pybullet_data, scale of its URDF)
PYBULLET_MESHES = {
    "pb_mug": ("objects/mug.obj", 1.0),
    "pb_duck": ("duck_vhacd.obj", 0.05),
    "pb_teddy": ("teddy2_VHACD_CHs.obj", 0.1),
}
#: the fixed list of random_urdfs (every 50th); scale from each URDF's collision mesh
RANDOM_URDFS = tuple(f"{i:03d}" for i in range(0, 1000, 50))
QUICK_OBJECTS = ("box", "pb_mug", "rnd_000")
APPROACH = (0.0, 0.0, -1.0)
GRIPPER = "franka_hand"
SPEED_OBJECT = "pb_mug"

TOP1_TARGET = 0.95
TOP10_TARGET = 0.90
TRIALS_PER_S_TARGET = 25.0
COMPILE_TARGET_S = 0.5


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def roc_auc(scores, labels) -> float | None:
    """Area under the ROC curve of ``scores`` for the binary ``labels`` (Mann-Whitney U with
    average ranks for ties); None when only one class is present."""
    from scipy.stats import rankdata

    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels, dtype=bool)
    n_pos = int(y.sum())
    n_neg = int(y.size - n_pos)
    if n_pos == 0 or n_neg == 0:
        return None
    r = rankdata(s)
    return float((r[y].sum() - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def object_specs(quick: bool) -> list[tuple[str, str, object]]:
    """(name, source, loader) for every benchmark object, in a fixed order."""
    from graspkit import load_mesh
    from sim_eval.assets import load_urdf_object, pybullet_object

    specs: list[tuple[str, str, object]] = []
    for name in PROJECT_OBJECTS:
        path = ROOT / "data" / "objects" / f"{name}.obj"
        specs.append((name, f"data/objects/{name}.obj", lambda p=path: (*load_mesh(p), 1.0)))
    for name, (rel, scale) in PYBULLET_MESHES.items():
        specs.append((name, f"pybullet_data/{rel}",
                      lambda r=rel, s=scale: (*load_mesh(pybullet_object(r), scale=s), s)))
    for idx in RANDOM_URDFS:
        rel = f"random_urdfs/{idx}/{idx}.urdf"
        specs.append((f"rnd_{idx}", f"pybullet_data/{rel}",
                      lambda r=rel: load_urdf_object(pybullet_object(r))[:3]))
    if quick:
        specs = [s for s in specs if s[0] in QUICK_OBJECTS]
    return specs


def _scale_json(scale) -> float | list[float]:
    if isinstance(scale, (tuple, list)):
        vals = [float(x) for x in scale]
        return vals[0] if len(set(vals)) == 1 else vals
    return float(scale)


def run_object(name: str, source: str, loader, grip) -> tuple[dict, dict]:
    """Generate, run the top grasps in sim; returns (JSON record, raw arrays for the totals)."""
    import torch

    from graspkit import GraspGenerator
    from graspkit.arrays import to_numpy
    from sim_eval import GraspEvaluator, resting_pose

    rec: dict = {"name": name, "source": source}
    t_all = time.perf_counter()
    v, f, scale = loader()
    rec["scale"] = _scale_json(scale)
    rec["extent_m"] = [round(float(x), 4) for x in np.ptp(v.numpy(), axis=0)]
    vn = v.double().numpy()
    object_pose = resting_pose(vn)

    gen = GraspGenerator(v, f, gripper_collision_cfg=grip.collision_cfg())
    t0 = time.perf_counter()
    hulls = gen.hulls
    rec["decomposition_s"] = time.perf_counter() - t0
    rec["n_hulls"] = len(hulls)
    rec["hulls_from_cache"] = bool(getattr(gen.collision_checker.convex, "from_cache", False)) \
        if hasattr(gen.collision_checker, "convex") else None

    ev = GraspEvaluator(v, f, gripper=grip, hulls=hulls)
    assert np.allclose(ev.object_pose, object_pose)
    rec["compile_time_s"] = ev.compile_time
    rec["evaluator_setup_s"] = ev.setup_time

    t0 = time.perf_counter()
    gen.generate()
    rec["n_pairs"] = int(gen.antipodal_pairs.shape[0])
    ok, P, W, C = gen.get_valid_grasp_poses(ev.object_pose, list(APPROACH))
    rec["generate_s"] = time.perf_counter() - t0
    P = to_numpy(P).astype(np.float64) if ok else np.zeros((0, 4, 4))
    W = to_numpy(W).astype(np.float64) if ok else np.zeros(0)
    C = to_numpy(C).astype(np.float64) if ok else np.zeros(0)
    n = int(P.shape[0])
    rec["n_grasps"] = n

    t0 = time.perf_counter()
    results = ev.evaluate(P, W, workers=1) if n else []
    rec["eval_wall_s"] = time.perf_counter() - t0
    rec["sim_time_s"] = float(sum(r.sim_time for r in results))
    rec["steps"] = int(sum(r.steps for r in results))
    rec["trials_per_s"] = n / rec["eval_wall_s"] if n and rec["eval_wall_s"] > 0 else None

    succ = np.array([r.success for r in results], dtype=bool)
    counts: dict[str, int] = {}
    for r in results:
        counts[r.outcome] = counts.get(r.outcome, 0) + 1
    rec["outcomes"] = dict(sorted(counts.items()))
    rec["n_success"] = int(succ.sum())
    rec["top1_success"] = bool(succ[0]) if n else None
    k = min(10, n)
    rec["top10_precision"] = float(succ[:k].mean()) if k else None
    rec["first_success_rank"] = int(np.argmax(succ)) if succ.any() else None
    rec["auc"] = roc_auc(-C, succ) if n else None
    rec["top10_outcomes"] = [r.outcome for r in results[:10]]
    rec["cost_range"] = [float(C.min()), float(C.max())] if n else None
    rec["ranked"] = [{"cost": round(float(c), 5), "open_length": round(float(w), 5), "outcome": r.outcome,
                      "lift": round(r.lift_height, 4), "drift_mm": round(r.drift_position * 1000, 1),
                      "drift_deg": round(math.degrees(r.drift_angle), 1)}
                     for c, w, r in zip(C, W, results)]
    rec["wall_s"] = time.perf_counter() - t_all
    raw = {"cost": C, "success": succ, "evaluator": ev, "poses": P, "widths": W, "results": results}
    return rec, raw


def speed_section(raw: dict, grip, objects: list[dict], specs) -> dict:
    """Trials/s with 1 and 2 workers over the same grasps, sim steps/s, warm compile times."""
    from sim_eval import GraspEvaluator

    ev, P, W = raw["evaluator"], raw["poses"], raw["widths"]
    out: dict = {"object": SPEED_OBJECT, "n_trials": int(P.shape[0]), "gripper": grip.name}
    t0 = time.perf_counter()
    r1 = ev.evaluate(P, W, workers=1)
    wall1 = time.perf_counter() - t0
    t0 = time.perf_counter()
    r2 = ev.evaluate(P, W, workers=2)
    wall2 = time.perf_counter() - t0
    n = len(r1)
    out["wall_s_workers1"] = wall1
    out["wall_s_workers2"] = wall2
    out["trials_per_s_workers1"] = n / wall1 if wall1 > 0 else None
    out["trials_per_s_workers2"] = n / wall2 if wall2 > 0 else None
    out["target_trials_per_s_workers2"] = TRIALS_PER_S_TARGET
    out["meets_trials_per_s_target"] = bool(out["trials_per_s_workers2"] and out["trials_per_s_workers2"] >= TRIALS_PER_S_TARGET)
    steps = sum(r.steps for r in r1)
    out["sim_steps_total"] = int(steps)
    out["sim_steps_per_s_workers1"] = steps / wall1 if wall1 > 0 else None
    out["sim_steps_per_s_in_trials"] = steps / sum(r.wall_time for r in r1) if steps else None
    out["steps_per_trial_mean"] = steps / n if n else None
    out["sim_seconds_per_wall_second"] = sum(r.sim_time for r in r1) / wall1 if wall1 > 0 else None

    def key(r):
        d = r.to_dict()
        d.pop("wall_time")
        return d

    same12 = [key(a) == key(b) for a, b in zip(r1, r2)]
    out["identical_workers1_vs_2"] = bool(all(same12) and len(r1) == len(r2))
    out["n_differing_workers1_vs_2"] = int(len(same12) - sum(same12))
    out["identical_to_first_run"] = bool([key(r) for r in r1] == [key(r) for r in raw["results"]])
    by_outcome: dict[str, list[int]] = {}
    for r in r1:
        by_outcome.setdefault(r.outcome, []).append(r.steps)
    out["mean_steps_by_outcome"] = {k: float(np.mean(v)) for k, v in sorted(by_outcome.items())}

    # compile per object, hulls cached (a second evaluator on each object, hulls from the cache)
    compile_warm = {}
    for name, _, loader in specs:
        v, f, _ = loader()
        e = GraspEvaluator(v, f, gripper=grip)
        compile_warm[name] = {"compile_s": e.compile_time, "setup_s": e.setup_time}
    cs = [c["compile_s"] for c in compile_warm.values()]
    ss = [c["setup_s"] for c in compile_warm.values()]
    out["compile_cached_per_object"] = compile_warm
    out["compile_cached_s_mean"] = float(np.mean(cs))
    out["compile_cached_s_max"] = float(np.max(cs))
    out["setup_cached_s_max"] = float(np.max(ss))
    out["target_compile_s"] = COMPILE_TARGET_S
    out["meets_compile_target"] = bool(np.max(ss) <= COMPILE_TARGET_S)
    return out


def main(argv=None) -> dict:
    import logging

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"smoke run on {', '.join(QUICK_OBJECTS)}")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    ap.add_argument("--no-ranked", action="store_true", help="leave the per-grasp list out of the JSON")
    ap.add_argument("--gripper", default=GRIPPER, help="gripper name or gripper.yaml path")
    args = ap.parse_args(argv)
    logging.disable(logging.WARNING)
    os.environ.setdefault("OMP_NUM_THREADS", "1")

    from graspkit.gripper import load_gripper

    grip = load_gripper(args.gripper)
    specs = object_specs(args.quick)
    t_start = time.perf_counter()
    objects: list[dict] = []
    raws: dict[str, dict] = {}
    for name, source, loader in specs:
        log(f"[bench_sim] {name} ({source}) ...")
        try:
            rec, raw = run_object(name, source, loader, grip)
        except Exception as exc:  # report, keep going: one bad asset must not hide the rest
            rec, raw = {"name": name, "source": source, "error": f"{type(exc).__name__}: {exc}"}, None
            log(f"[bench_sim]   ERROR {rec['error']}")
        else:
            log(f"[bench_sim]   n={rec['n_grasps']} top1={rec['top1_success']} p@10={rec['top10_precision']} "
                f"auc={rec['auc']} {rec['outcomes']} ({rec['wall_s']:.1f} s)")
        objects.append(rec)
        if raw is not None:
            raws[name] = raw

    ok_objs = [o for o in objects if "error" not in o and o["n_grasps"] > 0]
    with_success = [o for o in ok_objs if o["n_success"] > 0]
    top1 = [o["top1_success"] for o in with_success]
    p10_s = [o["top10_precision"] for o in with_success]
    p10_all = [o["top10_precision"] for o in ok_objs]
    aucs = [o["auc"] for o in ok_objs if o["auc"] is not None]
    all_cost = np.concatenate([raws[o["name"]]["cost"] for o in ok_objs]) if ok_objs else np.zeros(0)
    all_succ = np.concatenate([raws[o["name"]]["success"] for o in ok_objs]) if ok_objs else np.zeros(0, bool)
    outcome_tot: dict[str, int] = {}
    for o in ok_objs:
        for k, c in o["outcomes"].items():
            outcome_tot[k] = outcome_tot.get(k, 0) + c
    top1_rate = float(np.mean(top1)) if top1 else None
    p10_mean = float(np.mean(p10_s)) if p10_s else None
    totals = {
        "n_objects": len(objects),
        "n_objects_with_grasps": len(ok_objs),
        "n_objects_with_any_success": len(with_success),
        "objects_without_grasps": [o["name"] for o in objects if "error" in o or o["n_grasps"] == 0],
        "objects_without_success": [o["name"] for o in ok_objs if o["n_success"] == 0],
        "top1_success_rate": top1_rate,
        "top1_target": TOP1_TARGET,
        "meets_top1_target": bool(top1_rate is not None and top1_rate >= TOP1_TARGET),
        "top1_failures": [o["name"] for o in with_success if not o["top1_success"]],
        "top10_precision_mean": p10_mean,
        "top10_precision_mean_all_objects": float(np.mean(p10_all)) if p10_all else None,
        "top10_target": TOP10_TARGET,
        "meets_top10_target": bool(p10_mean is not None and p10_mean >= TOP10_TARGET),
        "low_top10_precision": [o["name"] for o in with_success if o["top10_precision"] < TOP10_TARGET],
        "auc_pooled": roc_auc(-all_cost, all_succ) if all_cost.size else None,
        "auc_mean_per_object": float(np.mean(aucs)) if aucs else None,
        "n_trials": int(all_succ.size),
        "success_rate_all_trials": float(all_succ.mean()) if all_succ.size else None,
        "outcomes": dict(sorted(outcome_tot.items())),
        "compile_time_s_max": max((o["compile_time_s"] for o in ok_objs), default=None),
        "quality_wall_s": time.perf_counter() - t_start,
    }
    speed = None
    if SPEED_OBJECT in raws:
        log("[bench_sim] speed section ...")
        speed = speed_section(raws[SPEED_OBJECT], grip, objects, specs)
    if args.no_ranked:
        for o in objects:
            o.pop("ranked", None)
    report = {
        "benchmark": "bench_sim",
        "quick": bool(args.quick),
        "gripper": grip.name, "gripper_file": str(grip.source), "gripper_sha256": grip.digest,
        "approach": list(APPROACH),
        "ranking": "default (seed cost of GraspGenerator)",
        "machine": machine(cache_dir=os.environ.get("GRASPKIT_CACHE_DIR", str(Path.home() / ".cache" / "graspkit"))),
        "totals": totals,
        "speed": speed,
        "objects": objects,
        "total_wall_s": time.perf_counter() - t_start,
    }
    return emit(report, args.out)


if __name__ == "__main__":
    main()
