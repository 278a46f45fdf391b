"""Inverse kinematics of a robot arm for grasps: the hand root link's pose, with joint limits, by
mink (differential IK on MuJoCo, a QP per step solved by daqp).

:func:`load_arm` compiles the robot (any URDF: an arm with its gripper merged by ``graspkit
assemble`` or by hand) in MuJoCo through the assembly (meshes MuJoCo cannot read converted,
``package://`` resolved, every link kept as a body), with its base at a world pose; the arm's
joints are the hinge and slide joints on the chain from the base to the hand root link (the
gripper's own joints lie below it and do not move it).  :func:`solve_ik` drives the hand root to a
target pose from a seed configuration; :func:`reach` solves many targets, with seeded restarts
where the seed does not converge.  A solution is accepted within ``pos_tol`` (1 mm) and
``rot_tol`` (0.5 deg) of its target, inside the joint limits.
"""
from __future__ import annotations

import logging
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from graspkit.errors import InputError

from sim_eval.errors import SimulationError

log = logging.getLogger(__name__)

__all__ = ["ArmModel", "IKResult", "load_arm", "arm_model", "mujoco_copy", "solve_ik", "reach", "hand_pose",
           "approach_penetration", "check_seed", "limit_margin", "manipulability", "reach_costs", "REACH_WEIGHT"]

#: weight of the reachability cost (0..1, :func:`reach_costs`) added to the generator's cost (each of
#: its three terms about 0..1) when an arm ranks the grasps
REACH_WEIGHT = 1.0


@dataclass
class ArmModel:
    """A robot compiled for IK: the model, the hand root body, the arm's joints and where they sit in qpos."""

    model: mujoco.MjModel
    hand_body: int
    joint_names: list[str]
    qpos_adr: np.ndarray  # (J,)
    lower: np.ndarray  # (J,)
    upper: np.ndarray  # (J,)
    base_pose: np.ndarray  # (4, 4) world
    urdf: str = ""
    hand_link: str = ""
    arm_geoms: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # the arm's links above the hand
    obstacle_geoms: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # table and objects
    data: Any = field(default=None, repr=False)

    def __post_init__(self):
        if self.data is None:
            self.data = mujoco.MjData(self.model)


@dataclass
class IKResult:
    q: np.ndarray  # (J,) the arm's joints (NaN where not ok)
    ok: bool
    position_error: float  # m
    rotation_error: float  # rad
    iterations: int


def _own_block(record: logging.LogRecord) -> bool:
    """False for the assembly's note that a merged robot's own ``<mujoco>`` block is not carried over."""
    return "are not carried into the assembly" not in record.getMessage()


def mujoco_copy(urdf: Path, folder: Path) -> Path:
    """The robot through the assembly: one component, meshes MuJoCo reads, every link a body."""
    from assembly import URDFAssemblyManager

    mgr = URDFAssemblyManager(robot_name="arm")
    # a root no robot has: the assembly's own "base_link" would collide with a merged robot's and
    # rename its links (a warning per object, and link names that no longer match the URDF's)
    mgr.ROOT_LINK = "graspkit_mujoco_root"
    mgr.name_case = {"joint": "original", "link": "original"}
    mgr.mujoco_meshes = True
    mgr.missing_visuals = "drop"  # a warning naming each: the arm's collision geometry is what is simulated
    quiet = logging.getLogger("assembly.manager")
    quiet.addFilter(_own_block)
    try:
        if not mgr.add_component("arm", urdf):
            raise InputError(f"robot URDF {urdf} was rejected by the assembly (see the error log)")
        out = folder / "robot.urdf"
        mgr.merge_urdfs(str(out), use_signature_check=False)
    finally:
        quiet.removeFilter(_own_block)
    return out


def load_arm(urdf: str | Path, hand_link: str, base_pose: Any = None, obstacles=(), table_z: float | None = None) -> ArmModel:
    """The robot of ``urdf`` with its base at ``base_pose`` (4, 4 world; identity by default), for
    IK of link ``hand_link``; ``obstacles`` (each ``(hulls, pose)``: an object's convex hulls in its
    frame and its world pose) and a table top at ``table_z`` (a plane) are static geoms the arm's
    links are checked against (:func:`approach_penetration`).  :class:`InputError` for a missing
    link or a hand no joint moves."""
    with tempfile.TemporaryDirectory(prefix="graspkit-arm-") as tmp:
        return arm_model(mujoco_copy(Path(urdf), Path(tmp)), urdf, hand_link, base_pose, obstacles, table_z)


