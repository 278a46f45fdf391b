"""``graspkit evaluate PATH...``: generate grasps for objects and confirm the top ones in MuJoCo."""
from __future__ import annotations

import math
import sys

from .common import (sentence, EXIT_CODES_HELP, Formatter, add_approach, add_common, check_approach, check_out, positive_float,
                     bounded_int, check_n_sample_fits, n_sample_arg, progress_enabled, workers_arg)

HELP = "generate grasps for one or many objects and confirm the top ones in MuJoCo (batch)"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "evaluate", help=HELP, formatter_class=Formatter, epilog=EXIT_CODES_HELP,
        description=f"{sentence(HELP)}.\n\nObjects: mesh files, single-object URDFs (mesh and scale read from "
                    "the URDF), folders (searched recursively; a folder with URDFs gives its URDFs) and globs. "
                    "Writes OUT/objects/<object>/results.json and grasps.npz (and run.rrd with --rerun), and "
                    "OUT/summary.csv|md|png. A failed object is recorded and the batch goes on.")
    p.add_argument("paths", nargs="+", metavar="PATH", help="mesh files, URDFs, folders or globs")
    p.add_argument("--scale", type=positive_float, default=None,
                   help="multiply vertices (0.001 for meshes in mm); default 1 (a URDF's own scale wins)")
    p.add_argument("--scales", default=None, metavar="FILE",
                   help="CSV with columns object,scale (a folder's own scales.csv is read too)")
    p.add_argument("--gripper", default="franka_hand", help="shipped gripper name or a gripper.yaml path")
    add_approach(p)
    p.add_argument("--top-k", type=bounded_int(1, 100_000, "trials per object"), default=10, help="ranked grasps tried in simulation")
    p.add_argument("--n-sample", type=n_sample_arg, default=20000, help="rays cast by the antipodal sampler")
    p.add_argument("--workers", type=workers_arg, default=1,
                   help="processes: objects run in parallel (spare workers run one object's trials in parallel)")
    p.add_argument("--timeout", type=positive_float, default=None, metavar="S",
                   help="seconds one object may take; past it the object is recorded as failed (default: none)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool or Ray tasks (results are identical)")
    p.add_argument("--resume", action="store_true",
                   help="skip objects whose results in --out are complete for the same mesh content, gripper "
                        "and settings")
    p.add_argument("--rerun", action="store_true", help="also write OUT/objects/<object>/run.rrd (Rerun recording)")
    p.add_argument("--robot", default=None, metavar="URDF",
                   help="run the trials with this robot's arm (an arm with the gripper merged, e.g. by `graspkit "
                        "assemble`); --gripper is then the gripper.yaml `graspkit gripper init URDF --root-link "
                        "HAND_ROOT` wrote for its hand. Grasps the arm cannot reach are 'unreachable'")
    p.add_argument("--robot-base", type=float, nargs=4, default=None, metavar=("X", "Y", "Z", "YAW"),
                   help="where the robot's base stands (m, rad about z); each object rests at the origin")
    p.add_argument("--robot-seed", type=float, nargs="+", default=None, metavar="Q",
                   help="the arm's joints the IK starts from (rad or m, in the arm's joint order; default all 0)")
    p.add_argument("--reach-weight", type=float, default=1.0, metavar="W",
                   help="with --robot: weight of the arm's reachability cost (0..1: distance to the joint limits, "
                        "manipulability) added to the generator's cost when ranking (default 1; 0: the generator's order)")
    p.add_argument("--obstacle", action="append", default=[], metavar="MESH",
                   help="a static obstacle (a shelf, a wall): a mesh file in the world where each object rests at "
                        "the origin, decomposed into convex hulls; the robot meeting it on the approach is "
                        "'collision_at_start' (with --robot: 'unreachable'). Repeat for more")
    p.add_argument("--out", default="out/evaluate", help="output folder")
    add_common(p)


def print_trials(record: dict) -> None:
    """The table of tried grasps: rank, cost, width, outcome, lift, drift (lengths in mm)."""
    print(f"{'rank':>4} {'cost':>7} {'width[mm]':>9} {'outcome':<19} {'lift[mm]':>8} {'drift[mm]':>9} {'drift[deg]':>10}")
    for tr in record["trials"]:
        print(f"{tr['rank']:>4} {tr['cost']:7.3f} {tr['open_length'] * 1000:9.1f} {tr['outcome']:<19} "
              f"{tr['lift_height'] * 1000:8.1f} {tr['drift_position'] * 1000:9.1f} {math.degrees(tr['drift_angle']):10.1f}")


def run(args) -> int:
    approach = check_approach(args.approach)
    out = check_out(args.out)
    from graspkit.gripper import load_gripper
    from sim_eval.batch import collect_inputs, run_batch, summary_markdown, summary_row
    from sim_eval.batch.report import no_grasp_reason

    load_gripper(args.gripper)  # a bad gripper is a bad argument: before any object is touched
    objects = collect_inputs(args.paths, scale=args.scale, scales_file=args.scales)
    if not objects:
        raise FileNotFoundError(f"no mesh or URDF found in {' '.join(args.paths)}")
    check_n_sample_fits(args.n_sample, min(args.workers, len(objects)))
    res = run_batch(objects, out, gripper=args.gripper, top_k=args.top_k, n_sample=args.n_sample,
                    approach=approach, workers=args.workers, backend=args.backend, timeout=args.timeout,
                    resume=args.resume, rerun=args.rerun, progress=progress_enabled(args), robot=args.robot,
                    robot_base=args.robot_base, robot_seed=args.robot_seed, reach_weight=args.reach_weight,
                    obstacles=args.obstacle)
    if not getattr(args, "quiet", False):
        if len(res.records) == 1 and res.records[0].get("status") == "ok":
            rec = res.records[0]
            c = rec["counts"]
            print(f"{rec['object']} with {rec['gripper']}: {c['pairs']} pairs, {c['collision_free_poses']} grasps, "
                  f"{c['trials']} trials in {rec['timings']['simulation']:.2f} s")
            print_trials(rec)
            best = rec["best_rank"]
            if best is None:
                print(no_grasp_reason(rec))
            else:
                print(f"confirmed best grasp: rank {best}, open length {rec['trials'][best]['open_length'] * 1000:.1f} mm")
        else:
            print(summary_markdown([summary_row(r) for r in res.records]), end="")
        if res.skipped:
            print(f"resumed: {len(res.skipped)} of {len(res.records)} objects were already complete")
        print(f"wrote {out}/objects/<object>/results.json, grasps.npz{', run.rrd' if args.rerun else ''} and "
              f"{out / 'summary.md'}, summary.csv, summary.png in {res.wall_time:.1f} s")
    for rec in res.records:
        if rec.get("status") != "ok":
            print(f"graspkit evaluate: {rec['object']} failed: {rec['error']['type']}: {rec['error']['message']}",
                  file=sys.stderr)
        elif rec.get("best_rank") is None:
            print(f"graspkit evaluate: {rec['object']}: no confirmed grasp: {no_grasp_reason(rec)}", file=sys.stderr)
    return 1 if (res.failed or res.without_grasp) else 0
