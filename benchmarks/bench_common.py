"""What the benchmarks share: the machine a report was measured on, printing the JSON report and
writing it to ``--out``."""
from __future__ import annotations

import json
import os
import platform
from pathlib import Path


def machine(**extra) -> dict:
    """Python, MuJoCo and torch versions, CPU count and torch threads of this process, plus ``extra``."""
    import mujoco
    import torch

    return {"python": platform.python_version(), "mujoco": mujoco.__version__, "torch": torch.__version__,
            "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(), **extra}


def emit(report: dict, out: Path | None) -> dict:
    """Print ``report`` as JSON (2-space indent) and, when ``out`` is given, write it there too."""
    text = json.dumps(report, indent=2)
    print(text)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    return report
