"""Arrays for replaying trials and drawing grippers: the math under the Rerun logs (no logging).

Trajectories are the ``TrialResult.trajectory`` dicts of :meth:`sim_eval.physics.trial.TrialRunner.run`
(poses as ``(n, 7)``: x y z, quaternion w x y z).  The gripper's geometry is read from the merged
robot URDF the trials ran on: its visual meshes (:func:`link_visuals`, the real hand) and
MuJoCo's collision geoms (:func:`link_collision_geoms`, what touched the object); both are in
the frame of their link, which MuJoCo poses (``trajectory["links"]`` or :func:`hand_link_poses`).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

log = logging.getLogger(__name__)

__all__ = ["Part", "GripperGeometry", "xyzw", "pose_matrices", "finger_boxes", "object_in_gripper", "drift_from", "lift", "change_indices", "contact_offsets", "per_frame_sum", "phase_end", "grid_offsets", "link_visuals", "link_collision_geoms", "hand_link_poses", "load_gripper_geometry"]


@dataclass
class Part:
    """One triangle mesh in its link's frame: ``vertices (V, 3)`` m, ``triangles (F, 3)``,
    ``colors`` per vertex ``(V, 4)`` uint8 or one ``(4,)`` colour."""

    vertices: np.ndarray
    triangles: np.ndarray
    colors: np.ndarray


@dataclass
class GripperGeometry:
    """A gripper as the simulator saw it: the robot model (for forward kinematics) and, per
    hand link (MuJoCo body name), its visual parts and its collision parts."""

    model: mujoco.MjModel
    link_names: list[str]
    visuals: dict[str, list[Part]] = field(default_factory=dict)
    collisions: dict[str, list[Part]] = field(default_factory=dict)


# --- trajectories ---------------------------------------------------------------------------
def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` w x y z (MuJoCo) as x y z w (Rerun, scipy)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def pose_matrices(p7: np.ndarray) -> np.ndarray:
    """``(n, 7)`` poses (x y z, w x y z) as ``(n, 4, 4)`` matrices."""
    from scipy.spatial.transform import Rotation

    p7 = np.asarray(p7, dtype=np.float64).reshape(-1, 7)
    T = np.tile(np.eye(4), (len(p7), 1, 1))
    if len(p7):
        T[:, :3, :3] = Rotation.from_quat(xyzw(p7[:, 3:])).as_matrix()
    T[:, :3, 3] = p7[:, :3]
    return T


def finger_boxes(opening: np.ndarray, cfg) -> tuple[np.ndarray, np.ndarray]:
    """The box model (docs/design.md) at each recorded jaw opening ``(n,)`` m, in the grasp frame:
    centres ``(n, 3, 3)`` (left finger, right finger, palm) and half sizes ``(3, 3)``.  The inner
    finger faces are at x = -+opening/2, where the simulated fingers were."""
    import torch

    from graspkit.collision import gripper_boxes

    w = torch.as_tensor(np.asarray(opening, dtype=np.float64) - cfg.open_check_margin)
    c, half = gripper_boxes(w, cfg)
    return c.numpy(), half.numpy()


def object_in_gripper(obj: np.ndarray, grip: np.ndarray) -> np.ndarray:
    """Object positions ``(n, 3)`` in the gripper (flange) frame from world poses ``(n, 7)``."""
    Rg = pose_matrices(grip)[:, :3, :3]
    return np.einsum("nji,nj->ni", Rg, np.asarray(obj)[:, :3] - np.asarray(grip)[:, :3])


def drift_from(obj: np.ndarray, grip: np.ndarray, ref: int) -> np.ndarray:
    """Object motion in the hand ``(n,)`` m relative to frame ``ref`` (the end of closing)."""
    rel = object_in_gripper(obj, grip)
    return np.linalg.norm(rel - rel[ref], axis=1)


def lift(obj: np.ndarray) -> np.ndarray:
    """Rise of the object ``(n,)`` m since the first frame."""
    z = np.asarray(obj)[:, 2]
    return z - z[0]


def change_indices(values: np.ndarray) -> np.ndarray:
    """Frames where ``values (n,)`` differs from the frame before (frame 0 included)."""
    v = np.asarray(values)
    if len(v) == 0:
        return np.zeros(0, np.int64)
    return np.concatenate([[0], np.nonzero(v[1:] != v[:-1])[0] + 1])


def contact_offsets(counts: np.ndarray) -> np.ndarray:
    """``(n + 1,)`` start of each frame's contacts in the ragged contact arrays."""
    return np.concatenate([[0], np.cumsum(np.asarray(counts, dtype=np.int64))])


