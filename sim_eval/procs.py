"""How the package starts worker processes: one start method for every pool.

Batches, datasets and ``GraspEvaluator.evaluate(workers > 1)`` all fork their workers from one
forkserver (``multiprocessing``'s), started single-threaded, with the heavy imports preloaded
once.  Forking the caller itself after torch or open3d have run (the ``fork`` default of
``ProcessPoolExecutor`` on Linux) copies their thread pools' state without their threads.
"""
from __future__ import annotations

import multiprocessing as mp
import os

__all__ = ["FORKSERVER_PRELOAD", "forkserver_context", "start_forkserver"]

#: what the forkserver imports once for every child it forks
FORKSERVER_PRELOAD = ["sim_eval.batch.task", "sim_eval.batch.pipeline", "sim_eval.physics.evaluator", "graspkit",
                      "graspkit.generator", "sim_eval.records.rerun_log", "rerun", "open3d"]

#: the forkserver's environment: one OpenMP/BLAS thread, so that no thread pool exists in it
_SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def start_forkserver() -> None:
    """Start the forkserver (if it does not run yet) with one OpenMP thread.

    A process forked from a parent that holds a GNU OpenMP thread pool inherits the pool's state
    but not its threads: its first parallel region with more than one thread waits for them
    forever.  Some releases of the preloaded libraries start such a pool at import (open3d
    0.18's does), so the first large torch matmul of every child hung.  With OMP_NUM_THREADS=1
    when the forkserver starts, no pool exists to inherit; each child then sets its own thread
    count (``torch.set_num_threads`` in the task) and creates its pool itself.  The variables
    are set in this process only while the forkserver is spawned, then restored."""
    from multiprocessing import forkserver

    saved = {k: os.environ.get(k) for k in _SINGLE_THREADED}
    os.environ.update(_SINGLE_THREADED)
    try:
        forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def forkserver_context():
    """The ``multiprocessing`` context every pool of the package uses: the forkserver, with
    :data:`FORKSERVER_PRELOAD` and started single-threaded (:func:`start_forkserver`)."""
    ctx = mp.get_context("forkserver")
    try:
        ctx.set_forkserver_preload(FORKSERVER_PRELOAD)
    except (ValueError, RuntimeError):  # pragma: no cover - the forkserver runs already
        pass
    start_forkserver()
    return ctx
