"""The MuJoCo scene of one (object, gripper): merged URDF + object hulls + floor, from specs.

The robot is the URDF that :mod:`assembly` merges from ``data/mounts/floating_6dof.urdf`` (the
``arm``) and the gripper's URDF (the ``hand``), attached at the mount's ``flange`` through the
inverse of the gripper's TCP transform: the flange frame *is* the grasp frame, so a grasp pose
maps straight to the six mount joints.  Physics constants live in :class:`GraspTrialCfg`.
"""
from __future__ import annotations

import contextlib
import math
import logging
import os
import re
import shutil
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from graspkit.cache import cache_dir
from graspkit.fileio import current_umask
from graspkit.gripper import GripperDescription

from sim_eval.physics.config import FINGER_ACCEL_LINEAR, FINGER_ARMATURE_ANGULAR, FINGER_KP, FINGER_KV, MOUNT_KP_ANGULAR, MOUNT_KP_LINEAR, MOUNT_KV_ANGULAR, MOUNT_KV_LINEAR, GraspTrialCfg
from sim_eval.errors import SimulationError

log = logging.getLogger(__name__)

__all__ = ["MOUNT_URDF", "MOUNT_JOINTS", "Mount", "FLOATING", "place_roots", "SceneIndex", "robot_urdf", "hull_mass_properties", "build_scene",
           "joint_couplings", "apply_couplings", "check_gripper", "hand_bodies", "mount_joint_values",
           "mount_joint_path"]

MOUNT_URDF = Path(__file__).resolve().parents[2] / "data" / "mounts" / "floating_6dof.urdf"
MOUNT_JOINTS = ("mount_x_joint", "mount_y_joint", "mount_z_joint", "mount_roll_joint", "mount_pitch_joint", "mount_yaw_joint")


@dataclass(frozen=True)
class Mount:
    """What carries the hand in a scene: the joints the trial drives (servoed), which of them are
    prismatic, and the body the hand hangs from (whose frame the trial measures the object in)."""

    joints: tuple
    linear: tuple
    hand: str = "flange"


#: the floating 6-DoF mount (x, y, z, roll, pitch, yaw) whose flange frame is the grasp frame
FLOATING = Mount(MOUNT_JOINTS, (True, True, True, False, False, False), "flange")



@dataclass
class SceneIndex:
    """Ids into the compiled model that a trial needs."""

    mount_qpos: np.ndarray  # (6,) qpos addresses of the mount joints
    mount_dof: np.ndarray  # (6,)
    mount_act: np.ndarray  # (6,) actuator ids
    finger_qpos: np.ndarray  # (D,) qpos addresses of the driven joints
    finger_dof: np.ndarray
    finger_act: np.ndarray
    table_q: np.ndarray  # (S, D) driven joint values of the gripper's kinematics table (openings increasing)
    table_opening: np.ndarray  # (S,) m
    table_offset: np.ndarray  # (S, 3) pad middle relative to the widest opening, grasp frame (m)
    closing_sign: np.ndarray  # (D,) +1: the joint value grows as the jaws close
    jaw_ratio: np.ndarray  # (D,) m of opening per joint unit
    object_body: int
    object_qpos: int  # free joint: 7 qpos from here
    object_geoms: np.ndarray
    finger_geoms: list = field(default_factory=list)  # one array of geom ids per finger
    robot_geoms: np.ndarray = None
    floor_geom: int = -1
    flange_body: int = -1
    object_mass: float = 0.0
    weightless: bool = False  # support "free": the object's gravity compensated until the fingers have closed
    couplings: np.ndarray = None  # (K, 4) follower qpos, leader qpos, c0, c1: q_f = c0 + c1 q_l (URDF <mimic>)
    # a cluttered scene's other objects (free bodies, obstacles of the approach): body ids, the qpos
    # address of each one's free joint, and their collision geoms
    neighbour_bodies: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    neighbour_qpos: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    neighbour_geoms: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    # static obstacles (a shelf, a wall, a bin: fixed in the world like the floor): their collision geoms
    obstacle_geoms: np.ndarray = field(default_factory=lambda: np.zeros(0, int))


