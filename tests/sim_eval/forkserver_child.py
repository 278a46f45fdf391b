"""A child for test_forkserver_threads.py: torch and open3d work with two threads in a process
the batch's forkserver forked (importable by the forkserver: tests/ is on its sys.path)."""
from __future__ import annotations


def parallel_work(conn) -> None:  # pragma: no cover - runs in a child
    import numpy as np
    import open3d as o3d
    import torch

    torch.set_num_threads(2)
    a = torch.ones(1500, 1500)
    total = float((a @ a).sum())  # MKL's sgemm: parallel with OpenMP at this size
    scene = o3d.t.geometry.RaycastingScene()
    mesh = o3d.t.geometry.TriangleMesh.create_box()
    scene.add_triangles(mesh)
    rays = np.zeros((20000, 6), np.float32)
    rays[:, :3] = [0.5, 0.5, -1.0]
    rays[:, 5] = 1.0
    hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    conn.send((total, float(hit.min()), float(hit.max())))
