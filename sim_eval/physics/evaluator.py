"""``GraspEvaluator``: one compiled MuJoCo model per (object, gripper), trials in order,
optionally over a process pool; ``confirm_best_grasp`` tries a generator's ranking in sim."""
from __future__ import annotations

import logging
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from graspkit.arrays import as_tensor, check_rigid, to_numpy
from graspkit.errors import InputError
from graspkit.gripper import GripperDescription, load_gripper
from graspkit.mesh import validate_mesh

from sim_eval.physics.config import GraspTrialCfg
from sim_eval.errors import SimulationError
from sim_eval.physics.scene import MOUNT_JOINTS, build_scene
from sim_eval.physics.trial import TrialResult, TrialRunner

log = logging.getLogger(__name__)

__all__ = ["GraspEvaluator", "ConfirmedGrasp", "confirm_best_grasp", "grasp_robustness", "resting_pose", "run_scaled",
           "robot_base_pose"]



def robot_base_pose(base: Any) -> np.ndarray:
    """A robot base pose (4, 4) from a (4, 4) transform, ``(x, y, z, yaw)`` (yaw in rad about world
    z) or None (the origin); :class:`InputError` otherwise."""
    if base is None:
        return np.eye(4)
    b = np.asarray(base, np.float64)
    if b.shape == (4,) and np.isfinite(b).all():
        T = np.eye(4)
        c, s = np.cos(b[3]), np.sin(b[3])
        T[:2, :2] = [[c, -s], [s, c]]
        T[:3, 3] = b[:3]
        return T
    if b.shape == (4, 4) and np.isfinite(b).all():
        return b
    raise InputError(f"robot_base must be (x, y, z, yaw) or a (4, 4) transform, got {b.tolist()}")


def _as_hulls(hulls) -> list:
    """``[(vertices float64, faces int64)]`` numpy arrays of hulls given as arrays or tensors."""
    return [(np.asarray(to_numpy(hv), np.float64), np.asarray(to_numpy(hf), np.int64)) for hv, hf in hulls]


def resting_pose(vertices: np.ndarray) -> np.ndarray:
    """The object in its given orientation, lifted so its lowest point is on the floor (z = 0)."""
    T = np.eye(4)
    T[2, 3] = -float(np.min(vertices[:, 2]))
    return T


# --- process pool: each worker compiles nothing, it unpickles the model once -------------------
_WORKER: TrialRunner | None = None


def _init_worker(payload, arm=None) -> None:
    """The process's runner: a :class:`TrialRunner` on ``payload``, or with ``arm`` (the arm model,
    the gripper's TCP and the IK seed) an :class:`~sim_eval.arm.trial.ArmTrialRunner`."""
    global _WORKER
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if arm is None:
        _WORKER = TrialRunner(*payload)
    else:
        from sim_eval.arm.trial import ArmTrialRunner

        _WORKER = ArmTrialRunner(*payload, *arm)


def _run_in_worker(args) -> TrialResult:
    pose, width, record, scales = args
    return run_scaled(_WORKER, pose, width, record, scales)


def run_scaled(runner: TrialRunner, pose, width, record: bool = False, scales=None) -> TrialResult:
    """One trial with the object's and the pads' friction scaled by ``scales[0]`` and the
    object's mass (and inertia) by ``scales[1]`` (None: as compiled); the model is restored
    afterwards, so later trials are unaffected."""
    if scales is None or (scales[0] == 1.0 and scales[1] == 1.0):
        return runner.run(pose, width, record=record)
    import mujoco

    m, idx = runner.model, runner.idx
    geoms = np.concatenate([idx.object_geoms, *idx.finger_geoms]).astype(int)
    saved = (m.geom_friction[geoms, 0].copy(), float(m.body_mass[idx.object_body]), m.body_inertia[idx.object_body].copy())
    try:
        m.geom_friction[geoms, 0] = saved[0] * float(scales[0])
        m.body_mass[idx.object_body] = saved[1] * float(scales[1])
        m.body_inertia[idx.object_body] = saved[2] * float(scales[1])
        mujoco.mj_setConst(m, runner.data)
        return runner.run(pose, width, record=record)
    finally:
        m.geom_friction[geoms, 0] = saved[0]
        m.body_mass[idx.object_body] = saved[1]
        m.body_inertia[idx.object_body] = saved[2]
        mujoco.mj_setConst(m, runner.data)