def joint_couplings(model: mujoco.MjModel) -> np.ndarray:
    """``(K, 4)`` rows ``(follower qpos, leader qpos, c0, c1)`` of the model's linear joint
    equalities (MuJoCo's translation of URDF ``<mimic>``: ``q_f = c0 + c1 q_l``)."""
    rows = []
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or model.eq_obj2id[e] < 0:
            continue
        c = model.eq_data[e]
        if np.abs(c[2:5]).max() > 0:  # a polynomial coupling: not a URDF mimic
            continue
        rows.append((model.jnt_qposadr[model.eq_obj1id[e]], model.jnt_qposadr[model.eq_obj2id[e]], c[0], c[1]))
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def apply_couplings(qpos: np.ndarray, couplings: np.ndarray) -> None:
    """Set every mimic joint in ``qpos`` from its leader (in place; chains resolved)."""
    for _ in range(3):
        for f, l, c0, c1 in couplings:
            qpos[int(f)] = c0 + c1 * qpos[int(l)]


def _log_mujoco_warning(message: str) -> None:
    log.info("MuJoCo: %s", message.strip())


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to logging (info level: a trial that blows up reports ``unstable``
    itself) instead of MuJoCo's default, which appends to ``MUJOCO_LOG.TXT`` in the current
    folder, outside any output folder the user named.  A per-process setting of MuJoCo; idempotent."""
    if mujoco.get_mju_user_warning() is not _log_mujoco_warning:
        mujoco.set_mju_user_warning(_log_mujoco_warning)


def _robot_manager(gripper: GripperDescription, hand_urdf: Path | None = None):
    from assembly import URDFAssemblyManager

    mgr = URDFAssemblyManager(robot_name=f"floating_{gripper.name}")
    mgr.name_case = {"joint": "original", "link": "original"}
    mgr.mujoco_meshes = True  # a gripper's COLLADA/PLY/glTF collision meshes as STL
    mgr.missing_visuals = "drop"  # trials collide the collision geometry; `gripper check` names them
    if not mgr.add_component("arm", MOUNT_URDF, attach_link="flange"):
        raise SimulationError(f"the mount URDF {MOUNT_URDF} was rejected (see the error log)")
    if not mgr.add_component("hand", hand_urdf or gripper.urdf_path, transform=np.linalg.inv(gripper.tcp),
                             root_link=gripper.root_link):
        raise SimulationError(f"the gripper URDF {gripper.urdf_path} was rejected (see the error log)")
    return mgr


def _usable_dir(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".probe.", suffix=".tmp")
        probe.close()
        return True
    except OSError:
        return False


def robot_urdf(gripper: GripperDescription, out_root: Path | None = None) -> Path:
    """Merged URDF of the floating mount with ``gripper`` as its hand.

    Cached under ``$GRASPKIT_CACHE_DIR/robots/<name>-<key>/robot.urdf`` (or ``out_root``, the
    folder that holds those), where ``key`` is the assembly's content signature (mount and
    gripper URDFs, their meshes, the TCP, the root link): two grippers with the same name but
    different files never share a folder.  A folder is built under a temporary name and
    renamed into place, so a concurrent run sees a complete robot or none.  Raises
    :class:`OSError` when ``out_root`` cannot be written (see :func:`robot_model_file`)."""
    from assembly.manager import output_is_current

    root = Path(out_root) if out_root is not None else cache_dir("robots")
    mgr = _robot_manager(gripper, hand_urdf(gripper, root))
    sig = mgr.signature("robot.urdf")
    final = root / f"{_safe(gripper.name)}-{sig[:16]}"
    path = final / "robot.urdf"
    if output_is_current(path, sig):
        return path
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=root))
    try:
        os.chmod(tmp, 0o777 & ~current_umask())  # as mkdir would make it: mkdtemp's 0o700 survives the rename
        mgr.merge_urdfs(str(tmp / "robot.urdf"), use_signature_check=False)
        try:
            os.rename(tmp, final)
        except OSError:  # another process put a complete folder there first, or a stale one is in the way
            if not output_is_current(path, sig):
                old = final.with_name(f".{final.name}.{os.getpid()}.old.tmp")
                try:
                    os.rename(final, old)
                    os.rename(tmp, final)
                finally:
                    shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def hand_urdf(gripper: GripperDescription, root: Path, urdf: Path | None = None) -> Path:
    """The gripper's URDF (or ``urdf``, a robot holding the gripper's links) as the simulation
    collides it: the URDF itself, or where the description names ``convex_pieces``,
    ``collision_proxies`` or ``collision_from_visual``, a copy under ``root`` with those meshes cut
    into convex pieces, the proxies' collision geometry left out and the drawn-only links given
    ``<collision>`` copies of their ``<visual>`` geometry (:func:`sim_eval.grippers.pieces.urdf_with_pieces`)."""
    path = Path(gripper.urdf_path if urdf is None else urdf)
    if not gripper.convex_pieces and not gripper.collision_proxies and not gripper.collision_from_visual:
        return path
    from sim_eval.grippers.init import _link_meshes, _load
    from sim_eval.grippers.pieces import urdf_with_pieces

    robot = []

    def meshes_of(link: str) -> list:
        if not robot:
            robot.append(_load(path))
        return _link_meshes(robot[0], link, path.parent, visual=link in gripper.collision_from_visual)

    return urdf_with_pieces(path, gripper.convex_pieces or {}, meshes_of, root, drop=gripper.collision_proxies,
                            from_visual=gripper.collision_from_visual)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".-")[:60] or "gripper"


ROBOT_CACHE_WARNING = "the robot cache"


def robot_cache_usable() -> bool:
    """Whether ``$GRASPKIT_CACHE_DIR/robots`` can be written (else robots are built in a
    temporary folder, with a warning)."""
    return _usable_dir(cache_dir("robots"))


@contextlib.contextmanager
def robot_model_file(gripper: GripperDescription):
    """The merged robot URDF for the duration of a ``with`` block: from the robot cache when
    it can be written, else (read-only cache, a file in its place) built in a temporary folder
    that is removed afterwards, with a warning."""
    root = cache_dir("robots")
    if _usable_dir(root):
        yield robot_urdf(gripper, root)
        return
    log.warning(ROBOT_CACHE_WARNING + " %s cannot be written (set GRASPKIT_CACHE_DIR to a writable folder to reuse "
                "merged robots); building the robot in a temporary folder", root)
    with tempfile.TemporaryDirectory(prefix="graspkit-robot-") as tmp:
        yield robot_urdf(gripper, Path(tmp))


def hull_mass_properties(hulls: Sequence[tuple[np.ndarray, np.ndarray]], density: float, mass: float | None):
    """Mass, centre of mass (3,), principal inertia (3,) and its frame quaternion (w x y z) of a
    solid made of the hulls (overlaps counted twice: a small over-estimate)."""
    import trimesh
    from scipy.spatial.transform import Rotation

    vols, coms, inertias = [], [], []
    for v, f in hulls:
        m = trimesh.Trimesh(v, f, process=False)
        if m.volume < 0:
            m.invert()
        m.density = 1.0
        vols.append(m.volume)
        coms.append(m.center_mass)
        inertias.append(m.moment_inertia)  # about its own centre of mass, unit density
    vols = np.array(vols)
    total = vols.sum()
    if total <= 0:
        raise SimulationError("the object's hulls enclose no volume")
    com = (np.array(coms) * vols[:, None]).sum(0) / total
    I = np.zeros((3, 3))
    for vol, c, Ii in zip(vols, coms, inertias):
        d = np.asarray(c) - com
        I += np.asarray(Ii) + vol * (d @ d * np.eye(3) - np.outer(d, d))
    rho = density if mass is None else mass / total
    I *= rho
    evals, evecs = np.linalg.eigh(I)
    if np.linalg.det(evecs) < 0:
        evecs[:, 0] *= -1
    q = Rotation.from_matrix(evecs).as_quat()  # x y z w
    return float(rho * total), com, np.maximum(evals, 1e-9), np.array([q[3], q[0], q[1], q[2]])


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


def build_scene(
    gripper: GripperDescription,
    hulls: Sequence[tuple[np.ndarray, np.ndarray]],
    object_pose: np.ndarray,
    cfg: GraspTrialCfg,
    neighbours: Sequence[tuple[Sequence, np.ndarray]] = (),
    obstacles: Sequence[tuple[Sequence, np.ndarray]] = (),
) -> tuple[mujoco.MjModel, SceneIndex]:
    """Compile the scene: robot from the merged URDF, the object as a free body whose collision
    geoms are ``hulls`` (object frame), resting at ``object_pose``, and a floor at z = 0.
    ``neighbours``: other objects of a cluttered scene, each ``(hulls, pose)`` (hulls in its own
    frame, pose in the world), free bodies with the object's density and contact parameters
    (support ``"floor"`` only).  ``obstacles``: static geometry, each ``(hulls, pose)`` the same
    way, fixed in the world like the floor (a shelf, a wall)."""
    if neighbours and cfg.support != "floor":
        raise SimulationError("neighbours need support 'floor': a scene's objects rest on its table")
    route_mujoco_warnings()
    with robot_model_file(gripper) as urdf:
        return _build_scene(gripper, urdf, hulls, object_pose, cfg, neighbours, obstacles=obstacles)


def check_gripper(gripper: GripperDescription) -> None:
    """The cheap part of checking a gripper, before any object is touched: its merged robot
    loads and compiles in MuJoCo with its finger joints, finger actuators and finger collision
    geometry (a 1 cm cube stands in for the object).  Raises :class:`GripperError` naming the
    gripper.yaml and the problem; also leaves the merged robot in the cache."""
    from assembly.errors import AssemblyError
    from graspkit.errors import GripperError

    h = 0.005
    cube = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    faces = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                      [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    pose = np.eye(4)
    pose[2, 3] = h
    try:
        build_scene(gripper, [(cube, faces)], pose, GraspTrialCfg())
    except (SimulationError, AssemblyError) as exc:
        raise GripperError(f"{gripper.source}: gripper {gripper.name!r} cannot be simulated: {exc}") from exc


def _subtree_bodies(body) -> list:
    """``body`` (first) and every body below it in a spec."""
    out = [body]
    for child in body.bodies:
        out += _subtree_bodies(child)
    return out


def _welded_group(body, hand: str = "flange") -> list:
    """``body`` and the bodies rigidly attached to it (no joint in between), up and down to the
    body the hand hangs from."""
    top = body
    while not top.joints and top.parent is not None and top.parent.name not in ("world", hand):
        top = top.parent
    group, stack = [], [top]
    while stack:
        b = stack.pop()
        group.append(b)
        stack += [c for c in b.bodies if not c.joints]
    return group


def _build_scene(gripper, urdf: Path, hulls, object_pose, cfg, neighbours=(), mount: Mount = FLOATING,
                 base_pose: np.ndarray | None = None, obstacles=()) -> tuple[mujoco.MjModel, SceneIndex]:
    """The steps of :func:`build_scene` on the merged robot ``urdf``: the robot and its drive,
    the floor, the object, the fingers' contacts, the couplings, then the compiled model and
    its :class:`SceneIndex`.  ``mount``: the joints that carry the hand (the floating mount's, or
    an arm's); ``base_pose``: where the robot's root stands (an arm; the mount's sits at the origin)."""
    spec = _robot_spec(urdf, cfg)
    if base_pose is not None:
        place_roots(spec, base_pose)
    drive_force = _add_actuators(spec, gripper, cfg, mount)
    floor = _add_floor(spec, cfg)
    mass = _add_object(spec, hulls, object_pose, cfg)
    for k, (n_hulls, n_pose) in enumerate(neighbours):
        _add_object(spec, n_hulls, n_pose, cfg, name=f"neighbour_{k}")
    if neighbours:
        _neighbours_asleep(spec, len(neighbours))
    for k, (o_hulls, o_pose) in enumerate(obstacles):
        _add_obstacle(spec, o_hulls, o_pose, cfg, k)
    finger_groups = _finger_groups(spec, gripper, urdf, drive_force, mount.hand)
    ratio = np.abs(gripper.jaw_ratio)
    jaw_force = float(np.max(drive_force[ratio > 0] / ratio[ratio > 0], initial=0.0))  # N at the jaws
    # one servo driving a mimic pair pushes its own finger with both jaws' force before the mimic
    # passes half on: the slide joints are made light for the largest slide servo's force
    # (_finger_groups has refused a finger joint missing from the spec)
    slide = [float(f) for fj, f in zip(gripper.finger_joints, drive_force)
             if spec.joint(fj.name).type == mujoco.mjtJoint.mjJNT_SLIDE]
    _set_hand_contacts(spec, finger_groups, cfg, mount.hand, whole_robot=mount is not FLOATING,
                       jaw_force=max([jaw_force, *slide]))
    # "free": no floor to touch (bit 4 meets nothing; 0/0 would make MuJoCo discard it as a visual)
    floor.contype, floor.conaffinity = (1, 3) if cfg.support == "floor" else (4, 4)
    _add_couplings(spec, gripper, cfg)
    try:
        model = spec.compile()
    except Exception as exc:
        raise SimulationError(f"MuJoCo failed to compile the scene for {gripper.name}: {exc}") from exc
    return model, _scene_index(model, gripper, finger_groups, mass, cfg, len(neighbours), mount, len(obstacles))


def _neighbours_asleep(spec, n: int) -> None:
    """A scene's neighbours start asleep (MuJoCo's sleeping: a resting tree is not integrated
    and its contacts with the floor are not solved) and wake when an awake body touches them; the
    robot and the target never sleep, so their trial is the one without sleeping.  Neighbours at
    rest cost a trial 4-6x its time otherwise (their hulls' contacts with the floor, every step)."""
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    for body in spec.worldbody.bodies:  # the free bodies (the robot's trees are actuated: MuJoCo never puts them to sleep)
        if body.name.startswith("neighbour_"):
            body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_INIT
        elif body.name == "object":
            body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER


def _robot_spec(urdf: Path, cfg) -> mujoco.MjSpec:
    """The merged robot's spec with the trial's physics options; every robot body weightless."""
    try:
        spec = mujoco.MjSpec.from_file(str(urdf))
    except Exception as exc:
        raise SimulationError(f"MuJoCo cannot load the merged robot {urdf}: {exc}") from exc
    opt = spec.option
    opt.timestep = cfg.timestep
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cfg.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.impratio = cfg.impratio
    opt.noslip_iterations = cfg.noslip_iterations
    if not cfg.multiccd:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for body in spec.bodies:  # the floating robot is weightless: the servos only carry the object
        if body.name not in ("world",):
            body.gravcomp = 1.0
    return spec


def place_roots(spec, pose: np.ndarray) -> None:
    """Every body directly under the world moved by ``pose`` (4, 4): the robot's base stands there."""
    T = np.asarray(pose, np.float64)
    for b in list(spec.worldbody.bodies):
        q = np.asarray(b.quat, np.float64)
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q / np.linalg.norm(q))
        P = np.eye(4)
        P[:3, :3], P[:3, 3] = m.reshape(3, 3), b.pos
        P = T @ P
        b.pos, b.quat = P[:3, 3], _quat_wxyz(P[:3, :3])


def _add_actuators(spec, gripper, cfg, mount: Mount = FLOATING) -> np.ndarray:
    """Position servos on the mount, force-limited position servos on the fingers; returns each
    driven joint's force limit (its own units)."""
    # drive: per joint in its own units; the servo gains scale with the lever (m of opening per
    # joint unit) squared so every gripper's jaws feel the same stiffness; cfg.finger_force is N
    ratio = np.abs(gripper.jaw_ratio)
    if cfg.finger_force is not None:
        drive_force = cfg.finger_force * ratio
    else:
        drive_force = np.full(len(ratio), gripper.actuation.force)

    # actuators: position servos on the mount, force-limited position servos on the fingers
    for name, linear in zip(mount.joints, mount.linear):
        act = spec.add_actuator(name=f"act_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=MOUNT_KP_LINEAR if linear else MOUNT_KP_ANGULAR, kv=MOUNT_KV_LINEAR if linear else MOUNT_KV_ANGULAR)
        act.ctrllimited = 0
    for fj, r, f in zip(gripper.finger_joints, ratio, drive_force):
        act = spec.add_actuator(name=f"act_{fj.name}", target=fj.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=FINGER_KP * r * r, kv=FINGER_KV * r * r)
        act.ctrllimited = 0
        act.forcelimited = 1
        act.forcerange = [-f, f]
    return drive_force


def _add_floor(spec, cfg):
    """The floor plane at z = 0 (its collision bits are set by :func:`_build_scene`, by support)."""
    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05])
    floor.friction = [cfg.floor_friction, cfg.torsional_friction, 1e-4]
    floor.condim = cfg.condim
    return floor


