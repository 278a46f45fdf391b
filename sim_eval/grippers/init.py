"""``graspkit gripper init URDF``: a gripper.yaml (version 2) measured from the URDF and its meshes.

Forward kinematics of the hand's subtree (the URDF read by yourdfpy; every link's transform
computed once per configuration in one pass down the tree, ``<mimic>`` joints following their
leader, so the cost grows linearly with the links):

* the **hand**: the subtree under ``root_link``; without one, the URDF's root for a gripper
  alone, and for a robot (an actuated joint with another below it: an arm) the hand is found
  (:func:`hand_roots`): the actuated joints with none below them (the finger joints) grouped
  by the rigid part that carries them, each group's root the lowest link above all of its joints
  and their mimics; the one group whose subtree measures as a parallel gripper is the hand
  (several: the caller is asked for ``root_link``).  A URDF of more than
  :data:`ROOT_LINK_HINT` links without ``root_link`` gets a warning that naming it narrows the
  search;

* the **driven joints** are the hand's actuated (non-mimic) prismatic/revolute joints; each one
  is swept alone (the others at mid-range) to see which links it moves;
* the two **pad links** are the links with collision geometry that approach each other most
  over those sweeps (ties within 2 mm: the pair with the smaller gap, i.e. the surfaces that
  touch the object, not the knuckles behind them); each joint's **closing direction** is the
  sense in which it brings them together, so opposite-sign jaws and "q = 0 is open" just work;
* the **closing axis** is the pads' relative motion, the **approach axis** points from the
  root link's origin to the pads, orthogonal to it;
* the **kinematics table**: every driven joint moved from its open to its closed end in
  ``SAMPLES`` steps; per step the opening (the distance between the pads' facing surfaces
  along the closing axis) and the pad middle (TCP), so a linkage's non-linear opening and its
  pads moving along the approach are tabulated, not fitted;
* the **TCP** is the pad middle at the widest opening; the **box model** covers the moving
  links and the palm there (the finger boxes sized over the whole table), and its coverage of
  the collision geometry over the table is reported (:func:`box_model_coverage`);
* the **drive** force and speed are the URDF's effort and velocity limits, with the jaw force
  they are equivalent to; a missing effort, or one that gives an implausible jaw force (Robotiq
  URDFs say 1000 N m), is replaced by a guess by the hand's size (:func:`guess_jaw_force`: 25 N
  at the jaws up to 50 mm open, 100 N from 80 mm), and the report says so.
"""
from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspkit.errors import GripperError

log = logging.getLogger(__name__)

__all__ = ["GripperInitError", "MeasuredGripper", "measure_gripper", "description_yaml", "write_description",
           "subtree_links", "hand_roots", "box_model_coverage", "fk_openings", "ROOT_LINK_HINT"]

SAMPLES = 21  # rows of the kinematics table
TIE = 0.002  # m: pad pairs approaching within this of the best are told apart by their gap
PATCH = 0.002  # m: pad vertices this close to the facing surface make the contact patch
FACE_PATCH = 0.0002  # m: the same for the facing surfaces' dense points (a finger slanted by 3 deg behind its pad is not the pad)
PAIR_CONE_DEG = 15.0  # the generator's default antipodal cone (AntipodalSamplerCfg.max_angle)
TURN_DEG = 5.0  # faces whose angle changes more than this over the drive turn (a rotating jaw)
LONG_FACE = 0.03  # m: turning faces overlapping longer than this along the approach hold an object at their tips ...
TIP_BAND = 0.015  # m: ... in this last part of their overlap toward the tips
TIP_REGION = 0.03  # m: a nearest face wholly this far behind the fingertips is not where an object is held
BETWEEN_TOL = 0.001  # m: another link's geometry this far inside both facing surfaces and above their foot stands between the jaws ...
CLEAR_ABOVE = 0.002  # m: ... and the faces are taken from this far above its top toward the fingertips ...
MIN_CLEAR_FACE = 0.005  # m: ... where as much as this of each face is left (else they are left whole)
MAX_JAW_FORCE = 1000.0  # N: an effort giving more than this at the jaws is not a real limit
#: (widest opening m, jaw force N): the guess where the URDF gives no usable effort, in proportion between
GUESS_JAW_FORCE = ((0.05, 25.0), (0.08, 100.0))
GUESS_JAW_SPEED = 0.05  # m/s
FINGER_JOINTS = 2  # actuated joints of a finger above its last one (proximal, medial): more is an arm
ROOT_LINK_HINT = 30  # links: a URDF this big without root_link gets a warning that naming it narrows the search

#: ``progress(message)``: told at the start of each stage of a measurement (also logged at info)
Progress = Callable[[str], None]


class GripperInitError(GripperError):
    """The URDF cannot be described automatically (the message says why and what to do): a
    :class:`~graspkit.errors.GripperError`, so also a ``GraspkitError`` and a ``ValueError``."""


@dataclass
class MeasuredGripper:
    name: str
    urdf: Path
    root_link: str
    drive: list[str]
    mimics: list[str]
    table_q: np.ndarray  # (S, D) rows from open to closed
    table_opening: np.ndarray  # (S,)
    table_tcp: np.ndarray  # (S, 3) pad middle in the root link
    opening_range: tuple[float, float]
    tcp: np.ndarray  # (4, 4) root link -> grasp frame at the widest opening
    box: dict
    force: float  # per driven joint, joint units
    speed: float  # joint units per s
    jaw_force: float  # N
    jaw_speed: float  # m/s per pad
    pads: tuple[str, str]
    units: str
    report: list[str] = field(default_factory=list)
    pad_faces: dict = field(default_factory=dict)  # pad link -> {"box", "normal"}: its facing surface, link frame
    convex_pieces: dict = field(default_factory=dict)  # pad link -> collision indices collided as convex pieces
    collision_proxies: list = field(default_factory=list)  # links whose collision geometry is left out
    held: list = field(default_factory=list)  # joints held at 0 (locked in the simulation): distal joints without <mimic>
    collision_from_visual: list = field(default_factory=list)  # links collided through their <visual> geometry


HULL_EDGE = 0.004  # m: spacing of the points on each collision geom's convex hull


def _link_meshes(robot, link, urdf_dir: Path, visual: bool = False) -> list:
    """Each collision geometry of a link as a trimesh in the link frame (primitives meshed); with
    ``visual``, each of its ``<visual>`` geometries instead (``collision_from_visual``: the
    simulation collides them, in their order, as the link's ``<collision>`` elements)."""
    import trimesh

    from assembly.meshes import resolve_mesh_path
    from sim_eval.assets import urdf_primitive_mesh

    out = []
    kind = "visual" if visual else "collision"
    for k, col in enumerate(robot.link_map[link].visuals if visual else robot.link_map[link].collisions):
        g = col.geometry
        m = urdf_primitive_mesh(g)
        if m is None and g.mesh is not None:
            path = resolve_mesh_path(g.mesh.filename, urdf_dir)
            if path is None:
                raise GripperInitError(f"link {link!r}: {kind} mesh {g.mesh.filename!r} not found")
            m = trimesh.load(str(path), force="mesh", process=False, skip_materials=True)
            if g.mesh.scale is not None:
                m.apply_scale(np.broadcast_to(np.asarray(g.mesh.scale, float), (3,)))
        if m is None or not len(m.vertices):
            continue
        m.apply_transform(col.origin if col.origin is not None else np.eye(4))
        m.metadata["collision_index"] = k  # its place among the link's <collision> elements (convex_pieces)
        out.append(m)
    return out


def _link_points(meshes: list, hull: bool = False, pieces=()) -> np.ndarray | None:
    """Collision geometry of a link (``meshes``: :func:`_link_meshes`) in the link frame (None: none): its vertices, or with
    ``hull`` points covering it as MuJoCo collides it: each geom's convex hull (MuJoCo collides
    a mesh through its hull, which spans a bent knuckle's concave side too), its faces
    subdivided to ``HULL_EDGE``.  The pads' surfaces and the TCP come from the vertices (the
    real contact surfaces, :mod:`sim_eval.grippers.pads`), the box model and its coverage from the hulls.
    ``pieces``: the collision indices the simulation collides as convex pieces
    (:mod:`sim_eval.grippers.pieces`): with ``hull``, their pieces' points instead of their hull."""
    import trimesh

    from sim_eval.grippers.pieces import convex_pieces

    pts = []
    for m in meshes:
        verts = np.asarray(m.vertices, dtype=np.float64)
        if hull and m.metadata.get("collision_index") in pieces:
            for v, f in convex_pieces(verts, np.asarray(m.faces)):
                pts.append(trimesh.remesh.subdivide_to_size(v, f, max_edge=HULL_EDGE)[0])
            continue
        if hull:
            try:
                h = trimesh.convex.convex_hull(verts)
                verts, _ = trimesh.remesh.subdivide_to_size(h.vertices, h.faces, max_edge=HULL_EDGE)
            except Exception:  # flat or degenerate geometry (qhull refuses it): its vertices
                pass
        pts.append(np.asarray(verts))
    return np.concatenate(pts) if pts else None


PROXY_SHARE = 0.9  # a collision-only link enclosing this share of its parent's collision vertices is a proxy
PROXY_TOL = 0.01  # m: how far outside the envelope's hull a vertex still counts as enclosed (envelopes are rough)


def collision_proxies(robot, links, points: dict[str, np.ndarray]) -> list[str]:
    """The links of ``links`` whose collision geometry is a motion planner's self-collision
    envelope of another link (franka_description's and compas_fab's ``panda_hand_sc``: a
    cylinder and spheres around the hand), not a surface that touches anything: a link with
    collision geometry and no ``<visual>``, fixed to a link with both, whose collision geometry's
    convex hull is larger than that link's and encloses at least :data:`PROXY_SHARE` of its
    collision vertices (within :data:`PROXY_TOL`).
    ``points``: each link's collision vertices in its frame (:func:`_link_points`)."""
    from scipy.spatial import ConvexHull, QhullError

    above = {j.child: j for j in robot.joint_map.values()}
    out = []
    for ln in links:
        j = above.get(ln)
        if (ln not in points or robot.link_map[ln].visuals or j is None or j.type != "fixed"
                or j.parent not in points or not robot.link_map[j.parent].visuals or j.parent in out):
            continue
        try:
            hull, inner = ConvexHull(points[ln]), ConvexHull(points[j.parent])
        except (QhullError, ValueError):  # flat or too few points: no envelope
            continue
        T = j.origin if j.origin is not None else np.eye(4)  # the link's frame in its parent's
        theirs = (points[j.parent] - T[:3, 3]) @ T[:3, :3]
        eq = hull.equations
        enclosed = np.mean(np.all(theirs @ eq[:, :3].T + eq[:, 3] <= PROXY_TOL, axis=1))
        if hull.volume > inner.volume and enclosed >= PROXY_SHARE:
            out.append(ln)
    return out


def _approach_through(mid: np.ndarray, x: np.ndarray) -> np.ndarray | None:
    """The unit approach axis toward ``mid`` (a point between the pads, root frame) across the
    closing axis ``x``: ``mid`` less its ``x`` part; None when ``mid`` lies on the axis."""
    z = mid - (mid @ x) * x
    n = float(np.linalg.norm(z))
    return None if n < 1e-6 else z / n


def _joint_above(robot, link: str) -> str:
    """The name of the joint whose child is ``link``."""
    return next(j.name for j in robot.joint_map.values() if j.child == link)


def subtree_links(robot, root: str) -> list[str]:
    """The link ``root`` of a yourdfpy URDF and every link below it."""
    kids: dict[str, list[str]] = {}
    for j in robot.joint_map.values():
        kids.setdefault(j.parent, []).append(j.child)
    out, stack = [], [root]
    while stack:
        n = stack.pop()
        out.append(n)
        stack += kids.get(n, [])
    return out


def _base_link(robot) -> str | None:
    """The URDF's root link, as yourdfpy picks it: the first link (in file order) that is no
    joint's child (None: every link is one)."""
    children = {j.child for j in robot.joint_map.values()}
    return next((ln.name for ln in robot.robot.links if ln.name not in children), None)


