"""Typed errors of the simulation harness."""
from __future__ import annotations

from graspkit.errors import GraspkitError


class SimulationError(GraspkitError, RuntimeError):
    """The MuJoCo model could not be built or a trial could not run."""
