"""The pads' facing surfaces: the part of each pad link's collision geometry that faces the other jaw.

A pad link is often more than its pad: a one-moving-jaw gripper's fixed jaw is one mesh with
the wrist servo it is screwed to, a rotating jaw carries its hub and horn.  The extreme points
of such a link along the closing axis are not where an object is touched, so the opening and
the pad middle are measured between the **facing surfaces** only:

* each pad link's collision geometry, subdivided to :data:`FACE_EDGE`, is posed at
  :data:`FACE_ROWS` fractions of the drive from open to closed (forward kinematics);
* from every triangle whose outward normal points toward the other pad (within
  ``acos(FACING_COS)`` of the closing axis) a ray is cast along the closing axis (open3d's
  ``RaycastingScene``, both pads in the scene): the triangle *faces* the other pad when the
  ray's first hit is the other pad, and the hit distance is its gap;
* the facing surface is the set of triangles that face the other pad at two poses or more and
  close on it at least :data:`FALL_SHARE` as fast as the fastest: a servo housing beside the
  moving jaw's hub keeps its gap and is left out, a rotating jaw's face keeps the part that
  closes on the object (a jaw swung wide open faces the other only near closed, hence the
  several poses).

Then, at the pose where those surfaces are most nearly parallel, the facing triangles whose
gap is within :data:`FACE_DEPTH` of the smallest are the face (the smallest counted from where
the triangles within :data:`FACE_DEPTH` have :data:`MIN_FACE_AREA`, or :data:`MIN_FACE_SHARE`
of the closing area: a rib of a few mm² standing proud near a hinge is no face) (:func:`nearest_faces`; the other pad's face is what their rays hit): the
pad's own surface, not the jaw body a few millimetres behind it.

The result is, per pad, a box and a mean normal in the pad link's own frame (``gripper.yaml``'s
``pad_faces``); the points used are the vertices of the subdivided triangles inside the box
that face along the normal, so ``gripper init`` and ``gripper check`` measure the same surface.
"""
from __future__ import annotations

import numpy as np

__all__ = ["FACE_EDGE", "FACING_COS", "FALL_SHARE", "FACE_ROWS", "subdivided", "facing_gaps", "closing_rate", "face_around",
           "face_box", "nearest_faces", "face_points", "face_angle"]

FACE_EDGE = 0.003  # m: collision geometry subdivided to this edge length
FACING_COS = 0.2  # a facing triangle's normal is within acos(0.2) = 78 deg of the closing axis
FALL_SHARE = 0.5  # the faces: triangles closing on the other pad at least this share as fast as the fastest
FACE_MARGIN = 0.0005  # m: the face box grows by this on every side
FACE_ROWS = (0.0, 0.25, 0.5, 0.75, 1.0)  # drive fractions (0 open, 1 closed) the faces are measured at
FACE_NORMAL_COS = 0.5  # a facing-surface triangle's normal is within 60 deg of the face's mean normal
FACE_DEPTH = 0.003  # m: at the most nearly parallel pose, the facing triangles this close to the nearest are the face
MIN_FALL = 1e-4  # m: below this nothing closes; no facing surface is told
MIN_FACE_AREA = 25e-6  # m^2: a face has at least this area (5 x 5 mm) ...
MIN_FACE_SHARE = 0.05  # ... or this share of the pad's closing area, where that is less


