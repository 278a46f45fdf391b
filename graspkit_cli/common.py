"""What every subcommand shares: common flags, logging set-up, argument checks, output folders."""
from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

__all__ = ["sentence", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_CODES_HELP", "DEFAULT_OBJECT", "Formatter", "add_common",
           "setup_logging", "progress_enabled", "check_out", "positive_int", "positive_float", "nonneg_float", "bounded_int",
           "MAX_N_SAMPLE", "MAX_SEED", "MAX_WORKERS", "MAX_TRIALS_PER_OBJECT", "n_sample_arg", "seed_arg", "workers_arg", "check_n_sample_fits",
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


def _integer(text: str) -> int:
    """An integer from ``12``, ``1e3`` or ``2.0e4`` (scientific notation of a whole number is an
    integer too: ``1e9`` is a size, not a typo); ValueError for anything else."""
    try:
        return int(text)
    except ValueError:
        value = float(text)  # ValueError: not a number at all
        if value != value or value in (float("inf"), float("-inf")) or value != int(value):
            raise ValueError(text) from None
        return int(value)


def _number(kind, text: str, test, what: str):
    try:
        value = _integer(text) if kind is int else kind(text)
    except (ValueError, OverflowError):
        raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if value != value or value in (float("inf"), float("-inf")) or not test(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be {what}")
    return value


def bounded_int(lo: int, hi: int, why: str = ""):
    """An argparse type: an integer in [lo, hi]; ``why`` says where the upper bound comes from
    (sizes past it would not fit a machine's memory or time, and are refused before any work)."""
    def parse(text: str) -> int:
        return _number(int, text, lambda v: lo <= v <= hi, f"an integer from {lo:,} to {hi:,}" + (f" ({why})" if why else ""))

    parse.__name__ = f"integer {lo}..{hi}"
    return parse


#: rays of the antipodal sampler: ~1.8 kB each at the peak of sampling and pairing (measured:
#: 0.84 GB for 1e5 rays, 2.44 GB for 1e6 on the box), so ~9 GB at the bound
MAX_N_SAMPLE = 5_000_000
RAY_BYTES, BASE_BYTES = 1800, 800_000_000
#: seeds: what torch's and numpy's generators both take
MAX_SEED = 2 ** 63 - 1
#: worker processes: far past any machine's cores (each one is a process with its own MuJoCo)
MAX_WORKERS = 1024
#: simulated trials of one dataset object (grasps x (1 + robustness)): 2.5 days of one core
MAX_TRIALS_PER_OBJECT = 10_000_000


def n_sample_arg(text: str) -> int:
    return bounded_int(1, MAX_N_SAMPLE, "about 2 kB of memory per ray")(text)


def check_n_sample_fits(n_sample: int, processes: int = 1) -> None:
    """UsageError when ``processes`` samplers of ``n_sample`` rays each would need more memory
    than this machine has (estimated from the measured peak per ray), before any work."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - no sysconf
        return
    need = processes * (BASE_BYTES + n_sample * RAY_BYTES)
    if need > total:
        raise UsageError(f"--n-sample {n_sample:,}{f' in {processes} processes' if processes > 1 else ''} needs about "
                         f"{need / 2 ** 30:.1f} GiB of memory, more than this machine's {total / 2 ** 30:.1f} GiB; "
                         "lower --n-sample" + (" or --workers" if processes > 1 else ""))


def seed_arg(text: str) -> int:
    return bounded_int(0, MAX_SEED)(text)


def workers_arg(text: str) -> int:
    return bounded_int(1, MAX_WORKERS, "one process each")(text)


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
