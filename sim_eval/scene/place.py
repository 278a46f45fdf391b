"""Objects on a table: stable poses, placement without overlap, settling in MuJoCo.

The scene's simulated world has the table top at z = 0 with the table centred on the origin
(the files shift it to ``SceneCfg.table_height``).  Placement draws, per object, one of its
stable poses (trimesh's ``compute_stable_poses``, weighted by their probability) turned by a
random yaw, and a position on the table; trimesh's ``CollisionManager`` (FCL) rejects a position
closer than ``clearance`` to an object already placed.  Settling drops the placed objects (their
CoACD hulls, the trial's contact parameters) ``drop_height`` onto a table box in MuJoCo and steps
until every object is still (see :func:`settle`).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np

from graspkit.errors import GraspkitError

log = logging.getLogger(__name__)

__all__ = ["SceneError", "PlacedObject", "covering_hulls", "stable_poses", "place_objects", "settle"]


class SceneError(GraspkitError, RuntimeError):
    """A scene that cannot be made (objects that do not fit, that do not settle); the message
    says which object and what to change."""


@dataclass
class PlacedObject:
    """One object of a scene: which input, its mesh (object frame) and hulls, its world pose."""

    source: int  # index of the input object
    name: str
    vertices: np.ndarray  # (V, 3) object frame (scaled)
    faces: np.ndarray  # (F, 3)
    hulls: list  # [(verts, faces)] object frame
    pose: np.ndarray  # (4, 4) world (table top at z = 0)

    def world_vertices(self) -> np.ndarray:
        return self.vertices @ self.pose[:3, :3].T + self.pose[:3, 3]


def covering_hulls(vertices: np.ndarray, hulls: Sequence[tuple[np.ndarray, np.ndarray]], max_vertices: int = 64) -> list:
    """``hulls`` grown to hold every vertex of the mesh: each vertex outside all hulls joins the
    hull it lies least far outside of, which is then the convex hull of both (capped at
    ``max_vertices`` by an outer approximation).  A convex decomposition cuts corners by up to its
    threshold (CoACD's hulls of a round bottle end 1.5 mm above its base); an object settled on
    such hulls sinks its mesh that far into the table or its neighbour.  The hulls' union then
    covers the mesh's vertices, so a resting hull keeps the mesh out of what it rests on."""
    from graspkit.convex import _hull_of, hull_planes, simplify_hull

    V = np.asarray(vertices, np.float64)
    out_by = np.empty((len(hulls), len(V)))
    for i, (hv, hf) in enumerate(hulls):
        n, d = hull_planes(np.asarray(hv, np.float64), np.asarray(hf, np.int64))
        out_by[i] = (V @ n.T - d).max(axis=1)
    tol = 1e-5 * max(float(np.ptp(V, axis=0).max()), 1e-9)
    best = out_by.argmin(axis=0)
    outside = out_by.min(axis=0) > tol
    grown = []
    for i, (hv, hf) in enumerate(hulls):
        extra = V[outside & (best == i)]
        if len(extra):
            hv, hf = _hull_of(np.concatenate([np.asarray(hv, np.float64), extra]))
            hv, hf = simplify_hull(hv, hf, max_vertices)
        grown.append((np.asarray(hv, np.float64), np.asarray(hf, np.int64)))
    return grown


def stable_poses(vertices: np.ndarray, faces: np.ndarray, max_poses: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """``(transforms (k, 4, 4), probabilities (k,))``: the mesh's most probable resting poses on
    the plane z = 0 (trimesh, from its convex hull), lowest point at z = 0, the bounding-box middle
    over the origin in x and y, probabilities normalised over the ``k`` kept."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    try:
        with np.errstate(all="ignore"):  # trimesh divides by zero on sliver hull faces (harmless)
            T, p = mesh.convex_hull.compute_stable_poses(n_samples=1)
    except Exception as exc:  # qhull on a flat or degenerate mesh
        log.info("stable poses failed (%s): resting as given", exc)
        T, p = np.eye(4)[None], np.ones(1)
    if not len(T):
        T, p = np.eye(4)[None], np.ones(1)
    order = np.argsort(-np.asarray(p), kind="stable")[:max_poses]
    T, p = np.asarray(T, np.float64)[order], np.asarray(p, np.float64)[order]
    for t in T:
        w = vertices @ t[:3, :3].T + t[:3, 3]
        lo, hi = w.min(0), w.max(0)
        t[:3, 3] -= [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]]
    total = p.sum()
    return T, (p / total if total > 0 else np.full(len(p), 1.0 / len(p)))


def _rot_z(theta: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(theta), math.sin(theta)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def place_objects(meshes: Sequence[tuple[np.ndarray, np.ndarray]], names: Sequence[str], table_size: tuple[float, float],
                  rng: np.random.Generator, clearance: float = 0.01, edge_margin: float = 0.01,
                  tries: int = 200, poses: Sequence[tuple[np.ndarray, np.ndarray]] | None = None) -> np.ndarray:
    """World poses ``(K, 4, 4)`` (table top at z = 0) of ``meshes`` (each ``(V, F)``, object
    frame) in one of their stable poses, on a ``table_size`` table centred on the origin, each
    at least ``clearance`` from the others and ``edge_margin`` inside the table's edges.
    ``poses``: each mesh's :func:`stable_poses` (computed when None).  Raises
    :class:`SceneError` for an object whose footprint is larger than the table in every stable
    pose, or when ``tries`` positions of an object all touch the objects already placed."""
    import trimesh
    from trimesh.collision import CollisionManager

    W, D = float(table_size[0]), float(table_size[1])
    manager = CollisionManager()
    out = []
    for k, ((V, F), name) in enumerate(zip(meshes, names)):
        T_stable, prob = poses[k] if poses is not None else stable_poses(V, F)
        mesh = trimesh.Trimesh(V, F, process=False)
        fits = []
        for T in T_stable:  # the footprint's half extents at any yaw: the radius about z
            w = V @ T[:3, :3].T + T[:3, 3]
            fits.append(float(np.linalg.norm(w[:, :2], axis=1).max()))
        fits = np.array(fits)
        room = min(W, D) / 2 - edge_margin
        usable = fits <= room
        if not usable.any():
            raise SceneError(f"object {name!r} does not fit on the {W:g} x {D:g} m table: in every stable pose its "
                             f"footprint reaches {fits.min():.3f} m from its middle (the table allows {room:.3f} m); "
                             "give a larger --table-size or a smaller scale")
        p = np.where(usable, prob, 0.0)
        p = p / p.sum()
        placed = None
        for _ in range(tries):
            i = int(rng.choice(len(T_stable), p=p))
            r = fits[i]
            x = rng.uniform(-W / 2 + edge_margin + r, W / 2 - edge_margin - r)
            y = rng.uniform(-D / 2 + edge_margin + r, D / 2 - edge_margin - r)
            T = _rot_z(rng.uniform(0, 2 * math.pi)) @ T_stable[i]
            T[:2, 3] += [x, y]
            if k == 0 or manager.min_distance_single(mesh, transform=T) >= clearance:
                placed = T
                break
        if placed is None:
            raise SceneError(f"no room on the {W:g} x {D:g} m table for object {name!r} ({k + 1} of {len(meshes)}): "
                             f"{tries} positions all came within {clearance * 1000:g} mm of the objects placed; give "
                             "fewer --objects-per-scene or a larger --table-size")
        manager.add_object(f"o{k}", mesh, transform=placed)
        out.append(placed)
    return np.array(out).reshape(-1, 4, 4)


def settle(objects: Sequence[PlacedObject], table_size: tuple[float, float], trial_cfg, drop_height: float = 0.002,
           max_time: float = 4.0, speed: float = 0.005, spin: float = 0.05, still_time: float = 0.2) -> dict:
    """Let the placed ``objects`` come to rest on the table in MuJoCo; updates each object's
    ``pose`` in place and returns ``{"time": s, "penetration": m, "steps": n}``.

    The objects (their hulls, the trial's density, friction, condim and contact stiffness, so
    they rest in the trials as they rested here) start ``drop_height`` above their placed poses
    over a table box (top at z = 0).  Still: every object's linear speed below ``speed`` m/s and
    angular speed below ``spin`` rad/s for ``still_time`` s in a row.  ``penetration`` is the
    deepest contact of an object with the table or another object at the end (MuJoCo's contact
    distance on the hulls).  Raises :class:`SceneError` when an object falls off the table or the
    scene is not still after ``max_time`` s."""
    from sim_eval.physics.scene import hull_mass_properties

    cfg = trial_cfg
    spec = mujoco.MjSpec()
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cfg.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = cfg.impratio
    solref = [max(cfg.contact_timeconst, 2 * cfg.timestep), 1.0]
    table = spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=[table_size[0] / 2, table_size[1] / 2, 0.025], pos=[0, 0, -0.025])
    table.friction = [cfg.floor_friction, cfg.torsional_friction, 1e-4]
    table.condim = cfg.condim
    for k, ob in enumerate(objects):
        mass, com, inertia, iquat = hull_mass_properties(ob.hulls, cfg.object_density, None)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(ob.pose[:3, :3]).reshape(9))
        body = spec.worldbody.add_body(name=f"obj_{k}", pos=ob.pose[:3, 3] + [0, 0, drop_height], quat=q)
        body.add_freejoint()
        body.explicitinertial = True
        body.mass, body.ipos, body.inertia, body.iquat = mass, com, inertia, iquat
        for i, (hv, hf) in enumerate(ob.hulls):
            spec.add_mesh(name=f"obj_{k}_hull_{i}", uservert=np.asarray(hv, np.float64).ravel(),
                          userface=np.asarray(hf, np.int32).ravel())
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"obj_{k}_hull_{i}")
            g.friction = [cfg.friction, cfg.torsional_friction, 1e-4]
            g.condim = cfg.condim
            g.solref = solref
            g.density = 0.0
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    chunk = 10
    need = max(1, int(round(still_time / (chunk * cfg.timestep))))
    still, steps = 0, 0
    n_chunks = int(math.ceil(max_time / (chunk * cfg.timestep)))
    v = np.zeros((len(objects), 2))
    for _ in range(n_chunks):
        mujoco.mj_step(model, data, nstep=chunk)
        steps += chunk
        qv = data.qvel.reshape(-1, 6)
        v = np.stack([np.linalg.norm(qv[:, :3], axis=1), np.linalg.norm(qv[:, 3:], axis=1)], axis=1)
        z = data.xipos[1:, 2]
        if (z < -0.02).any():
            k = int(np.argmin(z))
            raise SceneError(f"object {objects[k].name!r} fell off the table while settling; give a larger --table-size")
        if not np.isfinite(v).all():
            raise SceneError("the scene's simulation diverged while settling (NaN velocities)")
        still = still + 1 if ((v[:, 0] < speed) & (v[:, 1] < spin)).all() else 0
        if still >= need:
            break
    else:
        k = int(np.argmax(v[:, 0] / speed + v[:, 1] / spin))
        raise SceneError(f"the scene did not settle within {max_time:g} s: object {objects[k].name!r} still moves at "
                         f"{v[k, 0] * 1000:.1f} mm/s, {v[k, 1]:.2f} rad/s (a rolling or rocking shape; a stable pose "
                         "of its hulls may differ from its mesh's)")
    for k, ob in enumerate(objects):
        T = np.eye(4)
        T[:3, :3] = data.xmat[k + 1].reshape(3, 3)
        T[:3, 3] = data.xpos[k + 1]
        ob.pose = T
    n = data.ncon
    pen = float(max(0.0, -data.contact.dist[:n].min())) if n else 0.0
    return {"time": round(float(data.time), 4), "penetration": pen, "steps": steps}
