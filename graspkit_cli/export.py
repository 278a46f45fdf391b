"""``graspkit export BATCH_DIR --out DIR``: a batch's sim-labelled grasps as a dataset."""
from __future__ import annotations

import argparse

from .common import sentence, EXIT_CODES_HELP, Formatter, add_common, check_out

HELP = "write a batch's sim-confirmed grasps as a dataset (ACRONYM HDF5 or GraspGen JSON)"


def add_parser(sub) -> None:
    p = sub.add_parser("export", help=HELP, formatter_class=Formatter,
                       description=f"{sentence(HELP)}: one OUT/<object>.h5 (acronym) or OUT/<object>.json "
                                   "(graspgen) per object of the batch that has tried grasps.",
                       epilog=EXIT_CODES_HELP + " (1: an object was skipped - failed in the batch, not run, or its "
                              "files are damaged - and the rest exported; stderr says which and why)")
    p.add_argument("batch_dir", nargs="?", default=None, metavar="BATCH_DIR",
                   help="the --out folder of `graspkit evaluate` (default out/evaluate)")
    p.add_argument("--from", dest="batch_from", default=None, help=argparse.SUPPRESS)  # the old spelling
    p.add_argument("--format", choices=("acronym", "graspgen"), required=True,
                   help="acronym: <object>.h5 (h5py); graspgen: <object>.json")
    p.add_argument("--out", default="out/export", help="output folder, one file per object")
    add_common(p, progress=False)


def run(args) -> int:
    import sys

    from .common import EXIT_FAILED, EXIT_OK, UsageError

    if args.batch_dir and args.batch_from and args.batch_dir != args.batch_from:
        raise UsageError("give the batch folder once (BATCH_DIR), not also --from")
    batch = args.batch_dir or args.batch_from or "out/evaluate"
    out = check_out(args.out)
    from sim_eval.records.export import export_batch

    res = export_batch(batch, out, args.format)
    for name, why in res["skipped"].items():  # per-object failures: shown with -q too
        print(f"skipped {name}: {why}", file=sys.stderr)
    if not getattr(args, "quiet", False):
        print(f"wrote {len(res['written'])} {args.format} file(s) to {out}"
              + (f"; skipped {len(res['skipped'])} object(s)" if res["skipped"] else ""))
    return EXIT_FAILED if res["skipped"] or not res["written"] else EXIT_OK
