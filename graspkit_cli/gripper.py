"""``graspkit gripper check NAME|YAML``: validate a gripper description before any object."""
from __future__ import annotations

from .common import EXIT_CODES_HELP, Formatter, add_common, sentence

HELP = "check a gripper description (files, URDF, MuJoCo, a 10-trial self-test) before using it"


def add_parser(sub) -> None:
    p = sub.add_parser("gripper", help=HELP, formatter_class=Formatter, epilog=EXIT_CODES_HELP,
                       description=sentence(HELP) + ".")
    actions = p.add_subparsers(dest="gripper_command", metavar="ACTION", required=True)
    c = actions.add_parser("check", help="validate a gripper: exit 1 and one message per problem",
                           formatter_class=Formatter, epilog="exit codes: 0 every check passed; 1 a check failed; "
                           "2 bad arguments")
    c.add_argument("gripper", metavar="NAME|YAML", help="shipped gripper name, gripper folder or gripper.yaml")
    c.add_argument("--trials", type=int, default=10, help="self-test trials (0: the file checks only)")
    add_common(c, progress=False)


def run(args) -> int:
    from .common import UsageError

    if args.trials < 0:
        raise UsageError(f"--trials {args.trials}: must be >= 0")
    from sim_eval.gripper_check import check_gripper_description

    checks = check_gripper_description(args.gripper, sim_trials=args.trials)
    quiet = getattr(args, "quiet", False)
    for c in checks:
        if not c.ok or not quiet:
            print(f"{'ok  ' if c.ok else 'FAIL'} {c.name:<14} {c.message}")
    bad = [c for c in checks if not c.ok]
    if not quiet:
        print("all checks passed" if not bad else f"{len(bad)} check(s) failed")
    return 1 if bad else 0
