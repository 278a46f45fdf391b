"""Running a batch's objects: one scheduling loop over two backends.

* ``local`` (default): every object runs in its own child process (``forkserver`` start
  method, the heavy imports preloaded once), at most ``workers`` at a time; an object that
  exceeds ``timeout`` seconds or crashes its process is recorded with its error.
* ``ray``: the same task as Ray tasks (``ray.init(num_cpus=workers)`` when Ray is not
  initialised yet); a task past ``timeout`` is cancelled.  ``--rerun`` files are written by
  the task, so a multi-machine cluster needs the output folder on a shared file system.

Either way the loop keeps at most ``workers`` objects in flight, reports each start and each
outcome (``("ok", record, arrays)`` or ``("error", type, message, traceback)``) to the caller,
and removes the temporary files a killed task left in its object folder (only those).
"""
from __future__ import annotations

import heapq
import itertools
import logging
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from graspkit.fileio import remove_own_temp_files

from sim_eval.procs import FORKSERVER_PRELOAD, forkserver_context, start_forkserver  # noqa: F401 (re-exported)
from sim_eval.batch.store import OBJECT_FILES, prepare_object_dir
from sim_eval.batch.task import child_main, object_task, ray_task

log = logging.getLogger(__name__)

__all__ = ["BACKENDS", "FORKSERVER_PRELOAD", "run_jobs", "start_forkserver", "check_count", "check_backend"]

BACKENDS = ("local", "ray")


def check_count(value, name: str) -> None:
    """:class:`~graspkit.errors.InputError` unless ``value`` is an integer >= 1 (not a bool): a
    runner's ``workers``, ``top_k``, ``scenes``."""
    from graspkit.errors import InputError

    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")


def check_backend(backend) -> None:
    """:class:`~graspkit.errors.InputError` unless ``backend`` is one of :data:`BACKENDS`."""
    from graspkit.errors import InputError

    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}, got {backend!r}")


class _LocalBackend:
    """Child processes with a pipe each."""

    def __init__(self, workers: int):
        self.ctx = forkserver_context()
        self.procs: dict[Any, Any] = {}

    def submit(self, work, job: dict, obj_dir: Path, rerun: bool):
        parent, child = self.ctx.Pipe(duplex=False)
        proc = self.ctx.Process(target=child_main, args=(child, work, job, str(obj_dir), rerun), name=f"graspkit-{job['name']}")
        proc.start()
        child.close()
        self.procs[parent] = proc
        return parent

    def wait(self, handles: list, timeout: float) -> set:
        from multiprocessing.connection import wait

        return set(wait(handles, timeout=timeout))

    def result(self, handle, job: dict) -> tuple:
        proc = self.procs[handle]
        try:
            return handle.recv()
        except (EOFError, OSError):
            proc.join(5)
            return ("error", "WorkerCrashed",
                    f"the worker process died (exit code {proc.exitcode}) while running {job['name']}", None)

    def cancel(self, handle) -> None:
        self.procs[handle].kill()

    def finish(self, handle, obj_dir: Path) -> None:
        proc = self.procs.pop(handle)
        handle.close()
        proc.join(10)
        if proc.is_alive():  # pragma: no cover
            proc.kill()
            proc.join()
        remove_own_temp_files(obj_dir, OBJECT_FILES, pid=proc.pid)

    def shutdown(self) -> None:
        for handle in list(self.procs):
            proc = self.procs.pop(handle)
            if proc.is_alive():
                proc.kill()
            proc.join(5)
            handle.close()