def arm_model(mujoco_urdf: Path, source: str | Path, hand_link: str, base_pose: Any = None, obstacles=(),
              table_z: float | None = None) -> ArmModel:
    """:func:`load_arm` on ``mujoco_urdf``, the MuJoCo-ready copy of ``source`` (:func:`mujoco_copy`)."""
    from sim_eval.physics.scene import hand_bodies, place_roots

    T = np.eye(4) if base_pose is None else np.asarray(base_pose, np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"base_pose must be a finite (4, 4) transform, got shape {T.shape}")
    try:
        spec = mujoco.MjSpec.from_file(str(mujoco_urdf))
    except Exception as exc:
        raise SimulationError(f"MuJoCo cannot load the robot {source}: {exc}") from exc
    place_roots(spec, T)  # the robot's base sits at base_pose
    if spec.body(hand_link) is None:
        raise InputError(f"link {hand_link!r} is not in {source} (its links: {', '.join(b.name for b in spec.bodies[1:][:12])}"
                         "...); for a gripper on an arm give the gripper.yaml `graspkit gripper init ROBOT.urdf "
                         "--root-link HAND_ROOT` writes for the hand in the robot")
    _add_obstacles(spec, obstacles, table_z)
    model = spec.compile()
    hand = model.body(hand_link).id
    chain, b = [], hand
    while b > 0:
        chain.append(b)
        b = model.body_parentid[b]
    moving = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = [j for j in range(model.njnt) if int(model.jnt_bodyid[j]) in set(chain) and int(model.jnt_type[j]) in moving]
    if not joints:
        raise InputError(f"no joint of {source} moves link {hand_link!r}: it is not a hand on an arm")
    rng = model.jnt_range[joints].copy()
    limited = model.jnt_limited[joints].astype(bool)
    rng[~limited] = [-2 * math.pi, 2 * math.pi]
    below = np.zeros(model.nbody, bool)  # the hand: its root and every body under it
    below[hand_bodies(model, hand)] = True
    gb = model.geom_bodyid
    obstacle = np.array([model.geom(g).name == "ik_table" or model.body(gb[g]).name.startswith("ik_obstacle_")
                         for g in range(model.ngeom)], bool)
    arm_geoms = np.array([g for g in range(model.ngeom) if not obstacle[g] and gb[g] > 0 and not below[gb[g]]], int)
    return ArmModel(model, hand, [model.joint(j).name for j in joints], model.jnt_qposadr[joints].astype(int),
                    rng[:, 0], rng[:, 1], T, str(source), hand_link, arm_geoms, np.nonzero(obstacle)[0])


def _add_obstacles(spec, obstacles, table_z) -> None:
    """Static obstacle geoms in the world: the table plane and each object's hulls (contype 4,
    conaffinity 4: only the arm's geoms, set to meet them, collide with them)."""
    from sim_eval.physics.scene import _quat_wxyz

    for g in spec.geoms:  # the robot's own geoms meet only the obstacles
        g.contype, g.conaffinity = 4, 0
    if table_z is not None:
        spec.worldbody.add_geom(name="ik_table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1],
                                pos=[0, 0, float(table_z)], contype=0, conaffinity=4)
    for k, (hulls, pose) in enumerate(obstacles):
        P = np.asarray(pose, np.float64)
        body = spec.worldbody.add_body(name=f"ik_obstacle_{k}", pos=P[:3, 3], quat=_quat_wxyz(P[:3, :3]))
        for i, (hv, hf) in enumerate(hulls):
            spec.add_mesh(name=f"ik_obstacle_{k}_{i}", uservert=np.asarray(hv, np.float64).ravel(),
                          userface=np.asarray(hf, np.int32).ravel())
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"ik_obstacle_{k}_{i}", contype=0, conaffinity=4)


