"""sim_eval: headless MuJoCo close-and-lift trials that confirm generated grasps.

Imports graspkit and assembly; the math packages never import it.  Public names are imported
on first use (PEP 562): ``import sim_eval.batch.inputs`` does not load MuJoCo.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "OUTCOMES": "config", "GraspTrialCfg": "config", "SimulationError": "errors",
    "ConfirmedGrasp": "evaluator", "GraspEvaluator": "evaluator", "confirm_best_grasp": "evaluator",
    "resting_pose": "evaluator", "TrialResult": "trial",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sim_eval' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