def per_frame_sum(counts: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Sum ``(n,)`` of ragged per-contact ``values (M,)`` over each frame (0 without contacts)."""
    counts = np.asarray(counts, dtype=np.int64)
    frame = np.repeat(np.arange(len(counts)), counts)
    return np.bincount(frame, weights=np.asarray(values, dtype=np.float64), minlength=len(counts))


def phase_end(phase: np.ndarray, which: int) -> int | None:
    """Index of the last frame of phase ``which`` (None when it never ran)."""
    idx = np.nonzero(np.asarray(phase) == which)[0]
    return int(idx[-1]) if len(idx) else None


def grid_offsets(n: int, spacing: float) -> np.ndarray:
    """``(n, 3)`` positions of ``n`` cells on a near-square grid in the x-y plane, row by row."""
    cols = max(1, int(np.ceil(np.sqrt(n))))
    i = np.arange(n)
    return np.stack([(i % cols) * spacing, -(i // cols) * spacing, np.zeros(n)], axis=1)


# --- gripper geometry -----------------------------------------------------------------------
def _origin(T) -> np.ndarray:
    return np.eye(4) if T is None else np.asarray(T, dtype=np.float64)


def _mesh_file(filename: str, urdf: Path) -> Path:
    name = filename[len("file://"):] if filename.startswith("file://") else filename
    p = Path(name)
    return p if p.is_absolute() else urdf.parent / p


def _colour(material, materials: dict) -> np.ndarray:
    rgba = None
    if material is not None:
        if material.color is not None:
            rgba = material.color.rgba
        elif material.name in materials:
            rgba = materials[material.name]
    rgba = np.array([0.7, 0.7, 0.72, 1.0]) if rgba is None else np.asarray(rgba, dtype=np.float64)
    return np.clip(np.round(rgba * 255), 0, 255).astype(np.uint8)


def link_visuals(urdf_path: str | Path, link_names) -> dict[str, list[Part]]:
    """Visual parts of the URDF's links ``link_names`` (link frame, visual origin and mesh scale
    applied; texture colours sampled per vertex).  A mesh file that cannot be read is left out
    with a warning; links without visuals are absent."""
    import trimesh

    from sim_eval.assets import load_yourdfpy, urdf_primitive_mesh

    urdf_path = Path(urdf_path)
    robot = load_yourdfpy(urdf_path, build_scene_graph=False, build_collision_scene_graph=False)
    materials = {m.name: m.color.rgba for m in robot.robot.materials if m.color is not None}
    out: dict[str, list[Part]] = {}
    for name in link_names:
        link = robot.link_map.get(str(name))
        if link is None:
            continue
        for vis in link.visuals:
            colour = _colour(vis.material, materials)
            if vis.geometry.mesh is not None:
                path = _mesh_file(vis.geometry.mesh.filename, urdf_path)
                try:
                    mesh = trimesh.load(str(path), force="mesh")
                except Exception as exc:  # a broken visual must not hide the recording
                    log.warning("visual mesh %s of link %s not drawn: %s", path, name, exc)
                    continue
                scale = vis.geometry.mesh.scale
                if scale is not None:
                    mesh.apply_scale(np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)))
                colors = colour
                if isinstance(mesh.visual, trimesh.visual.TextureVisuals):
                    try:
                        colors = np.asarray(mesh.visual.to_color().vertex_colors, dtype=np.uint8)
                    except Exception:  # no image or no uv: the material colour
                        colors = colour
                elif getattr(mesh.visual, "kind", None) == "vertex":
                    colors = np.asarray(mesh.visual.vertex_colors, dtype=np.uint8)
            else:
                mesh = urdf_primitive_mesh(vis.geometry)
                if mesh is None:
                    continue
                colors = colour
            mesh.apply_transform(_origin(vis.origin))
            out.setdefault(str(name), []).append(
                Part(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int64), colors))
    return out


def link_collision_geoms(model: mujoco.MjModel, link_names) -> dict[str, list[Part]]:
    """MuJoCo's collision geoms of the bodies ``link_names``, as meshes in the body frame."""
    import trimesh

    out: dict[str, list[Part]] = {}
    for name in link_names:
        try:
            body = model.body(str(name)).id
        except KeyError:
            continue
        for g in np.nonzero(model.geom_bodyid == body)[0]:
            size, kind = model.geom_size[g], model.geom_type[g]
            if kind == mujoco.mjtGeom.mjGEOM_MESH:
                k = model.geom_dataid[g]
                v0, nv = model.mesh_vertadr[k], model.mesh_vertnum[k]
                f0, nf = model.mesh_faceadr[k], model.mesh_facenum[k]
                mesh = trimesh.Trimesh(model.mesh_vert[v0: v0 + nv], model.mesh_face[f0: f0 + nf], process=False)
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                mesh = trimesh.creation.box(extents=2 * size)
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0])
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1])
            else:
                log.warning("collision geom %d of %s (type %d) not drawn", g, name, kind)
                continue
            T = np.eye(4)
            T[:3, :3] = pose_matrices(np.concatenate([[0, 0, 0], model.geom_quat[g]])[None])[0, :3, :3]
            T[:3, 3] = model.geom_pos[g]
            mesh.apply_transform(T)
            rgba = np.array([0.95, 0.45, 0.1, 0.5])
            out.setdefault(str(name), []).append(Part(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int64),
                                                      np.round(rgba * 255).astype(np.uint8)))
    return out


