"""One run at a time in an output folder: ``batch``, ``dataset`` (and later ``label``/``scene``)
take a lock on their ``--out`` before writing anything.

Two runs into one folder would interleave their files (one run's settings in ``dataset.json``,
the other's grasps in the h5 files) and both exit 0.  The lock is an exclusive, non-blocking
``flock`` on ``OUT/.graspkit.lock``, which also holds who holds it (command, pid, host, start
time) so that the second run can name the holder; the kernel releases it when the holder exits
or is killed, so a crashed run never leaves a folder locked.  The file is removed on release.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Iterator

from graspkit.errors import InputError

__all__ = ["LOCK_NAME", "OutputInUseError", "out_lock"]

LOCK_NAME = ".graspkit.lock"


class OutputInUseError(InputError):
    """Another run holds the output folder (exit code 2, naming the holder)."""


def _holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        info = json.loads(os.read(fd, 4096).decode() or "{}")
    except (OSError, ValueError, RecursionError):
        info = {}
    if not isinstance(info, dict):
        info = {}
    if not info:
        return "another run"
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(info.get("started", 0)))
    return f"`{info.get('command', '?')}` (pid {info.get('pid', '?')} on {info.get('host', '?')}, since {since})"


@contextlib.contextmanager
def out_lock(out: Path, command: str) -> Iterator[Path]:
    """Hold ``out``'s lock for the body (``out`` must exist); :class:`OutputInUseError` when
    another run holds it, :class:`InputError` when the lock file is a symlink or not a file."""
    path = Path(out) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{str(path)!r} is a symbolic link; remove it (graspkit keeps its lock there)") from exc
        raise InputError(f"cannot create the lock {str(path)!r} of --out: {exc.strerror}") from exc
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputInUseError(f"--out {str(out)!r} is in use by {_holder(fd)}; wait for it to finish "
                                       "or choose another --out") from exc
            raise
        info = {"command": command, "pid": os.getpid(), "host": socket.gethostname(), "started": time.time(),
                "argv": sys.argv[1:]}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, json.dumps(info).encode())
        try:
            yield path
        finally:
            with contextlib.suppress(OSError):
                os.unlink(path)  # while still holding it: a waiting run then finds no holder
    finally:
        os.close(fd)
