"""The trial with the arm in the loop: the robot's own URDF (arm + hand) in MuJoCo, the arm's
joints driven by position servos along joint-space paths the IK (:mod:`.ik`) gives.

Per grasp: the hand root's pose at the grasp is the grasp frame (moved back as the floating trial
moves it for a linkage or a moving jaw) times the inverse of the gripper's TCP; IK at the
pre-grasp (``pregrasp_distance`` back along the approach) from the stated seed, at the grasp from
the pre-grasp solution, and at ``LIFT_WAYPOINTS`` poses up to the lift height.  The approach is
swept kinematically in joint space from the pre-grasp to the grasp: any robot link (the arm's or
the hand's) in the floor, a static obstacle or a neighbour, or the arm's links in the object,
and the plan is made again from up to ``COLLISION_RESTARTS`` seeded random configurations (another
IK branch: elbow up instead of down).  No IK solution within tolerance, or an approach that
collides whatever the branch, is ``unreachable`` and no physics runs; the hand in the object is
``collision_at_start`` as in the floating trial.  Then the fingers close, the arm's servos follow
the lift waypoints (cosine ramp) and hold.  The shake is not run with an arm.
"""
from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from sim_eval.physics.trial import TrialResult, TrialRunner

__all__ = ["LIFT_WAYPOINTS", "COLLISION_RESTARTS", "ArmTrialRunner", "build_arm_scene"]

LIFT_WAYPOINTS = 4  # IK solutions along the lift (the servos interpolate between them in joint space)
COLLISION_RESTARTS = 4  # plans from seeded random configurations where the seed's approach collides


def build_arm_scene(gripper, mujoco_urdf, base_pose, hulls, object_pose, cfg, arm, neighbours=(), obstacles=()):
    """The compiled scene of the robot (``mujoco_urdf``: its MuJoCo-ready copy, :func:`~sim_eval.arm.ik.mujoco_copy`,
    its base at ``base_pose``) with the object and a floor, the mount being ``arm``'s joints and the
    hand hanging from the gripper's root link."""
    from sim_eval.physics.scene import Mount, _build_scene, route_mujoco_warnings

    route_mujoco_warnings()
    linear = tuple(int(arm.model.jnt_type[arm.model.joint(n).id]) == int(mujoco.mjtJoint.mjJNT_SLIDE) for n in arm.joint_names)
    mount = Mount(tuple(arm.joint_names), linear, gripper.root_link or arm.hand_link)
    return _build_scene(gripper, mujoco_urdf, hulls, object_pose, cfg, neighbours, mount=mount, base_pose=base_pose,
                        obstacles=obstacles)