def hand_link_poses(geometry: GripperGeometry, gripper, pose: np.ndarray, opening: float) -> np.ndarray:
    """World poses ``(B, 7)`` of ``geometry.link_names`` with the grasp frame at ``pose (4, 4)``
    and the jaw opened to ``opening`` m (clipped to the gripper's range): MuJoCo forward
    kinematics of the robot the trials ran on."""
    from sim_eval.physics.scene import MOUNT_JOINTS, apply_couplings, joint_couplings
    from sim_eval.physics.scene import mount_joint_values

    m = geometry.model
    d = mujoco.MjData(m)
    q = mount_joint_values(np.asarray(pose, dtype=np.float64))
    for name, value in zip(MOUNT_JOINTS, q):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    lo, hi = gripper.opening_range
    for name, value in gripper.joint_values(float(np.clip(opening, lo, hi))).items():
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    apply_couplings(d.qpos, joint_couplings(m))
    mujoco.mj_kinematics(m, d)
    ids = [m.body(n).id for n in geometry.link_names]
    return np.concatenate([d.xpos[ids], d.xquat[ids]], axis=1)


def load_gripper_geometry(gripper, link_names=None) -> GripperGeometry:
    """The gripper's robot model and link parts, from the merged URDF of :mod:`sim_eval.physics.scene`.
    ``link_names`` None: the flange and every body below it (what a recorded trial holds)."""
    from sim_eval.physics.scene import hand_bodies, robot_model_file

    with robot_model_file(gripper) as urdf:
        model = mujoco.MjSpec.from_file(str(urdf)).compile()
        if link_names is None:
            link_names = [model.body(int(b)).name for b in hand_bodies(model, model.body("flange").id)]
        link_names = [str(n) for n in link_names]
        return GripperGeometry(model, link_names, cached_link_visuals(urdf, link_names),
                               link_collision_geoms(model, link_names))


def load_robot_geometry(robot_urdf, link_names) -> GripperGeometry:
    """A robot's (an arm with its hand: ``GraspEvaluator(robot=...)``) model and the parts of its
    links ``link_names``: visuals from the URDF itself, collision geoms from its MuJoCo-ready copy
    (made in a temporary folder: nothing is written beside the user's URDF)."""
    import tempfile

    from sim_eval.arm.ik import mujoco_copy

    names = [str(n) for n in link_names]
    with tempfile.TemporaryDirectory(prefix="graspkit-robot-") as tmp:
        model = mujoco.MjSpec.from_file(str(mujoco_copy(Path(robot_urdf), Path(tmp)))).compile()
    return GripperGeometry(model, names, link_visuals(robot_urdf, names), link_collision_geoms(model, names))


def cached_link_visuals(urdf: Path, link_names) -> dict[str, list[Part]]:
    """:func:`link_visuals`, stored beside the merged URDF (its folder is keyed by the robot's
    content) as ``visuals-<links>.npz``: loading and colouring textured meshes is most of the
    time of a recording.  A file that does not load or check is recomputed; a folder that
    cannot be written only costs the time."""
    import hashlib
    import zipfile
    import zlib

    from graspkit.fileio import atomic_write_npz

    names = [str(n) for n in link_names]
    path = Path(urdf).parent / f"visuals-{hashlib.sha256(chr(0).join(names).encode()).hexdigest()[:12]}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            if [str(n) for n in z["links"]] == names:
                out: dict[str, list[Part]] = {}
                for i, n in enumerate(z["part_link"]):
                    v, f, c = z[f"v{i}"], z[f"f{i}"], z[f"c{i}"]
                    if not (np.isfinite(v).all() and f.size and f.min() >= 0 and f.max() < len(v)):
                        raise ValueError("bad part")
                    out.setdefault(str(n), []).append(Part(v, f, c))
                return out
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error):  # a truncated or damaged file
        pass
    visuals = link_visuals(urdf, names)
    arrays: dict[str, np.ndarray] = {"links": np.array(names, dtype=str)}
    owners = []
    for n, parts in visuals.items():
        for part in parts:
            i = len(owners)
            owners.append(n)
            arrays[f"v{i}"], arrays[f"f{i}"], arrays[f"c{i}"] = part.vertices, part.triangles, part.colors
    arrays["part_link"] = np.array(owners, dtype=str)
    try:
        atomic_write_npz(path, arrays)
    except OSError:
        pass
    return visuals
