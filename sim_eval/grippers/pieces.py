"""Convex pieces: pad meshes whose convex hull would stand in the gap between the jaws.

MuJoCo (and PyBullet) collide a mesh geom through its convex hull.  Where one collision mesh is
a jaw *and* the body it is fixed to (a one-moving-jaw arm's fixed jaw is one mesh with the wrist
it is screwed to: the SO-101, phosphobot's Koch and SO-100), the hull spans the gap between the
jaw's face and the body behind it: a solid wedge where the real gripper is empty.  The object
meets the wedge before the pads, the box model cannot cover it, and grasps that hold on the
robot fail in simulation.

``gripper init`` tests each collision mesh of the two pad links (:func:`hull_wedge`): the
points of its convex hull that stand in front of the pad's facing surface (toward the other
pad) more than :data:`~sim_eval.grippers.pads.FACE_DEPTH`, and lie more than :data:`WEDGE` off
the mesh itself, are a wedge.  Such meshes are named in ``gripper.yaml``'s ``convex_pieces``
(link -> indices of its ``<collision>`` elements); the simulation then collides each as the
convex pieces CoACD cuts it into (:func:`convex_pieces`, cached like the objects' hulls), and
init's box model and ``check``'s coverage use the same pieces.  Editing ``convex_pieces`` (or
removing it) changes only what the simulation collides.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["WEDGE", "PIECE_HULLS", "PIECE_FACES", "PIECE_COACD", "hull_wedge", "wedged_geoms", "convex_pieces", "urdf_with_pieces"]

WEDGE = 0.005  # m: a hull standing this far off its mesh in front of the pad face is a wedge
PIECE_HULLS = 12  # convex pieces per decomposed mesh (CoACD's max_convex_hull)
PIECE_FACES = 20000  # a larger mesh is reduced to about this many faces for CoACD
#: CoACD's manifold preprocessing on: the cut meshes are vendor CAD exports (two shells, seams),
#: where cutting them as they are stalls (phosphobot's SO-100 fixed jaw: minutes; with it 20 s)
PIECE_COACD = {"preprocess_mode": "on"}
PIECE_EDGE = 0.002  # m: spacing of the hull points tested
PIECES_VERSION = 1  # the derived URDF's layout (its cache key)


def _front(points: np.ndarray, face) -> np.ndarray:
    """How far each point (link frame) stands in front of the face (toward the other pad):
    beyond the face box's foremost corner along the face normal."""
    from sim_eval.grippers.pads import FACE_DEPTH

    n = np.asarray(face["normal"], np.float64)
    lo, hi = np.asarray(face["box"], np.float64)
    foremost = float(np.where(n > 0, hi, lo) @ n)
    return points @ n - foremost - FACE_DEPTH


def hull_wedge(vertices: np.ndarray, faces: np.ndarray, face) -> float:
    """The largest distance (m) off the mesh ``(vertices, faces)`` of its convex hull's points
    that stand in front of the pad face ``face`` (``{"box", "normal"}``, the mesh's link frame)
    by more than ``FACE_DEPTH``; 0 when none do (or the hull cannot be built: flat geometry)."""
    import open3d as o3d
    import trimesh

    v = np.asarray(vertices, np.float64)
    try:
        h = trimesh.convex.convex_hull(v)
        pts, _ = trimesh.remesh.subdivide_to_size(h.vertices, h.faces, max_edge=PIECE_EDGE)
    except Exception:  # qhull refuses flat geometry: nothing to span
        return 0.0
    pts = pts[_front(pts, face) > 0]
    if not len(pts) or not len(faces):
        return 0.0
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(np.ascontiguousarray(v, np.float32), np.ascontiguousarray(faces, np.uint32))
    d = scene.compute_distance(o3d.core.Tensor(np.ascontiguousarray(pts, np.float32))).numpy()
    return float(d.max())


def wedged_geoms(meshes: list, face) -> list[tuple[int, float]]:
    """``[(collision index, wedge m)]`` of the link's collision meshes (trimesh, link frame, each
    with ``metadata["collision_index"]``) whose hull stands more than :data:`WEDGE` off the mesh
    in front of the pad face."""
    out = []
    for m in meshes:
        if not len(m.faces):
            continue
        w = hull_wedge(np.asarray(m.vertices), np.asarray(m.faces), face)
        if w > WEDGE:
            out.append((int(m.metadata.get("collision_index", -1)), w))
    return out


