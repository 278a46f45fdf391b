"""Array plumbing shared by the public entry points: accept torch or numpy, check shapes.

Positions are float32, indices int64; results go back to the input's device.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch

from .errors import InputError


def as_tensor(
    x: Any,
    name: str,
    shape: Sequence[int | None] | None = None,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
    finite: bool = True,
) -> torch.Tensor:
    """Convert ``x`` (tensor, ndarray, nested list) to a tensor and check its shape.

    ``shape`` uses ``None`` for a free dimension, e.g. ``(None, 3)``.  Raises
    :class:`InputError` with the argument's ``name`` on a wrong shape, a non-numeric dtype
    or NaN/inf values (when ``finite``).
    """
    if isinstance(x, torch.Tensor):
        t = x
    else:
        try:
            arr = np.asarray(x)
        except Exception as exc:  # ragged lists and the like
            raise InputError(f"{name}: cannot be read as an array ({exc})") from exc
        if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise InputError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
        t = torch.from_numpy(np.ascontiguousarray(arr))
    if t.is_complex():
        raise InputError(f"{name}: complex values are not supported")
    if shape is not None:
        ok = t.dim() == len(shape) and all(s is None or s == d for s, d in zip(shape, t.shape))
        if not ok:
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            raise InputError(f"{name}: expected shape {want}, got {tuple(t.shape)}")
    if dtype.is_floating_point:
        if finite and t.is_floating_point() and t.numel() and not bool(torch.isfinite(t).all()):
            raise InputError(f"{name}: contains NaN or infinite values")
        t = t.to(dtype)
    else:
        if t.is_floating_point():
            if t.numel() and not bool((t == t.round()).all()):
                raise InputError(f"{name}: expected integer indices, got non-integer floats")
        t = t.to(dtype)
    if device is not None:
        t = t.to(device)
    return t


def as_pose(x: Any, name: str = "pose", device=None) -> torch.Tensor:
    """A (4, 4) rigid transform as float32; :class:`InputError` if it is not rigid."""
    t = as_tensor(x, name, (4, 4), device=device)
    check_rigid(t.unsqueeze(0), name)
    return t


def check_rigid(poses: torch.Tensor, name: str, atol: float = 1e-3) -> None:
    """Raise :class:`InputError` unless every (…, 4, 4) matrix is a proper rigid transform."""
    r = poses[..., :3, :3].double()
    eye = torch.eye(3, dtype=r.dtype, device=r.device)
    ortho = (r @ r.transpose(-1, -2) - eye).abs().amax() if r.numel() else torch.tensor(0.0)
    det = torch.linalg.det(r) if r.numel() else torch.ones(1)
    bottom = poses[..., 3, :].double()
    want = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=bottom.dtype, device=bottom.device)
    if float(ortho) > atol or bool((det < 0).any()) or bool(((bottom - want).abs() > 1e-6).any()):
        raise InputError(
            f"{name}: expected rigid 4x4 transform(s) (orthonormal rotation with det +1, "
            f"last row 0 0 0 1)"
        )


def as_direction(x: Any, name: str, device=None) -> torch.Tensor:
    """A (3,) unit vector (float32); :class:`InputError` for a zero or non-finite vector.
    Any non-zero length is a direction (``1e-12 0 0`` is +x): it is normalised in float64."""
    t = as_tensor(x, name, (3,), dtype=torch.float64, device=device)
    m = float(t.abs().max())
    if m == 0.0:
        raise InputError(f"{name}: must be a non-zero 3-vector (a direction), got {t.tolist()}")
    u = t / m
    return (u / u.norm()).to(torch.float32)


def to_numpy(t: Any) -> np.ndarray:
    """Tensor or array to a numpy array (CPU)."""
    if isinstance(t, torch.Tensor):
        return t.detach().cpu().numpy()
    return np.asarray(t)


def device_of(*xs: Any) -> torch.device:
    """The device of the first tensor among ``xs`` (CPU when none is a tensor)."""
    for x in xs:
        if isinstance(x, torch.Tensor):
            return x.device
    return torch.device("cpu")