def _add_object(spec, hulls, object_pose, cfg, name: str = "object") -> float:
    """The object (or a scene's neighbour ``name``): a free body at ``object_pose`` with the
    hulls' mass properties and one mesh geom per hull (the trial's contact parameters); returns
    its mass.  A neighbour takes the density (``cfg.object_mass`` is the target's)."""
    mass, com, inertia, iquat = hull_mass_properties(hulls, cfg.object_density, cfg.object_mass if name == "object" else None)
    T = np.asarray(object_pose, dtype=np.float64)
    obj = spec.worldbody.add_body(name=name, pos=T[:3, 3], quat=_quat_wxyz(T[:3, :3]))
    obj.add_freejoint(name=f"{name}_free")
    obj.explicitinertial = True
    obj.mass = mass
    obj.ipos = com
    obj.inertia = inertia
    obj.iquat = iquat
    if cfg.support == "free":  # weightless (its weight carried at its centre of mass) until the fingers have closed
        obj.gravcomp = 1.0
    for i, (v, f) in enumerate(hulls):
        spec.add_mesh(name=f"{name}_hull_{i}", uservert=np.asarray(v, np.float64).ravel(), userface=np.asarray(f, np.int32).ravel())
        g = obj.add_geom(name=f"{name}_hull_{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_hull_{i}")
        g.friction = [cfg.friction, cfg.torsional_friction, 1e-4]
        g.condim = cfg.condim
        g.solref = [max(cfg.contact_timeconst, 2 * cfg.timestep), 1.0]
        g.density = 0.0
        g.contype, g.conaffinity = 1, 3
    return mass


