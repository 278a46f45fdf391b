"""sim_eval: headless MuJoCo close-and-lift trials that confirm generated grasps.

Imports graspkit and assembly; the math packages never import it.  Public names are imported
on first use (PEP 562): ``import sim_eval.batch.inputs`` does not load MuJoCo.
"""
from __future__ import annotations

from graspkit.lazy import lazy_exports

_EXPORTS = {
    "OUTCOMES": "config", "GraspTrialCfg": "config", "SimulationError": "errors",
    "ConfirmedGrasp": "evaluator", "GraspEvaluator": "evaluator", "confirm_best_grasp": "evaluator",
    "grasp_robustness": "evaluator",
    "resting_pose": "evaluator", "TrialResult": "trial",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
