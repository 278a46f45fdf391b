"""graspkit: antipodal grasp generation for parallel-jaw grippers (fast on a CPU).

>>> from graspkit import GraspGenerator, load_mesh
>>> v, f = load_mesh("data/objects/mug.obj")
>>> gen = GraspGenerator(v, f)
>>> pairs = gen.generate()
>>> ok, pose, width = gen.get_grasp_poses(torch.eye(4), [0, 0, -1])
"""
from .collision import GripperCollisionCfg, GripperCollisionChecker
from .config import MISSING, configclass
from .convex import ConvexCollisionChecker, ConvexCollisionCheckerCfg
from .errors import (
    ConfigError,
    DecompositionError,
    GraspkitError,
    GripperError,
    InputError,
    MeshError,
)
from .generator import GraspGenerator, GraspGeneratorCfg
from .mesh import load_mesh, validate_mesh
from .sampling import AntipodalSampler, AntipodalSamplerCfg

__version__ = "0.1.0"

__all__ = [
    "AntipodalSampler",
    "AntipodalSamplerCfg",
    "ConfigError",
    "ConvexCollisionChecker",
    "ConvexCollisionCheckerCfg",
    "DecompositionError",
    "GraspGenerator",
    "GraspGeneratorCfg",
    "GraspkitError",
    "GripperCollisionCfg",
    "GripperCollisionChecker",
    "GripperError",
    "InputError",
    "MISSING",
    "MeshError",
    "configclass",
    "load_mesh",
    "validate_mesh",
]