def _add_obstacle(spec, hulls, pose, cfg, k: int) -> None:
    """Static obstacle ``obstacle_k``: a body without joints (fixed in the world) at ``pose`` with one
    mesh geom per hull, colliding as the floor does (with the robot and the objects)."""
    T = np.asarray(pose, dtype=np.float64)
    body = spec.worldbody.add_body(name=f"obstacle_{k}", pos=T[:3, 3], quat=_quat_wxyz(T[:3, :3]))
    for i, (v, f) in enumerate(hulls):
        spec.add_mesh(name=f"obstacle_{k}_hull_{i}", uservert=np.asarray(v, np.float64).ravel(),
                      userface=np.asarray(f, np.int32).ravel())
        g = body.add_geom(name=f"obstacle_{k}_hull_{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"obstacle_{k}_hull_{i}")
        g.friction = [cfg.floor_friction, cfg.torsional_friction, 1e-4]
        g.condim = cfg.condim
        g.contype, g.conaffinity = 1, 3


def _finger_groups(spec, gripper, urdf: Path, drive_force: np.ndarray, hand: str = "flange") -> list:
    """Per finger, the spec bodies that touch the object as that finger; also lifts the finger
    joints' actuator force limits to ``drive_force``."""
    finger_bodies = []
    for fj, f in zip(gripper.finger_joints, drive_force):
        j = spec.joint(fj.name)
        if j is None:
            raise SimulationError(f"finger joint {fj.name!r} of gripper {gripper.name!r} is not in {urdf}")
        # the URDF's <limit effort> becomes the joint's actuator force range in MuJoCo and would cap
        # the finger servo (pybullet's panda.urdf: 20 N); the gripper description's force rules
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-f, f]
        finger_bodies.append(j.parent.name)
    if gripper.pads:  # version 2 names the links that touch the object
        missing = [p for p in gripper.pads if spec.body(p) is None]
        if missing:
            raise SimulationError(f"pad link(s) {missing} of gripper {gripper.name!r} are not in {urdf}")
        finger_bodies = list(gripper.pads)
    # a finger is its pad and every body welded to it (no joint between): the Robotiq's pad box
    # and the inner finger it is screwed to touch the object as one part
    return [_welded_group(spec.body(b), hand) for b in finger_bodies]


