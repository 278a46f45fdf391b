"""``graspkit``: the entry point; dispatches to one module per subcommand."""
from __future__ import annotations

import argparse
import importlib
import sys

from .common import EXIT_CODES_HELP, EXIT_USAGE, Formatter, UsageError, setup_logging

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

#: subcommand -> module of this package (imported only to add its parser: standard library only)
SUBCOMMANDS = ("generate", "evaluate", "dataset", "label", "scene", "export", "demo", "annotate", "assemble", "review", "gripper",
               "doctor")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("graspkit")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown"


class _VersionAction(argparse.Action):
    """``--version``: graspkit's version and those of the packages that change results."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from graspkit.versions import installed_versions

        deps = ", ".join(f"{k} {v}" for k, v in installed_versions().items() if v is not None)
        print(f"graspkit {_version()}\n{deps}\n(`graspkit doctor` compares them with the lock)")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graspkit", formatter_class=Formatter, epilog=EXIT_CODES_HELP,
        description="Grasp poses for a parallel-jaw gripper from a triangle mesh, ranked and confirmed in MuJoCo; "
                    "URDF assembly. `graspkit COMMAND --help` describes each command.")
    parser.add_argument("--version", action=_VersionAction,
                        help="print graspkit's version and those of the packages that change results")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more: -v info, -vv debug")
    parser.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__package__}.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) or a usage error (2)
        return int(exc.code or 0)
    if not args.command:
        parser.print_help()
        return 0
    setup_logging(args)
    from graspkit.errors import GraspkitError  # light: no torch

    try:
        return importlib.import_module(f"{__package__}.{args.command}").run(args)
    except (GraspkitError, UsageError, ValueError, FileNotFoundError, NotADirectoryError, IsADirectoryError,
            PermissionError) as exc:
        print(f"graspkit {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"graspkit {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
