"""What the benchmarks share: the machine and package versions a report was measured on, printing the JSON report and
writing it to ``--out``."""
from __future__ import annotations

import json
import os
import platform
from pathlib import Path


def machine(**extra) -> dict:
    """Python, the versions of the packages that change results (MuJoCo, torch, numpy, trimesh,
    CoACD, open3d, manifold3d, ...; :data:`graspkit.versions.RESULT_PACKAGES`), whether they are
    the locked ones, CPU count and torch threads of this process, plus ``extra``."""
    import torch

    from graspkit.versions import compare_with_lock, find_lock, installed_versions, read_lock

    versions = installed_versions()
    lock = find_lock()
    diffs = compare_with_lock(versions, read_lock(lock)) if lock is not None else None
    return {"python": platform.python_version(), "mujoco": versions["mujoco"], "torch": versions["torch"],
            "versions": versions, "locked": None if diffs is None else not diffs,
            "unlocked": [] if diffs is None else [str(d) for d in diffs],
            "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(), **extra}


def emit(report: dict, out: Path | None) -> dict:
    """Print ``report`` as JSON (2-space indent) and, when ``out`` is given, write it there too."""
    text = json.dumps(report, indent=2)
    print(text)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    return report
