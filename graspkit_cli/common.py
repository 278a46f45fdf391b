"""What every subcommand shares: common flags, logging set-up, argument checks, output folders."""
from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

__all__ = ["sentence", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_CODES_HELP", "DEFAULT_OBJECT", "Formatter", "add_common",
           "setup_logging", "progress_enabled", "check_out", "positive_int", "positive_float", "nonneg_float",
           "UsageError"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_CODES_HELP = ("exit codes: 0 done; 1 some object failed or found no grasp (the output says which); "
                   "2 bad arguments or inputs")
DEFAULT_OBJECT = Path(__file__).resolve().parent.parent / "data" / "objects" / "mug.obj"


class UsageError(ValueError):
    """A bad argument found by a subcommand before any work (exit code 2)."""


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Shows each default (unless it is None/False or the help already says it) and keeps the
    description's line breaks."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if "default" in text or d is None or d is False or d is argparse.SUPPRESS:
            return text
        if isinstance(d, (list, tuple)):
            d = " ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in d)
        return f"{text} (default: {d})"


def sentence(text: str) -> str:
    """``text`` with its first letter upper-case (``capitalize`` would lower-case the rest)."""
    return text[:1].upper() + text[1:]


def add_common(p: argparse.ArgumentParser, progress: bool = True) -> None:
    """``-v/--verbose``, ``-q/--quiet`` (and ``--no-progress``) on a subcommand."""
    g = p.add_argument_group("output")
    g.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                   help="log more: -v info, -vv debug")
    g.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="print only errors (no table, no progress, no warnings)")
    if progress:
        g.add_argument("--no-progress", action="store_true", default=False,
                       help="no progress bar or per-object lines (there is no bar when stderr is not a terminal)")


def setup_logging(args: argparse.Namespace) -> int:
    """Configure the root logger from ``-v``/``-q``; returns the level."""
    if getattr(args, "quiet", False):
        level = logging.ERROR
    else:
        level = {0: logging.WARNING, 1: logging.INFO}.get(getattr(args, "verbose", 0) or 0, logging.DEBUG)
    root = logging.getLogger()
    for h in list(root.handlers):
        if getattr(h, "_graspkit_cli", False):
            root.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    handler._graspkit_cli = True
    root.addHandler(handler)
    root.setLevel(level)
    os.environ["GRASPKIT_LOG_LEVEL"] = logging.getLevelName(level)  # for worker processes
    return level


def progress_enabled(args: argparse.Namespace) -> bool | None:
    """None: a bar on a terminal, one line per object otherwise; False: nothing."""
    if getattr(args, "quiet", False) or getattr(args, "no_progress", False):
        return False
    return None


def check_out(path: str | os.PathLike, flag: str = "--out") -> Path:
    """An output folder that exists or can be created (checked before any work)."""
    from graspkit.fileio import check_out_dir

    return check_out_dir(path, flag)


def _number(kind, text: str, test, what: str):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if value != value or value in (float("inf"), float("-inf")) or not test(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be {what}")
    return value


def positive_int(text: str) -> int:
    return _number(int, text, lambda v: v >= 1, "an integer >= 1")


def nonneg_int(text: str) -> int:
    return _number(int, text, lambda v: v >= 0, "an integer >= 0")


def fraction(text: str) -> float:
    return _number(float, text, lambda v: 0 <= v <= 1, "a fraction between 0 and 1")


def positive_float(text: str) -> float:
    return _number(float, text, lambda v: v > 0, "a positive number")


def nonneg_float(text: str) -> float:
    return _number(float, text, lambda v: v >= 0, "a number >= 0")


def finite_float(text: str) -> float:
    return _number(float, text, lambda v: True, "a finite number")


def add_approach(p: argparse.ArgumentParser, help_text: str = "approach direction, palm toward the object; "
                 "any non-zero length (0 0 -1 is from above)") -> None:
    p.add_argument("--approach", type=finite_float, nargs=3, default=[0.0, 0.0, -1.0], metavar=("X", "Y", "Z"),
                   help=help_text)


def check_approach(approach) -> list[float]:
    if not any(a != 0.0 for a in approach):
        raise UsageError(f"--approach {' '.join(map(str, approach))}: must be a non-zero direction")
    return [float(a) for a in approach]
