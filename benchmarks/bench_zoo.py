"""The gripper zoo's table (issue K, section 3): every gripper of ``tests/sim_eval/zoo.py`` through
``gripper init`` -> ``gripper check`` -> ``evaluate --top-k 5`` on the project's six objects, each
command run as a user runs it.  Prints JSON and, with ``--markdown``, the README's table: gripper,
source, kind, init/check, objects with a confirmed grasp, trials/s (simulation, one process).

    python benchmarks/bench_zoo.py [--markdown] [--out FILE]
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "sim_eval"))
from benchmarks.bench_common import emit, machine  # noqa: E402
from zoo import PROJECT_OBJECTS, run_entry, zoo  # noqa: E402


def _reason(message: str) -> str:
    """A refusal's or a failed check's message without the tool's name, the check's name and the
    file's path (the "from" column names the URDF; the gripper.yaml was a temporary one)."""
    msg = " ".join(message.replace("graspkit gripper init: ", "").split())
    msg = re.sub(r"^FAIL \S+ ", "", msg)
    if msg.startswith("/") and ": " in msg:
        msg = msg.split(": ", 1)[1]
    return msg[:160]


def markdown(rows) -> str:
    lines = ["| gripper | from | kind | init / check | confirmed grasp on | trials/s |", "|---|---|---|---|---|---:|"]
    for r in rows:
        if r["init"] != 0:
            status, objs = "refused by init", _reason(r["message"])
        elif r["check"] != 0:
            status, objs = "check fails", _reason(r["message"])
        else:
            status = "ok / ok"
            objs = f"{len(r['confirmed'])} of {len(r['tried'])}: {', '.join(r['confirmed'])}"
        kind = r["kind"]
        if r.get("convex_pieces") and "convex pieces" not in kind:
            kind += f"; convex pieces: {', '.join(r['convex_pieces'])}"
        lines.append(f"| {r['name']} | {r['source']} | {kind} | {status} | {objs} | {r['trials_per_s'] or '-'} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="also print the README table")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="run only this row (repeatable; the names of tests/sim_eval/zoo.py)")
    a = ap.parse_args()
    entries = zoo()
    unknown = sorted(set(a.only) - {e["name"] for e in entries})
    if unknown:
        ap.error(f"--only: no zoo row {unknown}; rows: {[e['name'] for e in entries]}")
    t0 = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory(prefix="graspkit-zoo-") as tmp:
        for entry in (e for e in entries if not a.only or e["name"] in a.only):
            print(f"[bench_zoo] {entry['name']} ...", file=sys.stderr, flush=True)
            rows.append(run_entry(entry, Path(tmp) / entry["name"].replace(" ", "_"), PROJECT_OBJECTS))
    rep = {"benchmark": "bench_zoo", "objects": list(PROJECT_OBJECTS), "rows": rows,
           "working": sum(r["init"] == 0 and r["check"] == 0 and bool(r["confirmed"]) for r in rows),
           "grippers": len(rows), "wall_s": round(time.perf_counter() - t0, 1), "machine": machine()}
    emit(rep, a.out)
    if a.markdown:
        print(markdown(rows))


if __name__ == "__main__":
    main()
