"""Typed errors of the grasp generator.

Every error says what was wrong, with which input, and what to do about it.
"""
from __future__ import annotations


class GraspkitError(Exception):
    """Base class of every error raised on purpose by graspkit."""


class MeshError(GraspkitError, ValueError):
    """A mesh could not be read or is not usable (empty, NaN, bad indices, degenerate)."""


class ConfigError(GraspkitError, ValueError):
    """A configuration value is out of range or inconsistent with another one."""


class InputError(GraspkitError, ValueError):
    """An array argument has the wrong shape, dtype or values."""


class DecompositionError(GraspkitError, RuntimeError):
    """Convex decomposition (CoACD) failed or returned no usable hull."""


class GripperError(GraspkitError, ValueError):
    """A gripper description is missing, unreadable or inconsistent."""


class AnnotationError(GraspkitError, RuntimeError):
    """The interactive annotator could not start (port in use, viser missing) or ended
    (timeout, Ctrl-C, page closed) before a selection was confirmed."""


class StateError(GraspkitError, RuntimeError):
    """A method was called before the step it needs, e.g. ``get_grasp_poses`` before
    ``generate()`` (or ``annotate()``) produced antipodal pairs."""