def _set_hand_contacts(spec, finger_groups: list, cfg, hand: str = "flange", whole_robot: bool = False,
                       jaw_force: float = 0.0) -> None:
    """The hand's armature (hinges; slide joints light for ``jaw_force``, N), the
    fingers' friction, condim and solref of the trial, and collision bits that keep the hand
    (``whole_robot``: every robot link, an arm's too) from colliding with itself."""
    hand_root = spec.body(hand)
    if hand_root is not None:  # the flange's own joint is the mount's yaw: only the bodies below it
        for j in (j for b in _subtree_bodies(hand_root)[1:] for j in b.joints):
            if j.type == mujoco.mjtJoint.mjJNT_HINGE:
                j.armature = max(float(j.armature), FINGER_ARMATURE_ANGULAR)
            elif j.type == mujoco.mjtJoint.mjJNT_SLIDE:  # a light finger: its mimic, limits and contacts give way
                moved = sum(float(b.mass) for b in _subtree_bodies(j.parent))
                need = jaw_force / FINGER_ACCEL_LINEAR - moved
                if need > 1e-6:
                    j.armature = max(float(j.armature), need)
    # finger pads: friction and condim of the trial
    grouped = {b.name for grp in finger_groups for b in grp}
    for body in spec.bodies:
        if body.name in grouped:
            for g in body.geoms:
                g.friction = [cfg.friction, cfg.torsional_friction, 1e-4]
                g.condim = cfg.condim
                g.solref = [max(cfg.contact_timeconst, 2 * cfg.timestep), 1.0]
    # the hand does not collide with itself (linkages overlap at their pivots; a URDF's own
    # collision filters, e.g. drake:collision_filter_group, are not read by MuJoCo): robot geoms
    # are type 2, touching type 1 (object, floor), which touch both
    if hand_root is not None:
        robot = [b for top in spec.worldbody.bodies if top.name != "object" and not top.name.startswith(("neighbour_", "obstacle_"))
                 for b in _subtree_bodies(top)] if whole_robot else _subtree_bodies(hand_root)
        for g in (g for b in robot for g in b.geoms):
            g.contype, g.conaffinity = 2, 1