class ArmTrialRunner(TrialRunner):
    """:class:`TrialRunner` with an arm for a mount: ``arm`` (an :class:`~sim_eval.arm.ik.ArmModel`
    of the same robot and base), the gripper's ``tcp`` (hand root to grasp frame) and the IK
    ``seed`` (J,).  ``last_plan`` holds the joint solutions of the last trial (NaN: none)."""

    def __init__(self, model, index, cfg, finger_speed, opening_range, object_pose, open_check_margin, arm, tcp, seed):
        super().__init__(model, index, cfg, finger_speed, opening_range, object_pose, open_check_margin)
        self.arm = arm
        self.tcp_inv = np.linalg.inv(np.asarray(tcp, np.float64))
        self.seed = np.asarray(seed, np.float64)
        hand = set(self._links.tolist())  # the hand's bodies (hand_bodies of the hand root)
        self._arm_geom = np.zeros(model.ngeom, bool)
        self._arm_geom[[g for g in index.robot_geoms if int(model.geom_bodyid[g]) not in hand]] = True
        self.last_plan: dict = {}
        self._plans: dict = {}  # IK plans by (pose, open length): :meth:`plan` then :meth:`run` solve once
        # recorded (record=True): every body of the robot, the arm's as well as the hand's
        others = {"object"} | {model.body(b).name for b in range(1, model.nbody)
                               if model.body(b).name.startswith(("neighbour_", "obstacle_"))}
        roots = {b for b in range(1, model.nbody) if model.body(int(model.body_rootid[b])).name not in others}
        self._links = np.array(sorted(roots), int)
        self._link_names = np.array([model.body(int(b)).name for b in self._links])

    def _plan(self, pose: np.ndarray, seed: np.ndarray) -> dict:
        """IK of the hand root at the pre-grasp (from ``seed``, then 3 seeded random restarts) and
        at the grasp of grasp frame ``pose`` (the lift: :meth:`_plan_lift`)."""
        from sim_eval.arm.ik import reach, solve_ik

        cfg = self.cfg
        root = pose @ self.tcp_inv
        pre = root.copy()
        pre[:3, 3] -= cfg.pregrasp_distance * pose[:3, 2]
        J = len(self.seed)
        plan = {"q_pre": np.full(J, np.nan), "q_grasp": np.full(J, np.nan), "q_lift": np.full((LIFT_WAYPOINTS, J), np.nan),
                "root_pose": root, "reason": None}
        q_pre, ok, err = reach(self.arm, pre[None], seed, restarts=3)
        if not ok[0]:
            plan["reason"] = (f"no IK solution at the pre-grasp ({err[0, 0] * 1000:.1f} mm, "
                              f"{math.degrees(err[0, 1]):.1f} deg off at the closest)")
            return plan
        plan["q_pre"] = q_pre[0]
        g = solve_ik(self.arm, root, q_pre[0])
        if not g.ok:
            plan["reason"] = f"no IK solution at the grasp from the pre-grasp ({g.position_error * 1000:.1f} mm off)"
            return plan
        plan["q_grasp"] = g.q
        return plan

    def _plan_lift(self, plan: dict) -> dict:
        """IK at the ``LIFT_WAYPOINTS`` poses up to the lift height, from the grasp's solution."""
        from sim_eval.arm.ik import solve_ik

        cfg, root, q = self.cfg, plan["root_pose"], plan["q_grasp"]
        for k in range(LIFT_WAYPOINTS):
            up = root.copy()
            up[2, 3] += cfg.lift_height * (k + 1) / LIFT_WAYPOINTS
            w = solve_ik(self.arm, up, q)
            if not w.ok:
                plan["reason"] = f"no IK solution for the lift at {cfg.lift_height * (k + 1) / LIFT_WAYPOINTS * 100:.0f} cm"
                return plan
            plan["q_lift"][k] = q = w.q
        return plan

    def plan(self, pose: np.ndarray, open_length: float) -> dict:
        """The kinematic part of a trial of grasp ``pose`` at ``open_length`` (no physics, kept for
        the trial that follows): the IK plan and its approach swept in joint space; ``reason`` None
        where the arm reaches it, ``hand_penetration`` (m) the hand's deepest in the object (the
        trial then ends ``collision_at_start``)."""
        return self._cached_plan(self._set_up(pose, open_length, False), pose, open_length)

    def _cached_plan(self, st, pose: np.ndarray, open_length: float) -> dict:
        """:meth:`_plan` from the seed; where its approach collides (:meth:`_sweep`: an elbow
        through the floor, say) up to ``COLLISION_RESTARTS`` plans from seeded random
        configurations, the first whose approach is clear kept."""
        key = (np.asarray(pose, np.float64).tobytes(), float(open_length))
        plan = self._plans.get(key)
        if plan is None:
            if len(self._plans) > 4096:
                self._plans.clear()
            plan = self._checked_plan(st, self.seed)
            rng = np.random.default_rng(1)
            for _ in range(COLLISION_RESTARTS if plan["collides"] else 0):
                alt = self._checked_plan(st, rng.uniform(self.arm.lower, self.arm.upper))
                if alt["reason"] is None:
                    plan = alt
                    break
            self._plans[key] = plan
        return dict(plan)

    def _checked_plan(self, st, seed: np.ndarray) -> dict:
        """:meth:`_plan` from ``seed``, its approach swept, then the lift; ``collides``: the arm's
        links (which another IK branch may move) made the approach collide."""
        plan = self._plan(st.pose, seed)
        plan["hand_penetration"], plan["collides"] = 0.0, False
        if plan["reason"] is None:
            sweep = self._sweep(st, plan, record=False)
            plan["reason"], plan["hand_penetration"], plan["collides"] = sweep
        if plan["reason"] is None:
            plan = self._plan_lift(plan)
        return plan

    def run(self, pose: np.ndarray, open_length: float, record: bool = False) -> TrialResult:
        st = self._set_up(pose, open_length, record)
        plan = self._cached_plan(st, pose, open_length)
        self.last_plan = plan
        if plan["reason"] is not None:
            out = self._result(st, "unreachable", detail=plan["reason"])
        else:
            st.q_grasp = plan["q_grasp"]
            out = self._approach(st)
            if out is None:
                plan["root_link_pose"] = self._root_pose()
                out = self._close(st)
            if out is None:
                ok, _ = self._lift_and_hold(st)
                out = self._judge(st, ok)
        q = plan["q_grasp"] if out.outcome != "unreachable" else np.full(len(self.seed), np.nan)
        out.arm_joints = q.tolist()
        out.root_link_pose = plan.get("root_link_pose", np.full((4, 4), np.nan)).tolist()
        return out

    def _root_pose(self) -> np.ndarray:
        """The hand root body's world pose in the simulation now (4, 4)."""
        d, b = self.data, self.idx.flange_body
        P = np.eye(4)
        P[:3, :3] = d.xmat[b].reshape(3, 3)
        P[:3, 3] = d.xpos[b]
        return P

    def _sweep(self, st, plan, record: bool = True) -> tuple[str | None, float, bool]:
        """The approach swept in joint space from the pre-grasp to the grasp solution (recorded at
        t < 0 when ``st`` records): ``(reason, hand_penetration, arm)``.  A reason (the grasp is
        ``unreachable``: the path collides before contact) where any robot link (the arm's or the
        hand's) penetrates the floor, an obstacle or a neighbour, or the arm's links the object;
        ``hand_penetration``: the hand's deepest penetration into the object (m); ``arm``: the arm's
        links collide and the hand's (whose poses the grasp fixes) do not: another IK branch may clear it."""
        m, d, cfg = self.model, self.data, self.cfg
        env = arm_obj = hand_obj = 0.0
        met, arm_env, hand_env = "", False, False
        n_steps = cfg.approach_checks
        for j, s in enumerate(np.linspace(0.0, 1.0, n_steps)):
            self._set_mount((1 - s) * plan["q_pre"] + s * plan["q_grasp"])
            mujoco.mj_forward(m, d)
            if record and st.traj is not None:
                self._record(st.traj, 0, -(n_steps - 1 - j) * cfg.chunk_steps * cfg.timestep)
            n = d.ncon
            if not n:
                continue
            g1, g2, dist = d.contact.geom1[:n], d.contact.geom2[:n], d.contact.dist[:n]
            robot_env = (self._robot[g1] & self._obstacle[g2]) | (self._robot[g2] & self._obstacle[g1])
            robot_obj = self._robot_object(g1, g2)
            arm = self._arm_geom[g1] | self._arm_geom[g2]
            deep = robot_env & (dist < -cfg.penetration_tolerance)
            arm_env |= bool((deep & arm).any())
            hand_env |= bool((deep & ~arm).any())
            if robot_env.any() and float(-dist[robot_env].min()) > env:
                i = np.nonzero(robot_env)[0][np.argmin(dist[robot_env])]
                env, met = float(-dist[i]), self._what(int(g1[i]) if self._obstacle[g1[i]] else int(g2[i]))
            if (robot_obj & arm).any():
                arm_obj = max(arm_obj, float(-dist[robot_obj & arm].min()))
            if (robot_obj & ~arm).any():
                hand_obj = max(hand_obj, float(-dist[robot_obj & ~arm].min()))
        tol = cfg.penetration_tolerance
        if env > tol:
            # another IK branch may move the arm's links, never the hand (the grasp fixes its poses)
            return f"the robot meets {met} on the approach ({env * 1000:.1f} mm deep)", hand_obj, arm_env and not hand_env
        if arm_obj > tol:
            return f"the arm's links penetrate the object {arm_obj * 1000:.1f} mm on the approach", hand_obj, True
        return None, max(0.0, hand_obj), False

    def _what(self, geom: int) -> str:
        """What an obstacle geom is, in words: the floor, obstacle k or neighbour k."""
        if geom == self.idx.floor_geom:
            return "the floor"
        name = self.model.body(int(self.model.geom_bodyid[geom])).name
        kind, _, k = name.partition("_")
        return f"{kind} {k}" if k else name

    def _approach(self, st) -> TrialResult | None:
        """:meth:`_sweep` in the trial: ``unreachable`` where the path collides before contact,
        ``collision_at_start`` where the hand penetrates the object, else None with the arm at the grasp."""
        m, d, cfg = self.model, self.data, self.cfg
        reason, hand, _ = self._sweep(st, self.last_plan)
        st.timing["approach"] = time.perf_counter() - st.t_wall
        if reason is not None:
            return self._result(st, "unreachable", detail=reason)
        if hand > cfg.penetration_tolerance:
            return self._result(st, "collision_at_start", start_penetration=hand,
                                detail=f"penetration {hand * 1000:.1f} mm on the approach")
        self._set_mount(st.q_grasp)
        mujoco.mj_forward(m, d)
        return None

    def _lift_and_hold(self, st) -> tuple[bool, bool]:
        """The arm's servos along the lift waypoints (joint space, a cosine ramp over them), then hold."""
        cfg, plan = self.cfg, self.last_plan
        path = np.vstack([plan["q_grasp"][None], plan["q_lift"]])
        s_knots = np.linspace(0.0, 1.0, len(path))

        def lift(fracs):
            s = 0.5 * (1 - np.cos(math.pi * np.asarray(fracs)))
            return np.stack([np.interp(s, s_knots, path[:, j]) for j in range(path.shape[1])], axis=1)

        ok, stopped = self._advance(st, "lift", cfg.lift_duration, 2, lift, self.idx.mount_act, st.stop, every_step=True)
        if ok and not stopped:
            ok, stopped = self._advance(st, "hold", cfg.hold_duration, 3, stop=st.stop)
        return ok, stopped
