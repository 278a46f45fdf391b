"""Robustness perturbations of grasps: seeded pose noise in each grasp's own frame and friction and
mass factors, as ``graspkit dataset --robustness``, ``graspkit label --robustness`` and
:func:`sim_eval.physics.evaluator.grasp_robustness` draw them."""
from __future__ import annotations

import math

import numpy as np

from graspkit.config import configclass

__all__ = ["PerturbationCfg", "perturbation_draws", "perturbed_poses"]


@configclass
class PerturbationCfg:
    """The noise of one perturbed re-run (``DatasetCfg`` holds the same four settings)."""

    pose_noise_position: float = 0.003
    """Std of the grasp position noise (m): a calibrated robot's hand-eye and tracking error."""
    pose_noise_angle: float = math.radians(3.0)
    """Std of the grasp orientation noise (rad), about a random axis."""
    friction_range: tuple[float, float] = (0.7, 1.3)
    """Pad-object friction scaled uniformly in this range (materials and dust)."""
    mass_range: tuple[float, float] = (0.7, 1.3)
    """Object mass (and inertia) scaled uniformly in this range (density unknown to +-30 %)."""


def perturbation_draws(n: int, k: int, cfg, seed: int) -> dict[str, np.ndarray]:
    """The robustness perturbations of ``n`` grasps x ``k`` re-runs, seeded: ``offset (n, k, 3)``
    position noise in the grasp frame (m), ``rotvec (n, k, 3)`` orientation noise (rad, grasp
    frame), ``scales (n, k, 2)`` friction and mass factors.  ``cfg``: a :class:`PerturbationCfg`
    or anything with its four settings (``DatasetCfg``)."""
    rng = np.random.default_rng([seed, 0x5EED])
    offset = rng.normal(scale=cfg.pose_noise_position, size=(n, k, 3))
    axis = rng.normal(size=(n, k, 3))
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    rotvec = axis * rng.normal(scale=cfg.pose_noise_angle, size=(n, k, 1))
    scales = np.stack([rng.uniform(*cfg.friction_range, size=(n, k)), rng.uniform(*cfg.mass_range, size=(n, k))], -1)
    return {"offset": offset, "rotvec": rotvec, "scales": scales}


def perturbed_poses(poses: np.ndarray, offset: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """``poses (n, 4, 4)`` moved by ``offset (n, 3)`` and turned by ``rotvec (n, 3)``, both in
    each grasp's own frame (zero noise gives the poses back exactly; a rigid pose stays as rigid:
    the noise is an exact rotation)."""
    from scipy.spatial.transform import Rotation

    D = np.tile(np.eye(4), (len(poses), 1, 1))
    D[:, :3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    D[:, :3, 3] = offset
    return np.asarray(poses, dtype=np.float64) @ D
