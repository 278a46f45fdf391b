"""Ranking grasps with the arm: which candidates the robot reaches, and in what order to try them.

:func:`rank_with_arm` runs the kinematic part of each candidate's arm trial (IK at the pre-grasp,
the grasp and the lift, the approach swept in joint space: :meth:`ArmTrialRunner.plan
<sim_eval.arm.trial.ArmTrialRunner.plan>`, no physics) and orders the reachable ones by the
generator's cost plus ``weight`` times the reachability cost (:func:`~sim_eval.arm.ik.reach_costs`:
distance to the joint limits and manipulability at the grasp, 0..1); the unreachable ones follow
in the generator's order.  :func:`arm_trials` is what ``graspkit evaluate --robot`` runs: of the
first ``REACH_TRIES x top_k`` candidates, trials of the ``top_k`` best reachable, and the
unreachable ones kept (their results say why; no physics ran for them).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.errors import InputError

from sim_eval.arm.ik import REACH_WEIGHT, reach_costs

__all__ = ["REACH_TRIES", "ArmRanking", "rank_with_arm", "arm_trials", "check_reach_weight"]

REACH_TRIES = 5  # candidates assessed per trial asked for (top_k, max_trials)


@dataclass
class ArmRanking:
    """The arm's verdict on ``N`` candidates (in the caller's order)."""

    order: np.ndarray  # (N,) candidate indices: reachable by ``cost``, then unreachable in input order
    reachable: np.ndarray  # (N,) bool
    q: np.ndarray  # (N, J) the arm's joints at the grasp (NaN: unreachable)
    reach_cost: np.ndarray  # (N,) 0..1 (NaN: unreachable)
    cost: np.ndarray  # (N,) generator cost + weight * reach_cost (NaN: unreachable)
    reasons: list  # (N,) why a candidate is unreachable (None: reachable)
    weight: float = REACH_WEIGHT

    @property
    def n_reachable(self) -> int:
        return int(self.reachable.sum())

    @property
    def reachable_order(self) -> np.ndarray:
        """The reachable candidates, best first (what gets trials)."""
        return self.order[self.reachable[self.order]]

    @property
    def unreachable_order(self) -> np.ndarray:
        """The unreachable candidates, in the generator's order (no physics runs for them)."""
        return self.order[~self.reachable[self.order]]


def check_reach_weight(weight) -> float:
    """``weight`` as a float, or :class:`InputError` unless it is a finite number >= 0."""
    if isinstance(weight, bool) or not isinstance(weight, (int, float, np.floating, np.integer)) \
            or not np.isfinite(weight) or weight < 0:
        raise InputError(f"reach_weight must be a finite number >= 0, got {weight!r}")
    return float(weight)


def rank_with_arm(evaluator, poses, open_lengths, costs, weight: float = REACH_WEIGHT) -> ArmRanking:
    """Rank candidates ``poses (N, 4, 4)`` world, ``open_lengths (N,)``, their generator ``costs
    (N,)`` for ``evaluator``'s arm (a :class:`~sim_eval.physics.evaluator.GraspEvaluator` built with
    ``robot=``); the plans are kept, so trials of these grasps do not solve the IK again."""
    if evaluator.arm is None:
        raise InputError("rank_with_arm needs a GraspEvaluator with a robot (GraspEvaluator(..., robot=URDF))")
    w = check_reach_weight(weight)
    P, W = evaluator.check_grasps(poses, open_lengths)
    C = np.asarray(costs, np.float64).reshape(-1)
    if C.shape != (len(P),) or not np.isfinite(C).all():
        raise InputError(f"costs must be {len(P)} finite numbers, got shape {C.shape}")
    runner = evaluator._runner
    plans = [runner.plan(p, float(x)) for p, x in zip(P, W)]
    reasons = [pl["reason"] for pl in plans]
    ok = np.array([r is None for r in reasons], bool)
    J = len(evaluator.arm.joint_names)
    q = np.full((len(P), J), np.nan)
    if ok.any():
        q[ok] = np.stack([pl["q_grasp"] for pl, good in zip(plans, ok) if good])
    rc = reach_costs(evaluator.arm, q)
    total = np.where(ok, C + w * np.nan_to_num(rc), np.nan)
    reach_idx = np.nonzero(ok)[0]
    order = np.concatenate([reach_idx[np.argsort(total[ok], kind="stable")], np.nonzero(~ok)[0]]).astype(int)
    return ArmRanking(order, ok, q, rc, total, reasons, w)


def arm_trials(evaluator, poses, open_lengths, costs, top_k: int, workers: int = 1, record: bool = False,
               weight: float = REACH_WEIGHT) -> tuple[np.ndarray, list, ArmRanking]:
    """Trials of the ``top_k`` best reachable of the first ``REACH_TRIES x top_k`` candidates (by
    :func:`rank_with_arm`), then the unreachable ones among them (no physics): ``(indices into the
    candidates, in the order of the results; results; the ranking of the candidates assessed)``."""
    P = np.asarray(poses, np.float64)
    n = min(len(P), REACH_TRIES * int(top_k))
    rank = rank_with_arm(evaluator, P[:n], np.asarray(open_lengths)[:n], np.asarray(costs)[:n], weight)
    tried, skipped = rank.reachable_order[:top_k], rank.unreachable_order
    idx = np.concatenate([tried, skipped]).astype(int)
    W = np.asarray(open_lengths, np.float64)
    results = evaluator.evaluate(P[tried], W[tried], workers=workers, record=record) if len(tried) else []
    if len(skipped):
        results += evaluator.evaluate(P[skipped], W[skipped], record=record)  # unreachable: the cached plans say so
    return idx, results, rank
