"""One close-and-lift trial on a compiled scene: phases and outcome (docs/design.md, "The trial").

Phases: the approach from ``pregrasp_distance`` behind the grasp is swept kinematically (any
penetration of gripper and object or floor → ``collision_at_start``); then, in physics, the
fingers close with a force limit, the mount lifts along world +z, holds, and optionally shakes
(``GraspTrialCfg.shake_mode``: sideways along world x, or the dataset shake along the grasp's
approach axis and about its closing axis).  ``mjData`` is reset for every trial; nothing
is recompiled.

Besides the outcome, a trial measures what ACRONYM stores per grasp: whether the object is still
between both fingers at the end (``object_in_gripper``) and how far it moved relative to the
gripper while closing and while shaking (``motion_closing_*``, ``motion_shaking_*``).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from graspkit.gripper import table_columns, table_openings

from sim_eval.physics.config import GraspTrialCfg
from sim_eval.physics.scene import SceneIndex, apply_couplings, hand_bodies, mount_joint_path, mount_joint_values

__all__ = ["MARGINAL", "label_margins", "TrialResult", "TrialRunner", "PHASES", "TRAJECTORY_KEYS"]

CHUNK = 10  # GraspTrialCfg.chunk_steps's default: physics steps between checks (20 ms at 2 ms)
#: phases of a recorded frame (``trajectory["phase"]`` holds the index)
PHASES = ("approach", "close", "lift", "hold", "shake")
#: what ``run(record=True)`` keeps per trial (see :meth:`TrialRunner.run`)
TRAJECTORY_KEYS = ("t", "phase", "object", "gripper", "opening", "fingers", "link_names", "links",
                   "contact_count", "contact_pos", "contact_force", "contact_dist", "contact_finger")


@dataclass
class TrialResult:
    """What one trial measured."""

    outcome: str
    success: bool
    lift_height: float = 0.0  # rise of the object (m)
    drift_position: float = 0.0  # object motion relative to the gripper after closing (m)
    drift_angle: float = 0.0  # object rotation relative to the gripper after closing (rad)
    left_contact: bool = False  # finger 0 touches the object at the end
    right_contact: bool = False  # finger 1 touches the object at the end
    start_penetration: float = 0.0  # deepest gripper penetration on the approach (m)
    object_in_gripper: bool = False  # at the end of the trial the object touches every finger
    # object motion relative to the gripper frame (its origin's displacement, m, and its rotation
    # angle, rad): from the start to the end of the close, and from the start to the end of the
    # shake (its settle included; 0 when no shake ran).  ACRONYM's object_motion_during_closing_*
    # and object_motion_during_shaking_*.  drift_* span the end of the close to the end of the trial.
    motion_closing_linear: float = 0.0
    motion_closing_angular: float = 0.0
    motion_shaking_linear: float = 0.0
    motion_shaking_angular: float = 0.0
    closing_measured: bool = False  # the close ran (motion_closing_* are measurements, not defaults)
    shaking_measured: bool = False  # the shake ran with the object in the hand (motion_shaking_* measured)
    sim_time: float = 0.0
    wall_time: float = 0.0
    steps: int = 0
    detail: str = ""
    trajectory: dict | None = field(default=None, repr=False)
    # a cluttered scene (neighbours in the model): the farthest any neighbour's middle moved from
    # where it rested, at the end of the trial (m); None without neighbours (not in to_dict then)
    neighbour_motion: float | None = None
    # the arm in the loop: its joints at the grasp (J,; NaN where unreachable) and the hand root
    # link's world pose in MuJoCo there, before closing (4, 4); None without an arm (not in to_dict then)
    arm_joints: list | None = None
    root_link_pose: list | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("trajectory", None)
        for key in ("neighbour_motion", "arm_joints", "root_link_pose"):
            if d[key] is None:
                d.pop(key)
        for key in ("arm_joints", "root_link_pose"):  # NaN (unreachable: none) is null in JSON
            if key in d:
                d[key] = np.where(np.isfinite(np.asarray(d[key], float)), np.asarray(d[key], float), np.nan).tolist()
                d[key] = _nan_to_none(d[key])
        return d


def _nan_to_none(v):
    if isinstance(v, list):
        return [_nan_to_none(x) for x in v]
    return None if isinstance(v, float) and not math.isfinite(v) else v


#: |margin| below this (or a robustness strictly between 0 and 1) marks a label as marginal
MARGINAL = 0.25


def label_margins(results, cfg) -> np.ndarray:
    """How far each trial's measurements were from the thresholds that decided it, in [-1, 1]
    (NaN where no threshold decided it: ``missed``, ``collision_at_start``, ``unstable``):
    ``1 - max(drift / max_drift_position, angle / max_drift_angle, lift shortfall / allowed
    shortfall)``, > 0 for a success (1: the object did not move in the hand), < 0 for a slip,
    -1 for a drop.  A success at 0.1 is one a slightly different physics may call a slip: a
    label a user can filter on (``|margin| < MARGINAL``)."""
    out = np.full(len(results), np.nan)
    allowed = cfg.lift_height * (1.0 - cfg.lift_fraction)
    for i, r in enumerate(results):
        if r.outcome == "dropped":
            out[i] = -1.0
        elif r.outcome in ("success", "slipped"):
            short = max(0.0, cfg.lift_height - r.lift_height) / allowed if allowed > 0 else 0.0
            worst = max(r.drift_position / cfg.max_drift_position, r.drift_angle / cfg.max_drift_angle, short)
            out[i] = float(np.clip(1.0 - worst, -1.0, 1.0))
    return out


#: ``shake_mode="grasp"``: a grasp whose approach (z) has a world-x component above this is run
#: turned 90° about the vertical (see :meth:`TrialRunner.run`)
_TURN_ABOVE = math.sqrt(0.5)
_TURN = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Rz(90°)
_TURN_QUAT = np.array([math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)])  # the same, w x y z


_DROP_CHUNKS = 2  # drop_early_exit: chunks in a row without contact (a bouncing object touches again)


def _mount_pose(q: np.ndarray) -> np.ndarray:
    """The flange pose ``Trans(x, y, z) Rx(r) Ry(p) Rz(w)`` of mount joints ``q``."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("XYZ", q[3:]).as_matrix()
    T[:3, 3] = q[:3]
    return T


