"""``graspkit label GRASPS...``: simulation labels for grasps from any source."""
from __future__ import annotations

import argparse
import sys

from .common import (EXIT_CODES_HELP, Formatter, add_common, bounded_int, check_out, positive_float, progress_enabled,
                     seed_arg, sentence, workers_arg)

HELP = "label grasps from any source (ACRONYM h5, GraspGen JSON, graspkit files) in MuJoCo"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "label", help=HELP, formatter_class=Formatter, epilog=EXIT_CODES_HELP,
        description=f"{sentence(HELP)}.\n\nEvery grasp of each file is run through the dataset trial (close until "
                    "settled, lift, hold, shake) at the opening the file gives (the gripper's full opening where it "
                    "gives none). ACRONYM and GraspGen files store the gripper's file frame (the Franka: its hand base, "
                    "z = approach, x = closing axis); their object/file is found under --mesh-root. Writes OUT/<file>.h5 "
                    "(every input grasp in the input's order, our label and the input's own beside it), OUT/label.json "
                    "and OUT/label_summary.md (agreement and confusion with the input labels).")
    p.add_argument("grasps", nargs="+", metavar="GRASPS", help="grasp files: .h5 (ACRONYM, graspkit), .json (GraspGen, "
                   "graspkit), a batch's grasps.npz")
    m = p.add_mutually_exclusive_group()
    m.add_argument("--mesh-root", default=None, metavar="DIR", help="folder the files' object/file paths are relative to")
    m.add_argument("--mesh", default=None, metavar="FILE", help="the object mesh of every file (instead of object/file)")
    p.add_argument("--scale", type=positive_float, default=None, help="object scale (default: the file's object/scale)")
    p.add_argument("--gripper", default="franka_hand", help="shipped gripper name or a gripper.yaml path")
    p.add_argument("--support", choices=("floor", "free"), default="free",
                   help="free: the object floating weightless until the fingers close, then under gravity (grasps from every "
                        "direction, as ACRONYM-style simulators); floor: resting on a floor (a table-top pick)")
    p.add_argument("--robustness", type=bounded_int(0, 1000, "re-runs per grasp"), default=0, metavar="K",
                   help="perturbed re-runs per grasp (pose noise 3 mm / 3 deg, friction and mass x0.7..1.3)")
    p.add_argument("--file-physics", action=argparse.BooleanOptionalAction, default=True,
                   help="use the object mass and friction a file states (ACRONYM's object/mass, object/friction; "
                        "default) or always the trial's density and friction (--no-file-physics)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the perturbations")
    p.add_argument("--workers", type=workers_arg, default=1, help="processes")
    p.add_argument("--timeout", type=positive_float, default=None, metavar="S", help="seconds one file may take")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="local processes or Ray tasks")
    p.add_argument("--resume", action="store_true", help="skip files whose OUT/<file>.h5 is complete for the same "
                   "input, mesh, gripper and settings")
    p.add_argument("--out", default="out/label", help="output folder")
    add_common(p)


def run(args) -> int:
    out = check_out(args.out)
    from sim_eval.label.run import label_grasps

    res = label_grasps(args.grasps, out, mesh_root=args.mesh_root, mesh=args.mesh, scale=args.scale,
                       gripper=args.gripper, support=args.support, robustness=args.robustness, seed=args.seed,
                       workers=args.workers, backend=args.backend, timeout=args.timeout, resume=args.resume,
                       progress=progress_enabled(args), file_physics=args.file_physics)
    t = res["totals"]
    if not getattr(args, "quiet", False):
        conf = t.get("confusion")
        agree = (f"; {conf['agreement'] * 100:.1f} % agree with the inputs' labels ({conf['n']} labelled)"
                 if conf else "")
        print(f"{t['files'] - t['failed']} of {t['files']} files: {t['grasps']} grasps labelled, {t['positives']} "
              f"with the object in the gripper{agree}; wrote {out}/<file>.h5, label.json, label_summary.md")
    for rec in res["records"]:
        if rec.get("status") == "error":
            print(f"graspkit label: {rec['object']} failed: {rec['error']['type']}: {rec['error']['message']}",
                  file=sys.stderr)
    return 1 if res["failed"] else 0
