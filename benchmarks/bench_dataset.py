"""Speed and labels of ``graspkit dataset`` (issue G, section 2). Prints JSON.

Objects (10, fixed): the six project meshes (data/objects), pybullet_data's objects/mug.obj,
duck_vhacd.obj (scale 0.05) and random_urdfs 000 and 500 (their URDF scales).  Gripper
franka_hand, N = 500 labelled grasps per object, K = 0 robustness re-runs, 64 directions, the
dataset trial protocol (``GraspTrialCfg.dataset()`` when present: close, lift, hold, shake).

Figures: labelled trials per second of simulation and over the whole run, time shares per
stage (decomposition, sampling, candidates, selection, simulation; summed over objects), the
positives ratio, and per object grasps / positives / directions with positives.  With
``--ray`` the same objects run again with ``--backend ray`` (Ray tasks on this machine) and the
overhead of the distributed path is reported.  Caches (hulls, pairs) are warm after the first
run.  Usage:
    python benchmarks/bench_dataset.py [--quick] [--workers 2] [--ray] [--out FILE]
    python benchmarks/bench_dataset.py --all29 --grasps 1000 --keep out/ds29   # issue G's coverage run
    python benchmarks/bench_dataset.py --five                # issue N: 5 objects x 1,000, cold cache

``--five`` (issue N, section 1): five objects (the project's box and bottle, pybullet's mug and
duck, random_urdfs 000) x 1,000 grasps on 2 workers, each run with an empty cache folder (cold:
decomposition and sampling included), scheduled by trials (plans, then chunks any worker takes)
and by objects (one task per object: the baseline), interleaved in this process; then the
steady-state rate: the same run again with the caches warm.  Printed per run: labelled grasps/s
over the wall clock, the worker-seconds a worker sat idle, and the ratio to the baseline.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from benchmarks.bench_common import emit, machine  # noqa: E402
sys.path.insert(0, str(ROOT / "benchmarks"))

PROJECT = ("mug", "bottle", "box", "cylinder", "bowl", "l_bracket")
PYBULLET = (("objects/mug.obj", 1.0, "pb_mug"), ("duck_vhacd.obj", 0.05, "pb_duck"))
RANDOM = ("000", "500")
QUICK = ("box", "pb_mug")


def objects_29():
    """The 29 objects of bench_sim.py (project meshes, pybullet's mug, duck and teddy, every
    50th random_urdf), for the coverage run of issue G's 'done when'."""
    import pybullet_data

    from bench_sim import PROJECT_OBJECTS, PYBULLET_MESHES, RANDOM_URDFS
    from sim_eval.batch.inputs import BatchObject

    pb = Path(pybullet_data.getDataPath())
    out = [BatchObject(n, str(ROOT / "data" / "objects" / f"{n}.obj"), 1.0) for n in PROJECT_OBJECTS]
    out += [BatchObject(n, str(pb / rel), scale) for n, (rel, scale) in PYBULLET_MESHES.items()]
    out += [BatchObject(f"rnd_{i}", str(pb / "random_urdfs" / i / f"{i}.urdf"), 1.0) for i in RANDOM_URDFS]
    return out


def objects(quick: bool):
    import pybullet_data

    from sim_eval.batch.inputs import BatchObject

    pb = Path(pybullet_data.getDataPath())
    out = [BatchObject(name, str(ROOT / "data" / "objects" / f"{name}.obj"), 1.0) for name in PROJECT]
    out += [BatchObject(name, str(pb / rel), scale) for rel, scale, name in PYBULLET]
    out += [BatchObject(f"rnd_{i}", str(pb / "random_urdfs" / i / f"{i}.urdf"), 1.0) for i in RANDOM]
    return [o for o in out if o.name in QUICK] if quick else out


def objects_five():
    import pybullet_data

    from sim_eval.batch.inputs import BatchObject

    pb = Path(pybullet_data.getDataPath())
    return [BatchObject("box", str(ROOT / "data" / "objects" / "box.obj"), 1.0),
            BatchObject("bottle", str(ROOT / "data" / "objects" / "bottle.obj"), 1.0),
            BatchObject("pb_mug", str(pb / "objects" / "mug.obj"), 1.0),
            BatchObject("pb_duck", str(pb / "duck_vhacd.obj"), 0.05),
            BatchObject("rnd_000", str(pb / "random_urdfs" / "000" / "000.urdf"), 1.0)]


