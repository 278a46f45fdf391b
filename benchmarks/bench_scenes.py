"""Cost of ``graspkit scene`` per scene, and the scenes checked outside the project's code.

Five objects, three of them from pybullet_data that the project did not make (duck_vhacd, the
random_urdfs plates 003 and 800) and the project's box and bottle; gripper franka_hand; by default
three scenes of four objects, two 640 x 480 cameras each and 100 grasps per object, on 2 workers,
with an empty cache folder (the CoACD decompositions of the inputs are part of ``prepare_s``).

Reports: per scene the seconds of placement, settling, candidates (sampling + box-model checks
among the neighbours), trials and rendering (median over scenes), the scheduler's scenes per
minute (inputs prepared), and per scene the checks of :mod:`benchmarks.scene_reference`
(penetration, depth errors, segmentation agreement, Contact-GraspNet's reading).  What bounds a
scene is its trials: ``grasps_per_object x objects_per_scene`` dataset trials, about 17 per second
per worker here (``trials_per_s``).

    python benchmarks/bench_scenes.py [--scenes 3] [--objects 4] [--cameras 2] [--grasps 100] [--workers 2] [--out F.json]
                                      [--keep DIR]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.bench_common import emit, machine  # noqa: E402
from benchmarks.scene_reference import camera_checks, cgn_checks, load_scene_contacts, penetration, placed_meshes, scene_record  # noqa: E402


def inputs() -> list[str]:
    import pybullet_data

    pd = Path(pybullet_data.getDataPath())
    return [str(ROOT / "data" / "objects" / "box.obj"), str(ROOT / "data" / "objects" / "bottle.obj"),
            str(pd / "duck_vhacd.urdf"), str(pd / "random_urdfs" / "003" / "003.urdf"),
            str(pd / "random_urdfs" / "800" / "800.urdf")]


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--cameras", type=int, default=2)
    ap.add_argument("--grasps", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--keep", type=Path, default=None, help="make the scenes in this folder and keep them (default: a temporary one)")
    args = ap.parse_args(argv)
    from sim_eval.scene.run import SceneCfg, build_scenes

    with tempfile.TemporaryDirectory(prefix="bench-scenes-") as tmp:
        os.environ["GRASPKIT_CACHE_DIR"] = str(Path(tmp) / "cache")
        out = args.keep if args.keep is not None else Path(tmp) / "scenes"
        cfg = SceneCfg(objects_per_scene=args.objects, cameras=args.cameras, grasps_per_object=args.grasps)
        t0 = time.perf_counter()
        index = build_scenes(inputs(), out, scenes=args.scenes, cfg=cfg, workers=args.workers, progress=True)
        wall = time.perf_counter() - t0
        made = [s["scene"] for s in index["scenes"] if s["status"] == "ok"]
        per_scene, stages = [], {}
        cgn = {i: c for i, c in enumerate(load_scene_contacts(out))}
        for n, k in enumerate(made):
            rec = scene_record(out, k)
            for key, v in rec["timings"].items():
                stages.setdefault(key, []).append(v)
            cams = [camera_checks(out, rec, c) for c in range(args.cameras)]
            per_scene.append({
                "scene": k, "objects": [o["name"] for o in rec["objects"]], "grasps": rec["grasps"],
                "positives": rec["positives"], "negatives": rec["grasps"] - rec["positives"],
                "neighbour_motion_max_m": None,
                "penetration_m": penetration(placed_meshes(out, rec), rec["table_height"]),
                "cameras": cams, "contact_graspnet": cgn_checks(out, cgn[n]) if n in cgn else None,
                "timings_s": rec["timings"]})
            from sim_eval.scene.files import read_scene_grasps

            g = read_scene_grasps(out / f"scene_{k}" / "grasps.h5")
            per_scene[-1]["neighbour_motion_max_m"] = float(np.max(g["neighbour_motion"])) if len(g["transforms"]) else None
            per_scene[-1]["neighbours_moved_over_1cm"] = int((g["neighbour_motion"] > 0.01).sum())
        t = index["totals"]
        trials = sum(s["grasps"] for s in per_scene)
        report = {
            "benchmark": "bench_scenes", "machine": machine(workers=args.workers),
            "settings": {"scenes": args.scenes, "objects_per_scene": args.objects, "cameras": args.cameras,
                         "grasps_per_object": args.grasps, "inputs": [Path(p).name for p in inputs()]},
            "made": t["made"], "failed": t["failed"], "wall_s": round(wall, 1),
            "prepare_s": round(wall - t["scheduler_wall_s"], 1), "scheduler_wall_s": t["scheduler_wall_s"],
            "scenes_per_min": t["scenes_per_min"],
            "median_stage_s": {k: round(float(np.median(v)), 3) for k, v in stages.items()},
            "trials_per_s_per_worker": round(trials / max(sum(stages.get("trials", [0])), 1e-9), 1),
            "worst": {
                "penetration_mm": round(1000 * max(max(s["penetration_m"]["table"], s["penetration_m"]["pair"]) for s in per_scene), 3),
                "depth_median_mm": round(1000 * max(c["depth_median"] for s in per_scene for c in s["cameras"]), 4),
                "depth_p95_mm": round(1000 * max(c["depth_p95"] for s in per_scene for c in s["cameras"]), 4),
                "segmentation": round(min(c["segmentation"] for s in per_scene for c in s["cameras"]), 4),
            } if per_scene and args.cameras else None,
            "scenes": per_scene,
        }
    return emit(report, args.out)


if __name__ == "__main__":
    main()
