"""The per-object task of a batch (``object_task``), and the wrappers that run any work function
``work(job, obj_dir, rerun) -> (record, arrays)`` in a worker process or a Ray task (datasets
and ``label`` hand the scheduler their own; this module knows none of them)."""
from __future__ import annotations

import logging
import os
import sys
import time
import traceback
from pathlib import Path

import numpy as np

__all__ = ["object_task", "error_record", "child_main", "ray_task"]


def object_task(job: dict, obj_dir: str, rerun: bool) -> tuple[dict, dict]:
    """Run one object: ``(record, arrays)``; with ``rerun`` also writes ``obj_dir/run.rrd``
    (``record["timings"]["logging"]`` is its time).  Raises what run_object raises."""
    from sim_eval.batch.pipeline import ObjectJob, run_object

    oj = ObjectJob(mesh=job["mesh"], scale=job["scale"], gripper=job["gripper"], top_k=job["top_k"],
                   workers=job.get("trial_workers", 1), approach=tuple(job["approach"]), n_sample=job["n_sample"],
                   name=job["name"], record=rerun, robot=job.get("robot"), robot_base=job.get("robot_base"),
                   robot_seed=job.get("robot_seed"), reach_weight=job.get("reach_weight", 1.0),
                   obstacles=tuple(job.get("obstacles", ())))
    record, arrays, extras = run_object(oj)
    record["settings"].pop("workers", None)  # how it ran, not what it computed
    if rerun:
        from sim_eval.records.rerun_log import log_object_run

        t = time.perf_counter()  # written atomically by log_object_run (.run.rrd.<pid>.<hex>.tmp, then renamed)
        log_object_run(Path(obj_dir) / "run.rrd", record, extras, recording_id=job.get("recording_id"))
        record["timings"]["logging"] = round(time.perf_counter() - t, 4)
    else:
        record["timings"]["logging"] = 0.0
    return record, arrays


def error_record(job: dict, kind: str, message: str) -> dict:
    """The results.json of an object that failed with ``kind: message``."""
    return {"version": 1, "object": job["name"], "mesh": job["mesh"],
            "scale": job["scale"] if np.isscalar(job["scale"]) else list(job["scale"]),
            "gripper": job["gripper_name"], "approach": list(map(float, job["approach"])),
            "settings": {"top_k": job["top_k"], "n_sample": job["n_sample"]},
            "status": "error", "error": {"type": kind, "message": message}}


def _setup_worker_logging(job: dict) -> None:
    """The driver's log level and format in a worker (warnings reach the user's stderr once)."""
    level = int(job.get("log_level", logging.WARNING))
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    if job.get("robot_cache_warned"):  # the driver already said the robot cache cannot be written
        from sim_eval.physics.scene import ROBOT_CACHE_WARNING

        handler.addFilter(lambda r: not (r.name == "sim_eval.physics.scene" and r.getMessage().startswith(ROBOT_CACHE_WARNING)))
    root.addHandler(handler)
    root.setLevel(level)


def _setup_worker_env(job: dict) -> None:
    """The driver's cache folder (a forkserver or Ray worker may have started with another) and the
    job's torch thread count (tasks run side by side: do not oversubscribe the cores), for every
    work function."""
    if job.get("cache_dir"):
        os.environ["GRASPKIT_CACHE_DIR"] = job["cache_dir"]
    if job.get("torch_threads"):
        import torch

        torch.set_num_threads(int(job["torch_threads"]))


def child_main(conn, work, job: dict, obj_dir: str, rerun: bool) -> None:  # pragma: no cover - runs in a child
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _setup_worker_logging(job)
    try:
        _setup_worker_env(job)
        record, arrays = work(job, obj_dir, rerun)
        conn.send(("ok", record, arrays))
    except BaseException as exc:  # report everything to the parent, which records it
        conn.send(("error", type(exc).__name__, str(exc), traceback.format_exc()))
    finally:
        conn.close()


def ray_task(work, job: dict, obj_dir: str, rerun: bool):  # pragma: no cover - runs in a Ray worker
    _setup_worker_logging(job)
    try:
        _setup_worker_env(job)
        record, arrays = work(job, obj_dir, rerun)
        return ("ok", record, arrays)
    except Exception as exc:
        return ("error", type(exc).__name__, str(exc), traceback.format_exc())