def approach_penetration(arm: ArmModel, q_from: np.ndarray, q_to: np.ndarray, steps: int = 10) -> float:
    """The deepest penetration (m, 0: none) of the arm's links above the hand into the table or an
    obstacle, over ``steps + 1`` configurations from ``q_from`` to ``q_to`` (straight in joint space)."""
    if not len(arm.obstacle_geoms):
        return 0.0
    m, d = arm.model, arm.data
    arm_g = np.zeros(m.ngeom, bool)
    arm_g[arm.arm_geoms] = True
    obst = np.zeros(m.ngeom, bool)
    obst[arm.obstacle_geoms] = True
    worst = 0.0
    for s in np.linspace(0.0, 1.0, steps + 1):
        d.qpos[:] = m.qpos0
        d.qpos[arm.qpos_adr] = (1 - s) * np.asarray(q_from) + s * np.asarray(q_to)
        mujoco.mj_forward(m, d)
        n = d.ncon
        if not n:
            continue
        g1, g2, dist = d.contact.geom1[:n], d.contact.geom2[:n], d.contact.dist[:n]
        sel = (arm_g[g1] & obst[g2]) | (arm_g[g2] & obst[g1])
        if sel.any():
            worst = max(worst, float(-dist[sel].min()))
    return max(0.0, worst)


def hand_pose(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """The hand root link's world pose (4, 4) at the arm's joints ``q`` (MuJoCo's forward kinematics)."""
    d = arm.data
    d.qpos[:] = arm.model.qpos0
    d.qpos[arm.qpos_adr] = q
    mujoco.mj_kinematics(arm.model, d)
    P = np.eye(4)
    P[:3, :3] = d.xmat[arm.hand_body].reshape(3, 3)
    P[:3, 3] = d.xpos[arm.hand_body]
    return P


def _errors(P: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    dR = P[:3, :3].T @ target[:3, :3]
    return float(np.linalg.norm(P[:3, 3] - target[:3, 3])), float(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)))


def solve_ik(arm: ArmModel, target: np.ndarray, seed: np.ndarray, pos_tol: float = 1e-3,
             rot_tol: float = math.radians(0.5), max_iters: int = 300, dt: float = 0.05) -> IKResult:
    """The arm's joints putting the hand root at ``target`` (4, 4 world), from ``seed`` (J,):
    mink's FrameTask on the hand root body and its ConfigurationLimit (the joint limits), daqp."""
    import mink

    T = np.asarray(target, np.float64)
    cfg = mink.Configuration(arm.model)
    q = arm.model.qpos0.copy()
    q[arm.qpos_adr] = np.clip(seed, arm.lower, arm.upper)
    cfg.update(q)
    task = mink.FrameTask(frame_name=arm.model.body(arm.hand_body).name, frame_type="body",
                          position_cost=1.0, orientation_cost=0.2, lm_damping=1e-3)
    task.set_target(mink.SE3.from_matrix(T))
    limits = [mink.ConfigurationLimit(arm.model)]
    pe = re = math.inf
    for it in range(max_iters):
        pe, re = _errors(hand_pose(arm, cfg.q[arm.qpos_adr]), T)
        if pe <= pos_tol and re <= rot_tol:
            qa = cfg.q[arm.qpos_adr].copy()
            return IKResult(qa, True, pe, re, it)
        vel = mink.solve_ik(cfg, [task], dt, solver="daqp", damping=1e-6, limits=limits)
        cfg.integrate_inplace(vel, dt)
    return IKResult(np.full(len(arm.qpos_adr), np.nan), False, pe, re, max_iters)


