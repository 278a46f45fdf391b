"""Typed errors of the URDF assembly.

Both subclass :class:`ValueError`: every failure here is caused by an input (a file, a transform,
a name) that the caller can fix. Messages say what was wrong, with which input, and what to do.
"""

from __future__ import annotations

__all__ = ["AssemblyError", "URDFError", "XacroFileError"]


class AssemblyError(ValueError):
    """The assembly cannot be built as requested (bad component, mesh, name, transform or tree)."""


class URDFError(AssemblyError):
    """An input URDF (or XML snippet) is unreadable, malformed or not a valid kinematic tree."""


class XacroFileError(URDFError):
    """The input is a xacro file, not yet expanded into a URDF (``graspkit gripper init`` expands one)."""
