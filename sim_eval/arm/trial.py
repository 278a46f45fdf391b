"""The trial with the arm in the loop: the robot's own URDF (arm + hand) in MuJoCo, the arm's
joints driven by position servos along joint-space paths the IK (:mod:`.ik`) gives.

Per grasp: the hand root's pose at the grasp is the grasp frame (moved back as the floating trial
moves it for a linkage or a moving jaw) times the inverse of the gripper's TCP; IK at the
pre-grasp (``pregrasp_distance`` back along the approach) from the stated seed, at the grasp from
the pre-grasp solution, and at ``LIFT_WAYPOINTS`` poses up to the lift height.  No solution
within tolerance, or the arm's links (not the hand's) penetrating the floor or the object on the
approach, is ``unreachable`` and no physics runs.  Then the approach is swept kinematically in
joint space (the hand's penetration: ``collision_at_start``), the fingers close, and the arm's
servos follow the lift waypoints (cosine ramp) and hold.  The shake is not run with an arm.
"""
from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from sim_eval.physics.trial import TrialResult, TrialRunner

__all__ = ["LIFT_WAYPOINTS", "ArmTrialRunner", "build_arm_scene"]

LIFT_WAYPOINTS = 4  # IK solutions along the lift (the servos interpolate between them in joint space)


def build_arm_scene(gripper, mujoco_urdf, base_pose, hulls, object_pose, cfg, arm):
    """The compiled scene of the robot (``mujoco_urdf``: its MuJoCo-ready copy, :func:`~sim_eval.arm.ik.mujoco_copy`,
    its base at ``base_pose``) with the object and a floor, the mount being ``arm``'s joints and the
    hand hanging from the gripper's root link."""
    from sim_eval.physics.scene import Mount, _build_scene, route_mujoco_warnings

    route_mujoco_warnings()
    linear = tuple(int(arm.model.jnt_type[arm.model.joint(n).id]) == int(mujoco.mjtJoint.mjJNT_SLIDE) for n in arm.joint_names)
    mount = Mount(tuple(arm.joint_names), linear, gripper.root_link or arm.hand_link)
    return _build_scene(gripper, mujoco_urdf, hulls, object_pose, cfg, mount=mount, base_pose=base_pose)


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

    def _plan(self, pose: np.ndarray) -> dict:
        """IK of the hand root at the pre-grasp, the grasp and the lift waypoints of grasp frame ``pose``."""
        from sim_eval.arm.ik import solve_ik

        cfg = self.cfg
        root = pose @ self.tcp_inv
        pre = root.copy()
        pre[:3, 3] -= cfg.pregrasp_distance * pose[:3, 2]
        J = len(self.seed)
        plan = {"q_pre": np.full(J, np.nan), "q_grasp": np.full(J, np.nan), "q_lift": np.full((LIFT_WAYPOINTS, J), np.nan),
                "root_pose": root, "reason": None}
        r = solve_ik(self.arm, pre, self.seed)
        if not r.ok:
            rng = np.random.default_rng(0)
            for _ in range(3):
                r = solve_ik(self.arm, pre, rng.uniform(self.arm.lower, self.arm.upper))
                if r.ok:
                    break
        if not r.ok:
            plan["reason"] = f"no IK solution at the pre-grasp ({r.position_error * 1000:.1f} mm, {math.degrees(r.rotation_error):.1f} deg off)"
            return plan
        plan["q_pre"] = r.q
        g = solve_ik(self.arm, root, r.q)
        if not g.ok:
            plan["reason"] = f"no IK solution at the grasp from the pre-grasp ({g.position_error * 1000:.1f} mm off)"
            return plan
        plan["q_grasp"] = q = g.q
        for k in range(LIFT_WAYPOINTS):
            up = root.copy()
            up[2, 3] += cfg.lift_height * (k + 1) / LIFT_WAYPOINTS
            w = solve_ik(self.arm, up, q)
            if not w.ok:
                plan["reason"] = f"no IK solution for the lift at {cfg.lift_height * (k + 1) / LIFT_WAYPOINTS * 100:.0f} cm"
                return plan
            plan["q_lift"][k] = q = w.q
        return plan

    def run(self, pose: np.ndarray, open_length: float, record: bool = False) -> TrialResult:
        st = self._set_up(pose, open_length, record)
        plan = self._plan(st.pose)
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

    def _approach(self, st) -> TrialResult | None:
        """The approach swept in joint space from the pre-grasp to the grasp solution: the arm's
        links in the floor or the object make the grasp ``unreachable``, the hand's ``collision_at_start``."""
        m, d, cfg, plan = self.model, self.data, self.cfg, self.last_plan
        worst_hand = worst_arm = 0.0
        for s in np.linspace(0.0, 1.0, cfg.approach_checks):
            self._set_mount((1 - s) * plan["q_pre"] + s * plan["q_grasp"])
            mujoco.mj_forward(m, d)
            n = d.ncon
            if not n:
                continue
            g1, g2, dist = d.contact.geom1[:n], d.contact.geom2[:n], d.contact.dist[:n]
            other = self._object | self._obstacle
            touch = (self._robot[g1] & other[g2]) | (self._robot[g2] & other[g1])
            arm = touch & (self._arm_geom[g1] | self._arm_geom[g2])
            if arm.any():
                worst_arm = max(worst_arm, float(-dist[arm].min()))
            if (touch & ~arm).any():
                worst_hand = max(worst_hand, float(-dist[touch & ~arm].min()))
        st.timing["approach"] = time.perf_counter() - st.t_wall
        if worst_arm > cfg.penetration_tolerance:
            return self._result(st, "unreachable", start_penetration=worst_arm,
                                detail=f"the arm's links penetrate {worst_arm * 1000:.1f} mm on the approach")
        if worst_hand > cfg.penetration_tolerance:
            return self._result(st, "collision_at_start", start_penetration=worst_hand,
                                detail=f"penetration {worst_hand * 1000:.1f} mm on the approach")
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
