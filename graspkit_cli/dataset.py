"""``graspkit dataset PATH...``: a grasp dataset over every approach direction, labelled in MuJoCo."""
from __future__ import annotations

import sys

from .common import (MAX_TRIALS_PER_OBJECT, sentence, EXIT_CODES_HELP, Formatter, UsageError, add_common, bounded_int,
                     check_n_sample_fits, check_out, fraction, n_sample_arg, positive_float, progress_enabled, seed_arg, workers_arg)

HELP = "build a grasp dataset: every approach direction, positives and negatives labelled in MuJoCo"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "dataset", help=HELP, formatter_class=Formatter, epilog=EXIT_CODES_HELP,
        description=f"{sentence(HELP)}.\n\nObjects as in `graspkit evaluate` (meshes, URDFs, folders, globs). Per "
                    "object: candidates from a Fibonacci set of approach directions over the sphere (minus those "
                    "from below the support plane), N chosen to cover directions and surface, each simulated "
                    "(close, lift, hold, shake) and kept with its outcome: failures are negatives. Writes "
                    "OUT/<object>.h5 (ACRONYM layout + graspkit groups), OUT/<object>.json (GraspGen style), "
                    "OUT/dataset.json and OUT/dataset_summary.md|png. A failed object is recorded and the run goes on.")
    p.add_argument("paths", nargs="+", metavar="PATH", help="mesh files, URDFs, folders or globs")
    p.add_argument("--scale", type=positive_float, default=None, help="multiply vertices (0.001 for meshes in mm)")
    p.add_argument("--scales", default=None, metavar="FILE", help="CSV with columns object,scale")
    p.add_argument("--gripper", default="franka_hand", help="shipped gripper name or a gripper.yaml path")
    p.add_argument("--grasps-per-object", type=bounded_int(1, 1_000_000, "about 1 kB of memory per grasp"), default=2000, metavar="N", help="labelled grasps per object")
    p.add_argument("--directions", type=bounded_int(1, 10_000, "a candidate search each"), default=64,
                   help="approach directions over the sphere (64: 95 %% of all directions within a 15 deg cone)")
    p.add_argument("--stable-poses", type=bounded_int(0, 1000), default=0, metavar="K",
                   help="rest each object in its K most likely stable poses (0: its given orientation)")
    p.add_argument("--robustness", type=bounded_int(0, 1000, "re-runs per grasp"), default=0, metavar="K",
                   help="perturbed re-runs per grasp (pose noise 3 mm / 3 deg, friction and mass x0.7..1.3)")
    p.add_argument("--no-collision-set", action="store_true",
                   help="do not store the candidates the collision check rejected (labelled 'collision')")
    p.add_argument("--n-sample", type=n_sample_arg, default=6000, help="rays cast by the antipodal sampler")
    p.add_argument("--depth-jitter", type=fraction, default=0.75, metavar="F",
                   help="move half of the grasps back along their approach by up to F x the finger length, so the "
                        "dataset holds fingertip grasps and misses too (0: every grasp at the generator's depth)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of sampling, selection and perturbations")
    p.add_argument("--workers", type=workers_arg, default=1, help="processes (objects run in parallel)")
    p.add_argument("--timeout", type=positive_float, default=None, metavar="S",
                   help="seconds one task may take: an object's planning, or one chunk of its trials")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="local processes or Ray tasks")
    p.add_argument("--resume", action="store_true", help="skip objects whose h5 in --out is complete for the same "
                   "object content, gripper and settings")
    p.add_argument("--support", choices=("floor", "free"), default="floor",
                   help="floor: objects rest on a floor (directions from below left out, a table-top pick); free: "
                        "floating weightless until the fingers close, then under gravity (every direction, as ACRONYM-style sets)")
    p.add_argument("--object-root", default=None, metavar="DIR",
                   help="folder the files' object/file paths are relative to (default: the inputs' common folder)")
    p.add_argument("--out", default="out/dataset", help="output folder")
    add_common(p)


def run(args) -> int:
    trials = args.grasps_per_object * (1 + args.robustness)
    if trials > MAX_TRIALS_PER_OBJECT:
        raise UsageError(f"--grasps-per-object {args.grasps_per_object:,} with --robustness {args.robustness:,} asks for "
                         f"{trials:,} trials per object, past the {MAX_TRIALS_PER_OBJECT:,} one object may take "
                         "(about 2.5 days of one core); lower either")
    out = check_out(args.out)
    from graspkit.gripper import load_gripper
    from sim_eval.batch import collect_inputs
    from sim_eval.dataset import DatasetCfg, run_dataset

    load_gripper(args.gripper)
    objects = collect_inputs(args.paths, scale=args.scale, scales_file=args.scales)
    if not objects:
        raise FileNotFoundError(f"no mesh or URDF found in {' '.join(args.paths)}")
    check_n_sample_fits(args.n_sample, min(args.workers, len(objects)))
    cfg = DatasetCfg(grasps_per_object=args.grasps_per_object, n_directions=args.directions,
                     stable_poses=args.stable_poses, robustness=args.robustness,
                     keep_collision=not args.no_collision_set, n_sample=args.n_sample, seed=args.seed,
                     depth_jitter=args.depth_jitter)
    from sim_eval import GraspTrialCfg

    res = run_dataset(objects, out, gripper=args.gripper, cfg=cfg, trial_cfg=GraspTrialCfg.dataset(support=args.support),
                      workers=args.workers, backend=args.backend,
                      timeout=args.timeout, resume=args.resume, progress=progress_enabled(args),
                      object_root=args.object_root)
    t = res["totals"]
    if not getattr(args, "quiet", False):
        ok = [r["object"] for r in res["records"] if r and r.get("status") == "ok"]
        files = (f"{out}/<object>.h5 and <object>.json for {', '.join(ok[:5])}{' ...' if len(ok) > 5 else ''}, "
                 if ok else "no object file (every object failed), ")
        print(f"{t['ok']} of {t['objects']} objects: {t['grasps']} labelled grasps ({t['positives']} positives, "
              f"{t['negatives']} negatives), {t['trials']} trials in {t['wall_s']:.0f} s; "
              f"wrote {files}dataset.json, dataset_summary.md and .png")
    for rec in res["records"]:
        if rec.get("status") != "ok":
            print(f"graspkit dataset: {rec['object']} failed: {rec['error']['type']}: {rec['error']['message']}",
                  file=sys.stderr)
        elif rec["positives"] == 0:
            print(f"graspkit dataset: {rec['object']}: no confirmed grasp"
                  + (" (no collision-free grasp from any direction)" if rec["n_candidates"] == 0 else ""), file=sys.stderr)
    return 1 if (res["failed"] or any(r.get("positives") == 0 for r in res["records"] if r.get("status") == "ok")) else 0
