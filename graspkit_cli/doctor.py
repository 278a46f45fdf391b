"""``graspkit doctor``: the versions that change results, against the project's lock."""
from __future__ import annotations

import sys
from pathlib import Path

from .common import EXIT_CODES_HELP, Formatter, add_common, sentence

HELP = "print the versions of the packages that change results and warn where they differ from the lock"


def add_parser(sub) -> None:
    p = sub.add_parser("doctor", help=HELP, formatter_class=Formatter, epilog=EXIT_CODES_HELP,
                       description=f"{sentence(HELP)}. Grasps, trial outcomes and the README's figures were "
                                   "measured with the versions of requirements.lock (`make setup` installs "
                                   "them); exit code 1 when any differs.")
    p.add_argument("--lock", default=None, metavar="FILE",
                   help="the lock to compare with (default: requirements.lock of the source tree graspkit runs from)")
    add_common(p, progress=False)


def run(args) -> int:
    from graspkit.versions import compare_with_lock, find_lock, installed_versions, read_lock

    have = installed_versions()
    lock = Path(args.lock) if args.lock else find_lock()
    if lock is not None and not lock.is_file():
        raise FileNotFoundError(f"--lock {str(lock)!r} is not a file")
    locked = read_lock(lock) if lock is not None else {}
    quiet = getattr(args, "quiet", False)
    if not quiet:
        print(f"python {sys.version.split()[0]} ({sys.platform})")
        for name, v in have.items():
            want = locked.get(name)
            note = "" if want is None or v is None or v.split("+")[0] == want.split("+")[0] else f"  (lock: {want})"
            print(f"{name:<11} {v or 'not installed'}{note}")
    if lock is None:
        if not quiet:
            print("no lock to compare with: graspkit runs without its source tree (pass --lock FILE)")
        return 0
    diffs = compare_with_lock(have, locked)
    for d in diffs:
        print(f"warning: {d}", file=sys.stderr)
    if diffs:
        print(f"graspkit doctor: {len(diffs)} package(s) differ from {lock}; results and figures may differ "
              f"from those recorded (`make setup` installs the locked versions)", file=sys.stderr)
        return 1
    if not quiet:
        print(f"every package above matches {lock}")
    return 0