def _rot_x(theta: np.ndarray) -> np.ndarray:
    """``(N, 3, 3)`` rotations about x by ``theta (N,)``."""
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((len(theta), 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1], R[:, 1, 2], R[:, 2, 1], R[:, 2, 2] = c, -s, s, c
    return R


def _shake_wave(t: np.ndarray, amplitude: float, frequency: float, duration: float) -> np.ndarray:
    """``amplitude sin(2 pi f t)`` under an envelope that rises from 0 to 1 over the first half
    cycle (raised cosine) and falls back over the last: starts and ends at rest, no velocity step."""
    ramp = min(0.5 / frequency, duration / 2)
    r = np.clip(np.minimum(t, duration - t) / ramp, 0.0, 1.0)
    return amplitude * 0.5 * (1 - np.cos(np.pi * r)) * np.sin(2 * np.pi * frequency * t)


_BAD_QPOS, _BAD_QVEL, _BAD_QACC, _BAD_CTRL = (int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
                                               int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADCTRL))


@dataclass(eq=False)
class _Trial:
    """What the phases of one :meth:`TrialRunner.run` share: set by ``_set_up``, then filled
    in phase by phase (one per trial; the runner's ``mjData`` holds the physics state)."""

    t_wall: float  # perf_counter() at the start of the trial (the result's wall_time)
    pose: np.ndarray  # (4, 4) the grasp as simulated: turned (see run), moved back for a linkage
    opening: float  # m the jaws open to before closing
    qf: np.ndarray  # (D,) driven joint values at that opening
    shift: np.ndarray  # (3,) pad middle at open_length relative to the widest opening (grasp frame)
    q_grasp: np.ndarray  # (6,) mount joints at the grasp
    grasp_shake: bool  # shake_mode "grasp" with the shake on
    traj: dict | None  # record=True: the frames so far (lists, see TrialRunner._packed)
    timing: dict  # per phase: wall time (s); also the runner's last_timing
    phase_steps: dict  # per phase: physics steps; also the runner's last_steps
    steps: int = 0  # physics steps run so far
    target_end: np.ndarray | None = None  # (D,) where the close targets end (held after the close)
    rel_closed: tuple | None = None  # the object relative to the flange at the end of the close
    closing: dict = field(default_factory=dict)  # motion_closing_* of the result
    T0: np.ndarray | None = None  # (4, 4) the object in the gripper frame at the end of the close
    z0: float = 0.0  # the object's height there (m)
    stop: object = None  # drop_early_exit: the check after each chunk of lift, hold and shake
    free_chunks: int = 0  # chunks in a row with the object away from the hand
    left_at: float | None = None  # sim time the object left the hand (drop_early_exit)
    shaking: dict = field(default_factory=dict)  # motion_shaking_* of the result
    neighbours_at: np.ndarray | None = None  # (K, 3) where the scene's neighbours rest at the start


