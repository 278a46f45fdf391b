"""sim_eval: headless MuJoCo close-and-lift trials that confirm generated grasps.

Imports graspkit and assembly; the math packages never import it.
"""
from .config import OUTCOMES, GraspTrialCfg
from .errors import SimulationError
from .evaluator import ConfirmedGrasp, GraspEvaluator, confirm_best_grasp, resting_pose
from .trial import TrialResult

__all__ = ["OUTCOMES", "ConfirmedGrasp", "GraspEvaluator", "GraspTrialCfg", "SimulationError", "TrialResult", "confirm_best_grasp", "resting_pose"]
