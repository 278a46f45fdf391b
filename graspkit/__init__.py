"""graspkit: antipodal grasp generation for parallel-jaw grippers (fast on a CPU).

>>> from graspkit import GraspGenerator, load_mesh
>>> v, f = load_mesh("data/objects/mug.obj")
>>> gen = GraspGenerator(v, f)
>>> pairs = gen.generate()
>>> ok, pose, width = gen.get_grasp_poses(torch.eye(4), [0, 0, -1])

The public names are imported on first use (PEP 562), so ``import graspkit.errors`` or
``graspkit.fileio`` does not load torch or open3d.  The contract: docs/design.md.
"""
from __future__ import annotations

from .lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "AntipodalSampler": "sampling", "AntipodalSamplerCfg": "sampling",
    "ConfigError": "errors", "DecompositionError": "errors", "GraspkitError": "errors", "GripperError": "errors",
    "InputError": "errors", "MeshError": "errors", "StateError": "errors", "AnnotationError": "errors",
    "ConvexCollisionChecker": "convex", "ConvexCollisionCheckerCfg": "convex",
    "GraspGenerator": "generator", "GraspGeneratorCfg": "generator",
    "GripperCollisionCfg": "collision", "GripperCollisionChecker": "collision",
    "MISSING": "config", "configclass": "config",
    "load_mesh": "mesh", "validate_mesh": "mesh",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