def _rpy(R: np.ndarray) -> list[float]:
    """URDF roll-pitch-yaw (extrinsic xyz) of ``R``; at gimbal lock (pitch +-90 deg, a gripper
    pointing along an axis) scipy's choice of a zero third angle still gives ``R``, so its
    warning is not passed on."""
    import warnings

    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        return [float(a) for a in Rotation.from_matrix(R).as_euler("xyz")]


def _load(urdf: Path):
    from sim_eval.assets import load_yourdfpy

    if not urdf.is_file():
        raise GripperInitError(f"URDF {str(urdf)!r} does not exist")
    _check_is_urdf(urdf)
    from assembly.errors import URDFError
    from graspkit.errors import MeshError

    try:
        robot = load_yourdfpy(urdf, build_scene_graph=False)  # forward kinematics: _Hand; meshes: _link_points
    except MeshError as exc:  # the project's reader refused it, saying why (an unexpanded xacro, a bad <capsule>)
        cause = exc.__cause__  # the XML reader's own message names the file already
        raise GripperInitError(str(cause if isinstance(cause, URDFError) else exc)) from None
    except Exception as exc:  # yourdfpy raises many kinds
        raise GripperInitError(f"{urdf}: yourdfpy cannot read it ({type(exc).__name__}: {exc})") from exc
    _check_tree(robot, urdf)
    return robot


def _check_is_urdf(urdf: Path) -> None:
    """:class:`GripperInitError` unless the file is XML whose root element is ``<robot>`` (a mesh,
    an MJCF or a xacro given by mistake is told so, not as yourdfpy's KeyError)."""
    from lxml import etree

    try:  # recovering, as yourdfpy reads (pybullet's wsg50 says <?xml version="0.0"?>)
        root = etree.parse(str(urdf), etree.XMLParser(recover=True, resolve_entities=False, no_network=True)).getroot()
    except (etree.XMLSyntaxError, OSError) as exc:
        raise GripperInitError(f"{urdf}: not a URDF (not XML: {exc}); give the robot's .urdf file") from None
    if root is None:
        raise GripperInitError(f"{urdf}: not a URDF (not XML); give the robot's .urdf file")
    tag = root.tag
    name = etree.QName(tag).localname if isinstance(tag, str) else ""
    if name != "robot":
        hint = " (an MJCF model: graspkit reads URDF)" if name == "mujoco" else (
            " (COLLADA: a mesh, not a robot)" if name == "COLLADA" else "")
        raise GripperInitError(f"{urdf}: not a URDF: its root element is <{name}>, not <robot>{hint}; give the "
                               "robot's .urdf file (expand a .xacro first)")


def _check_tree(robot, urdf: Path) -> None:
    """:class:`GripperInitError` unless the joints make the links a tree (what every walk down
    it relies on: a link with two parents or a loop of joints would never end)."""
    links = set(robot.link_map)
    parents: dict[str, list[str]] = {}
    for j in robot.joint_map.values():
        for end in (j.parent, j.child):
            if end not in links:
                raise GripperInitError(
                    f"{urdf}: joint {j.name!r} names the link {end!r}, which the URDF does not have (a part cut out of a "
                    f"larger robot?); add a <link name={end!r}/> or remove the joint"
                    + (f", so that {j.child!r} is the root" if end == j.parent and j.child in links else ""))
        parents.setdefault(j.child, []).append(j.name)
    two = {ln: js for ln, js in parents.items() if len(js) > 1}
    if two:
        ln, js = next(iter(two.items()))
        raise GripperInitError(f"{urdf}: link {ln!r} is the child of the joints {js}; a URDF's links form a tree "
                               "(one parent joint per link)")
    kids: dict[str, list[str]] = {}
    for j in robot.joint_map.values():
        kids.setdefault(j.parent, []).append(j.child)
    seen, stack = set(), [ln for ln in links if ln not in parents]
    while stack:
        n = stack.pop()
        seen.add(n)
        stack += kids.get(n, [])
    if len(seen) < len(links):
        raise GripperInitError(f"{urdf}: the links {_some(links - seen)} are in a loop of joints (no root link above "
                               "them); a URDF's links form a tree")


def _joint_motion(joint, value: float) -> np.ndarray:
    """Parent link -> child link transform of a yourdfpy joint at ``value`` (as yourdfpy's own
    forward kinematics: a prismatic joint moves by ``value * axis``, a revolute or continuous
    one turns about the normalised axis; fixed, floating and planar joints are their origin)."""
    import trimesh.transformations as tra

    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, np.float64)
    if joint.type == "prismatic":
        return origin @ tra.translation_matrix(value * np.asarray(joint.axis, np.float64))
    if joint.type in ("revolute", "continuous"):
        return origin @ tra.rotation_matrix(float(value), joint.axis)
    return origin