def _add_couplings(spec, gripper, cfg) -> None:
    """Joint equalities of the gripper's coupled drive, and every joint equality as stiff as the contacts."""
    # driven joints that move together (a coupled drive with independent joints in its URDF, e.g.
    # the Schunk EGK40's two jaws on one motor): joint equalities from the kinematics table, else
    # the pair of jaws floats along the closing axis under two saturated servos
    for follower, leader, c0, c1 in gripper.drive_coupling():
        eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=follower, name2=leader)
        eq.name = f"drive_coupling_{follower}"
        data = np.zeros(len(eq.data))
        data[:2] = c0, c1
        eq.data = data
    # held joints (a finger's distal joint without <mimic>): locked at 0, their URDF pose, where init
    # measured them; MuJoCo's joint equality without a second joint holds the first at data[0]
    for name in gripper.held:
        if spec.joint(name) is None:
            raise SimulationError(f"held joint {name!r} of gripper {gripper.name!r} is not in its URDF")
        eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=name)
        eq.name = f"held_{name}"
        eq.data = np.zeros(len(eq.data))
    # mimic couplings (MuJoCo turns URDF <mimic> into joint equalities) as stiff as the contacts:
    # the default 20 ms would let a squeezed linkage bend away from its kinematics
    for eq in spec.equalities:
        if eq.type == mujoco.mjtEq.mjEQ_JOINT:
            eq.solref = [max(cfg.contact_timeconst, 2 * cfg.timestep), 1.0]