class _RayBackend:
    """Ray tasks (one CPU each)."""

    def __init__(self, workers: int):
        try:
            import ray
        except ImportError as exc:
            raise ModuleNotFoundError("--backend ray needs Ray: pip install 'ray' (it is in the 'dev' extra)") from exc
        self.ray = ray
        if not ray.is_initialized():
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
        self.task = ray.remote(num_cpus=1, max_retries=0)(ray_task)

    def submit(self, work, job: dict, obj_dir: Path, rerun: bool):
        return self.task.remote(work, job, str(obj_dir), rerun)

    def wait(self, handles: list, timeout: float) -> set:
        ready, _ = self.ray.wait(handles, num_returns=1, timeout=timeout)
        return set(ready)

    def result(self, handle, job: dict) -> tuple:
        try:
            return self.ray.get(handle)
        except Exception as exc:  # the worker died, or Ray failed the task
            return ("error", "WorkerCrashed", f"the Ray task for {job['name']} failed: {exc}", None)

    def cancel(self, handle) -> None:
        self.ray.cancel(handle, force=True)

    def finish(self, handle, obj_dir: Path) -> None:
        remove_own_temp_files(obj_dir, OBJECT_FILES)  # the worker's pid is not known here

    def shutdown(self) -> None:
        pass


def run_jobs(pending: Sequence[tuple[int, dict, Path]], backend: str, workers: int, timeout: float | None,
             rerun: bool, on_start: Callable[[int, dict], None],
             on_done: Callable[[int, dict, Path, tuple], None], scratch: bool = False,
             work: Callable[[dict, str, bool], tuple[dict, dict]] = object_task) -> dict:
    """Run ``pending`` ``(index, job, object folder)`` with at most ``workers`` in flight, each
    as ``work(job, obj_dir, rerun)`` (a module-level function: it is pickled by reference to the
    worker; default the batch's :func:`~sim_eval.batch.task.object_task`).  A job runs as its
    ``work`` key says when it has one.  Jobs start in the order of their ``priority`` key (a
    tuple; default ``(0,)``: first in, first out); ``on_done`` may return more jobs to run
    (a runner that splits an object's work once it knows its size).  Returns ``{"wall_s",
    "idle_s"}``: the loop's time and the worker-seconds a worker slot sat free while the run
    was not over.
    ``scratch``: the object folders are only a task's scratch (``dataset``, ``label`` write their
    files elsewhere): each is removed once its object is done and empty, and so is ``objects/``
    at the end (folders still holding something are left)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    be = _LocalBackend(workers) if backend == "local" else _RayBackend(workers)
    seq = itertools.count()
    queue: list = []

    def push(items) -> None:
        for item in items or ():
            heapq.heappush(queue, (tuple(item[1].get("priority", (0,))), next(seq), item))

    push(pending)
    running: dict[Any, tuple[int, dict, Path, float]] = {}
    t_start = last = time.monotonic()
    idle = 0.0
    try:
        while queue or running:
            while queue and len(running) < workers:
                idx, job, obj_dir = heapq.heappop(queue)[2]
                obj_dir = prepare_object_dir(Path(obj_dir).parent.parent, Path(obj_dir).name)
                running[be.submit(job.get("work", work), job, obj_dir, rerun)] = (idx, job, obj_dir, time.monotonic())
                on_start(idx, job)
            wait_s = 1.0
            if timeout is not None:
                wait_s = max(0.0, min(wait_s, min(r[3] + timeout - time.monotonic() for r in running.values())))
            ready = be.wait(list(running), wait_s)
            now = time.monotonic()
            idle += (workers - len(running)) * (now - last)
            last = now
            for handle in list(running):
                idx, job, obj_dir, started = running[handle]
                if handle in ready:
                    outcome = be.result(handle, job)
                elif timeout is not None and now - started > timeout:
                    be.cancel(handle)
                    outcome = ("error", "Timeout", f"{job['name']} did not finish within the per-object timeout of "
                               f"{timeout:g} s (raise --timeout, or lower --top-k/--n-sample)", None)
                else:
                    continue
                del running[handle]
                be.finish(handle, obj_dir)
                push(on_done(idx, job, obj_dir, outcome))
                if scratch:
                    _remove_empty(obj_dir)
    finally:  # Ctrl-C or an error in the driver: no object process outlives it
        be.shutdown()
    if scratch and pending:
        _remove_empty(Path(pending[0][2]).parent)
    return {"wall_s": round(time.monotonic() - t_start, 3), "idle_s": round(idle, 3)}


def _remove_empty(folder: Path) -> None:
    try:
        Path(folder).rmdir()  # only when empty
    except OSError:
        pass
