"""The MuJoCo scene of one (object, gripper): merged URDF + object hulls + floor, from specs.

The robot is the URDF that :mod:`assembly` merges from ``data/mounts/floating_6dof.urdf`` (the
``arm``) and the gripper's URDF (the ``hand``), attached at the mount's ``flange`` through the
inverse of the gripper's TCP transform: the flange frame *is* the grasp frame, so a grasp pose
maps straight to the six mount joints.  Physics constants live in :class:`GraspTrialCfg`.
"""
from __future__ import annotations

import contextlib
import logging
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from graspkit.cache import cache_dir
from graspkit.gripper import GripperDescription

from .config import FINGER_KP, FINGER_KV, MOUNT_KP_ANGULAR, MOUNT_KP_LINEAR, MOUNT_KV_ANGULAR, MOUNT_KV_LINEAR, GraspTrialCfg
from .errors import SimulationError

log = logging.getLogger(__name__)

__all__ = ["MOUNT_URDF", "MOUNT_JOINTS", "SceneIndex", "robot_urdf", "hull_mass_properties", "build_scene",
           "check_gripper"]

MOUNT_URDF = Path(__file__).resolve().parent.parent / "data" / "mounts" / "floating_6dof.urdf"
MOUNT_JOINTS = ("mount_x_joint", "mount_y_joint", "mount_z_joint", "mount_roll_joint", "mount_pitch_joint", "mount_yaw_joint")



@dataclass
class SceneIndex:
    """Ids into the compiled model that a trial needs."""

    mount_qpos: np.ndarray  # (6,) qpos addresses of the mount joints
    mount_dof: np.ndarray  # (6,)
    mount_act: np.ndarray  # (6,) actuator ids
    finger_qpos: np.ndarray  # (n_fingers,)
    finger_dof: np.ndarray
    finger_act: np.ndarray
    finger_gain: np.ndarray  # opening = finger_offset + sum(gain * q)
    object_body: int
    object_qpos: int  # free joint: 7 qpos from here
    object_geoms: np.ndarray
    finger_geoms: list = field(default_factory=list)  # one array of geom ids per finger
    robot_geoms: np.ndarray = None
    floor_geom: int = -1
    flange_body: int = -1
    object_mass: float = 0.0
    finger_offset: float = 0.0  # m, the opening at q = 0