def _scene_index(model: mujoco.MjModel, gripper, finger_groups: list, mass: float, cfg, n_neighbours: int = 0,
                 mount: Mount = FLOATING, n_obstacles: int = 0) -> SceneIndex:
    """The ids a trial needs in the compiled ``model``; :class:`SimulationError` when a finger has no collision geometry."""

    def jid(name):
        return model.joint(name).id

    body_of_geom = model.geom_bodyid
    obj_id = model.body("object").id
    nb = np.array([model.body(f"neighbour_{k}").id for k in range(n_neighbours)], dtype=int)
    ob = np.array([model.body(f"obstacle_{k}").id for k in range(n_obstacles)], dtype=int)
    others = {0, *nb.tolist(), *ob.tolist()}
    robot_bodies = {i for i in range(model.nbody) if model.body_rootid[i] != obj_id and i not in others}
    finger_ids = [[model.body(b.name).id for b in grp] for grp in finger_groups]
    idx = SceneIndex(
        mount_qpos=np.array([model.jnt_qposadr[jid(n)] for n in mount.joints]),
        mount_dof=np.array([model.jnt_dofadr[jid(n)] for n in mount.joints]),
        mount_act=np.array([model.actuator(f"act_{n}").id for n in mount.joints]),
        finger_qpos=np.array([model.jnt_qposadr[jid(fj.name)] for fj in gripper.finger_joints]),
        finger_dof=np.array([model.jnt_dofadr[jid(fj.name)] for fj in gripper.finger_joints]),
        finger_act=np.array([model.actuator(f"act_{fj.name}").id for fj in gripper.finger_joints]),
        table_q=np.array(gripper.table_q, dtype=np.float64),
        table_opening=np.array(gripper.table_opening, dtype=np.float64),
        table_offset=gripper.tcp_offset(gripper.table_opening),
        closing_sign=np.array(gripper.closing_sign, dtype=np.float64),
        jaw_ratio=np.abs(np.array(gripper.jaw_ratio, dtype=np.float64)),
        couplings=joint_couplings(model),
        object_body=obj_id,
        object_qpos=int(model.jnt_qposadr[jid("object_free")]),
        object_geoms=np.nonzero(body_of_geom == obj_id)[0],
        finger_geoms=[np.nonzero(np.isin(body_of_geom, ids))[0] for ids in finger_ids],
        robot_geoms=np.array([g for g in range(model.ngeom) if body_of_geom[g] in robot_bodies], dtype=int),
        floor_geom=model.geom("floor").id,
        flange_body=model.body(mount.hand).id,
        object_mass=mass,
        weightless=cfg.support == "free",
        neighbour_bodies=nb,
        neighbour_qpos=np.array([model.jnt_qposadr[jid(f"neighbour_{k}_free")] for k in range(n_neighbours)], dtype=int),
        neighbour_geoms=np.nonzero(np.isin(body_of_geom, nb))[0],
        obstacle_geoms=np.nonzero(np.isin(body_of_geom, ob))[0],
    )
    if any(len(g) == 0 for g in idx.finger_geoms):
        raise SimulationError(f"gripper {gripper.name!r}: a finger body has no collision geometry")
    return idx


