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
    i = actions.add_parser("init", help="write DIR/gripper.yaml measured from a URDF (forward kinematics)",
                           formatter_class=Formatter, epilog=EXIT_CODES_HELP + " (1: the URDF cannot be described "
                           "automatically; the message says why)")
    i.add_argument("urdf", metavar="URDF", help="the gripper's URDF, or a robot's URDF with --root-link")
    i.add_argument("--root-link", default=None, help="the hand's root link (default: the URDF's root)")
    i.add_argument("--name", default=None, help="gripper name (default: the URDF's file name)")
    i.add_argument("--out", default=None, help="folder for gripper.yaml (default out/gripper/<name>)")
    i.add_argument("--force", action="store_true", help="replace an existing gripper.yaml")
    add_common(i, progress=False)


def run(args) -> int:
    if args.gripper_command == "init":
        return run_init(args)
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


def run_init(args) -> int:
    from pathlib import Path

    from .common import check_out

    urdf = Path(args.urdf)
    if not urdf.is_file():
        raise FileNotFoundError(f"URDF {str(urdf)!r} does not exist")
    name = args.name or urdf.stem
    out = check_out(args.out or Path("out") / "gripper" / name)
    from sim_eval.gripper_init import GripperInitError, measure_gripper, write_description

    try:
        m = measure_gripper(urdf, root_link=args.root_link, name=name)
        path = write_description(m, out, force=args.force)
    except GripperInitError as exc:
        import sys

        print(f"graspkit gripper init: {exc}", file=sys.stderr)
        return 1
    if not getattr(args, "quiet", False):
        for line in m.report:
            print(line)
        print(f"wrote {path}; check it with: graspkit gripper check {path}")
    return 0
