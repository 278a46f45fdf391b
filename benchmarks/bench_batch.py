"""Batch evaluation speed (issue D, section 5). Prints JSON.

The 20 ``random_urdfs`` of ``bench_sim.py`` (its fixed list, every 50th), gripper franka_hand,
``graspkit evaluate``'s defaults (top 10 in sim, n_sample 20000, approach (0, 0, -1)), with
``--rerun`` so that logging is measured, 2 workers on the local backend (one object per worker
process).  Cold: a fresh, empty ``$GRASPKIT_CACHE_DIR`` (a temp folder); warm: the same batch
again with that cache filled (a fresh output folder, so nothing is resumed).

Figures per run: objects per minute and trials per second (batch wall clock), and the share of
the objects' summed time in decomposition (CoACD hulls), sampling (antipodal pairs), collision
(box-vs-hull check and ranking), simulation (MuJoCo trials), logging (the .rrd) and the rest
(mesh loading, model compile).  Usage:
    python benchmarks/bench_batch.py [--workers N] [--top-k K] [--no-rerun] [--out FILE]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from benchmarks.bench_common import emit, machine  # noqa: E402

from benchmarks.bench_sim import RANDOM_URDFS  # noqa: E402  (the fixed list of issue C)

PHASES = ("decomposition", "sampling", "collision", "simulation", "logging", "other")


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def figures(res, wall: float) -> dict:
    recs = [r for r in res.records if r.get("status") == "ok"]
    phase = dict.fromkeys(PHASES, 0.0)
    total = 0.0
    for r in recs:
        t = r["timings"]
        dec = max(0.0, t["decomposition_and_compile"] - t.get("compile", 0.0))
        parts = {"decomposition": dec, "sampling": t["sampling"], "collision": t["collision_and_ranking"],
                 "simulation": t["simulation"], "logging": t.get("logging", 0.0)}
        whole = t["total"] + t.get("logging", 0.0)
        parts["other"] = max(0.0, whole - sum(parts.values()))
        for k, v in parts.items():
            phase[k] += v
        total += whole
    trials = sum(r["counts"]["trials"] for r in recs)
    return {
        "objects": len(res.records), "failed": res.failed, "trials": trials,
        "successes": sum(r["counts"]["successes"] for r in recs),
        "wall_s": round(wall, 2),
        "objects_per_minute": round(len(res.records) / wall * 60, 2),
        "trials_per_second": round(trials / wall, 2),
        "object_seconds_summed": round(total, 2),
        "share": {k: round(v / total, 4) if total else None for k, v in phase.items()},
        "seconds": {k: round(v, 2) for k, v in phase.items()},
    }


def main(argv=None) -> dict:
    import logging

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--top-k", type=int, default=10)
    ap.add_argument("--n-sample", type=int, default=20000)
    ap.add_argument("--no-rerun", action="store_true", help="no .rrd (logging share 0)")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    args = ap.parse_args(argv)
    logging.disable(logging.WARNING)

    from sim_eval.assets import pybullet_object
    from sim_eval.batch import collect_inputs, run_batch

    paths = [str(pybullet_object(f"random_urdfs/{i}/{i}.urdf")) for i in RANDOM_URDFS]
    objects = collect_inputs(paths)
    report: dict = {"benchmark": "bench_batch", "objects": [o.name for o in objects], "gripper": "franka_hand",
                    "workers": args.workers, "backend": "local", "top_k": args.top_k, "n_sample": args.n_sample,
                    "rerun": not args.no_rerun,
                    "machine": machine()}
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        os.environ["GRASPKIT_CACHE_DIR"] = str(Path(tmp) / "cache")
        for label in ("cold", "warm"):
            log(f"[bench_batch] {label} cache ...")
            t0 = time.perf_counter()
            res = run_batch(objects, Path(tmp) / label, top_k=args.top_k, n_sample=args.n_sample,
                            workers=args.workers, rerun=not args.no_rerun, progress=False)
            report[label] = figures(res, time.perf_counter() - t0)
            log(f"[bench_batch]   {report[label]['objects_per_minute']} objects/min, "
                f"{report[label]['trials_per_second']} trials/s")
    return emit(report, args.out)


if __name__ == "__main__":
    main()