class _Hand:
    """Forward kinematics of a hand's links with collision geometry (points in the root frame).

    The joints of the subtree are kept in an order where every joint comes after the one above
    it, so one pass gives every link's transform at a configuration (linear in the links)."""

    def __init__(self, robot, root: str, urdf: Path, proxies=None, from_visual=()):
        """``proxies``: links whose collision geometry the hand leaves out (``collision_proxies``);
        None: those :func:`collision_proxies` finds.  ``from_visual``: links whose ``<visual>``
        geometry stands for their collision geometry (``collision_from_visual``)."""
        self.robot, self.root, self.urdf = robot, root, urdf
        self.from_visual = tuple(from_visual)
        kids: dict[str, list] = {}
        for j in robot.joint_map.values():
            kids.setdefault(j.parent, []).append(j)
        self.joints, stack, sub = [], [root], []
        while stack:
            n = stack.pop()
            sub.append(n)
            for j in kids.get(n, []):
                self.joints.append(j)
                stack.append(j.child)
        actuated = set(robot.actuated_joint_names)
        #: mimic joint -> its leader's name (None: the leader is not actuated: the offset alone, as yourdfpy does)
        self._leader = {j.name: (j.mimic.joint if j.mimic.joint in actuated else None)
                        for j in self.joints if j.mimic is not None}
        self._meshes: dict[str, list] = {}  # link -> its collision meshes, read once
        self.points = {ln: p for ln in sub if (p := _link_points(self.meshes(ln))) is not None}
        #: links left out: a planner's self-collision envelopes (:func:`collision_proxies`)
        self.proxies = tuple(collision_proxies(robot, sub, self.points) if proxies is None else
                             (ln for ln in proxies if ln in self.points))
        for ln in self.proxies:
            self.points.pop(ln)
        self._centre = np.array([p.mean(0) for p in self.points.values()]).reshape(-1, 3)  # link frames
        self._hull: dict[str, np.ndarray] | None = None
        self._pieces: dict[str, tuple[int, ...]] = {}  # link -> collision indices collided as convex pieces
        self._motions: dict[tuple[str, float], np.ndarray] = {}  # (joint, value) -> its motion
        self._faces: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # link -> subdivided (V, F)

    def meshes(self, link: str) -> list:
        """The link's collision geometry as trimesh meshes in its frame (read from disk once)."""
        m = self._meshes.get(link)
        if m is None:
            m = self._meshes[link] = _link_meshes(self.robot, link, self.urdf.parent, visual=link in self.from_visual)
        return m

    def _motion(self, joint, value: float) -> np.ndarray:
        key = (joint.name, value)  # a sweep moves one joint: the others' motions are reused
        m = self._motions.get(key)
        if m is None:
            m = self._motions[key] = _joint_motion(joint, value)
        return m

    def transforms(self, q: dict[str, float]) -> dict[str, np.ndarray]:
        """Every link of the subtree in the root frame at ``q`` (joint name -> value; mimic
        joints follow their leader, joints not named are at 0)."""
        T = {self.root: np.eye(4)}
        for j in self.joints:
            if j.mimic is not None:
                lead = self._leader[j.name]
                value = (float(q.get(lead, 0.0)) if lead is not None else 0.0) * j.mimic.multiplier + j.mimic.offset
            else:
                value = float(q.get(j.name, 0.0))
            T[j.child] = T[j.parent] @ self._motion(j, value)
        return T

    def centres(self, q: dict[str, float]) -> np.ndarray:
        """(L, 3) the centre (mean vertex) of each link of :attr:`points`, in its order, in the
        root frame at ``q``."""
        T = self.transforms(q)
        M = np.stack([T[ln] for ln in self.points]) if self.points else np.zeros((0, 4, 4))
        return np.einsum("lij,lj->li", M[:, :3, :3], self._centre) + M[:, :3, 3]

    def face_mesh(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """``(V, F)``: the link's collision geometry subdivided to the facing-surface spacing (link frame)."""
        from sim_eval.grippers.pads import subdivided

        m = self._faces.get(link)
        if m is None:
            m = self._faces[link] = subdivided(self.meshes(link))
        return m

    def pad_world(self, q: dict[str, float], links, boxes: dict | None) -> dict[str, np.ndarray]:
        """The pads' contact points in the root frame at ``q``: per link, its facing surface
        (``boxes``: link -> ``{"box", "normal"}`` in the link frame, :func:`~sim_eval.grippers.pads.face_points`),
        or all its vertices where ``boxes`` names none (descriptions written before faces were measured)."""
        from sim_eval.grippers.pads import face_points

        T = self.transforms(q)
        out = {}
        for ln in links:
            if boxes and ln in boxes:
                p = face_points(*self.face_mesh(ln), boxes[ln])
            else:
                p = self.points.get(ln)
            if p is None or not len(p):
                continue
            out[ln] = p @ T[ln][:3, :3].T + T[ln][:3, 3]
        return out

    def set_pieces(self, pieces: dict[str, list[int]] | None) -> None:
        """Collide these collision meshes (link -> indices) as their convex pieces from now on
        (:attr:`hull_points`), as the simulation does with ``convex_pieces``."""
        self._pieces = {ln: tuple(int(i) for i in v) for ln, v in (pieces or {}).items()}
        self._hull = None

    @property
    def hull_points(self) -> dict[str, np.ndarray]:
        if self._hull is None:
            self._hull = {ln: _link_points(self.meshes(ln), hull=True, pieces=self._pieces.get(ln, ()))
                          for ln in self.points}
        return self._hull

    def world(self, q: dict[str, float], hull: bool = False) -> dict[str, np.ndarray]:
        """Each link's vertices (``hull``: its convex-hull points) in the root frame at ``q``."""
        T = self.transforms(q)
        return {ln: p @ T[ln][:3, :3].T + T[ln][:3, 3] for ln, p in (self.hull_points if hull else self.points).items()}


def _gap(pa: np.ndarray, pb: np.ndarray, x: np.ndarray) -> float:
    """Distance between the facing surfaces of point sets a (on -x) and b (on +x) along x."""
    return float((pb @ x).min() - (pa @ x).max())


def _pad_patch(pa: np.ndarray, pb: np.ndarray, x: np.ndarray, tol: float) -> np.ndarray:
    """The pads' contact patches: the points within ``tol`` of each pad's surface nearest the other along ``x``."""
    ax, bx = pa @ x, pb @ x
    return np.concatenate([pa[ax > ax.max() - tol], pb[bx < bx.min() + tol]])


def _pad_middle(pa: np.ndarray, pb: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray,
                tol: float = PATCH) -> np.ndarray:
    """The middle between the pads' contact patches: the points within ``tol`` of each pad's
    surface nearest the other along ``x``."""
    ax, bx = pa @ x, pb @ x
    patch = _pad_patch(pa, pb, x, tol)
    mx = 0.5 * (ax.max() + bx.min())
    my = 0.5 * ((patch @ y).min() + (patch @ y).max())
    mz = 0.5 * ((patch @ z).min() + (patch @ z).max())
    return mx * x + my * y + mz * z


def _patch(faces: dict | None) -> float:
    """The contact patch's depth: :data:`FACE_PATCH` on measured facing surfaces, else :data:`PATCH`."""
    return FACE_PATCH if faces else PATCH


def _stage(progress: Progress | None, message: str) -> None:
    """Start of a measurement stage: logged at info and told to ``progress``."""
    log.info("%s", message)
    if progress is not None:
        progress(message)


def _some(names, n: int = 12) -> str:
    """``names`` sorted, the first ``n`` of them (a robot's 300 links make no message)."""
    names = sorted(names)
    return ", ".join(names[:n]) + (f", ... ({len(names)} in all)" if len(names) > n else "")


def hand_roots(robot) -> list[str]:
    """Candidate root links of the hand of a yourdfpy URDF, in joint order; ``[]`` for a gripper
    alone (no actuated joint has another actuated joint below it).

    On a robot, the actuated joints with no actuated joint below them are the finger joints (an
    arm's joints all carry the hand).  They are grouped by the rigid part carrying them (found
    going up through fixed and mimic joints to the next actuated joint); a group's root is the
    lowest link above every joint of the group and every mimic joint following one of them
    (the palm, not the arm links it is welded to).  Linear in the links."""
    actuated = set(robot.actuated_joint_names)
    kids: dict[str, list] = {}
    above: dict[str, object] = {}  # link -> the joint above it
    for j in robot.joint_map.values():
        kids.setdefault(j.parent, []).append(j)
        above[j.child] = j
    order: list[str] = []  # links, every parent before its children
    stack = [ln.name for ln in robot.robot.links if ln.name not in above]
    while stack:
        n = stack.pop()
        order.append(n)
        stack += [j.child for j in kids.get(n, [])]
    holds: dict[str, bool] = {}  # the link's subtree has an actuated joint
    for n in reversed(order):
        holds[n] = any(j.name in actuated or holds.get(j.child, False) for j in kids.get(n, []))
    joints = list(robot.joint_map.values())
    if not any(j.name in actuated and holds.get(j.child, False) for j in joints):
        return []
    depth = {}
    for n in order:
        depth[n] = depth[above[n].parent] + 1 if n in above else 0

    def carrier(link: str) -> str:  # the top of the part that moves with link
        while link in above and above[link].name not in actuated:
            link = above[link].parent
        return link

    def lowest_common(a: str, b: str) -> str:
        while a != b:
            if depth[a] >= depth[b]:
                a = above[a].parent
            else:
                b = above[b].parent
        return a

    groups: dict[str, list[str]] = {}  # carrier -> parent links of its finger joints
    leader_group: dict[str, str] = {}
    for j in joints:
        if j.name in actuated and not holds.get(j.child, False):
            c = carrier(j.parent)
            groups.setdefault(c, []).append(j.parent)
            leader_group[j.name] = c
    for j in joints:
        if j.mimic is not None and j.mimic.joint in leader_group:
            groups[leader_group[j.mimic.joint]].append(j.parent)
    roots = []
    for parents in groups.values():
        r = parents[0]
        for p in parents[1:]:
            r = lowest_common(r, p)
        if r not in roots:
            roots.append(r)

    def actuated_between(top: str, link: str) -> int:  # actuated joints on the path down from top to link
        n = 0
        while link != top:
            n += above[link].name in actuated
            link = above[link].parent
        return n

    # fingers of two or more joints each without <mimic> (the Kinova Gen3 lite's proximal and
    # distal joints): each finger's last joint is a group of its own, under its proximal link; two
    # groups that meet a few finger joints up (not an arm's) are one hand, under the palm they meet at
    def one_hand() -> tuple[int, int, str] | None:  # the first two roots that meet that close, and where
        for a in range(len(roots)):
            for b in range(a + 1, len(roots)):
                top = lowest_common(roots[a], roots[b])
                if max(actuated_between(top, roots[a]), actuated_between(top, roots[b])) <= FINGER_JOINTS:
                    return a, b, top
        return None

    while (pair := one_hand()) is not None:
        a, b, top = pair
        roots = [r for k, r in enumerate(roots) if k not in (a, b) and r != top]
        roots.insert(a, top)
    return roots


@dataclass
class _Found:
    """What the search of a hand subtree found: its drive, each joint's open and closed end,
    the pads and the closing axis (from pad ``a`` to pad ``b``)."""
    root: str
    sub: list[str]
    driven: list[str]
    mimics: list[str]
    lims: dict[str, tuple[float, float]]
    hand: _Hand
    open_q: dict[str, float]
    closed_q: dict[str, float]
    a: str
    b: str
    x: np.ndarray
    faces: dict = field(default_factory=dict)  # pad link -> {"box", "normal"}: its facing surface (pads.py)
    held: list = field(default_factory=list)  # continuous joints beside the drive (a servo horn), held at 0
    locked: list = field(default_factory=list)  # distal finger joints without <mimic>, held at 0 (the simulator locks them)
    from_visual: list = field(default_factory=list)  # links without <collision> collided through their <visual>
    #: the opening table once made (:func:`_opening_table`): rows, worlds, openings and its report lines
    table: tuple | None = None

    def pads_at(self, q: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """The two pads' facing-surface points in the root frame at ``q``."""
        w = self.hand.pad_world(q, (self.a, self.b), self.faces)
        return w[self.a], w[self.b]

    def pads_across(self, q: dict[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(pa, pb, z)``: :meth:`pads_at` and the approach axis through their middle
        (:func:`_approach_through`); None where a pad has no points or the middle is on the axis."""
        pa, pb = self.pads_at(q)
        if not len(pa) or not len(pb):
            return None
        z = _approach_through(0.5 * (pa.mean(0) + pb.mean(0)), self.x)
        return None if z is None else (pa, pb, z)


def _drive_row(open_q: dict, closed_q: dict, t: float) -> dict[str, float]:
    """The driven joints' values at drive fraction ``t`` (0 open, 1 closed)."""
    return {n: open_q[n] + t * (closed_q[n] - open_q[n]) for n in open_q}


def _pose_gaps(hand: _Hand, a: str, b: str, x: np.ndarray, q: dict, hits: bool = False) -> tuple:
    """:func:`~sim_eval.grippers.pads.facing_gaps` of pads ``a`` and ``b`` posed at ``q``."""
    from sim_eval.grippers.pads import facing_gaps

    (Va, Fa), (Vb, Fb) = hand.face_mesh(a), hand.face_mesh(b)
    T = hand.transforms(q)
    return facing_gaps(Va @ T[a][:3, :3].T + T[a][:3, 3], Fa, Vb @ T[b][:3, :3].T + T[b][:3, 3], Fb, x, hits)


def _face_angles(hand: _Hand, a: str, b: str, faces: dict, rows: list[dict]) -> np.ndarray:
    """Per row, the angle (rad) between the pads' facing surfaces (their mean normals)."""
    from sim_eval.grippers.pads import face_angle

    out = []
    for r in rows:
        T = hand.transforms(r)
        out.append(face_angle(T[a][:3, :3], faces[a], T[b][:3, :3], faces[b]))
    return np.array(out)


def _measure_faces(hand: _Hand, a: str, b: str, x: np.ndarray, open_q: dict,
                   closed_q: dict) -> tuple[dict, dict]:
    """Each pad's facing surface (:mod:`sim_eval.grippers.pads`), ``({link: {"box", "normal"}},
    {link: per-triangle closing rate})``; ``({}, {})`` when none is found (the whole links)."""
    from sim_eval.grippers.pads import FACE_ROWS, closing_rate, face_box

    (Va, Fa), (Vb, Fb) = hand.face_mesh(a), hand.face_mesh(b)
    if not len(Fa) or not len(Fb):
        return {}, {}
    gaps = [_pose_gaps(hand, a, b, x, _drive_row(open_q, closed_q, t)) for t in FACE_ROWS]
    rates = {a: closing_rate(np.array(FACE_ROWS), [g[0] for g in gaps]),
             b: closing_rate(np.array(FACE_ROWS), [g[1] for g in gaps])}
    faces = {a: face_box(Va, Fa, rates[a]), b: face_box(Vb, Fb, rates[b])}
    if any(v is None for v in faces.values()):
        return {}, {}
    return faces, rates


def _nearest_faces(hand: _Hand, a: str, b: str, x: np.ndarray, open_q: dict, closed_q: dict,
                   faces: dict, rates: dict) -> dict:
    """The faces again, at the drive pose where ``faces`` are most nearly parallel (the open end
    on a tie): the closing triangles nearest the other pad (:func:`~sim_eval.grippers.pads.nearest_faces`);
    ``faces`` where none are found."""
    from sim_eval.grippers.pads import nearest_faces

    rows = [_drive_row(open_q, closed_q, t) for t in np.linspace(0, 1, SAMPLES)]
    q = rows[int(np.argmin(np.round(np.degrees(_face_angles(hand, a, b, faces, rows)), 1)))]
    gaps = _pose_gaps(hand, a, b, x, q, hits=True)
    near = nearest_faces(*hand.face_mesh(a), *hand.face_mesh(b), gaps, rates[a], rates[b])
    if near is not None:
        tip = _tip_region(hand, a, x, q, gaps[0], rates[a], near[0])
        if tip is not None:  # the nearest faces lie far behind the fingertips: the tips' faces
            near = nearest_faces(*hand.face_mesh(a), *hand.face_mesh(b), gaps, np.where(tip, rates[a], 0.0),
                                 rates[b]) or near
    return faces if near is None else dict(zip((a, b), near))


def _tip_region(hand: _Hand, a: str, x: np.ndarray, q: dict, gaps_a: np.ndarray, rate_a: np.ndarray,
                face_a: dict) -> np.ndarray | None:
    """Pad ``a``'s triangles within :data:`TIP_REGION` of its closing triangles' far end along the
    approach (toward the fingertips) at ``q``, when its nearest face ``face_a`` lies wholly
    behind that region (fingers whose base blocks pass each other as they close: Baxter's
    electric gripper, the blocks 10 cm behind the paddle tips); else None.  An object enters
    between the fingertips and is held there: it cannot reach a narrower gap behind them."""
    from sim_eval.grippers.pads import FALL_SHARE, face_points

    V, F = hand.face_mesh(a)
    T = hand.transforms(q)[a]
    c = V[F].mean(axis=1) @ T[:3, :3].T + T[:3, 3]
    closing = np.isfinite(gaps_a) & (rate_a >= FALL_SHARE * max(float(rate_a.max()), 1e-12))
    if not closing.any():
        return None
    z = _approach_through(c[closing].mean(0), x)
    if z is None:
        return None
    depth = c @ z
    far = float(depth[closing].max())
    pts = face_points(V, F, face_a) @ T[:3, :3].T + T[:3, 3]
    if not len(pts) or float((pts @ z).max()) >= far - TIP_REGION:
        return None
    return depth >= far - TIP_REGION


def _fixed_jaw_axis(hand: _Hand, a: str, b: str, open_q: dict, closed_q: dict, faces: dict) -> np.ndarray | None:
    """For one fixed jaw and one moving jaw: the closing axis along the fixed pad's facing
    surface (its mean normal, toward the moving pad), so grasps put the fixed pad flat on its
    contact; None when both pads move."""
    To, Tc = hand.transforms(open_q), hand.transforms(closed_q)
    still = [ln for ln in (a, b) if np.allclose(To[ln], Tc[ln], atol=1e-9)]
    if len(still) != 1:
        return None
    ln = still[0]
    n = To[ln][:3, :3] @ np.asarray(faces[ln]["normal"], np.float64)
    return n if ln == a else -n


def _search(robot, root: str, urdf: Path, progress: Progress | None) -> _Found:
    """The drive, closing sense and pads of the subtree under ``root`` (steps 1-3 of the module
    docstring); :class:`GripperInitError` when it is no parallel gripper."""
    sub = subtree_links(robot, root)
    inside_links = set(sub)
    inside = {n for n, j in robot.joint_map.items() if j.parent in inside_links and j.child in inside_links}
    driven = [n for n in robot.actuated_joint_names
              if n in inside and robot.joint_map[n].type in ("prismatic", "revolute")]
    if not driven:
        spin = [n for n in robot.actuated_joint_names if n in inside and robot.joint_map[n].type == "continuous"]
        if spin:
            raise GripperInitError(
                f"{urdf}: the only moving joint(s) below {root!r}, {spin}, are type=\"continuous\": a jaw joint has a "
                "travel; make it type=\"revolute\" with <limit lower upper> (rad) from open to closed")
        raise GripperInitError(f"{urdf}: no prismatic or revolute joint below {root!r}; give --root-link of the hand")
    odd = [n for n in robot.actuated_joint_names if n in inside and n not in driven]
    # a continuous joint beside the finger joints (Interbotix: the servo horn that drives the finger
    # pair in the real gripper, a joint of its own in the URDF) is no finger: held at 0
    held = [n for n in odd if robot.joint_map[n].type == "continuous"]
    odd = [n for n in odd if n not in held]
    if odd:
        raise GripperInitError(f"{urdf}: joint(s) {odd} below {root!r} are {[robot.joint_map[n].type for n in odd]}, "
                               "not prismatic or revolute with limits; a parallel gripper's drive cannot be told")
    mimics = sorted(n for n, j in robot.joint_map.items() if j.mimic is not None and n in inside)
    _check_fixed_mimics(robot, urdf, mimics)
    locked = _distal_joints(robot, urdf, root, driven)
    driven = [n for n in driven if n not in locked]
    lims = {}
    for n in driven:
        rng = joint_range(robot.joint_map[n])
        if rng is None:
            raise GripperInitError(f"{urdf}: joint {n!r} has no <limit lower upper>: add its travel (m or rad)")
        lower, upper = rng
        if not upper > lower:
            raise GripperInitError(f"{urdf}: joint {n!r} has no range (<limit lower={lower:g} upper={upper:g}>): a "
                                   "finger joint needs upper > lower; set the finger's travel")
        lims[n] = (lower, upper)
    _stage(progress, f"reading the collision geometry of the {len(sub)} link(s) under {root!r}")
    def drawn_only(n: str) -> bool:  # a finger with <visual> and no <collision> at or below it
        links = [robot.link_map[k] for k in subtree_links(robot, robot.joint_map[n].child)]
        return not any(ln.collisions for ln in links) and any(ln.visuals for ln in links)

    # fingers drawn but not given collision geometry: the hand's drawn-only links collide their drawing
    from_visual = (sorted(ln for ln in sub if robot.link_map[ln].visuals and not robot.link_map[ln].collisions)
                   if any(drawn_only(n) for n in driven) else [])
    hand = _Hand(robot, root, urdf, from_visual=from_visual)
    points = hand.points
    bare = _bare_fingers(robot, driven, points)
    if bare:
        raise GripperInitError(
            f"{urdf}: the finger link(s) {bare} moved by {driven} have no collision geometry: a gripper body sold "
            "without fingertips? Attach the fingertips' URDF to them (graspkit assemble, as sensors or parts) and run "
            "init on the assembled URDF")
    if len(points) < 2:
        raise GripperInitError(f"{urdf}: fewer than two links with collision geometry below {root!r}")
    mid = {n: 0.5 * (lo + hi) for n, (lo, hi) in lims.items()}
    _check_not_in_lockstep(robot, urdf, hand, mimics, mid, lims)
    # 1. each driven joint alone: how the distance between every two links' centres changes
    _stage(progress, f"sweeping {len(driven)} driven joint(s) under {root!r} "
                     f"({len(points)} links with collision geometry)")
    names = list(points)
    delta = {}
    for n, (lo, hi) in lims.items():
        ends = [hand.centres({**mid, n: v}) for v in (lo, hi)]
        d0 = np.linalg.norm(ends[0][:, None] - ends[0][None], axis=-1)
        d1 = np.linalg.norm(ends[1][:, None] - ends[1][None], axis=-1)
        delta[n] = d1 - d0  # (L, L): > 0 when the joint's upper end separates the two links
    score = sum(np.abs(d) for d in delta.values())
    np.fill_diagonal(score, 0.0)
    if score.max() < 1e-4:
        raise GripperInitError(f"{urdf}: no two links approach each other when {driven} move; is it a parallel gripper?")
    # 2. closing direction per joint (towards the pair that approaches most), then the open pose
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    open_q, closed_q = {}, {}
    for n, (lo, hi) in lims.items():
        dn = delta[n][i, j]
        if abs(dn) < 1e-5:
            raise GripperInitError(f"{urdf}: joint {n!r} does not move the links {names[i]!r} and {names[j]!r} that "
                                   "the other drive joints bring together; not a parallel gripper's drive")
        open_q[n], closed_q[n] = (hi, lo) if dn > 0 else (lo, hi)
    w_open, w_closed = hand.world(open_q), hand.world(closed_q)
    # 3. the pads: pairs that approach within TIE of the best, the one with the smallest gap wins
    cands = [(a, b) for a in range(len(names)) for b in range(a + 1, len(names)) if score[a, b] > score.max() - TIE]
    best = None
    for a, b in cands:
        la, lb = names[a], names[b]
        x = (w_open[lb].mean(0) - w_open[la].mean(0)) - (w_closed[lb].mean(0) - w_closed[la].mean(0))
        if np.linalg.norm(x) < 1e-9:
            continue
        x /= np.linalg.norm(x)
        gap = _gap(w_open[la], w_open[lb], x)
        if best is None or gap < best[0] - 1e-6:
            best = (gap, la, lb, x)
    if best is None:
        raise GripperInitError(f"{urdf}: the links that approach each other do not move apart along one axis")
    _, a, b, x = best
    if x[int(np.argmax(np.abs(x)))] < 0:  # deterministic: the closing axis along the root's positive axis
        a, b, x = b, a, -x
    _check_not_crossing(urdf, driven, a, b, x, open_q, closed_q, w_open, w_closed)
    faces, rates = _measure_faces(hand, a, b, x, open_q, closed_q)
    if faces:  # one moving jaw: close along the fixed pad's normal, before and after the faces are refined
        fixed_x = _fixed_jaw_axis(hand, a, b, open_q, closed_q, faces)
        x = x if fixed_x is None else fixed_x
        faces = _nearest_faces(hand, a, b, x, open_q, closed_q, faces, rates)
        fixed_x = _fixed_jaw_axis(hand, a, b, open_q, closed_q, faces)
        x = x if fixed_x is None else fixed_x
    return _Found(root, sub, driven, mimics, lims, hand, open_q, closed_q, a, b, x, faces, held, locked, from_visual)


def _bare_fingers(robot, driven: list[str], points: dict) -> list[str]:
    """The child links of the ``driven`` joints with no collision geometry (``points``) at or below them."""
    return [robot.joint_map[n].child for n in driven
            if not any(ln in points for ln in subtree_links(robot, robot.joint_map[n].child))]


def _distal_joints(robot, urdf: Path, root: str, driven: list[str]) -> list[str]:
    """The driven joints below another driven or mimic joint (a finger's distal joint on its
    proximal one) with no ``<mimic>`` saying how they move with it (Kinova's Gen3 lite gripper as shipped with
    its mimics commented out): held at 0, their URDF pose, when 0 is inside their limits (or the
    joint has none); refused otherwise.  In ``driven``'s order; empty when every driven joint hangs
    from the root's rigid part."""
    parent = {j.child: j for j in robot.joint_map.values()}
    dset = set(driven) | {n for n, j in robot.joint_map.items() if j.mimic is not None}  # a mimic finger moves too
    out = []
    for n in driven:
        link, above = robot.joint_map[n].parent, None
        while link != root and link in parent:
            if parent[link].name in dset:
                above = parent[link].name
                break
            link = parent[link].parent
        if above is None:
            continue
        lo, hi = joint_range(robot.joint_map[n]) or (0.0, 0.0)
        if not lo <= 0.0 <= hi:
            raise GripperInitError(
                f"{urdf}: joint {n!r} moves below the finger joint {above!r} with no <mimic> saying how it moves "
                f"with it, and its URDF pose 0 is outside its limits [{lo:g}, {hi:g}]: add <mimic joint={above!r} "
                "multiplier=... offset=...> to it (its coupling to the drive), or make it type=\"fixed\"")
        out.append(n)
    return out


def _check_fixed_mimics(robot, urdf: Path, mimics: list[str]) -> None:
    """Refuse ``<mimic>`` joints of type fixed that carry collision geometry: they never move, so
    the fingers on them stay put (example-robot-data's ``talos_left_arm.urdf``: its fingertips'
    joints mimic the gripper joint but are fixed; the full TALOS model has them revolute)."""
    stuck = [n for n in mimics if robot.joint_map[n].type == "fixed"
             and any(robot.link_map[ln].collisions for ln in subtree_links(robot, robot.joint_map[n].child))]
    if stuck:
        lead = sorted({robot.joint_map[n].mimic.joint for n in stuck})
        raise GripperInitError(
            f"{urdf}: joint(s) {stuck} follow {lead} by <mimic> but are type=\"fixed\", so they never move and the "
            "fingers on them stay where they are; give each the type of the joint it mimics (revolute or prismatic) "
            "with a <limit>, or use the robot's model whose finger joints move")


def _check_not_in_lockstep(robot, urdf: Path, hand: _Hand, mimics: list[str], mid: dict,
                           lims: dict[str, tuple[float, float]]) -> None:
    """Refuse a ``<mimic>`` finger joint that moves its finger exactly as its leader moves the other
    (the same motion in the root frame over the leader's travel, both hung from the same link):
    the two fingers keep their distance, so the hand never closes.  roboplan's reachback (an
    OnRobot gripper): ``arm_finger_b_joint`` has the axis opposite to its leader's *and*
    multiplier -1, which cancel (the search then took a finger and the palm for the pads)."""
    for n in mimics:
        j = robot.joint_map[n]
        lead = robot.joint_map.get(j.mimic.joint)
        if j.type not in ("prismatic", "revolute") or lead is None or lead.name not in lims or lead.parent != j.parent:
            continue
        lo, hi = lims[lead.name]
        T0, T1 = hand.transforms({**mid, lead.name: lo}), hand.transforms({**mid, lead.name: hi})
        motion = [T1[c] @ np.linalg.inv(T0[c]) for c in (lead.child, j.child)]
        if np.abs(motion[0] - np.eye(4)).max() > 1e-6 and np.allclose(motion[0], motion[1], atol=1e-7):
            raise GripperInitError(
                f"{urdf}: joint {n!r} follows {lead.name!r} by <mimic multiplier={j.mimic.multiplier:g}> and moves "
                f"{j.child!r} exactly as {lead.name!r} moves {lead.child!r}: the two fingers move together and never "
                f"close (axis {(np.round(j.axis, 3) + 0.0).tolist()} against the leader's "
                f"{(np.round(lead.axis, 3) + 0.0).tolist()}); flip the sign of the multiplier or of one axis")


def joint_range(joint) -> tuple[float, float] | None:
    """``(lower, upper)`` of a yourdfpy joint's ``<limit>``, a missing bound the URDF's default 0
    (compas_fab's Panda gives only ``upper``); None without ``<limit>``."""
    lim = joint.limit
    if lim is None:
        return None
    return (0.0 if lim.lower is None else float(lim.lower), 0.0 if lim.upper is None else float(lim.upper))


def _check_not_crossing(urdf: Path, driven, a: str, b: str, x: np.ndarray, open_q: dict, closed_q: dict,
                        w_open: dict, w_closed: dict) -> None:
    """:class:`GripperInitError` when the pads swap sides along the closing axis between the open
    and the closed end of the drive: the jaws would pass through each other (a mirrored finger
    ``<axis>`` or ``<origin>`` rotation; no real gripper moves so, and no opening can be told)."""
    def side(w) -> tuple[int, float]:  # +1: b wholly on +x of a (1 mm overlap allowed), -1: wholly on -x
        pa, pb = w[a] @ x, w[b] @ x
        s = 1 if pb.min() > pa.max() - 1e-3 else -1 if pb.max() < pa.min() + 1e-3 else 0
        return s, float(pb.mean() - pa.mean())

    (s_o, c_o), (s_c, c_c) = side(w_open), side(w_closed)
    if s_o * s_c < 0:  # open on one side, closed on the other: they went through each other
        def show(q):
            return ", ".join(f"{n}={q[n]:.4g}" for n in driven)
        raise GripperInitError(
            f"{urdf}: the fingers {a!r} and {b!r} pass through each other as {list(driven)} close: along the closing "
            f"axis {b!r} lies {c_o * 1000:+.1f} mm from {a!r} at the open end ({show(open_q)}) and {c_c * 1000:+.1f} mm "
            f"at the closed end ({show(closed_q)}). A finger joint's <axis> (or its <origin> rotation) is likely "
            "mirrored: flip the sign of the finger joints' <axis> (and their limits) so the fingers close toward "
            "each other, then run init again")


def _find_hand(robot, urdf: Path, progress: Progress | None) -> tuple[_Found, list[str]]:
    """The hand of a URDF given without a root link: the subtree under the URDF's root for a
    gripper alone, else the one candidate of :func:`hand_roots` that measures as a parallel
    gripper; returns it and the report lines saying how it was found."""
    base = _base_link(robot)
    if base is None:
        raise GripperInitError(f"{urdf}: no root link (every link is some joint's child)")
    roots = hand_roots(robot)
    if not roots:
        return _search(robot, base, urdf, progress), []
    _stage(progress, f"a robot ({len(robot.link_map)} links, actuated joints carrying others): looking for the hand "
                     f"under {len(roots)} candidate root link(s): {_some(roots)}")
    found, failed = [], {}
    for r in roots:
        try:
            f = _search(robot, r, urdf, progress)
            _opening_table(f, urdf, [], progress)  # the test init applies next (kept for it): a pan-tilt head fails it
            found.append(f)
        except GripperInitError as exc:
            failed[r] = str(exc).removeprefix(f"{urdf}: ")
            log.info("no hand under %r: %s", r, failed[r])
    if len(found) == 1:
        f = found[0]
        # the one that measures is short of a chain that does not (a head beside an arm whose hand fails)
        mine = _actuated_above(robot, f.root)
        longer = {r: _actuated_above(robot, r) for r in failed}
        longer = {r: d for r, d in longer.items() if d >= mine + 2}
        if longer:
            r = max(longer, key=longer.get)
            raise GripperInitError(
                f"{urdf}: a robot; only the subtree under {f.root!r} ({mine} actuated joints "
                f"above it: a head or a tool?) measures as a parallel gripper, and the one at the end of the longest "
                f"chain, under {r!r} ({longer[r]} actuated joints above), does not: {failed[r]}. Mend that hand, or "
                f"give --root-link {f.root} if that subtree is the gripper")
        return f, [f"guessed: a robot; the hand is the subtree under {f.root!r}, the lowest link carrying the finger "
                   f"joints {f.driven}" + (f" and their mimics {f.mimics}" if f.mimics else "")
                   + f" (give --root-link {f.root} to say so)"]
    if not found and len(failed) == 1:  # the one candidate is the hand: its own reason is the cause
        (r, m), = failed.items()
        raise GripperInitError(f"{urdf}: a robot; the hand under {r!r} (the only candidate root) does not "
                               f"measure as a parallel gripper: {m}")
    if not found:
        # the hand most likely ends the longest chain of actuated joints (an arm's): its own cause first
        chain = {r: _actuated_above(robot, r) for r in failed}
        first = max(chain, key=chain.get)
        others = "; ".join(f"under {r!r}: {m}" for r, m in failed.items() if r != first)
        raise GripperInitError(f"{urdf}: a robot (its actuated joints carry others), and no subtree below them "
                               f"measures as a parallel gripper; the one at the end of the longest chain, under "
                               f"{first!r} ({chain[first]} actuated joints above): {failed[first]} (the others: "
                               f"{others}); mend that hand, or give --root-link of the hand")
    # a robot's head (pan and tilt) measures like a rotating jaw: the hand ends the arm, the longest
    # chain of actuated joints from the base (a mobile manipulator's torso, arm and wrist: 8; its head: 1-2)
    depth = [_actuated_above(robot, f.root) for f in found]
    order = sorted(range(len(found)), key=lambda k: -depth[k])
    if depth[order[0]] >= depth[order[1]] + 2:
        f = found[order[0]]
        others = ", ".join(f"{found[k].root!r} ({depth[k]})" for k in order[1:])
        return f, [f"guessed: a robot; of the subtrees that measure as parallel grippers, the hand is the one under "
                   f"{f.root!r}, at the end of the longest chain of actuated joints ({depth[order[0]]} above it; "
                   f"the others: {others}, a head or a tool) (give --root-link {f.root} to say so, or another's)"]
    raise GripperInitError(f"{urdf}: a robot with {len(found)} subtrees that measure as parallel grippers, under "
                           f"{[f.root for f in found]} ({', '.join(f'{d} actuated joints above' for d in depth)}); give "
                           "--root-link of the one to describe")


def _actuated_above(robot, link: str) -> int:
    """How many actuated joints lie on the path from the URDF's root down to ``link``."""
    parent = {j.child: j for j in robot.joint_map.values()}
    actuated = set(robot.actuated_joint_names)
    n, seen = 0, set()
    while link in parent and link not in seen:
        seen.add(link)
        j = parent[link]
        n += j.name in actuated
        link = j.parent
    return n


def _hand_of(robot, urdf: Path, root_link: str | None, progress: Progress | None) -> tuple[_Found, list[str]]:
    """The hand to measure, under ``root_link`` or (None) found in the URDF, and the report
    lines saying how it was found."""
    if root_link is None:
        if len(robot.link_map) > ROOT_LINK_HINT:
            log.warning("%s has %d links and no root link was given: the whole robot is searched for the hand; "
                        "give the hand's root link (--root-link LINK) to narrow the search", urdf.name,
                        len(robot.link_map))
        return _find_hand(robot, urdf, progress)
    if root_link not in robot.link_map:
        raise GripperInitError(f"{urdf}: no link {root_link!r}; links: {_some(robot.link_map, 40)}")
    try:
        return _search(robot, root_link, urdf, progress), []
    except GripperInitError as exc:
        below = set(subtree_links(robot, root_link))
        hands = [r for r in hand_roots(robot) if r in below and r != root_link]
        if not hands:
            raise
        raise GripperInitError(f"{exc} (the subtree under {root_link!r} holds an arm - actuated joints carrying "
                               f"others - and the hand looks to be under {_some(hands)}: give that --root-link)"
                               ) from exc


def _opening_table(found: _Found, urdf: Path, report: list[str],
                   progress: Progress | None) -> tuple[list[dict], list[tuple], np.ndarray]:
    """Step 4: the joint values, the pads' facing-surface points (root frame) and the opening of
    each row from open to closed, ending where the opening stops falling (said in ``report``).
    Made once per ``found`` (the hand search tests each candidate with it; the measurement reuses it)."""
    if found.table is None:
        lines: list[str] = []
        found.table = (*_tabulate(found, urdf, lines, progress), lines)
    rows, worlds, openings, lines = found.table
    report.extend(lines)
    return rows, worlds, openings


def _tabulate(found: _Found, urdf: Path, report: list[str],
              progress: Progress | None) -> tuple[list[dict], list[tuple], np.ndarray]:
    """:func:`_opening_table`'s work."""
    driven, open_q, closed_q, a, b, x = found.driven, found.open_q, found.closed_q, found.a, found.b, found.x
    _stage(progress, f"tabulating the opening over {SAMPLES} rows between pads {a!r} and {b!r}")
    ts, best = _antipodal_window(found, urdf, report)
    if best is not None:
        _tip_faces(found, best, report)
    rows = [_drive_row(open_q, closed_q, t) for t in ts]
    _clear_faces(found, rows, report)
    worlds = [found.pads_at(r) for r in rows]
    openings = np.array([_gap(pa, pb, x) for pa, pb in worlds])
    if not openings.max() > 0:  # what the description's own check would refuse ('max_open_length' must be > 0)
        raise GripperInitError(
            f"{urdf}: the links {a!r} and {b!r} that {driven} move measure {openings.max() * 1000:.1f} mm apart at "
            f"most: they do not face each other across the closing axis, so they are no gripper's jaws (an arm's "
            f"last joint? then attach the hand first, graspkit assemble; or give --root-link of the hand)")
    step = np.diff(openings)
    if not np.all(step < 0):
        k = int(np.argmax(step >= 0))  # first row after which the opening stops falling
        if k < 2:
            raise GripperInitError(f"{urdf}: the opening between pads {a!r} and {b!r} does not fall as {driven} close "
                                   f"({np.round(openings * 1000, 1).tolist()} mm)")
        report.append(f"guessed: the opening stops falling after row {k} ({openings[k] * 1000:.1f} mm); "
                      "the table ends there")
        rows, worlds, openings = rows[:k + 1], worlds[:k + 1], openings[:k + 1]
    return rows, worlds, openings


def _antipodal_window(found: _Found, urdf: Path, report: list[str]) -> tuple[np.ndarray, dict | None]:
    """The table's drive fractions (0 open, 1 closed): the whole drive, or where the pads' facing
    surfaces turn (a rotating jaw), the part of it around the most nearly parallel pose where
    they stay within twice the generator's pair cone: a jaw swung wide open makes no antipodal
    pair, and a box model sized for it would cover the hand poorly (said in ``report``).  With
    them, the drive row where the faces are most nearly parallel when they turn by more than
    :data:`TURN_DEG` over the drive, else None."""
    full = np.linspace(0.0, 1.0, SAMPLES)
    if not found.faces:
        return full, None
    fine = np.linspace(0.0, 1.0, 4 * (SAMPLES - 1) + 1)
    rows = [_drive_row(found.open_q, found.closed_q, t) for t in fine]
    ang = np.degrees(_face_angles(found.hand, found.a, found.b, found.faces, rows))
    limit = 2 * PAIR_CONE_DEG
    if not np.isfinite(ang).all():
        return full, None
    k = int(np.argmin(ang))
    best = rows[k] if ang.max() - ang[k] > TURN_DEG else None
    if ang.max() <= limit:
        return full, best
    if ang[k] > limit:
        raise GripperInitError(f"{urdf}: the facing surfaces of pads {found.a!r} and {found.b!r} are never within "
                               f"{limit:g} deg of parallel as {found.driven} close (at best {ang[k]:.0f} deg): the "
                               "jaws make no antipodal pair; give --root-link of the hand if these are not its pads")
    lo, hi = k, k
    while lo > 0 and ang[lo - 1] <= limit:
        lo -= 1
    while hi < len(fine) - 1 and ang[hi + 1] <= limit:
        hi += 1
    if hi == lo:
        hi, lo = min(hi + 1, len(fine) - 1), max(lo - 1, 0)
    q0 = {n: rows[lo][n] for n in found.driven}
    q1 = {n: rows[hi][n] for n in found.driven}
    report.append(f"measured: the pads' faces turn as the jaws close ({ang[0]:.0f} deg apart fully open, "
                  f"{ang[k]:.1f} deg at best); the table covers the drive where they are within {limit:g} deg "
                  "(twice the generator's pair cone, where the jaws make an antipodal pair): "
                  + ", ".join(f"{n} {q0[n]:+.4g} -> {q1[n]:+.4g}" for n in found.driven))
    return np.linspace(fine[lo], fine[hi], SAMPLES), best


def _tip_faces(found: _Found, q: dict, report: list[str]) -> None:
    """Long faces that turn (a rotating jaw whose face runs the length of the finger) open as a V:
    the gap between them is smallest at one end and an object sits where the V is as wide as it,
    so the smallest gap (the opening, :func:`_gap`) would not be where a grasp touches.  Where the
    faces overlap by more than :data:`LONG_FACE` along the approach at ``q`` (their most nearly
    parallel pose), each face is cut to its part within :data:`TIP_BAND` of the overlap's end
    toward the fingertips, where such jaws hold what they grasp (``found.faces`` changed, said
    in ``report``)."""
    a, b = found.a, found.b
    across = found.pads_across(q)
    if across is None:
        return
    pa, pb, z = across
    za, zb = pa @ z, pb @ z
    lo, hi = max(za.min(), zb.min()), min(za.max(), zb.max())
    if hi - lo <= LONG_FACE:
        return
    tips = [p[(zz >= hi - TIP_BAND) & (zz <= hi)] for p, zz in ((pa, za), (pb, zb))]
    if any(len(t) < 3 for t in tips):  # a face with no surface in the band: leave both whole
        return
    from sim_eval.grippers.pads import face_around

    T = found.hand.transforms(q)
    for ln, tip in zip((a, b), tips):
        found.faces[ln] = face_around((tip - T[ln][:3, 3]) @ T[ln][:3, :3], found.faces[ln]["normal"])  # link frame
    report.append(f"measured: the pads' faces turn as the jaws close and overlap by {(hi - lo) * 1000:.0f} mm along "
                  f"the approach, so they open as a V and hold an object near their tips: the faces are taken as "
                  f"their last {TIP_BAND * 1000:.0f} mm toward the fingertips")


def _clear_faces(found: _Found, rows: list[dict], report: list[str]) -> None:
    """Where another link of the hand stands between the facing surfaces (a bar or rail the
    fingers slide on, a palm between jaws: Interbotix's gripper bar stands 10 mm above the foot
    of its fingers' faces), an object cannot reach the faces below its top.  Over the table
    ``rows``, each face is cut to its part more than :data:`CLEAR_ABOVE` above the highest point
    (along the approach) of the collision hulls lying between the two faces: more than
    :data:`BETWEEN_TOL` inside both along the closing axis and above the higher of their feet,
    within both faces' extent across it, on links that are not part of a moving jaw (rigid with
    its pad).  A palm flush with the feet is the palm box's.  The faces are left whole where
    less than :data:`MIN_CLEAR_FACE` of either would be left (``found.faces`` changed, said in
    ``report``)."""
    a, b, x, hand = found.a, found.b, found.x, found.hand
    if not found.faces or not rows:
        return
    T0, T1 = hand.transforms(rows[0]), hand.transforms(rows[-1])

    def rigid(u: str, v: str) -> bool:
        return np.allclose(np.linalg.solve(T0[u], T0[v]), np.linalg.solve(T1[u], T1[v]), atol=1e-6)

    moving = [p for p in (a, b) if not rigid(hand.root, p)]

    def jaw(ln: str) -> bool:  # moves with a moving pad: part of that jaw (Baxter's fingertips), not between the jaws
        return any(rigid(p, ln) for p in moving)

    others = [ln for ln in hand.points if ln not in (a, b) and not jaw(ln)]
    if not others:
        return
    blocked, standing, rise, axis = None, set(), 0.0, None
    for r in rows:
        across = found.pads_across(r)
        if across is None:
            return
        pa, pb, z = across
        y = np.cross(z, x)
        w = hand.world(r, hull=True)
        foot = max(float((pa @ z).min()), float((pb @ z).min()))
        # between the faces: along the closing axis, along the approach above the feet, across both
        x0, x1 = (pa @ x).max() + BETWEEN_TOL, (pb @ x).min() - BETWEEN_TOL
        z0, z1 = foot + BETWEEN_TOL, min(float((pa @ z).max()), float((pb @ z).max()))
        y0, y1 = max((pa @ y).min(), (pb @ y).min()), min((pa @ y).max(), (pb @ y).max())
        for ln in others:
            p = w[ln]
            px, pz, py = p @ x, p @ z, p @ y
            inside = (px > x0) & (px < x1) & (pz > z0) & (pz <= z1) & (py >= y0) & (py <= y1)
            if not inside.any():
                continue
            level = float(pz[inside].max())
            standing.add(ln)
            if level - foot >= rise:
                rise, axis = level - foot, z
            cut = level + CLEAR_ABOVE - 1e-7  # a vertex on the cut stays
            low = [(pa @ z) < cut, (pb @ z) < cut]  # out of an object's reach
            blocked = low if blocked is None else [u | v for u, v in zip(blocked, low)]
    if blocked is None:
        return
    from sim_eval.grippers.pads import face_around, face_points

    kept = {}
    for ln, cut in zip((a, b), blocked):
        local = face_points(*hand.face_mesh(ln), found.faces[ln])[~cut]
        if len(local) < 3 or float(np.ptp((local @ T0[ln][:3, :3].T) @ axis)) < MIN_CLEAR_FACE:
            report.append(f"measured: {_some(standing, 4)} stand(s) between the pads' faces up to {rise * 1000:.1f} mm "
                          "above their foot, leaving too little of them free; the faces are kept whole")
            return
        kept[ln] = local
    for ln, local in kept.items():
        found.faces[ln] = face_around(local, found.faces[ln]["normal"])
    report.append(f"measured: {_some(standing, 4)} stand(s) between the pads' faces up to {rise * 1000:.1f} mm above "
                  "their foot, where an object cannot reach them: the faces are taken from "
                  f"{CLEAR_ABOVE * 1000:.0f} mm above it, toward the fingertips")


def _grasp_axes(found: _Found, worlds: list[tuple],
                urdf: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(z, ptcp, R, tcp)``: the approach axis, each row's pad middle, the grasp frame's
    rotation and the TCP (the pad middle when open) in the root link (``worlds``: each row's
    two pads' facing-surface points)."""
    a, b, x = found.a, found.b, found.x
    z = _approach_through(0.5 * (worlds[0][0].mean(0) + worlds[0][1].mean(0)), x)
    if z is None:
        raise GripperInitError(f"{urdf}: the pads ({a!r}, {b!r}) sit at the root link's origin; cannot tell the approach axis")
    y = np.cross(z, x)
    ptcp = np.array([_pad_middle(pa, pb, x, y, z, _patch(found.faces)) for pa, pb in worlds])
    R = np.stack([x, y, z], axis=1)
    tcp = np.eye(4)
    tcp[:3, :3] = R
    tcp[:3, 3] = ptcp[0]
    return z, ptcp, R, tcp


def _report_measured(report: list[str], found: _Found, openings: np.ndarray, ptcp: np.ndarray, tcp: np.ndarray,
                     z: np.ndarray) -> None:
    """The report's lines on the pads, drive, opening range and TCP."""
    driven, mimics, open_q, closed_q, root = found.driven, found.mimics, found.open_q, found.closed_q, found.root
    along = (ptcp - ptcp[0]) @ z
    report.append(f"measured: pads {found.a!r} and {found.b!r}; drive {driven}"
                  + (f" with mimics {mimics}" if mimics else "") + "; closing "
                  + ", ".join(f"{n} {open_q[n]:+.4g} -> {closed_q[n]:+.4g}" for n in driven))
    if found.held:
        report.append(f"guessed: the continuous joint(s) {found.held} (a servo horn?) are not part of the drive; "
                      "held at 0, the simulator leaves them unactuated")
    if found.locked:
        report.append(f"guessed: the joint(s) {found.locked} move below another finger joint with no <mimic> saying how "
                      "they follow the drive (a finger's distal joint?); held at 0, their URDF pose, and locked there in "
                      "the simulation (drive.held); add a <mimic> to each and run init again if they move with the drive")
    if found.faces:
        report.append("measured: the pads' facing surfaces (the collision geometry that faces the other jaw and "
                      "closes on it; pad_faces, boxes in each link's frame): " + "; ".join(
                          f"{ln!r} {np.round(f['box'][1] - f['box'][0], 4).tolist()} m at "
                          f"{np.round(f['box'].mean(0), 4).tolist()}, normal {np.round(f['normal'], 3).tolist()}"
                          for ln, f in found.faces.items()))
    else:
        report.append("guessed: no facing surfaces found between the pads; the opening is measured between the "
                      "pad links' extreme points")
    report.append(f"measured: opening {openings[0] * 1000:.1f} mm (open) .. {openings[-1] * 1000:.1f} mm (closed) over "
                  f"{len(openings)} rows; pad middle moves {np.ptp(along) * 1000:.1f} mm along the approach")
    if openings[-1] < 0:
        report.append(f"measured: the pads overlap by {-openings[-1] * 1000:.1f} mm when closed; the range starts at 0")
    report.append(f"measured: TCP at the pad middle when open, {(np.round(tcp[:3, 3], 4) + 0.0).tolist()} m in {root!r}; "
                  f"approach {(np.round(z, 4) + 0.0).tolist()}, closing {(np.round(found.x, 4) + 0.0).tolist()}")


def guess_jaw_force(widest: float) -> float:
    """The jaw force (N) ``init`` writes where the URDF gives no usable effort, for a hand whose
    widest opening is ``widest`` (m): :data:`GUESS_JAW_FORCE`, 25 N up to 50 mm (the hobby-servo
    jaws of the low-cost arms: 20-50 N), 100 N from 80 mm (industrial grippers: Franka 70 N
    continuous, Robotiq 2F-85 20-235 N), in proportion between.  By size, not pad area: PR2's
    7 mm fingertips need 60 N or more to hold the box, while a Koch's 14 x 16 mm jaws hold the
    bottle at 20-30 N and push its lip out of the jaws at 40 N and more."""
    (w0, f0), (w1, f1) = GUESS_JAW_FORCE
    return round(float(np.interp(widest, [w0, w1], [f0, f1])), 1)


def _drive_limits(robot, found: _Found, openings: np.ndarray,
                  report: list[str]) -> tuple[float, float, float, np.ndarray, str]:
    """Step 5: ``(force, speed, jaw_force, ratio, units)`` from the URDF's effort and velocity
    limits (guessed where they are missing or implausible, said in ``report``); ``ratio``: per
    driven joint, the opening's change per joint unit, shared among the driven joints."""
    driven, open_q, closed_q = found.driven, found.open_q, found.closed_q
    D = len(driven)
    ratio = np.array([abs(openings[0] - openings[-1]) / (D * abs(closed_q[n] - open_q[n])) for n in driven])
    types = {robot.joint_map[n].type for n in driven}
    units = "N" if types == {"prismatic"} else ("N m" if types == {"revolute"} else "joint units")
    lim0 = robot.joint_map[driven[0]].limit
    effort = float(lim0.effort) if lim0.effort else 0.0
    jaw_force = effort / ratio.max() if effort > 0 else 0.0
    if not 1.0 <= jaw_force <= MAX_JAW_FORCE:
        widest, urdf_jaw = float(np.max(openings)), jaw_force
        jaw_force = guess_jaw_force(widest)
        (w0, f0), (w1, f1) = GUESS_JAW_FORCE
        report.append(f"guessed: the URDF effort ({effort:g} {units}) gives {urdf_jaw:.3g} N "
                      f"at the jaws, not a real limit; using {jaw_force:.3g} N, the guess for a hand {widest * 1000:.0f} mm "
                      f"open ({f0:g} N up to {w0 * 1000:g} mm, {f1:g} N from {w1 * 1000:g} mm, in proportion between: the "
                      "servo jaws of a small arm squeeze less than an industrial gripper; edit drive.force if the "
                      "datasheet says otherwise)")
        force = jaw_force * float(ratio.max())
    else:
        force = effort
        report.append(f"from the URDF: {force:g} {units} per driven joint (<limit effort>) = {jaw_force:.3g} N at the "
                      "jaws; URDF efforts are often not the rated grip force: edit drive.force if the datasheet "
                      "says otherwise")
    velocity = float(lim0.velocity) if lim0.velocity else 0.0
    if velocity > 0:
        speed = velocity
        report.append(f"from the URDF: {speed:g} {'rad' if units == 'N m' else 'm'}/s per driven joint "
                      f"(<limit velocity>) = {speed * ratio.min() * 1000:.0f} mm/s per pad")
    else:
        speed = GUESS_JAW_SPEED / float(ratio.min())
        report.append(f"guessed: no <limit velocity>; {GUESS_JAW_SPEED * 1000:.0f} mm/s per pad")
    if D > 1:
        report.append(f"guessed: the {D} driven joints move together (one motor, as in most parallel grippers; "
                      "the simulator couples them); set drive.coupled: false for independently driven jaws")
    return force, speed, jaw_force, ratio, units


def measure_gripper(urdf_path: str | os.PathLike, root_link: str | None = None, name: str | None = None,
                    progress: Progress | None = None) -> MeasuredGripper:
    """Measure a parallel gripper from its URDF (see the module docstring).  ``root_link``: the
    hand's root link (None: the URDF's root, or for a robot the hand found in it); ``progress``
    is told of each stage as it starts (each stage is also logged at info)."""
    urdf = Path(urdf_path).absolute()
    _stage(progress, f"reading {urdf}")
    robot = _load(urdf)
    found, notes = _hand_of(robot, urdf, root_link, progress)
    root, driven, hand, a, b = found.root, found.driven, found.hand, found.a, found.b
    report = [f"URDF {urdf}, hand subtree under {root!r} ({len(found.sub)} links)", *notes]
    rows, worlds, openings = _opening_table(found, urdf, report, progress)
    z, ptcp, R, tcp = _grasp_axes(found, worlds, urdf)
    hi_open = float(openings[0])
    lo_open = float(max(openings[-1], 0.0))
    _report_measured(report, found, openings, ptcp, tcp, z)
    if found.from_visual:
        report.append(f"guessed: the finger link(s) have <visual> but no <collision> geometry, so the links {found.from_visual} "
                      "collide their <visual> geometry (collision_from_visual in gripper.yaml; the simulation gives them "
                      "<collision> copies of it); add a <collision> to each in the URDF (a box around the pad will do) "
                      "to choose what touches the object, and run init again")
    pieces = _wedges(hand, found, report, progress)
    for ln in hand.proxies:
        report.append(f"measured: link {ln!r} has collision geometry and no visual, and encloses its parent "
                      f"{robot.joint_map[_joint_above(robot, ln)].parent!r}: a motion planner's self-collision "
                      "envelope, not the hand's surface; the simulation and the box model leave it out "
                      "(collision_proxies in gripper.yaml: remove it there to collide it)")
    _stage(progress, "sizing the box model over the table (collision hulls)")
    hull_worlds = [hand.world(r, hull=True) for r in rows]
    box = _box_model(hand.points, hull_worlds, ptcp, R, a, b, openings, report, _pad_low(worlds, ptcp, R, found.faces))
    if found.faces:
        _report_pad_angles(report, None, a, b, found.x, openings, angles=_face_angles(hand, a, b, found.faces, rows))
    else:
        _report_pad_angles(report, hull_worlds, a, b, found.x, openings)
    force, speed, jaw_force, ratio, units = _drive_limits(robot, found, openings, report)
    q_table = np.array([[r[n] for n in driven] for r in rows])
    return MeasuredGripper(
        name=name or urdf.stem, urdf=urdf, root_link=root, drive=driven, mimics=found.mimics,
        table_q=np.round(q_table, 7), table_opening=np.round(openings, 7), table_tcp=np.round(ptcp, 7),
        opening_range=(math.ceil(round(lo_open, 7) * 1e6) / 1e6, math.floor(round(hi_open, 7) * 1e6) / 1e6), tcp=tcp, box=box, force=round(float(force), 6),
        speed=round(float(speed), 6), jaw_force=round(float(jaw_force), 3),
        jaw_speed=round(float(speed * ratio.min()), 6), pads=(a, b), units=units, report=report,
        pad_faces={ln: {"box": np.round(f["box"], 6), "normal": np.round(f["normal"], 6)}
                   for ln, f in found.faces.items()}, convex_pieces=pieces, collision_proxies=list(hand.proxies),
        held=list(found.locked), collision_from_visual=list(found.from_visual))


def _wedges(hand: _Hand, found: _Found, report: list[str], progress: Progress | None) -> dict[str, list[int]]:
    """The pad meshes whose convex hull stands in the gap between the jaws
    (:mod:`sim_eval.grippers.pieces`): collided as convex pieces from here on (``hand``), said in
    ``report``; link -> collision indices (``convex_pieces``)."""
    from sim_eval.grippers.pieces import PIECE_HULLS, wedged_geoms

    out: dict[str, list[int]] = {}
    for ln in (found.a, found.b):
        if ln not in found.faces:
            continue
        for i, w in wedged_geoms(hand.meshes(ln), found.faces[ln]):
            if i < 0:
                continue
            if not out:
                _stage(progress, "cutting the pad meshes whose convex hull spans the gap into convex pieces (CoACD)")
            out.setdefault(ln, []).append(i)
            report.append(f"measured: {ln!r} collision {i}: MuJoCo collides a mesh through its convex hull, and this "
                          f"one's stands up to {w * 1000:.1f} mm off the mesh in front of the pad face (a jaw and the "
                          f"body behind it in one mesh); the simulation collides it as up to {PIECE_HULLS} convex "
                          "pieces (CoACD; convex_pieces in gripper.yaml)")
    hand.set_pieces(out)
    return out


def pad_face_angles(worlds: list[dict], a: str, b: str, x: np.ndarray) -> np.ndarray:
    """Per table row, the angle (rad) between the two pads' facing surfaces where no facing
    surface was measured: each pad's points within ``PATCH`` of its extreme along the closing
    axis ``x`` (towards the other pad), the normal of their best-fit plane; 0 where the faces
    are parallel, NaN where a face is a line."""
    out = []
    for w in worlds:
        normals = []
        for link, sign in ((a, 1.0), (b, -1.0)):
            p = np.asarray(w[link], np.float64)
            s = sign * (p @ x)
            face = p[s > s.max() - PATCH]
            if len(face) < 3:
                normals.append(None)
                continue
            _, sv, vt = np.linalg.svd(face - face.mean(0), full_matrices=False)
            normals.append(vt[-1] if sv[1] > 1e-6 else None)  # a line of points has no plane
        na, nb = normals
        out.append(np.nan if na is None or nb is None else float(np.arccos(min(1.0, abs(float(na @ nb))))))
    return np.array(out)


def _report_pad_angles(report: list[str], worlds, a: str, b: str, x: np.ndarray, openings: np.ndarray,
                       angles: np.ndarray | None = None) -> None:
    """Says where the pads' faces are parallel: a rotating jaw's are at one angle only, and the
    jaws make an antipodal pair only while the angle is within the generator's pair cone
    (``angles``: per row, rad, measured already; else from ``worlds`` by :func:`pad_face_angles`)."""
    ang = np.degrees(pad_face_angles(worlds, a, b, x) if angles is None else angles)
    if not np.isfinite(ang).any():
        return
    if np.nanmax(ang) <= 1.0:
        report.append(f"measured: the pads' faces stay parallel (within {np.nanmax(ang):.1f} deg) over the table")
        return
    k = int(np.nanargmin(ang))
    ok = openings[np.isfinite(ang) & (ang <= 2 * PAIR_CONE_DEG)]
    within = (f"within twice the generator's {PAIR_CONE_DEG:g} deg pair cone (AntipodalSamplerCfg.max_angle) at "
              f"openings {ok.min() * 1000:.1f}-{ok.max() * 1000:.1f} mm" if len(ok) else
              f"never within twice the generator's {PAIR_CONE_DEG:g} deg pair cone")
    report.append(f"measured: the pads' faces are not parallel everywhere: {ang[0]:.1f} deg apart at the widest opening "
                  f"({openings[0] * 1000:.1f} mm), {ang[-1]:.1f} deg at the narrowest ({openings[-1] * 1000:.1f} mm), "
                  f"most nearly parallel ({ang[k]:.1f} deg) at {openings[k] * 1000:.1f} mm; {within}, where the jaws "
                  "make an antipodal pair")


def _boundaries(frames, openings, dz, zbs, top: float, reach_dz: float) -> tuple[np.ndarray, ...]:
    """Per candidate palm/finger boundary ``zbs`` (widest row's frame): ``(points left between the
    finger boxes, finger box x thickness beyond the pads, y half-width, palm box x and y
    half-widths, palm depth, total box volume)`` over all rows (``frames``: each row's hull
    points in its grasp frame; ``dz``: each row's pad middle along the approach; ``top``: the
    fingertips above the pad middle)."""
    C = len(zbs)
    x_th, y_half = np.full(C, 1e-3), np.full(C, 1e-3)
    px, py, depth, inner = np.zeros(C), np.zeros(C), np.zeros(C), np.zeros(C)
    for f, o, s in zip(frames, openings, dz):
        face = (zbs - s)[:, None]  # (C, 1) this row's frame
        above = f[None, :, 2] > face + 1e-6  # (C, N)
        below = ~above
        ax, ay = np.abs(f[:, 0])[None], np.abs(f[:, 1])[None]
        inner += (above & (ax < 0.5 * max(o, 0.0) - 1e-3)).sum(1)  # between the fingers: uncovered
        x_th = np.maximum(x_th, np.where(above, ax - 0.5 * max(o, 0.0), -np.inf).max(1))
        y_half = np.maximum(y_half, np.where(above, ay, -np.inf).max(1))
        px = np.maximum(px, np.where(below, ax, 0.0).max(1))
        py = np.maximum(py, np.where(below, ay, 0.0).max(1))
        depth = np.maximum(depth, np.where(below, face - f[None, :, 2], 0.0).max(1))
    vol = 2 * x_th * 2 * y_half * (top - zbs + reach_dz) + 4 * px * py * depth
    return inner, x_th, y_half, px, py, depth, vol


def _pad_low(worlds: list[tuple], ptcp: np.ndarray, R: np.ndarray, faces: dict) -> float:
    """The lowest point of the pads' contact patches along the approach, over the table, relative to
    the pad middle at the widest opening (the palm box may rise no higher)."""
    z = R[:, 2]
    return min(float((_pad_patch(pa, pb, R[:, 0], _patch(faces)) @ z).min() - ptcp[0] @ z) for pa, pb in worlds)


def _box_model(points, worlds, ptcp, R, a, b, openings, report, pad_low: float = -np.inf) -> dict:
    """The box model, sized over the whole table: each row's collision hulls (points on them) in that row's
    grasp frame (origin at the pad middle at that opening).  Finger boxes reach from the
    fingertips (``finger_length / 2`` above the pad middle, docs/design.md) down to a boundary
    fixed to the palm (``finger_extension`` below ``-finger_length / 2``); what lies below the
    boundary (the palm, a linkage's knuckles) sizes the palm box, what lies above it the finger
    boxes' thickness beyond the pads.  The boundary is the one giving the smallest total box
    volume among those that leave no vertex between the finger boxes, so thin fingers standing
    out of a wide palm get finger boxes and a linkage's knuckles between them a palm box.  Where
    no boundary below ``-finger_length / 2`` leaves nothing between them, boundaries up to 1 mm
    below ``pad_low`` (the pads' contact patch) are tried too: the palm box rises between the
    fingers (``finger_extension`` < 0)."""
    moving = [ln for ln in points if np.ptp([w[ln].mean(0) for w in worlds], axis=0).max() > 1e-4]
    frames = [(np.concatenate(list(w.values())) - p) @ R for w, p in zip(worlds, ptcp)]
    top = max(float(((np.concatenate([w[ln] for ln in moving]) - p) @ R)[:, 2].max()) for w, p in zip(worlds, ptcp))
    top = max(top, 5e-4)
    dz = (ptcp - ptcp[0]) @ R[:, 2]  # pad middle along the approach, relative to the widest opening
    reach_dz = max(0.0, float(dz.max()))
    zmin = min(float(f[:, 2].min() + s) for f, s in zip(frames, dz))  # in the widest row's frame
    zbs = np.linspace(-top, zmin, 200)  # candidate boundaries, widest row's frame (fixed to the palm)
    cand = _boundaries(frames, openings, dz, zbs, top, reach_dz)
    k = int(np.lexsort((cand[-1], cand[0]))[0])  # cover everything first, then the least volume
    # geometry left between the finger boxes at every boundary below them (a rotating jaw's V
    # toward its hinge, a palm that stands up between jaws whose pads run their whole length): the
    # palm box may rise between the fingers, to just below the pads' patch, or where the patch
    # reaches the fingers' bottom up to half-way to the pad middle (the patch's lowest part is
    # then not a contact: what the palm box covers, an object must not reach)
    rise = max(pad_low - 1e-3, -0.5 * top) if np.isfinite(pad_low) else -np.inf  # no pads' patch known: none
    if cand[0][k] > 0 and rise > -top:
        zbs = np.concatenate([np.linspace(rise, -top, 100, endpoint=False), zbs])
        cand = _boundaries(frames, openings, dz, zbs, top, reach_dz)
        k = int(np.lexsort((cand[-1], cand[0]))[0])
        if zbs[k] > -top:
            over = " (over the lowest part of the pads' patch)" if zbs[k] > pad_low - 1e-3 else ""
            report.append(f"measured: the jaws come closer than the opening below the pads, or the palm stands between "
                          f"them; the palm box rises between the fingers to {(-zbs[k]) * 1000:.1f} mm below the pad "
                          f"middle{over} (finger_extension < 0)")
    zb = zbs[k]
    _, x_th, y_half, px, py, depth, _ = (float(c[k]) for c in cand)
    if x_th > 0.08:
        report.append(f"guessed: the fingers reach {x_th * 1000:.0f} mm beyond the pads; finger boxes capped at 80 mm")
        x_th = 0.08
    box = {"max_open_length": math.floor(round(float(openings[0]), 7) * 1e6) / 1e6, "finger_length": round(2 * top, 6),
           "y_thickness": round(2 * y_half, 6), "x_thickness": round(x_th, 6)}
    if depth > 0:
        box["root_z_width"] = round(max(depth, 0.005), 6)
    else:
        box["root_z_width"] = 0.01
        report.append("guessed: no geometry below the fingers; a 1 cm palm box")
    box.update(point_sample_dense=0.01, max_decomposition_hulls=16, open_check_margin=0.01)
    if depth > 0:
        box.update(root_x_width=round(2 * px, 6), root_y_thickness=round(2 * py, 6))
    box["finger_extension"] = round(float(-top - zb), 6) + 0.0  # < 0: the palm box meets the fingers above -top
    report.append(f"measured: box model covering the hand over the table: {box}")
    return box


def fk_openings(gripper) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of a loaded :class:`~graspkit.gripper.GripperDescription` at each row
    of its kinematics table: ``(openings (S,), pad middles (S, 3))`` measured between its pads'
    facing surfaces (``pad_faces``; the whole pad links where the file has none) along its
    closing axis (what the table should say)."""
    robot = _load(Path(gripper.urdf_path))
    hand = _Hand(robot, gripper.root_link, Path(gripper.urdf_path), proxies=gripper.collision_proxies,
                 from_visual=gripper.collision_from_visual)
    R = gripper.tcp[:3, :3]
    a, b = _pads_of(gripper, robot)
    faces = dict(gripper.pad_faces or {})

    def pads(q):
        w = hand.pad_world(dict(zip(gripper.drive_joints, map(float, q))), a + b, faces)
        return _pad_points(w, a), _pad_points(w, b)

    pa, pb = pads(gripper.table_q[-1])  # widest: a on -x
    if (pa @ R[:, 0]).mean() > (pb @ R[:, 0]).mean():
        a, b = b, a
    ops, mids = [], []
    for q in gripper.table_q:
        pa, pb = pads(q)
        ops.append(_gap(pa, pb, R[:, 0]))
        mids.append(_pad_middle(pa, pb, R[:, 0], R[:, 1], R[:, 2], _patch(faces)))
    return np.array(ops), np.array(mids)


def _pads_of(gripper, robot) -> tuple[list[str], list[str]]:
    """The links of each pad: version 2 names them; version 1: the driven joints' child subtrees."""
    if gripper.pads:
        return [gripper.pads[0]], [gripper.pads[1]]
    kids = [subtree_links(robot, robot.joint_map[n].child) for n in gripper.drive_joints]
    if len(kids) != 2:
        raise GripperInitError(f"{gripper.source}: version 1 with {len(kids)} finger joints: cannot tell the two pads")
    return kids[0], kids[1]


def _pad_points(world: dict, links: list[str]) -> np.ndarray:
    parts = [world[ln] for ln in links if ln in world]
    if not parts:
        raise GripperInitError(f"pad link(s) {links} have no collision geometry")
    return np.concatenate(parts)


def box_model_coverage(gripper, tolerance: float = 0.001) -> dict:
    """How well the box model covers the hand's collision geometry over the kinematics table:
    the hand posed at each row (forward kinematics), in that row's grasp frame, against the
    boxes for that opening (no margin).  Returns ``{"fraction": share of the hull points
    within ``tolerance`` of a box (worst row), "worst_outside": m, "worst_link": name,
    "rows": S}``."""
    import torch

    from graspkit.collision import gripper_boxes

    robot = _load(Path(gripper.urdf_path))
    hand = _Hand(robot, gripper.root_link, Path(gripper.urdf_path), proxies=gripper.collision_proxies,
                 from_visual=gripper.collision_from_visual)
    hand.set_pieces(gripper.convex_pieces)  # collided as the simulation collides them
    cfg = gripper.collision_cfg().replace(open_check_margin=0.0)
    worst_frac, worst_out, worst_link = 1.0, 0.0, ""
    for q, o in zip(gripper.table_q, gripper.table_opening):
        if o < 0:
            continue
        w = hand.world(dict(zip(gripper.drive_joints, map(float, q))), hull=True)
        T = gripper.tcp_at(float(o))
        c, half = gripper_boxes(torch.tensor([float(o)], dtype=torch.float64), cfg)
        c, half = c[0].numpy(), half.numpy()
        names = list(w)
        pts = np.concatenate([w[n] for n in names])
        owner = np.concatenate([[k] * len(w[n]) for k, n in enumerate(names)])
        g = (pts - T[:3, 3]) @ T[:3, :3]
        out = np.min(np.max(np.abs(g[:, None, :] - c[None]) - half[None], axis=-1), axis=1)  # (P,) > 0 outside all boxes
        frac = float(np.mean(out <= tolerance))
        if frac < worst_frac or (frac == worst_frac and out.max() > worst_out):
            worst_frac = min(worst_frac, frac)
        if out.max() > worst_out:
            worst_out, worst_link = float(out.max()), names[int(owner[int(np.argmax(out))])]
    return {"fraction": worst_frac, "worst_outside": worst_out, "worst_link": worst_link, "rows": len(gripper.table_q)}


def description_yaml(m: MeasuredGripper, out_dir: Path) -> str:
    """The gripper.yaml (version 2) text for ``m`` (URDF path as ``pybullet_data://`` or
    ``pkg://`` where it lies in such a package, else relative to ``out_dir`` when it can be)."""
    import yaml

    ref = _urdf_reference(m.urdf, out_dir)
    data = {
        "version": 2, "name": m.name, "urdf": ref, "root_link": m.root_link,
        "axes": {"approach": [round(float(v), 9) + 0.0 for v in m.tcp[:3, 2]],
                 "closing": [round(float(v), 9) + 0.0 for v in m.tcp[:3, 0]]},
        "drive": {"joints": list(m.drive), "mimics": list(m.mimics), "force": m.force, "speed": m.speed,
                  "units": m.units, "jaw_force": m.jaw_force, "jaw_speed": m.jaw_speed,
                  **({"coupled": True} if len(m.drive) > 1 else {}), **({"held": list(m.held)} if m.held else {})},
        "pads": list(m.pads),
        **({"pad_faces": {ln: {"box": [[float(v) + 0.0 for v in r] for r in f["box"]],
                               "normal": [float(v) + 0.0 for v in f["normal"]]} for ln, f in m.pad_faces.items()}}
           if m.pad_faces else {}),
        **({"convex_pieces": {ln: [int(i) for i in v] for ln, v in m.convex_pieces.items()}} if m.convex_pieces else {}),
        **({"collision_proxies": list(m.collision_proxies)} if m.collision_proxies else {}),
        **({"collision_from_visual": list(m.collision_from_visual)} if m.collision_from_visual else {}),
        "kinematics": {"q": [[float(v) + 0.0 for v in r] for r in m.table_q],
                       "opening": [float(v) + 0.0 for v in m.table_opening],
                       "tcp": [[float(v) + 0.0 for v in r] for r in m.table_tcp]},
        "opening_range": list(m.opening_range),
        "tcp": {"xyz": [round(float(v), 7) + 0.0 for v in m.tcp[:3, 3]],
                "rpy": [round(a, 9) + 0.0 for a in _rpy(m.tcp[:3, :3])]},
        "box_model": m.box,
    }
    head = "".join(f"# {line}\n" for line in ["Written by `graspkit gripper init`; check it with `graspkit gripper check`.",
                                               *[line.replace(str(m.urdf), ref) for line in m.report]])
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)


def _urdf_reference(urdf: Path, out_dir: Path) -> str:
    try:
        import pybullet_data

        pb = Path(pybullet_data.getDataPath()).absolute()
        if pb in urdf.parents:
            return "pybullet_data://" + urdf.relative_to(pb).as_posix()
    except ImportError:  # pragma: no cover
        pass
    import site
    import sysconfig

    roots = {Path(p).absolute() for p in [*site.getsitepackages(), sysconfig.get_paths()["purelib"]] if p}
    for root in roots:
        if root in urdf.parents:
            rel = urdf.relative_to(root).as_posix()
            package = rel.split("/", 1)[0]
            if package.isidentifier():
                return f"pkg://{rel}"
    try:
        return os.path.relpath(urdf, out_dir.absolute())
    except ValueError:
        return str(urdf)


def _unusable_measurement(m: MeasuredGripper, exc) -> str:
    """Why a measured description fails its own checks, in the URDF's terms, and what to do."""
    a, b = m.pads
    opening = float(m.table_opening[0]) if len(m.table_opening) else float("nan")
    if not opening > 0:
        cause = (f"the pads {a!r} and {b!r} measure {opening * 1000:.1f} mm apart at the widest opening: they do not "
                 f"face each other across the closing axis as {m.drive} open (one fixed jaw and one moving jaw, or "
                 "tip frames that are not the pads?)")
    elif float(m.box.get("finger_extension", 0.0)) <= -float(m.box.get("finger_length", 0.0)):
        cause = (f"the geometry between the pads {a!r} and {b!r} reaches past their tips, so the finger boxes "
                 "cannot be bounded below the fingertips")
    else:
        cause = "a measured value is out of range"
    return (f"{m.urdf}: gripper init measured a description that does not describe a gripper: {cause}. "
            f"Give --root-link of the hand if the subtree holds more, or write gripper.yaml by hand from "
            f"data/grippers/README.md; nothing was written (the description's own check: {exc})")


def write_description(m: MeasuredGripper, out_dir: str | os.PathLike, force: bool = False,
                      progress: Progress | None = None) -> Path:
    """Write ``out_dir/gripper.yaml`` (nothing else); refuses to overwrite unless ``force``.
    The file is read back (its coverage added to the report) before it is kept; a measurement
    that fails the description's own checks is a :class:`GripperInitError` naming the
    measurement and the URDF's links, and nothing is written;
    ``progress`` as for :func:`measure_gripper`."""
    from graspkit.fileio import atomic_write_text
    from graspkit.gripper import gripper_from_copy

    out = Path(out_dir)
    path = out / "gripper.yaml"
    if path.exists() and not force:
        raise GripperInitError(f"{path} exists; pass --force to replace it")
    text = description_yaml(m, out)
    _stage(progress, "reading the description back and checking the box model's coverage")
    try:
        g = gripper_from_copy(text, path)  # the file as a user will load it
    except GripperError as exc:  # our own measurement is off: say what it measured, write nothing
        raise GripperInitError(_unusable_measurement(m, str(exc).removeprefix(f"{path}: "))) from None
    cov = box_model_coverage(g)
    line = (f"measured: the box model covers {cov['fraction'] * 100:.1f} % of the collision hulls (points 4 mm apart) over the "
            f"{cov['rows']} table rows (worst: {cov['worst_link']!r}, {cov['worst_outside'] * 1000:.1f} mm outside)")
    m.report.append(line)
    return atomic_write_text(path, description_yaml(m, out))