def _log_mujoco_warning(message: str) -> None:
    log.info("MuJoCo: %s", message.strip())


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to logging (info level: a trial that blows up reports ``unstable``
    itself) instead of MuJoCo's default, which appends to ``MUJOCO_LOG.TXT`` in the current
    folder, outside any output folder the user named.  A per-process setting of MuJoCo; idempotent."""
    if mujoco.get_mju_user_warning() is not _log_mujoco_warning:
        mujoco.set_mju_user_warning(_log_mujoco_warning)


def _robot_manager(gripper: GripperDescription):
    from assembly import URDFAssemblyManager

    mgr = URDFAssemblyManager(robot_name=f"floating_{gripper.name}")
    mgr.name_case = {"joint": "original", "link": "original"}
    if not mgr.add_component("arm", MOUNT_URDF, attach_link="flange"):
        raise SimulationError(f"the mount URDF {MOUNT_URDF} was rejected (see the error log)")
    if not mgr.add_component("hand", gripper.urdf_path, transform=np.linalg.inv(gripper.tcp), root_link=gripper.root_link):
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

    mgr = _robot_manager(gripper)
    root = Path(out_root) if out_root is not None else cache_dir("robots")
    sig = mgr.signature("robot.urdf")
    final = root / f"{_safe(gripper.name)}-{sig[:16]}"
    path = final / "robot.urdf"
    if output_is_current(path, sig):
        return path
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=root))
    try:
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
) -> tuple[mujoco.MjModel, SceneIndex]:
    """Compile the scene: robot from the merged URDF, the object as a free body whose collision
    geoms are ``hulls`` (object frame), resting at ``object_pose``, and a floor at z = 0."""
    route_mujoco_warnings()
    with robot_model_file(gripper) as urdf:
        return _build_scene(gripper, urdf, hulls, object_pose, cfg)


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


def _build_scene(gripper, urdf: Path, hulls, object_pose, cfg) -> tuple[mujoco.MjModel, SceneIndex]:
    try:
        spec = mujoco.MjSpec.from_file(str(urdf))
    except Exception as exc:
        raise SimulationError(f"MuJoCo cannot load the merged robot {urdf}: {exc}") from exc
    opt = spec.option
    opt.timestep = cfg.timestep
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cfg.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.impratio = cfg.impratio
    opt.noslip_iterations = cfg.noslip_iterations
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for body in spec.bodies:  # the floating robot is weightless: the servos only carry the object
        if body.name not in ("world",):
            body.gravcomp = 1.0
    finger_force = cfg.finger_force if cfg.finger_force is not None else gripper.actuation.max_finger_force

    # actuators: position servos on the mount, force-limited position servos on the fingers
    for name in MOUNT_JOINTS:
        act = spec.add_actuator(name=f"act_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        linear = name in MOUNT_JOINTS[:3]
        act.set_to_position(kp=MOUNT_KP_LINEAR if linear else MOUNT_KP_ANGULAR, kv=MOUNT_KV_LINEAR if linear else MOUNT_KV_ANGULAR)
        act.ctrllimited = 0
    for fj in gripper.finger_joints:
        act = spec.add_actuator(name=f"act_{fj.name}", target=fj.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=FINGER_KP, kv=FINGER_KV)
        act.ctrllimited = 0
        act.forcelimited = 1
        act.forcerange = [-finger_force, finger_force]

    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05])
    floor.friction = [cfg.floor_friction, cfg.torsional_friction, 1e-4]
    floor.condim = cfg.condim

    mass, com, inertia, iquat = hull_mass_properties(hulls, cfg.object_density, cfg.object_mass)
    T = np.asarray(object_pose, dtype=np.float64)
    obj = spec.worldbody.add_body(name="object", pos=T[:3, 3], quat=_quat_wxyz(T[:3, :3]))
    obj.add_freejoint(name="object_free")
    obj.explicitinertial = True
    obj.mass = mass
    obj.ipos = com
    obj.inertia = inertia
    obj.iquat = iquat
    for i, (v, f) in enumerate(hulls):
        spec.add_mesh(name=f"object_hull_{i}", uservert=np.asarray(v, np.float64).ravel(), userface=np.asarray(f, np.int32).ravel())
        g = obj.add_geom(name=f"object_hull_{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"object_hull_{i}")
        g.friction = [cfg.friction, cfg.torsional_friction, 1e-4]
        g.condim = cfg.condim
        g.solref = [max(cfg.contact_timeconst, 2 * cfg.timestep), 1.0]
        g.density = 0.0

    # finger pads: friction and condim of the trial
    finger_bodies = []
    for fj in gripper.finger_joints:
        j = spec.joint(fj.name)
        if j is None:
            raise SimulationError(f"finger joint {fj.name!r} of gripper {gripper.name!r} is not in {urdf}")
        # the URDF's <limit effort> becomes the joint's actuator force range in MuJoCo and would cap
        # the finger servo (pybullet's panda.urdf: 20 N); the gripper description's force rules
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-finger_force, finger_force]
        finger_bodies.append(j.parent.name)
    for body in spec.bodies:
        if body.name in finger_bodies:
            for g in body.geoms:
                g.friction = [cfg.friction, cfg.torsional_friction, 1e-4]
                g.condim = cfg.condim
                g.solref = [max(cfg.contact_timeconst, 2 * cfg.timestep), 1.0]
    try:
        model = spec.compile()
    except Exception as exc:
        raise SimulationError(f"MuJoCo failed to compile the scene for {gripper.name}: {exc}") from exc

    def jid(name):
        return model.joint(name).id

    body_of_geom = model.geom_bodyid
    obj_id = model.body("object").id
    robot_bodies = {i for i in range(model.nbody) if model.body_rootid[i] != obj_id and i != 0}
    finger_ids = [model.body(b).id for b in finger_bodies]
    idx = SceneIndex(
        mount_qpos=np.array([model.jnt_qposadr[jid(n)] for n in MOUNT_JOINTS]),
        mount_dof=np.array([model.jnt_dofadr[jid(n)] for n in MOUNT_JOINTS]),
        mount_act=np.array([model.actuator(f"act_{n}").id for n in MOUNT_JOINTS]),
        finger_qpos=np.array([model.jnt_qposadr[jid(fj.name)] for fj in gripper.finger_joints]),
        finger_dof=np.array([model.jnt_dofadr[jid(fj.name)] for fj in gripper.finger_joints]),
        finger_act=np.array([model.actuator(f"act_{fj.name}").id for fj in gripper.finger_joints]),
        finger_gain=np.array([fj.gain for fj in gripper.finger_joints], dtype=np.float64),
        finger_offset=float(gripper.opening_offset),
        object_body=obj_id,
        object_qpos=int(model.jnt_qposadr[jid("object_free")]),
        object_geoms=np.nonzero(body_of_geom == obj_id)[0],
        finger_geoms=[np.nonzero(body_of_geom == b)[0] for b in finger_ids],
        robot_geoms=np.array([g for g in range(model.ngeom) if body_of_geom[g] in robot_bodies], dtype=int),
        floor_geom=model.geom("floor").id,
        flange_body=model.body("flange").id,
        object_mass=mass,
    )
    if any(len(g) == 0 for g in idx.finger_geoms):
        raise SimulationError(f"gripper {gripper.name!r}: a finger body has no collision geometry")
    return model, idx
