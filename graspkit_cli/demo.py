"""``graspkit demo``: the whole pipeline on one mesh (the project mug by default)."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from .common import (sentence, DEFAULT_OBJECT, EXIT_CODES_HELP, Formatter, add_common, bounded_int, check_out,
                     workers_arg)

HELP = "the whole pipeline on the project mug: generate, simulate the top 10, log to Rerun"


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help=HELP, formatter_class=Formatter,
                       description=f"{sentence(HELP)}. Writes OUT/results.json and OUT/demo.rrd.",
                       epilog=EXIT_CODES_HELP + " (1: no simulated grasp held)")
    p.add_argument("mesh", nargs="?", default=None, help=f"mesh file (default {DEFAULT_OBJECT.name}, the project mug)")
    p.add_argument("--mesh", dest="mesh_opt", default=None, help=argparse.SUPPRESS)  # the old spelling
    p.add_argument("--gripper", default=None, help="gripper name or gripper.yaml (default franka_hand; "
                   "parallel_jaw when pybullet is missing)")
    p.add_argument("--top-k", type=bounded_int(1, 100_000, "trials per object"), default=10, help="ranked grasps tried in simulation")
    p.add_argument("--workers", type=workers_arg, default=1, help="processes running trials")
    p.add_argument("--out", default="out/demo", help="output folder")
    add_common(p, progress=False)


def run(args) -> int:
    import importlib.util

    mesh = Path(args.mesh or args.mesh_opt or DEFAULT_OBJECT)
    out = check_out(args.out)
    from graspkit.paths import require_file

    require_file(mesh, "mesh file")
    from graspkit.fileio import atomic_write_json
    from graspkit.gripper import load_gripper
    from sim_eval.batch.pipeline import ObjectJob, run_object
    from sim_eval.records.rerun_log import log_object_run

    from .evaluate import print_trials

    gripper = args.gripper or ("franka_hand" if importlib.util.find_spec("pybullet_data") else "parallel_jaw")
    from sim_eval.physics.scene import check_gripper

    check_gripper(load_gripper(gripper))  # a gripper MuJoCo cannot simulate is a bad input (rc 2)
    quiet = getattr(args, "quiet", False)
    t0 = time.perf_counter()
    if not quiet:
        print(f"graspkit demo: {mesh.name} with {gripper}: generate grasps, simulate the top {args.top_k}")
    record, _, extras = run_object(ObjectJob(str(mesh), gripper=gripper, top_k=args.top_k, workers=args.workers,
                                             record=True))
    t_log = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    rrd = log_object_run(out / "demo.rrd", record, extras, application_id="graspkit_demo")
    record["timings"]["logging"] = round(time.perf_counter() - t_log, 4)
    atomic_write_json(out / "results.json", record)
    if not quiet:
        c = record["counts"]
        print(f"{c['pairs']} antipodal pairs, {c['candidates_checked']} poses checked, "
              f"{c['collision_free_poses']} collision-free grasps, {c['trials']} simulated")
        print_trials(record)
        best = record["best_rank"]
        if best is None:
            print("no simulated grasp held")
        else:
            tr = record["trials"][best]
            centre = ", ".join(f"{x * 1000:+.1f}" for x in [row[3] for row in tr["pose"][:3]])
            print(f"confirmed best grasp: rank {best}, centre ({centre}) mm, open {tr['open_length'] * 1000:.1f} mm, "
                  f"lifted {tr['lift_height'] * 1000:.0f} mm")
        print(f"done in {time.perf_counter() - t0:.1f} s; wrote {out / 'results.json'} and {rrd}")
        print(f"open the recording with: rerun {rrd}")
    return 0 if record["best_rank"] is not None else 1
