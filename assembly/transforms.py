"""Rigid transforms: validation and conversion between 4×4 matrices and URDF ``xyz``/``rpy``.

URDF ``rpy`` is roll about x, then pitch about y, then yaw about z, all about fixed axes:
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from assembly.errors import AssemblyError

__all__ = [
    "as_rigid_transform",
    "matrix_from_xyz_rpy",
    "xyz_rpy_from_matrix",
    "rotation_from_rpy",
    "format_floats",
]

_ORTHO_TOL = 1e-6


def rotation_from_rpy(rpy: Sequence[float]) -> np.ndarray:
    """(3,) roll, pitch, yaw in radians -> (3, 3) rotation ``Rz @ Ry @ Rx``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_from_xyz_rpy(xyz: Sequence[float] = (0, 0, 0), rpy: Sequence[float] = (0, 0, 0)) -> np.ndarray:
    """(3,) translation in metres and (3,) URDF rpy in radians -> (4, 4) float64 pose."""
    xyz_a = np.asarray(xyz, dtype=float).reshape(-1)
    rpy_a = np.asarray(rpy, dtype=float).reshape(-1)
    if xyz_a.shape != (3,) or rpy_a.shape != (3,):
        raise AssemblyError(
            f"xyz and rpy must have three numbers each, got xyz={list(xyz)!r} rpy={list(rpy)!r}."
        )
    if not (np.all(np.isfinite(xyz_a)) and np.all(np.isfinite(rpy_a))):
        raise AssemblyError(f"xyz/rpy must be finite, got xyz={xyz_a.tolist()} rpy={rpy_a.tolist()}.")
    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(rpy_a)
    T[:3, 3] = xyz_a
    return T


def xyz_rpy_from_matrix(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(4, 4) rigid pose -> ((3,) xyz, (3,) rpy) such that ``matrix_from_xyz_rpy`` rebuilds it.

    At the pitch = ±π/2 singularity roll is set to 0 and yaw absorbs the rotation about z.
    """
    R = np.asarray(T, dtype=float)[:3, :3]
    xyz = np.asarray(T, dtype=float)[:3, 3].copy()
    cp = float(np.hypot(R[0, 0], R[1, 0]))
    pitch = float(np.arctan2(-R[2, 0], cp))
    if cp > 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    return xyz, np.array([roll, pitch, yaw])


def as_rigid_transform(transform: Any, what: str = "transform") -> np.ndarray:
    """Validate ``transform`` (None or a 4×4 array-like) and return a (4, 4) float64 copy.

    None is the identity. Raises :class:`AssemblyError` unless the matrix is finite, has bottom
    row ``[0, 0, 0, 1]`` and a proper rotation (orthonormal within 1e-6, determinant +1).
    """
    if transform is None:
        return np.eye(4)
    try:
        T = np.array(transform, dtype=float)
    except (TypeError, ValueError) as exc:
        raise AssemblyError(
            f"{what}: cannot be read as a 4x4 matrix of numbers ({exc}); pass a 4x4 homogeneous "
            "transform (numpy array or nested list)."
        ) from exc
    if T.shape != (4, 4):
        raise AssemblyError(
            f"{what}: expected shape (4, 4), got {T.shape}; pass a 4x4 homogeneous transform."
        )
    if not np.all(np.isfinite(T)):
        raise AssemblyError(f"{what}: contains NaN or infinity; pass finite numbers.")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise AssemblyError(
            f"{what}: bottom row is {T[3].tolist()}, must be [0, 0, 0, 1] for a rigid transform."
        )
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > _ORTHO_TOL:
        raise AssemblyError(
            f"{what}: the rotation block is not orthonormal (max |R^T R - I| = {err:.2e}); "
            "scaling and shear are not allowed in a rigid transform."
        )
    if np.linalg.det(R) < 0:
        raise AssemblyError(
            f"{what}: the rotation block has determinant -1 (a reflection); use a proper rotation."
        )
    T[3] = [0.0, 0.0, 0.0, 1.0]
    return T


def format_floats(values: Sequence[float]) -> str:
    """Space-separated repr of floats for URDF attributes, with tiny values snapped to 0."""
    out = []
    for v in values:
        fv = float(v)
        if abs(fv) < 1e-15:
            fv = 0.0
        out.append(repr(fv))
    return " ".join(out)
