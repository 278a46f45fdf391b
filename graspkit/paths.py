"""What is wrong with a path a user gave, in words: "does not exist" only when nothing is there.

A folder, a FIFO, a device or a dangling link given where a file is expected used to be reported
as "does not exist", which sends the user looking for a typo.  Standard library only.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["path_problem", "require_file"]

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def path_problem(path: str | os.PathLike, want: str = "file") -> str | None:
    """None when ``path`` is what is wanted (``"file"``: a regular file, ``"folder"``: a folder),
    else what it is instead: ``"does not exist"``, ``"is a broken symbolic link"``, ``"is a
    folder, not a file"``, ``"is a FIFO (named pipe), not a regular file"``, ..."""
    p = Path(path)
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        return "is a broken symbolic link" if p.is_symlink() else "does not exist"
    except NotADirectoryError:
        return "does not exist (a part of the path is a file)"
    except PermissionError:
        return "cannot be reached (permission denied)"
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    if want == "folder":
        if stat.S_ISDIR(mode):
            return None
        return "is a file, not a folder" if stat.S_ISREG(mode) else _kind(mode) + ", not a folder"
    if stat.S_ISREG(mode):
        return None
    return _kind(mode) + (", not a file" if stat.S_ISDIR(mode) else ", not a regular file")


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return f"is {name}"
    return "is not a regular file"


def require_file(path: str | os.PathLike, what: str, error=FileNotFoundError, hint: str = "") -> Path:
    """``path`` as a Path when it is a regular file; else ``error(f"{what} '{path}' {problem}")``
    (``FileNotFoundError`` for a missing path, ``IsADirectoryError`` for a folder when ``error`` is
    the default)."""
    problem = path_problem(path)
    if problem is None:
        return Path(path)
    if error is FileNotFoundError and problem.startswith("is a folder"):
        error = IsADirectoryError
    raise error(f"{what} {str(path)!r} {problem}" + (f"; {hint}" if hint else ""))