def hand_bodies(model: mujoco.MjModel, flange: int) -> np.ndarray:
    """Ids of the body ``flange`` and of every body below it (the hand), in model order."""
    sub = np.zeros(model.nbody, bool)
    sub[flange] = True
    for b in range(flange + 1, model.nbody):  # MuJoCo orders parents before children
        sub[b] = sub[model.body_parentid[b]]
    return np.nonzero(sub)[0]


def mount_joint_values(pose: np.ndarray) -> np.ndarray:
    """Mount joints (x, y, z, roll, pitch, yaw) putting the flange (= grasp frame) at ``pose``:
    ``pose = Trans(x, y, z) Rx(roll) Ry(pitch) Rz(yaw)``."""
    q = np.zeros(6)
    q[:3] = pose[:3, 3]
    with warnings.catch_warnings():
        # at pitch ±90° (grasp z along world ±x) roll and yaw share one axis: scipy picks
        # yaw = 0 and warns; the rotation is still exact (tested), and trials never turn it
        warnings.simplefilter("ignore", UserWarning)
        q[3:] = Rotation.from_matrix(pose[:3, :3]).as_euler("XYZ")
    return q


def mount_joint_path(poses: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Mount joints ``(N, 6)`` for flange poses ``(N, 4, 4)`` (or ``(6,)`` for one pose) as close
    to the joint values ``q_ref (6,)`` as the parametrisation allows: of the two Euler XYZ
    solutions of each rotation ((r, p, w) and (r + pi, pi - p, w + pi)), each angle moved by
    whole turns to within pi of ``q_ref``, the one nearer ``q_ref``.  For targets a short way
    from the current joints (a shake): a top grasp has roll ±pi, where ``mount_joint_values``
    would jump between +pi and -pi and the servo would spin the hand a whole turn.

    Near pitch ±90° (grasp z near world ±x) roll and yaw turn about nearly the same axis and a
    rotation about an axis perpendicular to both needs large, opposite roll and yaw motions (the
    joints' Jacobian has determinant cos(pitch)): the mount cannot follow such a path smoothly
    (:meth:`TrialRunner.run` turns such trials away from it)."""
    P = np.asarray(poses, dtype=np.float64)
    single = P.ndim == 2
    P = P.reshape(-1, 4, 4)
    ref = np.asarray(q_ref, dtype=np.float64)[3:]
    a = _euler_xyz(P[:, :3, :3])
    b = np.stack([a[:, 0] + math.pi, math.pi - a[:, 1], a[:, 2] + math.pi], axis=-1)
    a, b = _near(a, ref), _near(b, ref)
    pick_b = np.abs(b - ref).sum(axis=1) < np.abs(a - ref).sum(axis=1)
    out = np.empty((P.shape[0], 6))
    out[:, :3] = P[:, :3, 3]
    out[:, 3:] = np.where(pick_b[:, None], b, a)
    return out[0] if single else out


def _euler_xyz(R: np.ndarray) -> np.ndarray:
    """``(..., 3)`` angles (r, p, w) with ``R = Rx(r) Ry(p) Rz(w)``, p in [-pi/2, pi/2] (the
    branch scipy's ``as_euler("XYZ")`` returns), for rotation matrices ``(..., 3, 3)``."""
    R = np.asarray(R, dtype=np.float64)
    p = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    r = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    w = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([r, p, w], axis=-1)


def _near(angles: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``angles`` shifted by whole turns to lie within pi of ``ref``."""
    return ref + np.mod(angles - ref + math.pi, 2 * math.pi) - math.pi