def reach(arm: ArmModel, targets: np.ndarray, seed: np.ndarray, restarts: int = 4, rng_seed: int = 0,
          **kw) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IK for each target ``(N, 4, 4)`` from ``seed``, then from up to ``restarts`` random
    configurations within the limits (seeded) where it did not converge: ``(q (N, J), NaN where
    unreachable; ok (N,); errors (N, 2) position m, rotation rad of the best try)``."""
    rng = np.random.default_rng(rng_seed)
    P = np.asarray(targets, np.float64).reshape(-1, 4, 4)
    Q = np.full((len(P), len(arm.qpos_adr)), np.nan)
    ok = np.zeros(len(P), bool)
    err = np.full((len(P), 2), np.inf)
    for i, T in enumerate(P):
        starts = [np.asarray(seed, np.float64)] + [rng.uniform(arm.lower, arm.upper) for _ in range(restarts)]
        for s in starts:
            r = solve_ik(arm, T, s, **kw)
            if r.position_error + r.rotation_error < err[i].sum():
                err[i] = r.position_error, r.rotation_error
            if r.ok:
                Q[i], ok[i] = r.q, True
                break
    return Q, ok, err


def check_seed(arm: ArmModel, seed) -> np.ndarray:
    """``seed`` as the arm's ``J`` joint values (float64), or :class:`InputError`: the wrong count,
    a value that is not finite, or one outside its joint's limits (the IK would start from a
    configuration the robot cannot take)."""
    try:
        q = np.asarray(seed, np.float64).reshape(-1)
    except (TypeError, ValueError):
        q = np.zeros(0)
    names = arm.joint_names
    if q.shape != (len(names),) or not np.isfinite(q).all():
        raise InputError(f"robot_seed must be {len(names)} finite joint values ({', '.join(names)}), got "
                         f"{np.asarray(seed, dtype=object).tolist()}")
    bad = np.nonzero((q < arm.lower - 1e-9) | (q > arm.upper + 1e-9))[0]
    if bad.size:
        j = int(bad[0])
        raise InputError(f"robot_seed: {names[j]} = {q[j]:g} is outside its limits [{arm.lower[j]:g}, {arm.upper[j]:g}] "
                         f"({bad.size} of {len(names)} joints outside)")
    return q


def limit_margin(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """How far the arm's joints ``q (..., J)`` are from their limits: per configuration the smallest
    over the joints of ``min(q - lower, upper - q) / ((upper - lower) / 2)``, 1 with every joint
    mid-range, 0 with one at a limit (unlimited joints count over +-2 pi)."""
    q = np.asarray(q, np.float64)
    half = 0.5 * (arm.upper - arm.lower)
    return np.clip(np.minimum(q - arm.lower, arm.upper - q) / half, 0.0, 1.0).min(axis=-1)


def manipulability(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """Yoshikawa's manipulability ``sqrt(det(J J^T))`` of the hand root body (its 6 x J Jacobian in
    the world, MuJoCo's ``mj_jacBody``, metres and radians) at each configuration ``q (N, J)``;
    0 at a singularity."""
    m, d = arm.model, arm.data
    dofs = m.jnt_dofadr[[m.joint(n).id for n in arm.joint_names]]
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    out = []
    for row in np.asarray(q, np.float64).reshape(-1, len(dofs)):
        d.qpos[:] = m.qpos0
        d.qpos[arm.qpos_adr] = row
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacBody(m, d, jp, jr, arm.hand_body)
        J = np.vstack([jp[:, dofs], jr[:, dofs]])
        out.append(math.sqrt(max(0.0, float(np.linalg.det(J @ J.T)))) if J.shape[1] >= 6 else
                   math.sqrt(max(0.0, float(np.linalg.det(J.T @ J)))))
    return np.array(out)


def reach_costs(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """The reachability cost (0..1, lower is better) of the arm's grasp configurations ``q (N, J)``
    (rows of NaN: unreachable, cost NaN): ``0.5 (1 - limit_margin) + 0.5 (1 - w / w_max)``, ``w``
    the manipulability and ``w_max`` the largest among the reachable rows (a grasp far from the
    joint limits, the arm far from a singularity, costs least)."""
    q = np.asarray(q, np.float64).reshape(-1, len(arm.joint_names))
    out = np.full(len(q), np.nan)
    ok = np.isfinite(q).all(axis=1)
    if ok.any():
        w = manipulability(arm, q[ok])
        top = w.max()
        rel = w / top if top > 0 else np.zeros_like(w)
        out[ok] = 0.5 * (1.0 - limit_margin(arm, q[ok])) + 0.5 * (1.0 - rel)
    return out