def convex_pieces(vertices: np.ndarray, faces: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The convex pieces of a mesh (link frame) the simulation collides instead of its hull:
    CoACD (:data:`PIECE_COACD`) on the mesh (reduced to about :data:`PIECE_FACES` faces when it
    has more), at most :data:`PIECE_HULLS` pieces, cached by the mesh's hash
    (:func:`graspkit.convex.decompose`)."""
    from graspkit.convex import decompose

    parts, _ = decompose(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), PIECE_HULLS,
                         params=PIECE_COACD, max_coacd_faces=PIECE_FACES)
    return parts


def urdf_with_pieces(urdf: Path, pieces: dict[str, list[int]], meshes_of, root: Path, drop=(), from_visual=()) -> Path:
    """A copy of ``urdf`` where the links ``from_visual`` (``collision_from_visual``) get a
    ``<collision>`` copy of each ``<visual>`` (its origin and geometry, in order), each
    ``<collision>`` named in ``pieces`` (link -> indices in the link's ``<collision>`` order) is
    replaced by its convex pieces (STL files, link frame), the links ``drop``
    (``collision_proxies``) lose their ``<collision>`` elements, and every other mesh is referred
    to by its absolute path.  ``meshes_of(link)``: the link's collision meshes
    as :func:`~sim_eval.grippers.init._link_meshes` gives them.  Written once under
    ``root/<urdf stem>-pieces-<key>/`` (a content key of the URDF, ``pieces``, ``drop`` and
    ``from_visual``),
    built in a temporary folder and renamed into place."""
    import trimesh
    from lxml import etree

    from assembly.meshes import resolve_mesh_path

    urdf = Path(urdf)
    raw = urdf.read_bytes()
    spec = {str(k): sorted(int(i) for i in v) for k, v in sorted((pieces or {}).items())}
    drop = sorted(set(map(str, drop)))
    from_visual = sorted(set(map(str, from_visual)))
    tree = etree.fromstring(raw, etree.XMLParser(remove_blank_text=False, resolve_entities=False))
    stamps = []  # the cut meshes' files: a changed mesh gives another copy
    for link in tree.findall("link"):
        if link.get("name") in spec:
            for mesh in link.iter("mesh"):
                path = resolve_mesh_path(mesh.get("filename", ""), urdf.parent)
                if path is not None:
                    st = path.stat()
                    stamps.append([str(path), st.st_size, st.st_mtime_ns])
    extra = ([drop] if drop else []) + ([{"from_visual": from_visual}] if from_visual else [])
    key = hashlib.sha256(raw + json.dumps([spec, str(urdf.parent), stamps, PIECES_VERSION] + extra)
                         .encode()).hexdigest()[:16]
    final = Path(root) / f"{urdf.stem[:40]}-pieces-{key}"
    out = final / urdf.name
    if out.is_file():
        return out
    Path(root).mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=root))
    try:
        for mesh in tree.iter("mesh"):  # every mesh by its absolute path: the copy lives elsewhere
            path = resolve_mesh_path(mesh.get("filename", ""), urdf.parent)
            if path is not None:
                mesh.set("filename", str(path))
        for link in tree.findall("link"):
            name = link.get("name")
            if name in from_visual and not link.findall("collision"):  # drawn only: collide the drawing
                for k, vis in enumerate(link.findall("visual")):
                    col = etree.SubElement(link, "collision", name=f"{name}_visual{k}")
                    col.extend(copy.deepcopy(el) for el in vis if el.tag in ("origin", "geometry"))
            if name in drop:  # a planner's self-collision envelope: nothing of it is simulated
                for col in link.findall("collision"):
                    link.remove(col)
            if name not in spec:
                continue
            by_index = {int(m.metadata.get("collision_index", -1)): m for m in meshes_of(name)}
            cols = link.findall("collision")
            for i in spec[name]:
                if i >= len(cols) or i not in by_index:
                    continue
                m = by_index[i]
                col = cols[i]
                at = list(link).index(col)
                link.remove(col)
                for k, (v, f) in enumerate(convex_pieces(np.asarray(m.vertices), np.asarray(m.faces))):
                    stl = tmp / f"{name}_collision{i}_piece{k}.stl"
                    trimesh.Trimesh(v, f, process=False).export(str(stl))
                    piece = etree.Element("collision", name=f"{name}_collision{i}_piece{k}")
                    etree.SubElement(piece, "origin", xyz="0 0 0", rpy="0 0 0")
                    geom = etree.SubElement(piece, "geometry")
                    etree.SubElement(geom, "mesh", filename=str((final / stl.name).absolute()))
                    link.insert(at + k, piece)
        (tmp / urdf.name).write_bytes(etree.tostring(tree, xml_declaration=True, encoding="utf-8"))
        os.chmod(tmp, 0o755)
        try:
            os.rename(tmp, final)
        except OSError:  # another process put it there first
            if not out.is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
