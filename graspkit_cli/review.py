"""``graspkit review BATCH_DIR``: one Rerun recording of a whole batch."""
from __future__ import annotations

from pathlib import Path

from .common import sentence, EXIT_CODES_HELP, Formatter, add_common

HELP = "one Rerun recording of a batch: every object's best grasp and the outcome statistics"


def add_parser(sub) -> None:
    p = sub.add_parser("review", help=HELP, formatter_class=Formatter,
                       epilog=EXIT_CODES_HELP + " (1: an object's files are damaged; it is not shown, stderr says "
                              "which file and why)",
                       description=f"{sentence(HELP)}. Writes BATCH_DIR/review.rrd (or --out); open it with "
                                   "`rerun FILE`.")
    p.add_argument("batch_dir", metavar="BATCH_DIR", help="the --out folder of `graspkit evaluate`")
    p.add_argument("--out", default=None, help="recording file (default BATCH_DIR/review.rrd)")
    add_common(p, progress=False)


def run(args) -> int:
    batch = Path(args.batch_dir)
    if not batch.is_dir():
        raise FileNotFoundError(f"batch folder {str(batch)!r} does not exist; run `graspkit evaluate ... --out DIR` first")
    out = Path(args.out) if args.out else batch / "review.rrd"
    if out.is_dir():
        raise IsADirectoryError(f"--out {str(out)!r} is a folder; give the recording's file name")
    import sys

    from sim_eval.records.review import review_batch

    from .common import EXIT_FAILED, EXIT_OK

    res = review_batch(batch, out)
    for name, why in res.skipped.items():  # per-object failures: shown with -q too
        print(f"skipped {name}: {why}", file=sys.stderr)
    if not getattr(args, "quiet", False):
        print(f"wrote {res.path}; open it with: rerun {res.path}"
              + (f" ({len(res.skipped)} object(s) not shown: their files are damaged)" if res.skipped else ""))
    return EXIT_FAILED if res.skipped else EXIT_OK
