"""``graspkit gripper check NAME|YAML``: validate a gripper description before any object."""
from __future__ import annotations

from .common import Formatter, add_common, bounded_int, sentence

HELP = "check a gripper description (files, URDF, MuJoCo, a 10-trial self-test) before using it"


def add_parser(sub) -> None:
    p = sub.add_parser("gripper", help=HELP, formatter_class=Formatter,
                       description=sentence(HELP) + ".")
    actions = p.add_subparsers(dest="gripper_command", metavar="ACTION", required=True)
    c = actions.add_parser("check", help="validate a gripper: exit 1 and one message per problem",
                           formatter_class=Formatter, epilog="exit codes: 0 every check passed; 1 a check failed; "
                           "2 bad arguments")
    c.add_argument("gripper", metavar="NAME|YAML", help="shipped gripper name, gripper folder or gripper.yaml")
    c.add_argument("--trials", type=bounded_int(0, 1000), default=10,
                   help="self-test trials, at most the self-test box's distinct grasps (0: the file checks only)")
    add_common(c, progress=False)
    i = actions.add_parser("init", help="write DIR/gripper.yaml measured from a URDF (forward kinematics)",
                           formatter_class=Formatter, epilog="exit codes: 0 written; 2 bad arguments, or a URDF "
                           "that cannot be described automatically (the message says why and what to do)")
    i.add_argument("urdf", metavar="URDF", help="the gripper's URDF, or a robot's URDF (its hand is found; "
                   "--root-link narrows the search); a xacro file is expanded into --out first")
    i.add_argument("--root-link", default=None, help="the hand's root link (default: the URDF's root; for a robot, "
                   "the root of the hand found in it)")
    i.add_argument("--name", default=None, help="gripper name (default: the URDF's file name)")
    i.add_argument("--out", default=None, help="folder for gripper.yaml (default out/gripper/<name>)")
    i.add_argument("--force", action="store_true", help="replace an existing gripper.yaml (and expanded URDF)")
    i.add_argument("--xacro-arg", action="append", default=None, metavar="NAME:=VALUE",
                   help="a <xacro:arg> of a xacro URDF (repeatable), as `xacro FILE NAME:=VALUE` takes it")
    add_common(i, progress=True)


def run(args) -> int:
    if args.gripper_command == "init":
        return run_init(args)
    from sim_eval.grippers.check import check_gripper_description

    checks = check_gripper_description(args.gripper, sim_trials=args.trials)
    quiet = getattr(args, "quiet", False)
    for c in checks:
        if not c.ok or c.warn or not quiet:
            print(f"{'FAIL' if not c.ok else 'warn' if c.warn else 'ok  '} {c.name:<14} {c.message}")
    bad = [c for c in checks if not c.ok]
    if not quiet:
        print("all checks passed" if not bad else f"{len(bad)} check(s) failed")
    return 1 if bad else 0


PROGRESS_AFTER_S = 2.0  # s: `gripper init` prints its stages on stderr once it has run this long


def _init_progress(args):
    """The stage reporter of `gripper init`: one line per stage on stderr once the run has
    taken :data:`PROGRESS_AFTER_S` (None with -q, --no-progress, or -v, which logs the stages)."""
    import logging
    import sys
    import time

    from .common import progress_enabled

    if progress_enabled(args) is False or logging.getLogger().getEffectiveLevel() <= logging.INFO:
        return None
    t0 = time.monotonic()

    def report(message: str) -> None:
        elapsed = time.monotonic() - t0
        if elapsed >= PROGRESS_AFTER_S:
            print(f"graspkit gripper init: {message} ({elapsed:.0f} s so far)", file=sys.stderr, flush=True)

    return report


def run_init(args) -> int:
    import sys
    from pathlib import Path

    from .common import check_out

    from graspkit.paths import require_file

    urdf = require_file(args.urdf, "URDF")
    base = urdf.name.removesuffix(".xacro").removesuffix(".XACRO")
    base = base[: -len(".urdf")] if base.lower().endswith(".urdf") else Path(base).stem
    name = args.name or base
    out = check_out(args.out or Path("out") / "gripper" / name)
    from sim_eval.grippers.expand import expand_xacro, is_xacro
    from sim_eval.grippers.init import GripperInitError, measure_gripper, write_description

    progress = _init_progress(args)
    expanded, made_out = None, not out.exists()
    try:
        mappings = _xacro_args(args.xacro_arg or [])
        if is_xacro(urdf):
            expanded = out / f"{base}.urdf"
            for path in (out / "gripper.yaml", expanded):
                if path.exists() and not args.force:
                    raise GripperInitError(f"{path} exists; pass --force to replace it")
            said = expand_xacro(urdf, expanded, mappings)
            urdf = expanded
        elif mappings:
            raise GripperInitError(f"{urdf}: --xacro-arg is for a xacro file, and this one is a URDF")
        m = measure_gripper(urdf, root_link=args.root_link, name=name, progress=progress)
        if expanded is not None:
            m.report.insert(1, said)
        path = write_description(m, out, force=args.force, progress=progress)
    except GripperInitError as exc:
        if expanded is not None and expanded.exists() and not (out / "gripper.yaml").exists():
            expanded.unlink()  # nothing is left behind by a refusal
            if made_out and not any(out.iterdir()):
                out.rmdir()
        print(f"graspkit gripper init: {exc}", file=sys.stderr)
        return 2  # a URDF init cannot describe (the message says why and what to do) is a bad input
    if not getattr(args, "quiet", False):
        for line in m.report:
            print(line)
        print(f"wrote {path}; check it with: graspkit gripper check {path}")
    return 0


def _xacro_args(values: list[str]) -> dict[str, str]:
    """``NAME:=VALUE`` strings as a mapping (:class:`GripperInitError` for one without ``:=``)."""
    from sim_eval.grippers.init import GripperInitError

    out = {}
    for v in values:
        key, sep, value = v.partition(":=")
        if not sep or not key.strip():
            raise GripperInitError(f"--xacro-arg {v!r}: give NAME:=VALUE, as xacro takes its arguments")
        out[key.strip()] = value
    return out
