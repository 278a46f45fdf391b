"""One close-and-lift trial on a compiled scene: phases and outcome (docs/design.md, "The trial").

Phases: the approach from ``pregrasp_distance`` behind the grasp is swept kinematically (any
penetration of gripper and object or floor → ``collision_at_start``); then, in physics, the
fingers close with a force limit, the mount lifts along world +z, holds, and optionally shakes.
``mjData`` is reset for every trial; nothing is recompiled.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .config import GraspTrialCfg
from .replay import hand_bodies
from .scene import SceneIndex, apply_couplings

__all__ = ["TrialResult", "TrialRunner", "mount_joint_values", "PHASES", "TRAJECTORY_KEYS"]

CHUNK = 10  # physics steps between control updates and checks (20 ms at 2 ms)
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
    sim_time: float = 0.0
    wall_time: float = 0.0
    steps: int = 0
    detail: str = ""
    trajectory: dict | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("trajectory", None)
        return d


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


_BAD_STATE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                       mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)


class TrialRunner:
    """Runs trials on one compiled model (one ``mjData``, reset per trial)."""

    def __init__(self, model: mujoco.MjModel, index: SceneIndex, cfg: GraspTrialCfg, finger_speed: float,
                 opening_range: tuple[float, float], object_pose: np.ndarray, open_check_margin: float):
        from .scene import route_mujoco_warnings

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
        self._finger_of = np.full(model.ngeom, -1)
        for k, geoms in enumerate(index.finger_geoms):
            self._finger_of[geoms] = k
        self._links = hand_bodies(model, index.flange_body)  # recorded with record=True
        self._link_names = np.array([model.body(int(b)).name for b in self._links])

    # --- state helpers -------------------------------------------------------------------

    def _finger_q(self, opening: float) -> np.ndarray:
        """Driven joint values for ``opening`` m, interpolated in the gripper's kinematics table
        (forward kinematics of its URDF: linkages, offsets and opposite-sign jaws included)."""
        idx = self.idx
        return np.array([np.interp(opening, idx.table_opening, idx.table_q[:, k]) for k in range(idx.table_q.shape[1])])

    def _opening(self) -> float:
        """The jaw opening (m) of the current driven joint values: each joint's opening in the
        table, averaged (linear past the table's ends)."""
        idx = self.idx
        q = self.data.qpos[idx.finger_qpos]
        out = 0.0
        for k in range(len(q)):
            col, op = idx.table_q[:, k], idx.table_opening
            order = np.argsort(col)
            c, o = col[order], op[order]
            if q[k] < c[0]:
                v = o[0] + (q[k] - c[0]) * (o[1] - o[0]) / (c[1] - c[0])
            elif q[k] > c[-1]:
                v = o[-1] + (q[k] - c[-1]) * (o[-1] - o[-2]) / (c[-1] - c[-2])
            else:
                v = np.interp(q[k], c, o)
            out += v
        return float(out / len(q))

    def _hand_offset(self, open_length: float) -> np.ndarray:
        """(3,) where the pad middle is at ``open_length``, relative to the widest opening, in
        the grasp frame: the hand is placed that much back so the pads meet at the grasp point."""
        idx = self.idx
        o = float(np.clip(open_length, idx.table_opening[0], idx.table_opening[-1]))
        return np.array([np.interp(o, idx.table_opening, idx.table_offset[:, k]) for k in range(3)])

    def _set_mount(self, q: np.ndarray) -> None:
        self.data.qpos[self.idx.mount_qpos] = q
        self.data.ctrl[self.idx.mount_act] = q

    def _contacts(self):
        """(deepest robot-object penetration, deepest robot-floor penetration, touching fingers)."""
        d = self.data
        n = d.ncon
        if n == 0:
            return 0.0, 0.0, set()
        g1 = d.contact.geom1[:n]
        g2 = d.contact.geom2[:n]
        dist = d.contact.dist[:n]
        robot_obj = (self._robot[g1] & self._object[g2]) | (self._robot[g2] & self._object[g1])
        floor = self.idx.floor_geom
        robot_floor = (self._robot[g1] & (g2 == floor)) | (self._robot[g2] & (g1 == floor))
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
        traj["t"].append(t)
        traj["phase"].append(phase)
        traj["object"].append(np.concatenate([d.xpos[idx.object_body], d.xquat[idx.object_body]]))
        traj["gripper"].append(np.concatenate([d.xpos[idx.flange_body], d.xquat[idx.flange_body]]))
        traj["opening"].append(self._opening() if opening is None else opening)
        traj["fingers"].append(sum(1 << int(k) for k in self._contacts()[2]))  # bit k: finger k touches the object
        traj["links"].append(np.concatenate([d.xpos[self._links], d.xquat[self._links]], axis=1))
        n = d.ncon
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        sel = np.nonzero((self._robot[g1] & self._object[g2]) | (self._robot[g2] & self._object[g1]))[0]
        f6 = np.zeros(6)
        for i in sel:
            mujoco.mj_contactForce(self.model, d, int(i), f6)
            normal = d.contact.frame[i, :3]  # points from geom1 to geom2
            sign = 1.0 if self._object[g2[i]] else -1.0  # the force on the object
            traj["contact_pos"].append(d.contact.pos[i].copy())
            traj["contact_force"].append(sign * f6[0] * normal)
            traj["contact_dist"].append(float(d.contact.dist[i]))
            robot_geom = g1[i] if self._robot[g1[i]] else g2[i]
            traj["contact_finger"].append(int(self._finger_of[robot_geom]))
        traj["contact_count"].append(len(sel))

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
        if any(d.warning[w].number for w in _BAD_STATE_WARNINGS):
            return False
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all() and np.abs(d.qvel).max() < self.cfg.max_speed)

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
        outcome is the same with and without it."""
        t_wall = time.perf_counter()
        m, d, cfg, idx = self.model, self.data, self.cfg, self.idx
        pose = np.asarray(pose, dtype=np.float64)
        mujoco.mj_resetData(m, d)
        op = self.object_pose
        d.qpos[idx.object_qpos: idx.object_qpos + 3] = op[:3, 3]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, op[:3, :3].reshape(9))
        d.qpos[idx.object_qpos + 3: idx.object_qpos + 7] = quat
        lo, hi = self.opening_range
        opening = float(np.clip(open_length + self.margin, lo, hi))
        qf = self._finger_q(opening)
        d.qpos[idx.finger_qpos] = qf
        apply_couplings(d.qpos, idx.couplings)  # mimic joints where their leaders put them
        d.ctrl[idx.finger_act] = qf
        shift = self._hand_offset(open_length)
        if np.abs(shift).max() > 0:  # a linkage: its pad middle at open_length lies elsewhere
            pose = pose.copy()
            pose[:3, 3] -= pose[:3, :3] @ shift
        q_grasp = mount_joint_values(pose)
        traj = {k: [] for k in TRAJECTORY_KEYS if k != "link_names"} if record else None

        def packed():
            out = {k: np.asarray(v, dtype=np.float64) for k, v in traj.items()}
            for k in ("phase", "fingers", "contact_count", "contact_finger"):
                out[k] = out[k].astype(np.int64)
            out["links"] = out["links"].reshape(-1, len(self._links), 7)
            out["contact_pos"] = out["contact_pos"].reshape(-1, 3)
            out["contact_force"] = out["contact_force"].reshape(-1, 3)
            out["link_names"] = self._link_names.copy()
            return out

        def result(outcome, **kw):
            kw.setdefault("sim_time", d.time)
            if traj is not None and "trajectory" not in kw:
                kw["trajectory"] = packed()
            return TrialResult(outcome=outcome, success=outcome == "success", wall_time=time.perf_counter() - t_wall, **kw)

        # kinematic sweep of the approach: pre-grasp → grasp (recorded at t < 0, one chunk per pose)
        worst = 0.0
        sweep = np.linspace(cfg.pregrasp_distance, 0.0, cfg.approach_checks)
        for j, s in enumerate(sweep):
            p = pose.copy()
            p[:3, 3] -= s * pose[:3, 2]
            self._set_mount(mount_joint_values(p))
            mujoco.mj_forward(m, d)
            pen_obj, pen_floor, _ = self._contacts()
            worst = max(worst, pen_obj, pen_floor)
            if traj is not None:
                self._record(traj, 0, -(len(sweep) - 1 - j) * CHUNK * cfg.timestep)
        if worst > cfg.penetration_tolerance:
            return result("collision_at_start", start_penetration=worst, detail=f"penetration {worst * 1000:.1f} mm on the approach")
        self._set_mount(q_grasp)
        mujoco.mj_forward(m, d)

        steps = 0

        def advance(duration, control=None, phase=1):
            nonlocal steps
            n_chunks = max(1, int(round(duration / (cfg.timestep * CHUNK))))
            for c in range(n_chunks):
                if control is not None:
                    control((c + 1) / n_chunks)
                if traj is None:
                    mujoco.mj_step(m, d, nstep=CHUNK)
                else:  # the same steps; the last one split to record one consistent state
                    mujoco.mj_step(m, d, nstep=CHUNK - 1)
                    mujoco.mj_step1(m, d)  # poses and contacts of the state recorded
                    state = (d.time, self._opening())
                    mujoco.mj_step2(m, d)  # its contact forces, then the integration
                steps += CHUNK
                if not self._stable():
                    return False
                if traj is not None:
                    self._record(traj, phase, *state)
            return True

        # close: each driven joint's target ramps towards closing (the table's direction) at the
        # gripper's speed (joint units per s), to 5 cm of opening past fully closed; force-limited servo
        close_dir = idx.closing_sign
        rate = self.finger_speed
        target_end = idx.table_q[0] + close_dir * 0.05 / idx.jaw_ratio
        def close(frac):
            t = frac * cfg.close_duration
            moved = qf + close_dir * rate * t
            d.ctrl[idx.finger_act] = np.where(close_dir < 0, np.maximum(moved, target_end), np.minimum(moved, target_end))

        if not advance(cfg.close_duration, close):
            return result("unstable", steps=steps, detail="simulation diverged while closing")
        _, _, fingers = self._contacts()
        if len(fingers) < len(idx.finger_geoms):
            return result("missed", steps=steps, left_contact=0 in fingers, right_contact=1 in fingers,
                          detail="not every finger touches the object after closing")
        T0 = self._object_in_gripper()
        z0 = float(d.xpos[idx.object_body][2])
        d.ctrl[idx.finger_act] = target_end

        # lift along world +z (cosine ramp), hold, optional shake
        z_grasp = q_grasp[2]
        def lift(frac):
            d.ctrl[idx.mount_act[2]] = z_grasp + cfg.lift_height * 0.5 * (1 - math.cos(math.pi * frac))

        ok = advance(cfg.lift_duration, lift, phase=2) and advance(cfg.hold_duration, phase=3)
        if ok and cfg.shake:
            x0 = q_grasp[0]
            def shake(frac):
                t = frac * cfg.shake_duration
                d.ctrl[idx.mount_act[0]] = x0 + cfg.shake_amplitude * math.sin(2 * math.pi * cfg.shake_frequency * t)
            ok = advance(cfg.shake_duration, shake, phase=4) and advance(
                0.1, lambda f: d.ctrl.__setitem__(idx.mount_act[0], x0), phase=4)
        if not ok:
            return result("unstable", steps=steps, detail="simulation diverged while lifting")
        mujoco.mj_forward(m, d)
        _, _, fingers = self._contacts()
        T1 = self._object_in_gripper()
        lift_h = float(d.xpos[idx.object_body][2]) - z0
        drift_p = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
        dR = T0[:3, :3].T @ T1[:3, :3]
        drift_a = float(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)))
        kw = dict(lift_height=lift_h, drift_position=drift_p, drift_angle=drift_a, left_contact=0 in fingers,
                  right_contact=1 in fingers, steps=steps)
        if traj is not None:
            kw["trajectory"] = packed()
        if lift_h < cfg.lift_fraction * cfg.lift_height:
            outcome = "dropped" if not fingers else "slipped"
            return result(outcome, detail=f"object rose {lift_h * 100:.1f} cm of {cfg.lift_height * 100:.0f}", **kw)
        if drift_p > cfg.max_drift_position or drift_a > cfg.max_drift_angle:
            return result("slipped", detail=f"object moved {drift_p * 1000:.0f} mm / {math.degrees(drift_a):.0f} deg in the hand", **kw)
        return result("success", **kw)
