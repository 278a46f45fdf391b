"""Where a batch folder keeps its files: names only (no I/O), shared by the writers
(:mod:`.store`) and the validating readers (:mod:`sim_eval.records.outputs`)."""
from __future__ import annotations

from pathlib import Path

__all__ = ["OBJECTS_DIR", "BATCH_FILES", "OBJECT_FILES", "object_dir"]

OBJECTS_DIR = "objects"
BATCH_FILES = ("batch.json", "summary.csv", "summary.md", "summary.png")
OBJECT_FILES = ("results.json", "grasps.npz", "run.rrd", "traceback.txt")


def object_dir(out: Path, name: str) -> Path:
    """The folder of object ``name`` under the batch folder ``out``."""
    return Path(out) / OBJECTS_DIR / name
