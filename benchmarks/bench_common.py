"""What the benchmarks share: printing their JSON report and writing it to ``--out``."""
from __future__ import annotations

import json
from pathlib import Path


def emit(report: dict, out: Path | None) -> dict:
    """Print ``report`` as JSON (2-space indent) and, when ``out`` is given, write it there too."""
    text = json.dumps(report, indent=2)
    print(text)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    return report
