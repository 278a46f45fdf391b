"""sim_eval: headless MuJoCo close-and-lift trials that confirm generated grasps.

Imports graspkit and assembly; the math packages never import it.  Public names are imported
on first use (PEP 562): ``import sim_eval.batch.inputs`` does not load MuJoCo.

Folders by concern: :mod:`.physics` (the MuJoCo trial: configuration, scene, trial, evaluator,
perturbations, replay), :mod:`.grippers` (``gripper init``/``check``), :mod:`.records` (Rerun
recordings, review, exports, the output reader), and the runners :mod:`.batch`
(``evaluate``), :mod:`.dataset` and :mod:`.label`; :mod:`.procs` (the one process start
method) and :mod:`.assets` (object files of URDFs and ``pybullet_data``) serve them all.
"""
from __future__ import annotations

from graspkit.lazy import lazy_exports

_EXPORTS = {
    "OUTCOMES": "physics.config", "GraspTrialCfg": "physics.config", "SimulationError": "errors",
    "ConfirmedGrasp": "physics.evaluator", "GraspEvaluator": "physics.evaluator",
    "confirm_best_grasp": "physics.evaluator", "grasp_robustness": "physics.evaluator",
    "resting_pose": "physics.evaluator", "TrialResult": "physics.trial",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
