"""A batch's child processes must not inherit a dead OpenMP pool from the forkserver.

With open3d 0.18 preloaded, the forkserver held a GNU OpenMP pool; every forked child then hung
in its first parallel region (a torch matmul in ``grasp_frames``), and the batch tests hung with
it. The forkserver now starts single-threaded (``start_forkserver``); this test runs the kind of
work a child does, in a child of that forkserver, with two threads, under a timeout."""
from __future__ import annotations

import os

import pytest

from sim_eval.batch.schedule import FORKSERVER_PRELOAD, _LocalBackend

from forkserver_child import parallel_work


def test_children_of_the_forkserver_run_parallel_torch_and_open3d():
    backend = _LocalBackend(1)
    assert backend.ctx.get_start_method() == "forkserver" and "open3d" in FORKSERVER_PRELOAD
    parent, child = backend.ctx.Pipe(duplex=False)
    proc = backend.ctx.Process(target=parallel_work, args=(child,))
    proc.start()
    child.close()
    try:
        ready = parent.poll(120)
    finally:
        if proc.is_alive() and not ready:
            proc.kill()
        proc.join(10)
    assert ready, "a child of the forkserver hung in a parallel region (an inherited OpenMP pool)"
    total, t_min, t_max = parent.recv()
    assert total == pytest.approx(1500.0 ** 3)  # every entry of ones @ ones is 1500
    assert t_min == pytest.approx(1.0) and t_max == pytest.approx(1.0)  # z = -1 to the box's bottom at z = 0
    assert proc.exitcode == 0


def test_starting_the_forkserver_leaves_this_process_environment_alone(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    _LocalBackend(1)
    assert os.environ["OMP_NUM_THREADS"] == "3" and "MKL_NUM_THREADS" not in os.environ