class TrialRunner:
    """Runs trials on one compiled model (one ``mjData``, reset per trial)."""

    def __init__(self, model: mujoco.MjModel, index: SceneIndex, cfg: GraspTrialCfg, finger_speed: float,
                 opening_range: tuple[float, float], object_pose: np.ndarray, open_check_margin: float):
        from sim_eval.physics.scene import route_mujoco_warnings

        route_mujoco_warnings()  # also in worker processes, which unpickle the model
        self.model = model
        self.data = mujoco.MjData(model)
        self.idx = index
        self.cfg = cfg
        self.finger_speed = float(finger_speed)
        self.opening_range = opening_range
        self.object_pose = np.asarray(object_pose, dtype=np.float64)
        self.margin = float(open_check_margin)
        self._robot = np.zeros(model.ngeom, bool)
        self._robot[index.robot_geoms] = True
        self._object = np.zeros(model.ngeom, bool)
        self._object[index.object_geoms] = True
        self._obstacle = np.zeros(model.ngeom, bool)  # what the approach must not penetrate besides the object
        self._obstacle[index.floor_geom] = True
        self._obstacle[index.neighbour_geoms] = True
        self._obstacle[index.obstacle_geoms] = True
        self._finger_of = np.full(model.ngeom, -1)
        for k, geoms in enumerate(index.finger_geoms):
            self._finger_of[geoms] = k
        self._links = hand_bodies(model, index.flange_body)  # recorded with record=True
        self._link_names = np.array([model.body(int(b)).name for b in self._links])
        self._object_dof = int(model.body_dofadr[index.object_body])  # free joint: 6 dofs from here
        self._spin_dofs = slice(self._object_dof + 3, self._object_dof + 6)
        self._finger_limit = np.abs(model.actuator_forcerange[index.finger_act]).min(axis=1)
        self._turned = None  # rotation from the simulated world to the caller's in a turned trial
        self._turned_quat = None
        #: per phase of the last trial: wall time (s) and physics steps (diagnostics for benchmarks)
        self.last_timing: dict[str, float] = {}
        self.last_steps: dict[str, int] = {}

    # --- state helpers -------------------------------------------------------------------

    def _finger_q(self, opening: float) -> np.ndarray:
        """Driven joint values for ``opening`` m, interpolated in the gripper's kinematics table
        (forward kinematics of its URDF: linkages, offsets and opposite-sign jaws included)."""
        return table_columns(opening, self.idx.table_opening, self.idx.table_q)

    def _opening(self) -> float:
        """The jaw opening (m) of the current driven joint values (:func:`table_openings`)."""
        idx = self.idx
        return float(table_openings(self.data.qpos[idx.finger_qpos][None], idx.table_q, idx.table_opening)[0])

    def _hand_offset(self, open_length: float) -> np.ndarray:
        """(3,) where the pad middle is at ``open_length``, relative to the widest opening, in
        the grasp frame: the hand is placed that much back so the pads meet at the grasp point."""
        return table_columns(open_length, self.idx.table_opening, self.idx.table_offset)

    def _set_mount(self, q: np.ndarray) -> None:
        self.data.qpos[self.idx.mount_qpos] = q
        self.data.ctrl[self.idx.mount_act] = q

    def _robot_object(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        """Which of the contacts between geoms ``g1[i]`` and ``g2[i]`` (``mjData.contact``'s
        geom1/geom2) are between a robot geom and an object geom, either way round."""
        return (self._robot[g1] & self._object[g2]) | (self._robot[g2] & self._object[g1])

    def _contacts(self):
        """(deepest robot-object penetration, deepest penetration of the robot into the floor, a
        scene's neighbour or a static obstacle, touching fingers)."""
        d = self.data
        n = d.ncon
        if n == 0:
            return 0.0, 0.0, set()
        g1 = d.contact.geom1[:n]
        g2 = d.contact.geom2[:n]
        dist = d.contact.dist[:n]
        robot_obj = self._robot_object(g1, g2)
        obstacle = self._obstacle
        robot_floor = (self._robot[g1] & obstacle[g2]) | (self._robot[g2] & obstacle[g1])
        pen_obj = float(max(0.0, -dist[robot_obj].min())) if robot_obj.any() else 0.0
        pen_floor = float(max(0.0, -dist[robot_floor].min())) if robot_floor.any() else 0.0
        fingers = set(self._finger_of[g1[robot_obj]]) | set(self._finger_of[g2[robot_obj]])
        fingers.discard(-1)
        return pen_obj, pen_floor, fingers

    def _record(self, traj: dict, phase: int, t: float, opening: float | None = None) -> None:
        """Append the state of the last forward pass to ``traj``: time, phase, object and flange
        poses, opening (of that state: ``opening``, else from qpos), touching fingers, the hand's
        body poses and the robot-object contacts (world points, the normal force on the object
        (N, world vector), the penetration distance (m, < 0 inside), the finger, -1 for other links)."""
        d, idx = self.data, self.idx
        F = self._turned  # None, or the rotation from the simulated world back to the caller's
        traj["t"].append(t)
        traj["phase"].append(phase)
        traj["object"].append(self._world_pose(d.xpos[idx.object_body][None], d.xquat[idx.object_body][None])[0])
        traj["gripper"].append(self._world_pose(d.xpos[idx.flange_body][None], d.xquat[idx.flange_body][None])[0])
        traj["opening"].append(self._opening() if opening is None else opening)
        traj["fingers"].append(sum(1 << int(k) for k in self._contacts()[2]))  # bit k: finger k touches the object
        traj["links"].append(self._world_pose(d.xpos[self._links], d.xquat[self._links]))
        n = d.ncon
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        sel = np.nonzero(self._robot_object(g1, g2))[0]
        f6 = np.zeros(6)
        for i in sel:
            mujoco.mj_contactForce(self.model, d, int(i), f6)
            normal = d.contact.frame[i, :3]  # points from geom1 to geom2
            sign = 1.0 if self._object[g2[i]] else -1.0  # the force on the object
            pos, force = d.contact.pos[i].copy(), sign * f6[0] * normal
            if F is not None:
                pos, force = F @ pos, F @ force
            traj["contact_pos"].append(pos)
            traj["contact_force"].append(force)
            traj["contact_dist"].append(float(d.contact.dist[i]))
            robot_geom = g1[i] if self._robot[g1[i]] else g2[i]
            traj["contact_finger"].append(int(self._finger_of[robot_geom]))
        traj["contact_count"].append(len(sel))

    def _touching(self) -> tuple[set, bool]:
        """(fingers touching the object, whether any gripper link touches it) of the last forward pass."""
        d = self.data
        n = d.ncon
        if n == 0:
            return set(), False
        g1 = d.contact.geom1[:n]
        g2 = d.contact.geom2[:n]
        robot_obj = self._robot_object(g1, g2)
        if not robot_obj.any():
            return set(), False
        fingers = set(np.maximum(self._finger_of[g1[robot_obj]], self._finger_of[g2[robot_obj]]).tolist())
        fingers.discard(-1)
        return fingers, True

    def _relative(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's position (3,) and rotation (3, 3) in the flange frame."""
        d, idx = self.data, self.idx
        Rg = d.xmat[idx.flange_body].reshape(3, 3)
        return Rg.T @ (d.xpos[idx.object_body] - d.xpos[idx.flange_body]), Rg.T @ d.xmat[idx.object_body].reshape(3, 3)

    @staticmethod
    def _motion(a, b) -> tuple[float, float]:
        """(displacement m, rotation angle rad) between two relative poses from :meth:`_relative`."""
        dR = a[1].T @ b[1]
        return float(np.linalg.norm(b[0] - a[0])), float(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)))

    def _world_pose(self, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """Poses ``(B, 7)`` (x y z, quaternion w x y z) of bodies at ``pos (B, 3)``, ``quat (B, 4)``
        in the simulated world, in the caller's world (they differ in a turned trial)."""
        pos, quat = np.array(pos, dtype=np.float64), np.array(quat, dtype=np.float64)
        if self._turned is not None:
            pos = pos @ self._turned.T
            for k in range(len(quat)):
                mujoco.mju_mulQuat(quat[k], self._turned_quat, quat[k].copy())
        return np.concatenate([pos, quat], axis=1)

    def _object_in_gripper(self) -> np.ndarray:
        d = self.data
        Tg = np.eye(4)
        Tg[:3, :3] = d.xmat[self.idx.flange_body].reshape(3, 3)
        Tg[:3, 3] = d.xpos[self.idx.flange_body]
        To = np.eye(4)
        To[:3, :3] = d.xmat[self.idx.object_body].reshape(3, 3)
        To[:3, 3] = d.xpos[self.idx.object_body]
        return np.linalg.inv(Tg) @ To

    def _stable(self) -> bool:
        """False once the state is non-finite, too fast, or MuJoCo had to reset it: MuJoCo
        replaces a NaN/inf qpos/qvel/qacc with the reset state and counts a warning, so the
        NaN itself is never seen here."""
        d = self.data
        w = d.warning.number
        if w[_BAD_QPOS] or w[_BAD_QVEL] or w[_BAD_QACC] or w[_BAD_CTRL]:
            return False
        # a NaN/inf velocity is not within max_speed; a sum is finite only if every term is
        qvel, vmax, spin = d.qvel, self.cfg.max_speed, self._spin_dofs
        if not math.isfinite(qvel.sum() + d.qpos.sum()):
            return False
        if -vmax < qvel.min() and qvel.max() < vmax:  # the common case, checked every chunk
            return True
        fast = np.abs(qvel) >= vmax
        w = qvel[spin]  # the object's angular velocity: its own limit
        fast[spin] = False
        return bool(not fast.any() and w @ w < self.cfg.max_spin ** 2)

    # --- the trial ------------------------------------------------------------------------

    def run(self, pose: np.ndarray, open_length: float, record: bool = False) -> TrialResult:
        """One trial of the grasp ``pose`` (4, 4, world; grasp frame) opened to ``open_length``.

        ``record``: the result's ``trajectory`` holds one frame per approach pose (``t`` < 0, one
        chunk apart) and per chunk of physics: ``t (n,)`` s, ``phase (n,)`` (index in
        :data:`PHASES`), ``object``/``gripper (n, 7)`` object and flange poses (x y z, quaternion
        w x y z), ``opening (n,)`` m, ``fingers (n,)`` (bit k: finger k touches), ``link_names
        (B,)`` and ``links (n, B, 7)`` the hand's bodies, and the robot-object contacts, ragged:
        ``contact_count (n,)``, ``contact_pos (M, 3)``, ``contact_force (M, 3)`` (normal force on
        the object, N), ``contact_dist (M,)`` (m, < 0: penetration), ``contact_finger (M,)`` (-1:
        not a finger).  A physics frame is the state before the chunk's last integration step
        (poses, contacts and forces of one forward pass).  Recording reads the state only: the
        outcome is the same with and without it.

        With ``shake_mode="grasp"``, a grasp whose approach axis is within 45° of world ±x runs
        with object and grasp turned 90° about the world's vertical axis through the origin (the
        mount's roll-pitch-yaw joints lock at grasp z = ±x, where the shake about the closing axis
        would need huge joint motions; floor and gravity are the same after the turn); what it
        records is turned back, and what it measures (heights, motions relative to the gripper,
        contacts) does not change under the turn.

        The phases, in order: :meth:`_set_up`, :meth:`_approach`, :meth:`_close` (with
        :meth:`_closed`), :meth:`_lift_and_hold`, :meth:`_shake`, :meth:`_judge`; what they
        share is one :class:`_Trial`."""
        st = self._set_up(pose, open_length, record)
        out = self._approach(st)
        if out is None:
            out = self._close(st)
        if out is not None:
            return out
        ok, stopped = self._lift_and_hold(st)
        if ok and not stopped and self.cfg.shake:
            ok, stopped = self._shake(st)
        return self._judge(st, ok)

    def _set_up(self, pose: np.ndarray, open_length: float, record: bool) -> _Trial:
        """Reset ``mjData`` and put the object where it rests (both turned for a grasp-shake
        trial near world ±x, see :meth:`run`), the jaws at ``open_length + margin`` and the
        mount's joint values of the grasp (moved back for a linkage whose pad middle at
        ``open_length`` lies elsewhere).  The mount itself is placed by :meth:`_approach`."""
        t_wall = time.perf_counter()
        m, d, cfg, idx = self.model, self.data, self.cfg, self.idx
        timing, phase_steps = {}, {}
        self.last_timing, self.last_steps = timing, phase_steps
        pose = np.asarray(pose, dtype=np.float64)
        mujoco.mj_resetData(m, d)
        op = self.object_pose
        grasp_shake = cfg.shake and cfg.shake_mode == "grasp"
        self._turned = self._turned_quat = None
        if grasp_shake and abs(pose[0, 2]) > _TURN_ABOVE:
            pose, op = self._turn(pose, op)
        self._place_object(op)
        neighbours_at = self._place_neighbours()
        lo, hi = self.opening_range
        # the jaws open the margin wider than the contacts, clipped to the gripper's range (the box
        # model's w); GraspEvaluator.check_grasps refused open lengths outside [0, hi]
        opening = float(np.clip(open_length + self.margin, lo, hi))
        qf = self._finger_q(opening)
        d.qpos[idx.finger_qpos] = qf
        apply_couplings(d.qpos, idx.couplings)  # mimic joints where their leaders put them
        d.ctrl[idx.finger_act] = qf
        shift = self._hand_offset(open_length)
        # along the closing axis (one fixed jaw, one moving: the pad middle slides as they close)
        # the hand is centred on the jaws as they start, each margin / 2 clear of its contact as the
        # box model checked it; the moving jaw then pushes the object onto the fixed one.  Along the
        # approach (a linkage) the pads must reach the contacts' depth when they close on them.
        shift[0] = self._hand_offset(opening)[0]
        if np.abs(shift).max() > 0:  # a linkage or a moving jaw: its pad middle at open_length lies elsewhere
            pose = pose.copy()
            pose[:3, 3] -= pose[:3, :3] @ shift
        # the original trial keeps scipy's angles (bit for bit); a grasp-shake trial takes the same
        # angles (to 1e-15) from the cheaper closed form
        q_grasp = mount_joint_path(pose, np.zeros(6)) if grasp_shake else mount_joint_values(pose)
        traj = {k: [] for k in TRAJECTORY_KEYS if k != "link_names"} if record else None
        return _Trial(t_wall=t_wall, pose=pose, opening=opening, qf=qf, shift=shift, q_grasp=q_grasp,
                      grasp_shake=grasp_shake, traj=traj, timing=timing, phase_steps=phase_steps,
                      neighbours_at=neighbours_at)

    def _turn(self, pose: np.ndarray, op: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``pose`` and the object pose ``op`` turned by 90° about world z (see :meth:`run`)."""
        # the mount's Euler joints lock at grasp z = world ±x; gravity and the floor do not
        # change under a turn about the vertical, so the trial runs turned by 90° about world z
        # (grasp z then near ±y) and records in the caller's world
        turn = np.eye(4)
        turn[:3, :3] = _TURN
        self._turned = _TURN.T.copy()
        self._turned_quat = np.zeros(4)
        mujoco.mju_mat2Quat(self._turned_quat, self._turned.reshape(9))
        return turn @ pose, turn @ op

    def _place_object(self, op: np.ndarray) -> None:
        """The object's free joint at pose ``op`` (4, 4); weightless where it starts for support "free"."""
        d, idx = self.data, self.idx
        d.qpos[idx.object_qpos: idx.object_qpos + 3] = op[:3, 3]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, op[:3, :3].reshape(9))
        d.qpos[idx.object_qpos + 3: idx.object_qpos + 7] = quat
        if idx.weightless:  # support "free": floats, weightless, where it starts until the fingers have closed
            self.model.body_gravcomp[idx.object_body] = 1.0

    def _place_neighbours(self) -> np.ndarray | None:
        """A scene's neighbours where they rest (``mj_resetData`` put them at the compiled poses),
        turned with the object in a turned trial; their positions ``(K, 3)``, None without any."""
        adr = self.idx.neighbour_qpos
        if not len(adr):
            return None
        q = self.data.qpos
        if self._turned is not None:  # the world turned by _TURN (= self._turned.T) about z
            for a in adr:
                q[a: a + 3] = _TURN @ q[a: a + 3]
                quat = np.zeros(4)
                mujoco.mju_mulQuat(quat, _TURN_QUAT, q[a + 3: a + 7].copy())
                q[a + 3: a + 7] = quat
        return q[adr[:, None] + np.arange(3)].copy()

    def _packed(self, traj: dict) -> dict:
        """The recorded frames ``traj`` (lists) as the arrays of :data:`TRAJECTORY_KEYS`."""
        out = {k: np.asarray(v, dtype=np.float64) for k, v in traj.items()}
        for k in ("phase", "fingers", "contact_count", "contact_finger"):
            out[k] = out[k].astype(np.int64)
        out["links"] = out["links"].reshape(-1, len(self._links), 7)
        out["contact_pos"] = out["contact_pos"].reshape(-1, 3)
        out["contact_force"] = out["contact_force"].reshape(-1, 3)
        out["link_names"] = self._link_names.copy()
        return out

    def _result(self, st: _Trial, outcome: str, **kw) -> TrialResult:
        """The trial's result: ``kw`` plus the simulated time, the trajectory (recorded) and the wall time."""
        kw.setdefault("sim_time", self.data.time)
        if st.neighbours_at is not None:
            now = self.data.qpos[self.idx.neighbour_qpos[:, None] + np.arange(3)]
            kw["neighbour_motion"] = float(np.linalg.norm(now - st.neighbours_at, axis=1).max())
        if st.traj is not None and "trajectory" not in kw:
            kw["trajectory"] = self._packed(st.traj)
        st.timing["total"] = time.perf_counter() - st.t_wall
        return TrialResult(outcome=outcome, success=outcome == "success", wall_time=st.timing["total"], **kw)

    def _approach(self, st: _Trial) -> TrialResult | None:
        """Kinematic sweep of the approach: pre-grasp → grasp (recorded at t < 0, one chunk per
        pose); ``collision_at_start`` past ``penetration_tolerance``, else None with the mount at
        the grasp.  The poses differ by a translation only, so they share the grasp's joint angles."""
        m, d, cfg, pose = self.model, self.data, self.cfg, st.pose
        worst = 0.0
        sweep = np.linspace(cfg.pregrasp_distance, 0.0, cfg.approach_checks)
        q = st.q_grasp.copy()
        for j, s in enumerate(sweep):
            q[:3] = pose[:3, 3] - s * pose[:3, 2]
            self._set_mount(q)
            mujoco.mj_forward(m, d)
            pen_obj, pen_floor, _ = self._contacts()
            worst = max(worst, pen_obj, pen_floor)
            if st.traj is not None:
                self._record(st.traj, 0, -(len(sweep) - 1 - j) * cfg.chunk_steps * cfg.timestep)
        if worst > cfg.penetration_tolerance:
            st.timing["approach"] = time.perf_counter() - st.t_wall
            return self._result(st, "collision_at_start", start_penetration=worst,
                                detail=f"penetration {worst * 1000:.1f} mm on the approach")
        self._set_mount(st.q_grasp)
        mujoco.mj_forward(m, d)
        st.timing["approach"] = time.perf_counter() - st.t_wall
        return None

    def _advance(self, st: _Trial, name: str, duration: float, phase: int, targets=None, acts=None, stop=None,
                 every_step: bool | None = None):
        """Run ``duration`` s in whole chunks.  ``targets(fracs) -> (len(fracs), len(acts))``
        control values of actuators ``acts`` at the ends of the steps (``every_step``; None:
        ``control_every_step``) or chunks (else), given as fractions of the phase; ``stop()`` ends
        the phase early when it returns True (checked after every chunk).  Returns (stable, stopped)."""
        m, d, cfg, traj = self.model, self.data, self.cfg, st.traj
        chunk = cfg.chunk_steps
        every_step = cfg.control_every_step if every_step is None else every_step
        t0 = time.perf_counter()
        n_chunks = max(1, int(round(duration / (cfg.timestep * chunk))))
        n_ctrl = n_chunks * chunk if every_step else n_chunks
        table = None if targets is None else targets(np.arange(1, n_ctrl + 1) / n_ctrl)
        ok, stopped, k = True, False, 0
        ctrl = d.ctrl
        if acts is not None and len(acts) and np.array_equal(acts, np.arange(acts[0], acts[0] + len(acts))):
            acts = slice(int(acts[0]), int(acts[0]) + len(acts))  # contiguous: a slice is cheaper
        for c in range(n_chunks):
            if table is not None and not every_step:
                ctrl[acts] = table[c]
            if table is not None and every_step:
                for _ in range(chunk - 1):
                    ctrl[acts] = table[k]
                    mujoco.mj_step(m, d)
                    k += 1
                ctrl[acts] = table[k]
                k += 1
                last = 1
            else:
                last = chunk
            if traj is None:
                mujoco.mj_step(m, d, nstep=last)
            else:  # the same steps; the last one split to record one consistent state
                if last > 1:
                    mujoco.mj_step(m, d, nstep=last - 1)
                mujoco.mj_step1(m, d)  # poses and contacts of the state recorded
                state = (d.time, self._opening())
                mujoco.mj_step2(m, d)  # its contact forces, then the integration
            st.steps += chunk
            if not self._stable():
                ok = False
                break
            if traj is not None:
                self._record(traj, phase, *state)
            if stop is not None and stop():
                stopped = True
                break
        st.timing[name] = st.timing.get(name, 0.0) + time.perf_counter() - t0
        st.phase_steps[name] = st.phase_steps.get(name, 0) + (c + 1) * chunk
        return ok, stopped

    def _close_targets(self, st: _Trial, times: np.ndarray) -> np.ndarray:
        """Driven joint targets ``(len(times), D)`` at ``times`` s into the close: from the open
        values towards closing at the gripper's speed, capped at ``st.target_end``."""
        close_dir = self.idx.closing_sign
        moved = st.qf + close_dir * self.finger_speed * np.asarray(times)[:, None]
        return np.where(close_dir < 0, np.maximum(moved, st.target_end), np.minimum(moved, st.target_end))

    def _close_settled(self) -> bool:
        """The close has settled: every finger servo at its force limit, jaws and object slower
        than ``close_stall_speed`` and every finger touching the object."""
        d, idx, stall = self.data, self.idx, self.cfg.close_stall_speed
        if (np.abs(d.actuator_force[idx.finger_act]) < 0.99 * self._finger_limit).any():
            return False
        if (np.abs(d.qvel[idx.finger_dof]) * idx.jaw_ratio).max() > stall:
            return False
        v = d.qvel[self._object_dof: self._object_dof + 6]
        if v[:3] @ v[:3] > stall ** 2 or v[3:] @ v[3:] > (stall / 0.05) ** 2:
            return False
        return len(self._touching()[0]) == len(idx.finger_geoms)

    def _close(self, st: _Trial) -> TrialResult | None:
        """Close the fingers (phase 1); ``unstable`` or ``missed`` ends the trial here, else
        None with the object gripped (:meth:`_closed`)."""
        cfg, idx = self.cfg, self.idx
        lo = self.opening_range[0]
        # close: each driven joint's target ramps towards closing (the table's direction) at the
        # gripper's speed (joint units per s), to 5 cm / jaw_ratio past its fully closed value: each
        # joint's own share, so the targets together aim D x 5 cm of opening past closed (10 cm for
        # the Franka's two fingers, 5 cm for a one-joint linkage); force-limited servo
        st.target_end = idx.table_q[0] + idx.closing_sign * 0.05 / idx.jaw_ratio
        rel_start = self._relative()
        ok, settled = self._advance(st, "close", cfg.close_duration, 1,
                                    lambda fracs: self._close_targets(st, fracs * cfg.close_duration), idx.finger_act,
                                    self._close_settled if cfg.close_early_exit else None)
        closed_at = lo + 1e-3  # m of opening: the jaws have closed fully (on nothing, or on something thinner)
        if ok and not settled and not self._close_settled() and self._opening() > closed_at:
            # not settled yet (a wide opening still travelling): go on until the jaws settle on the
            # object or close fully, at most their full travel time at the gripper's speed + settling
            travel = max(0.0, st.opening - lo) / max(self.finger_speed * float(np.max(idx.jaw_ratio)), 1e-9)
            extra = travel + cfg.close_settle_duration - cfg.close_duration
            if extra > 0:
                t_close = cfg.close_duration
                ok, _ = self._advance(st, "close", extra, 1, lambda fracs: self._close_targets(st, t_close + fracs * extra),
                                      idx.finger_act, lambda: self._close_settled() or self._opening() <= closed_at)
        if not ok:
            return self._result(st, "unstable", steps=st.steps, detail="simulation diverged while closing")
        return self._closed(st, rel_start)

    def _closed(self, st: _Trial, rel_start) -> TrialResult | None:
        """After the close: the object under gravity, its motion while closing measured
        (``rel_start``: its pose relative to the flange before), ``missed`` unless every finger
        touches it, else None with the grip recorded (``st.T0``, ``st.z0``) and held."""
        d, idx = self.data, self.idx
        if idx.weightless:
            self.model.body_gravcomp[idx.object_body] = 0.0  # under gravity from here on: lift, hold, shake
        _, _, fingers = self._contacts()
        st.rel_closed = self._relative()
        mc_lin, mc_ang = self._motion(rel_start, st.rel_closed)
        st.closing = dict(motion_closing_linear=mc_lin, motion_closing_angular=mc_ang, closing_measured=True)
        if len(fingers) < len(idx.finger_geoms):
            return self._result(st, "missed", steps=st.steps, left_contact=0 in fingers, right_contact=1 in fingers,
                                detail="not every finger touches the object after closing", **st.closing)
        st.T0 = self._object_in_gripper()
        st.z0 = float(d.xpos[idx.object_body][2])
        d.ctrl[idx.finger_act] = st.target_end
        st.stop = (lambda: self._lost(st)) if self.cfg.drop_early_exit else None
        return None

    def _lost(self, st: _Trial) -> bool:
        """``drop_early_exit``'s test after a chunk: the object has been away from the hand (moved
        more than ``max_drift_position`` in the flange frame since the close, touching no gripper
        link) for ``_DROP_CHUNKS`` chunks in a row; sets ``st.left_at``."""
        d, idx = self.data, self.idx
        fb, ob = idx.flange_body, idx.object_body
        dp = (d.xpos[ob] - d.xpos[fb]) @ d.xmat[fb].reshape(3, 3) - st.rel_closed[0]  # object drift in the flange frame
        if dp @ dp <= self.cfg.max_drift_position ** 2 or self._touching()[1]:
            st.free_chunks = 0
            return False
        st.free_chunks += 1
        if st.free_chunks < _DROP_CHUNKS:
            return False
        st.left_at = d.time
        return True

    def _lift_and_hold(self, st: _Trial) -> tuple[bool, bool]:
        """Lift along world +z (cosine ramp, phase 2), then hold (phase 3).  Returns (stable, stopped).
        The lift's target is set every physics step whatever ``control_every_step``: set once per
        20 ms chunk it climbs in stairs of up to 6 mm that the stiff mount servo follows with jerks
        of 26-66 m/s^2 (the ramp itself peaks at 2 m/s^2), and a light hand gripping at a few
        newtons loses an object it holds when lifted smoothly (as the arm's servos lift it)."""
        cfg = self.cfg
        z_grasp, h = st.q_grasp[2], cfg.lift_height

        def lift(fracs):
            return (z_grasp + h * 0.5 * (1 - np.cos(math.pi * np.asarray(fracs, np.float64))))[:, None]

        ok, stopped = self._advance(st, "lift", cfg.lift_duration, 2, lift, self.idx.mount_act[2:3], st.stop,
                                    every_step=True)
        if ok and not stopped:
            ok, stopped = self._advance(st, "hold", cfg.hold_duration, 3, stop=st.stop)
        return ok, stopped

    def _shake(self, st: _Trial) -> tuple[bool, bool]:
        """The shake (phase 4: ``shake_mode``'s, then ``shake_settle_duration`` at rest); the
        object's motion in the hand over it goes to ``st.shaking`` when it was held at the start.
        Returns (stable, stopped)."""
        cfg, idx, q_grasp = self.cfg, self.idx, st.q_grasp
        rel_shake = self._relative()
        held = len(self._touching()[0]) == len(idx.finger_geoms)  # an object already out of the hand is not shaken
        q_hold = q_grasp.copy()
        q_hold[2] = q_grasp[2] + cfg.lift_height  # where the lift ended
        if st.grasp_shake:
            ok, stopped = self._grasp_shake(st, q_hold)
        else:
            x0 = q_grasp[0]
            amp, freq, dur = cfg.shake_amplitude, cfg.shake_frequency, cfg.shake_duration

            def shake(fracs):
                return np.array([[x0 + amp * math.sin(2 * math.pi * freq * (f * dur))] for f in fracs.tolist()])

            ok, stopped = self._advance(st, "shake", dur, 4, shake, idx.mount_act[0:1], st.stop)
        if ok and not stopped and cfg.shake_settle_duration > 0:  # at rest (grasp shake: its last target)
            back = None if st.grasp_shake else (lambda f: np.full((len(f), 1), q_grasp[0]))
            ok, stopped = self._advance(st, "shake", cfg.shake_settle_duration, 4, back, idx.mount_act[0:1], st.stop)
        if ok and held:
            ms_lin, ms_ang = self._motion(rel_shake, self._relative())
            st.shaking = dict(motion_shaking_linear=ms_lin, motion_shaking_angular=ms_ang, shaking_measured=True)
        return ok, stopped

    def _judge(self, st: _Trial, ok: bool) -> TrialResult:
        """The outcome at the end of the trial (``ok``: lift, hold and shake stayed stable):
        ``unstable``, ``dropped``, ``slipped`` or ``success`` from the object's rise and its
        drift in the hand since the close."""
        cfg, d, idx = self.cfg, self.data, self.idx
        if not ok:
            return self._result(st, "unstable", steps=st.steps, detail="simulation diverged while lifting", **st.closing)
        mujoco.mj_forward(self.model, d)
        fingers, _ = self._touching() if st.left_at is None else (set(), False)
        T0, T1 = st.T0, self._object_in_gripper()
        lift_h = float(d.xpos[idx.object_body][2]) - st.z0
        drift_p = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
        dR = T0[:3, :3].T @ T1[:3, :3]
        drift_a = float(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)))
        kw = dict(lift_height=lift_h, drift_position=drift_p, drift_angle=drift_a, left_contact=0 in fingers,
                  right_contact=1 in fingers, object_in_gripper=len(fingers) == len(idx.finger_geoms), steps=st.steps,
                  **st.closing, **st.shaking)
        if st.traj is not None:
            kw["trajectory"] = self._packed(st.traj)
        if st.left_at is not None:
            return self._result(st, "dropped", detail=f"object left the hand at t = {st.left_at:.2f} s (trial ended there)", **kw)
        if lift_h < cfg.lift_fraction * cfg.lift_height:
            outcome = "dropped" if not fingers else "slipped"
            return self._result(st, outcome, detail=f"object rose {lift_h * 100:.1f} cm of {cfg.lift_height * 100:.0f}", **kw)
        if drift_p > cfg.max_drift_position or drift_a > cfg.max_drift_angle:
            return self._result(st, "slipped", detail=f"object moved {drift_p * 1000:.0f} mm / {math.degrees(drift_a):.0f} deg in the hand", **kw)
        return self._result(st, "success", **kw)

    def _grasp_shake(self, st: _Trial, q_hold: np.ndarray):
        """The dataset shake (``shake_mode="grasp"``) from the held pose ``q_hold`` (mount joints):
        along the grasp's approach axis (z) and about its closing axis (x) through the pad middle
        (``st.shift`` from the flange, grasp frame), the angular one ``shake_angular_delay`` after
        the linear one starts.  Returns :meth:`_advance`'s (stable, stopped)."""
        cfg, idx, shift = self.cfg, self.idx, st.shift
        T = _mount_pose(q_hold)
        R = T[:3, :3]
        approach = R[:, 2]
        centre = T[:3, 3] + R @ shift  # the pad middle, lifted with the hand
        lin_dur, ang_dur = cfg.shake_linear_duration, cfg.shake_angular_duration
        delay = lin_dur if cfg.shake_angular_delay is None else cfg.shake_angular_delay
        total = max(lin_dur, delay + ang_dur)
        if total <= 0:
            return True, False

        def shake(fracs):
            t = fracs * total
            s = _shake_wave(t, cfg.shake_linear_amplitude, cfg.shake_linear_frequency, lin_dur) if lin_dur > 0 else 0 * t
            theta = _shake_wave(t - delay, cfg.shake_angular_amplitude, cfg.shake_angular_frequency, ang_dur) \
                if ang_dur > 0 else 0 * t
            Rs = R @ _rot_x(theta)
            pos = centre + s[:, None] * approach - Rs @ shift
            poses = np.tile(np.eye(4), (len(fracs), 1, 1))
            poses[:, :3, :3] = Rs
            poses[:, :3, 3] = pos
            return mount_joint_path(poses, q_hold)

        return self._advance(st, "shake", total, 4, shake, idx.mount_act, st.stop)