def run(objs, gripper: str, n: int, workers: int, backend: str, keep: Path | None = None, schedule: str = "trials",
        cold: bool = False) -> dict:
    import os

    from sim_eval.dataset import DatasetCfg, run_dataset

    with tempfile.TemporaryDirectory(prefix="bench-dataset-") as tmp:
        saved = os.environ.get("GRASPKIT_CACHE_DIR")
        if cold:  # an empty cache folder: hulls, pairs and the robot model made again
            os.environ["GRASPKIT_CACHE_DIR"] = str(Path(tmp) / "cache")
        try:
            t = time.perf_counter()
            res = run_dataset(objs, keep or Path(tmp) / "ds", gripper=gripper,
                              cfg=DatasetCfg(grasps_per_object=n, robustness=0), workers=workers, backend=backend,
                              progress=keep is not None, schedule=schedule)
            wall = time.perf_counter() - t
        finally:
            if cold:
                if saved is None:
                    os.environ.pop("GRASPKIT_CACHE_DIR", None)
                else:
                    os.environ["GRASPKIT_CACHE_DIR"] = saved
    recs = [r for r in res["records"] if r and r.get("status") == "ok"]
    stages = ("decomposition", "sampling", "candidates", "selection", "simulation")
    time_sum = {s: round(sum(r["timings"].get(s, 0.0) for r in recs), 2) for s in stages}
    total = sum(time_sum.values()) or 1.0
    trials = sum(r["trials"] for r in recs)
    sim = time_sum["simulation"]
    return {
        "backend": backend, "schedule": schedule, "cold_cache": cold, "workers": workers, "wall_s": round(wall, 2),
        "trials": trials, "worker_idle_s": res["totals"].get("worker_idle_s"),
        "labelled_trials_per_s_wall": round(trials / wall, 2),
        "labelled_trials_per_s_in_simulation": round(trials / sim * min(workers, len(objs)), 2) if sim else None,
        "time_s_per_stage_summed": time_sum, "time_share": {s: round(v / total, 3) for s, v in time_sum.items()},
        "positives_ratio": round(sum(r["positives"] for r in recs) / max(1, sum(r["grasps"] for r in recs)), 3),
        "failed": res["failed"],
        "objects": [{"name": r["object"], "grasps": r["grasps"], "positives": r["positives"],
                     "negatives": r["negatives"], "directions_with_positives": r["directions_with_positives"],
                     "directions_with_candidates": r["directions_with_candidates"], "n_candidates": r["n_candidates"],
                     "candidates_by_cone_deg": r.get("candidates_by_cone_deg"), "outcomes": r.get("outcomes"),
                     "hulls": r["n_hulls"], "refined": bool(r.get("refined")), "trials_per_s": r["trials_per_s"]}
                    for r in recs],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    ap.add_argument("--grasps", type=int, default=500, help="labelled grasps per object")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--gripper", default="franka_hand")
    ap.add_argument("--ray", action="store_true", help="also run with --backend ray and report its overhead")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    ap.add_argument("--all29", action="store_true", help="the 29 bench_sim objects instead of the 10")
    ap.add_argument("--keep", type=Path, default=None, help="keep the dataset in this folder (default: a temporary one)")
    ap.add_argument("--five", action="store_true", help="issue N's run: 5 objects x 1,000 grasps, cold cache, "
                                                        "trials vs objects scheduling, then warm")
    ap.add_argument("--repeats", type=int, default=1, help="--five: runs of each schedule, interleaved")
    args = ap.parse_args()
    from sim_eval.physics.config import GraspTrialCfg

    if args.five:
        emit(five(args), args.out)
        return

    objs = objects_29() if args.all29 else objects(args.quick)
    run(objs[:1], args.gripper, 10, 1, "local")  # warm the caches (hulls, pairs, robot) out of the figures
    local = run(objs, args.gripper, args.grasps, args.workers, "local", args.keep)
    out = {"benchmark": "bench_dataset", "quick": args.quick, "gripper": args.gripper, "grasps_per_object": args.grasps,
           "robustness": 0, "n_objects": len(objs),
           "trial_protocol": (GraspTrialCfg.dataset() if hasattr(GraspTrialCfg, "dataset") else GraspTrialCfg(shake=True)).to_dict(),
           "machine": machine(),
           "local": local}
    if args.ray:
        r = run(objs, args.gripper, args.grasps, args.workers, "ray")
        out["ray"] = r
        out["ray_overhead"] = round(r["wall_s"] / local["wall_s"] - 1.0, 3)
    emit(out, args.out)


def five(args) -> dict:
    objs = objects_five()
    n = 1000 if args.grasps == 500 else args.grasps  # --grasps keeps its meaning when given
    runs = {"trials": [], "objects": []}
    for _ in range(max(1, args.repeats)):
        for schedule in ("objects", "trials"):  # the baseline first, then the new, in turn
            runs[schedule].append(run(objs, args.gripper, n, args.workers, "local", schedule=schedule, cold=True))
    warm = run(objs, args.gripper, n, args.workers, "local", schedule="trials")  # the caches of the runs above are gone
    warm = run(objs, args.gripper, n, args.workers, "local", schedule="trials")  # so: once to fill them, then warm

    def best(rs):
        return max(rs, key=lambda r: r["labelled_trials_per_s_wall"])

    t, o = best(runs["trials"]), best(runs["objects"])
    slim = ("schedule", "cold_cache", "wall_s", "trials", "labelled_trials_per_s_wall", "worker_idle_s",
            "labelled_trials_per_s_in_simulation", "time_s_per_stage_summed")
    return {"benchmark": "bench_dataset --five", "objects": [b.name for b in objs], "grasps_per_object": n,
            "workers": args.workers, "gripper": args.gripper, "machine": machine(),
            "cold_trials": {k: t[k] for k in slim}, "cold_objects": {k: o[k] for k in slim},
            "warm_trials": {k: warm[k] for k in slim},
            "cold_speedup_vs_objects": round(t["labelled_trials_per_s_wall"] / o["labelled_trials_per_s_wall"], 3),
            "cold_vs_warm": round(t["labelled_trials_per_s_wall"] / warm["labelled_trials_per_s_wall"], 3),
            "all_runs": {s: [r["labelled_trials_per_s_wall"] for r in rs] for s, rs in runs.items()}}


if __name__ == "__main__":
    main()