class GraspEvaluator:
    """Close-and-lift trials of grasps on one object with one gripper (see docs/design.md).

    ``vertices``/``triangles`` are the object mesh in its own frame; ``hulls`` (list of
    ``(vertices, faces)``) are its collision geoms, by default the CoACD hulls that graspkit's
    collision check uses (same cache).  ``object_pose`` None rests the object on the floor in
    its given orientation; the pose used is :attr:`object_pose`.  ``neighbours``: the other objects
    of a cluttered scene, each ``(hulls, pose)`` (hulls in that object's frame, its pose in the same
    world as ``object_pose``): free bodies on the floor the approach must not penetrate; each
    result's ``neighbour_motion`` says how far they were pushed (support ``"floor"`` only).
    ``obstacles``: static geometry the same way, each ``(hulls, pose)`` (a shelf, a wall, a bin's
    sides), fixed in the world like the floor; the robot penetrating one on the approach is
    ``collision_at_start`` (with an arm: ``unreachable``).
    ``robot``: a robot URDF (an arm with this gripper merged, the gripper's ``root_link`` in it) standing
    at ``robot_base`` (4, 4 world, or ``(x, y, z, yaw)``); the trials then drive its arm's joints
    along IK paths from ``robot_seed`` (J,; default all zeros) instead of the floating mount
    (:mod:`sim_eval.arm.trial`: ``unreachable`` where IK fails or the arm's links collide on the
    approach; support ``"floor"``, no shake; poses are not moved relative to the object).
    """

    def __init__(
        self,
        vertices: Any,
        triangles: Any,
        gripper: str | GripperDescription = "franka_hand",
        object_pose: Any = None,
        trial_cfg: GraspTrialCfg | None = None,
        hulls: Sequence[tuple[Any, Any]] | None = None,
        neighbours: Sequence[tuple[Sequence[tuple[Any, Any]], Any]] = (),
        obstacles: Sequence[tuple[Sequence[tuple[Any, Any]], Any]] = (),
        robot: Any = None,
        robot_base: Any = None,
        robot_seed: Any = None,
    ):
        t0 = time.perf_counter()
        self.trial_cfg = GraspTrialCfg() if trial_cfg is None else trial_cfg
        if not isinstance(self.trial_cfg, GraspTrialCfg):
            raise TypeError(f"trial_cfg must be a GraspTrialCfg, got {type(self.trial_cfg).__name__}")
        self.gripper = gripper if isinstance(gripper, GripperDescription) else load_gripper(gripper)
        v, f = validate_mesh(vertices, triangles, warn=False)
        self.vertices = v.cpu().double().numpy()
        self.triangles = f.cpu().numpy()
        if object_pose is None:
            self.object_pose = resting_pose(self.vertices)
        else:
            import torch

            T = as_tensor(object_pose, "object_pose", (4, 4), dtype=torch.float64)
            check_rigid(T.unsqueeze(0), "object_pose")
            self.object_pose = to_numpy(T)
        # trials run relative to the object: the scene is built with the object near the origin
        # (its x, y on a floor; x, y, z when free), where the floating mount reaches (+-2 m), and
        # every pose in or out is moved by ``origin``: an object 5 m or 1 km away gets the
        # outcomes it would get at the origin
        # (the object's middle, not its frame's origin: a mesh may lie metres from its own origin,
        # as in ShapeNet-derived sets)
        # The object's body frame sits at that middle too (``body_in_mesh``, a translation in the
        # mesh frame): its pose, the motions measured relative to the hand and MuJoCo's free joint
        # are about the object, not about a frame origin metres away.
        middle = 0.5 * (self.vertices.min(axis=0) + self.vertices.max(axis=0))
        self.body_in_mesh = middle
        self.origin = self.object_pose[:3, :3] @ middle + self.object_pose[:3, 3]
        if self.trial_cfg.support == "floor":
            self.origin[2] = 0.0  # the floor stays at z = 0
        self.arm = None
        if robot is not None:  # an arm stands in the world: nothing is moved
            self.origin = np.zeros(3)
        self._local_object_pose = self.object_pose.copy()
        self._local_object_pose[:3, 3] += self.object_pose[:3, :3] @ middle - self.origin  # the body frame
        if hulls is None:
            from graspkit.convex import ConvexCollisionChecker

            hulls = ConvexCollisionChecker(self.vertices, self.triangles, self.gripper.collision_cfg().max_decomposition_hulls).hulls
        self.hulls = _as_hulls(hulls)
        if not self.hulls:
            raise SimulationError("hulls is empty: the object needs at least one convex hull")
        t1 = time.perf_counter()
        body_hulls = [(hv - middle, hf) for hv, hf in self.hulls]  # in the body frame
        near = self._placed(neighbours, "neighbours")
        fixed = self._placed(obstacles, "obstacles")
        if robot is not None:
            self._arm_scene(robot, robot_base, robot_seed, body_hulls, near, fixed)
        else:
            self.model, self.index = build_scene(self.gripper, body_hulls, self._local_object_pose, self.trial_cfg, near, fixed)
            mount = self.model.jnt_range[[self.model.joint(n).id for n in MOUNT_JOINTS[:3]]]
            self._reach = (mount[:, 0].copy(), mount[:, 1].copy())  # the mount's prismatic joint ranges (m)
        self.compile_time = time.perf_counter() - t1
        self.setup_time = time.perf_counter() - t0
        self._runner = self._make_runner(self._payload())

    def _placed(self, items, what: str) -> list:
        """``neighbours`` or ``obstacles`` (each ``(hulls, pose)``) checked, their poses moved by :attr:`origin`."""
        out = []
        for k, (n_hulls, n_pose) in enumerate(items):
            Tn = np.array(n_pose, dtype=np.float64)
            if Tn.shape != (4, 4) or not np.isfinite(Tn).all():
                raise InputError(f"{what}[{k}]: the pose must be a finite (4, 4) transform, got shape {Tn.shape}")
            Tn[:3, 3] -= self.origin
            hs = _as_hulls(n_hulls)
            if not hs:
                raise InputError(f"{what}[{k}] has no hulls")
            out.append((hs, Tn))
        return out

    def _arm_scene(self, robot, robot_base, robot_seed, body_hulls, near, fixed) -> None:
        import tempfile
        from pathlib import Path

        from graspkit.cache import cache_dir
        from sim_eval.arm.ik import arm_model, mujoco_copy
        from sim_eval.arm.trial import build_arm_scene
        from sim_eval.physics.scene import hand_urdf, robot_cache_usable

        cfg = self.trial_cfg
        if cfg.support != "floor" or cfg.shake:
            raise InputError("a trial with the robot needs support 'floor' and no shake (not supported yet)")
        if self.gripper.root_link is None:
            raise InputError(f"gripper {self.gripper.name!r} names no root_link: give the gripper.yaml that "
                             "`graspkit gripper init ROBOT.urdf --root-link HAND_ROOT` writes for the hand in the robot")
        base = robot_base_pose(robot_base)
        with tempfile.TemporaryDirectory(prefix="graspkit-arm-") as tmp:  # one MuJoCo-ready copy: IK model and scene
            # the hand's convex_pieces cut as in the floating trial (the copy kept in the robot cache, or here)
            pieces_root = cache_dir("robots") if robot_cache_usable() else Path(tmp)
            urdf = mujoco_copy(hand_urdf(self.gripper, pieces_root, Path(robot)), Path(tmp))
            self.arm = arm_model(urdf, robot, self.gripper.root_link, base)
            self._check_seed(robot_seed)
            self.model, self.index = build_arm_scene(self.gripper, urdf, base, body_hulls, self._local_object_pose, cfg,
                                                     self.arm, near, fixed)
        self._reach = None

    def _check_seed(self, robot_seed) -> None:
        from sim_eval.arm.ik import check_seed

        if robot_seed is None:  # all zeros, or the nearest limit of a joint whose range excludes 0
            self.robot_seed = np.clip(np.zeros(len(self.arm.joint_names)), self.arm.lower, self.arm.upper)
        else:
            self.robot_seed = check_seed(self.arm, robot_seed)

    def _make_runner(self, payload):
        if self.arm is None:
            return TrialRunner(*payload)
        from sim_eval.arm.trial import ArmTrialRunner

        return ArmTrialRunner(*payload, *self._arm_args())

    def _arm_args(self):
        """What an :class:`~sim_eval.arm.trial.ArmTrialRunner` takes beside the payload (None without an arm)."""
        return None if self.arm is None else (self.arm, self.gripper.tcp, self.robot_seed)

    def _payload(self):
        g = self.gripper
        return (self.model, self.index, self.trial_cfg, g.actuation.speed, tuple(g.opening_range),
                self._local_object_pose, g.collision_cfg().open_check_margin)

    def check_grasps(self, poses: Any, open_lengths: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(poses (N, 4, 4), open_lengths (N,))`` as float64 arrays, or :class:`InputError`:
        poses must be finite rigid transforms (orthonormal rotation, det +1, last row 0 0 0 1)
        and open lengths (the distance between the contacts) finite and in [0, the gripper's
        largest opening]; nothing here is clipped.  The trial then opens the jaws to
        ``open_length + open_check_margin`` clipped to the gripper's ``opening_range``, as the
        box model's ``w = min(open_length + margin, max_open_length)``: a contact distance below
        the smallest opening (a part thinner than the closed jaws) is a valid grasp."""
        import torch

        P = as_tensor(poses, "poses", (None, 4, 4), dtype=torch.float64)
        W = as_tensor(open_lengths, "open_lengths", (P.shape[0],), dtype=torch.float64)
        check_rigid(P, "poses")
        lo, hi = self.gripper.opening_range
        bad = torch.nonzero((W < -1e-9) | (W > hi + 1e-6)).flatten()
        if bad.numel():
            i = int(bad[0])
            raise InputError(f"open_lengths[{i}] = {float(W[i]):g} m is outside [0, {hi:g}] m, 0 to the largest opening of "
                             f"gripper {self.gripper.name!r} ({bad.numel()} of {W.numel()} out of range)")
        P, W = to_numpy(P), to_numpy(W)
        self._check_reach(P)
        return P, W

    def _check_reach(self, P: np.ndarray) -> None:
        """:class:`InputError` for a grasp the floating mount cannot reach: relative to the
        object (:attr:`origin`), its pre-grasp, grasp and lifted positions must lie within the
        mount's joint ranges (a pose out there would end ``missed`` or ``unstable`` silently)."""
        if not len(P) or self._reach is None:  # an arm's reach is its IK's: unreachable trials
            return
        cfg = self.trial_cfg
        local = P[:, :3, 3] - self.origin
        pre = local - cfg.pregrasp_distance * P[:, :3, 2]
        span = cfg.lift_height + max(cfg.shake_amplitude, cfg.shake_linear_amplitude) + 0.05
        lo, hi = self._reach
        bad = np.nonzero(((np.minimum(local, pre) < lo).any(axis=1)) | ((np.maximum(local, pre) + [0, 0, span] > hi).any(axis=1)))[0]
        if bad.size:
            i = int(bad[0])
            raise InputError(f"poses[{i}] is {np.linalg.norm(local[i]):.2f} m from the object (its middle at "
                             f"{np.round(self.origin, 3).tolist()}): the floating mount reaches "
                             f"{lo.round(2).tolist()} .. {hi.round(2).tolist()} m around it ({bad.size} of {len(P)} "
                             "poses out of reach); give grasps near the object, in the same world frame as object_pose")

    def _to_local(self, P: np.ndarray) -> np.ndarray:
        if not self.origin.any():
            return P
        P = P.copy()
        P[:, :3, 3] -= self.origin
        return P

    def _to_world(self, results: list[TrialResult]) -> list[TrialResult]:
        """Recorded trajectories back in the caller's world and the object's pose back to its
        mesh frame (what is measured is relative)."""
        for r in results:
            t = r.trajectory
            if not t:
                continue
            obj = t["object"]
            if len(obj) and self.body_in_mesh.any():  # body frame -> mesh frame: p - R(q) middle
                from scipy.spatial.transform import Rotation

                R = Rotation.from_quat(obj[:, [4, 5, 6, 3]]).as_matrix()
                obj[:, :3] -= R @ self.body_in_mesh
            if self.origin.any():
                for key in ("object", "gripper"):
                    t[key][:, :3] += self.origin
                t["links"][:, :, :3] += self.origin
                t["contact_pos"] += self.origin
        return results

    def evaluate(self, poses: Any, open_lengths: Any, workers: int = 1, record: bool = False,
                 scales: Any = None) -> list[TrialResult]:
        """Run one trial per grasp (``poses (N, 4, 4)`` world, ``open_lengths (N,)``) and return
        the results in input order.  ``workers > 1`` uses a process pool; every trial starts
        from a reset state, so results do not depend on the number of workers.  ``scales (N, 2)``
        (optional): per trial, a factor on the pads' and the object's friction and one on the
        object's mass (robustness trials; 1, 1 is the nominal trial)."""
        P, W = self.check_grasps(poses, open_lengths)
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"workers must be an integer >= 1, got {workers!r}")
        if scales is None:
            S = [None] * P.shape[0]
        else:
            S = np.asarray(scales, dtype=np.float64)
            if S.shape != (P.shape[0], 2) or not np.isfinite(S).all() or (S <= 0).any():
                raise InputError(f"scales must be ({P.shape[0]}, 2) positive factors (friction, mass), got shape {S.shape}")
            S = [tuple(row) for row in S]
        P = self._to_local(P)
        if workers == 1 or P.shape[0] <= 1:
            return self._to_world([run_scaled(self._runner, p, w, record, s) for p, w, s in zip(P, W, S)])
        from sim_eval.procs import forkserver_context

        with ProcessPoolExecutor(max_workers=workers, mp_context=forkserver_context(), initializer=_init_worker,
                                 initargs=(self._payload(), self._arm_args())) as pool:
            chunk = max(1, P.shape[0] // (4 * workers))
            return self._to_world(list(pool.map(_run_in_worker, [(p, w, record, s) for p, w, s in zip(P, W, S)],
                                                chunksize=chunk)))


@dataclass
class ConfirmedGrasp:
    """The first grasp of a ranking that held in simulation (or none)."""

    success: bool
    pose: np.ndarray | None  # (4, 4) world
    open_length: float
    rank: int  # in the generator's list; -1 when none held
    result: TrialResult | None
    tried: list[TrialResult] = field(default_factory=list)
    costs: np.ndarray | None = None
    reason: str = ""
    robustness: float | None = None  # fraction of the perturbed re-runs that held (min_robustness)


def grasp_robustness(evaluator: GraspEvaluator, pose: np.ndarray, open_length: float, trials: int = 8,
                     seed: int = 0, cfg=None) -> float:
    """The fraction of ``trials`` perturbed re-runs of one grasp that hold: pose noise, friction
    and mass scaled as ``graspkit dataset --robustness`` does (``cfg``: a
    :class:`~sim_eval.physics.perturb.PerturbationCfg`, or a ``DatasetCfg``), seeded."""
    from sim_eval.physics.perturb import PerturbationCfg, perturbation_draws, perturbed_poses

    cfg = PerturbationCfg() if cfg is None else cfg
    d = perturbation_draws(1, trials, cfg, seed)
    PP = perturbed_poses(np.repeat(np.asarray(pose, np.float64)[None], trials, 0), d["offset"][0], d["rotvec"][0])
    W = np.full(trials, float(open_length))
    return float(np.mean([r.success for r in evaluator.evaluate(PP, W, scales=d["scales"][0])]))


def confirm_best_grasp(generator, evaluator: GraspEvaluator, object_pose: Any, approach_direction: Any,
                       max_trials: int = 10, min_robustness: float | None = None,
                       robustness_trials: int = 8, reach_weight: float = 1.0) -> ConfirmedGrasp:
    """Try ``generator``'s ranked grasps in order in ``evaluator`` and return the first success,
    or a result that says none held (never raises for "no grasp").  With an arm in the evaluator
    (``GraspEvaluator(robot=...)``) the first ``5 x max_trials`` candidates are ranked by the arm
    (:func:`~sim_eval.arm.rank.rank_with_arm`: the generator's cost plus ``reach_weight`` times the
    reachability cost, 0..1), the reachable ones tried in that order and the ``unreachable`` ones
    passed over without counting against ``max_trials`` (``costs`` then holds the combined costs;
    ``rank`` stays the generator's).  With ``min_robustness`` a
    success counts only when at least that fraction of ``robustness_trials`` perturbed re-runs
    (:func:`grasp_robustness`: pose noise 3 mm / 3 deg, friction and mass x0.7..1.3) also hold.
    A ``max_trials`` or ``robustness_trials`` that is no integer >= 1, or a ``min_robustness``
    outside [0, 1], is an :class:`~graspkit.errors.InputError` (a ``ValueError``)."""
    if isinstance(max_trials, bool) or not isinstance(max_trials, int) or max_trials < 1:
        raise InputError(f"max_trials must be an integer >= 1, got {max_trials!r}")
    if min_robustness is not None and not (0.0 <= min_robustness <= 1.0):
        raise InputError(f"min_robustness must be in [0, 1], got {min_robustness!r}")
    if isinstance(robustness_trials, bool) or not isinstance(robustness_trials, int) or robustness_trials < 1:
        raise InputError(f"robustness_trials must be an integer >= 1, got {robustness_trials!r}")
    if generator.antipodal_pairs is None:
        generator.generate()
    ok, poses, widths, costs = generator.get_valid_grasp_poses(object_pose, approach_direction)
    if not ok:
        return ConfirmedGrasp(False, None, 0.0, -1, None, [], None, "the generator found no collision-free grasp")
    P, W, C = to_numpy(poses), to_numpy(widths), to_numpy(costs)
    tried: list[TrialResult] = []
    order, skipped = np.arange(min(P.shape[0], max_trials)), []
    if getattr(evaluator, "arm", None) is not None:
        # with an arm (GraspEvaluator(robot=...)): the first REACH_TRIES x max_trials candidates are
        # ranked by the arm (sim_eval.arm.rank); the reachable ones are tried in that order, the
        # unreachable get no trial and do not count against max_trials (their results come last)
        from sim_eval.arm.rank import REACH_TRIES, rank_with_arm

        n = min(P.shape[0], REACH_TRIES * max_trials)
        rank = rank_with_arm(evaluator, P[:n], W[:n], C[:n], reach_weight)
        order, skipped = rank.reachable_order[:max_trials], rank.unreachable_order
        C = C.copy()
        C[:n] = np.where(rank.reachable, rank.cost, C[:n])
    for i in order:
        r = evaluator.evaluate(P[i: i + 1], W[i: i + 1])[0]
        tried.append(r)
        if r.success:
            if min_robustness is None:
                return ConfirmedGrasp(True, P[i], float(W[i]), int(i), r, tried, C)
            rob = grasp_robustness(evaluator, P[i], float(W[i]), robustness_trials, seed=int(i))
            if rob >= min_robustness:
                return ConfirmedGrasp(True, P[i], float(W[i]), int(i), r, tried, C, robustness=rob)
            log.info("grasp %d held but only %.0f %% of its perturbed re-runs did (< %.0f %%)", i, rob * 100,
                     min_robustness * 100)
    if len(skipped):
        tried += evaluator.evaluate(P[skipped], W[skipped])  # unreachable (no physics): what the arm said
    outcomes = ", ".join(r.outcome for r in tried)
    extra = f" with robustness >= {min_robustness:g}" if min_robustness is not None else ""
    return ConfirmedGrasp(False, None, 0.0, -1, None, tried, C, f"none of the top {len(tried)} held{extra} ({outcomes})")
