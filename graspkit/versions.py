"""The versions of the packages that change results, and how they compare with the project's lock.

Grasps, trial outcomes and benchmark figures depend on the physics engine, the mesh and hull
libraries and the numerics underneath them; a figure or a label is only reproducible with the
versions it was measured on.  ``make setup`` installs exact versions from ``requirements.lock``
(torch: the CPU wheel pinned in the Makefile, named in the lock's header); these functions say what
this environment has and where it differs.  Standard library only: nothing here imports the
packages it reports on.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["RESULT_PACKAGES", "LOCK_NAME", "installed_versions", "find_lock", "read_lock", "VersionDiff",
           "compare_with_lock"]

#: distributions whose version can change a grasp, a label or a figure
RESULT_PACKAGES = ("mujoco", "torch", "numpy", "scipy", "trimesh", "coacd", "open3d", "manifold3d",
                   "h5py", "lxml", "yourdfpy", "rerun-sdk", "pybullet")

#: the lock's file name at the top of the source tree
LOCK_NAME = "requirements.lock"

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)")
_HEADER_PIN = re.compile(r"^#.*?\b(torch)==([^\s,;)]+)")


def _norm(name: str) -> str:
    """A distribution name in PEP 503 normal form (``Rerun_SDK`` → ``rerun-sdk``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _base(v: str) -> str:
    """A version without its local label (``2.13.0+cpu`` → ``2.13.0``)."""
    return v.split("+", 1)[0]


def installed_versions(names: tuple[str, ...] = RESULT_PACKAGES) -> dict[str, str | None]:
    """``{name: version}`` of each distribution in this environment (None: not installed)."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def find_lock(start: Path | None = None) -> Path | None:
    """The lock of the source tree this package runs from (an editable install or a checkout),
    or None when graspkit was installed without its source tree."""
    here = Path(start) if start is not None else Path(__file__).resolve().parent
    for folder in (here, *here.parents)[:3]:
        candidate = folder / LOCK_NAME
        if candidate.is_file():
            return candidate
    return None


def read_lock(path: Path) -> dict[str, str]:
    """``{normalised name: version}`` of every ``name==version`` line of a requirements lock (hash
    lines, comments and markers aside), plus torch when the header names its pin."""
    pins: dict[str, str] = {}
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        m = _PIN.match(line.strip())
        if m:
            pins[_norm(m.group(1))] = m.group(2)
            continue
        m = _HEADER_PIN.match(line.strip())
        if m and "torch" not in pins:
            pins["torch"] = m.group(2)
    return pins


@dataclass(frozen=True)
class VersionDiff:
    """One package whose installed version is not the locked one (``installed`` None: missing)."""

    name: str
    installed: str | None
    locked: str

    def __str__(self) -> str:
        have = self.installed if self.installed is not None else "not installed"
        return f"{self.name} {have}, the lock has {self.locked}"


def compare_with_lock(installed: dict[str, str | None], locked: dict[str, str]) -> list[VersionDiff]:
    """The packages of ``installed`` that the lock pins to another version (local labels such as
    ``+cpu`` aside); packages the lock does not name are not compared."""
    diffs = []
    for name, have in installed.items():
        want = locked.get(_norm(name))
        if want is None:
            continue
        if have is None or _base(have) != _base(want):
            diffs.append(VersionDiff(name, have, want))
    return diffs