def subdivided(meshes) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)``: trimesh meshes (one link's collision geometry, in the link frame) merged and
    subdivided so no edge is longer than :data:`FACE_EDGE` (original vertices are kept)."""
    import trimesh

    Vs, Fs, n = [], [], 0
    for m in meshes:
        if not len(m.faces):
            continue
        v, f = trimesh.remesh.subdivide_to_size(np.asarray(m.vertices, np.float64), np.asarray(m.faces),
                                                max_edge=FACE_EDGE, max_iter=12)
        Vs.append(v)
        Fs.append(f + n)
        n += len(v)
    if not Vs:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return np.concatenate(Vs), np.concatenate(Fs)


def _normals(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle: its centroid, unit normal (zero for a degenerate one) and area."""
    tri = V[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return tri.mean(1), np.divide(n, norm, out=np.zeros_like(n), where=norm > 0), 0.5 * norm[:, 0]


def facing_gaps(Va: np.ndarray, Fa: np.ndarray, Vb: np.ndarray, Fb: np.ndarray,
                x: np.ndarray, hits: bool = False):
    """Per triangle of pad a (on -x) and of pad b (on +x), posed in one frame: the distance along
    ``x`` (a) or ``-x`` (b) from the triangle's centroid to the other pad when the triangle faces
    it (normal toward it, first hit the other pad), else ``inf``; with ``hits`` also the index
    of the other pad's triangle each ray hits (-1: none)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    ids = [scene.add_triangles(np.ascontiguousarray(V, np.float32), np.ascontiguousarray(F, np.uint32))
           for V, F in ((Va, Fa), (Vb, Fb))]
    out, hit_ids = [], []
    for (V, F), other, d in (((Va, Fa), ids[1], x), ((Vb, Fb), ids[0], -x)):
        c, n, _ = _normals(V, F)
        facing = n @ d > FACING_COS
        rays = np.concatenate([c + 1e-5 * d, np.broadcast_to(d, c.shape)], axis=1).astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(rays))
        t = hit["t_hit"].numpy().astype(np.float64)
        gid = hit["geometry_ids"].numpy()
        ok = facing & (gid == other) & np.isfinite(t)
        out.append(np.where(ok, t + 1e-5, np.inf))
        hit_ids.append(np.where(ok, hit["primitive_ids"].numpy().astype(np.int64), -1))
    return (out[0], out[1], hit_ids[0], hit_ids[1]) if hits else (out[0], out[1])


def closing_rate(ts: np.ndarray, gaps: list[np.ndarray]) -> np.ndarray:
    """Per triangle, how fast it closes on the other pad: ``gaps[k]`` is each triangle's gap at
    drive fraction ``ts[k]`` (0 open, 1 closed; ``inf`` where it does not face the other pad); a
    triangle facing it at two rows or more closes at ``(first gap - last gap) / (last t - first
    t)`` (m per drive), the others at ``-inf``."""
    G = np.stack(gaps)  # (K, F)
    ok = np.isfinite(G)
    count = ok.sum(0)
    K = len(ts)
    first = np.argmax(ok, axis=0)
    last = K - 1 - np.argmax(ok[::-1], axis=0)
    cols = np.arange(G.shape[1])
    span = np.asarray(ts)[last] - np.asarray(ts)[first]
    Gz = np.where(ok, G, 0.0)
    fall = Gz[first, cols] - Gz[last, cols]
    good = (count >= 2) & (span > 0)
    return np.where(good, fall / np.where(good, span, 1.0), -np.inf)


def face_box(V: np.ndarray, F: np.ndarray, rate: np.ndarray) -> dict | None:
    """``{"box": (2, 3) [lo, hi], "normal": (3,)}`` in the link frame of ``V``: the box around
    the triangles that close on the other pad within :data:`FALL_SHARE` of the fastest
    (:func:`closing_rate`) and their area-weighted mean normal; None when none closes by
    :data:`MIN_FALL` over the drive."""
    top = float(rate.max()) if len(rate) else -np.inf
    if top < MIN_FALL:
        return None
    return _face(V, F, rate >= FALL_SHARE * top)


def nearest_faces(Va, Fa, Vb, Fb, gaps: tuple, rate_a: np.ndarray, rate_b: np.ndarray) -> tuple | None:
    """The facing surfaces at one pose (the most nearly parallel): among pad a's triangles that
    close on b at least :data:`FALL_SHARE` as fast as the fastest (``rate_a``,
    :func:`closing_rate`; a servo housing beside a hub never closes), those within
    :data:`FACE_DEPTH` of the smallest gap (the pad's face, not what lies behind it); pad b's
    face is what their rays hit, and its own closing triangles whose rays hit that face, within
    :data:`FACE_DEPTH` of their smallest gap: the two faces face each other.  ``gaps``:
    :func:`facing_gaps` with ``hits``.  ``({"box", "normal"} of a, of b)``; None when there are none."""
    ga, gb, ha, hb = gaps
    ta, tb = float(rate_a.max()), float(rate_b.max())
    if ta < MIN_FALL or tb < MIN_FALL:
        return None
    g = np.where(rate_a >= FALL_SHARE * ta, ga, np.inf)
    if not np.isfinite(g).any():
        return None
    keep_a = g <= _face_gap(g, _normals(Va, Fa)[2]) + FACE_DEPTH
    hit = np.zeros(len(Fb), bool)
    hit[ha[keep_a & (ha >= 0)]] = True
    back = (rate_b >= FALL_SHARE * tb) & (hb >= 0) & keep_a[np.maximum(hb, 0)]
    if back.any():
        hit |= back & (gb <= float(gb[back].min()) + FACE_DEPTH)
    if not hit.any():
        return None
    fa, fb = _face(Va, Fa, keep_a), _face(Vb, Fb, hit)
    return None if fa is None or fb is None else (fa, fb)


def _face_gap(g: np.ndarray, area: np.ndarray) -> float:
    """The smallest gap of a face: the smallest ``g`` (per triangle, ``inf``: not closing) from
    which the triangles within :data:`FACE_DEPTH` have :data:`MIN_FACE_AREA`, or
    :data:`MIN_FACE_SHARE` of the closing area where that is less: a bump of a few mm² standing
    proud of the pad (a rotating jaw's rib near its hinge) is no face."""
    ok = np.isfinite(g)
    order = np.argsort(g[ok])
    gs, cum = g[ok][order], np.concatenate([[0.0], np.cumsum(area[ok][order])])
    need = min(MIN_FACE_AREA, MIN_FACE_SHARE * float(cum[-1]))
    window = cum[np.searchsorted(gs, gs + FACE_DEPTH, side="right")] - cum[:-1]
    first = np.flatnonzero(window >= need - 1e-15)
    return float(gs[first[0]] if len(first) else gs[0])


def _face(V: np.ndarray, F: np.ndarray, keep: np.ndarray) -> dict | None:
    """``{"box", "normal"}`` of the triangles ``keep``: the box around them, their area-weighted mean normal."""
    _, nrm, area = _normals(V, F[keep])
    mean = (nrm * area[:, None]).sum(0)
    if np.linalg.norm(mean) < 1e-12:
        return None
    return face_around(V[F[keep]].reshape(-1, 3), mean / np.linalg.norm(mean))


def face_around(points: np.ndarray, normal: np.ndarray) -> dict:
    """``{"box", "normal"}``: the facing surface of ``points`` (link frame), the box around them
    grown by :data:`FACE_MARGIN` on every side."""
    return {"box": np.stack([points.min(0) - FACE_MARGIN, points.max(0) + FACE_MARGIN]), "normal": normal}


def face_points(V: np.ndarray, F: np.ndarray, face) -> np.ndarray:
    """The facing surface of a link's subdivided geometry ``(V, F)`` (link frame): the vertices
    of the triangles whose centroid lies in ``face["box"]`` and whose normal is within
    ``acos(FACE_NORMAL_COS)`` of ``face["normal"]`` (the pad's own surface, not the body behind it)."""
    lo, hi = np.asarray(face["box"], np.float64)
    c, n, _ = _normals(V, F)
    keep = np.all((c >= lo) & (c <= hi), axis=1) & (n @ np.asarray(face["normal"], np.float64) >= FACE_NORMAL_COS)
    return V[np.unique(F[keep])]


def face_angle(Ra: np.ndarray, face_a, Rb: np.ndarray, face_b) -> float:
    """The angle (rad) between two pads' facing surfaces, their mean normals turned by the links'
    rotations ``Ra``, ``Rb``; 0 when they face each other squarely."""
    na, nb = Ra @ np.asarray(face_a["normal"]), Rb @ np.asarray(face_b["normal"])
    return float(np.arccos(np.clip(-(na @ nb), -1.0, 1.0)))
