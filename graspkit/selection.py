"""Rectangle selection of mesh faces through a camera: the pure math behind ``annotate()``.

Conventions follow viser's client camera (OpenCV): the camera frame has +z forward (look
direction), +x right and +y down; ``wxyz`` is the rotation ``R_world_camera`` (so
``p_world = R p_camera + position``); ``fov`` is the *vertical* field of view in radians and
``aspect`` = image width / height.  Screen coordinates are normalised image coordinates in
[0, 1]: (0, 0) is the upper-left corner, (1, 1) the lower-right one (what viser's rect-select
event reports).

A face is selected when all three of its vertices project inside the rectangle and lie in
front of the camera.  There is no occlusion test: a rectangle selects through the object, as
the reference annotator does.  ``largest_component=True`` keeps the largest set of selected
faces connected through shared vertices.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import torch

from .arrays import as_tensor, device_of, to_numpy
from .errors import InputError

__all__ = [
    "Camera",
    "look_at_wxyz",
    "project_points",
    "points_in_rect",
    "faces_in_rect",
    "quat_to_matrix",
]


@dataclasses.dataclass(frozen=True)
class Camera:
    """A pinhole camera in viser's convention (see the module doc)."""

    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    fov: float
    """Vertical field of view (radians)."""
    aspect: float
    """Image width / height."""
    near: float = 1e-6
    """Points closer than this along the look direction count as not visible."""

    def __post_init__(self):
        pos = np.asarray(self.position, dtype=np.float64).reshape(-1)
        q = np.asarray(self.wxyz, dtype=np.float64).reshape(-1)
        if pos.shape != (3,) or not np.isfinite(pos).all():
            raise InputError(f"Camera.position must be 3 finite numbers, got {self.position!r}")
        if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) < 1e-9:
            raise InputError(f"Camera.wxyz must be a non-zero quaternion (w, x, y, z), got {self.wxyz!r}")
        if not (isinstance(self.fov, (int, float)) and 0.0 < float(self.fov) < math.pi):
            raise InputError(f"Camera.fov must be a vertical field of view in (0, pi) radians, got {self.fov!r}")
        if not (isinstance(self.aspect, (int, float)) and math.isfinite(self.aspect) and float(self.aspect) > 0):
            raise InputError(f"Camera.aspect must be width / height > 0, got {self.aspect!r}")
        object.__setattr__(self, "position", tuple(float(x) for x in pos))
        object.__setattr__(self, "wxyz", tuple(float(x) for x in q / np.linalg.norm(q)))
        object.__setattr__(self, "fov", float(self.fov))
        object.__setattr__(self, "aspect", float(self.aspect))

    @classmethod
    def from_viser(cls, camera: Any) -> "Camera":
        """From a viser ``CameraHandle`` (``client.camera``)."""
        return cls(
            position=tuple(np.asarray(camera.position, dtype=np.float64)),
            wxyz=tuple(np.asarray(camera.wxyz, dtype=np.float64)),
            fov=float(camera.fov),
            aspect=float(camera.aspect),
        )

    @classmethod
    def looking_at(cls, position: Any, target: Any, up: Any = (0.0, 0.0, 1.0), fov: float = math.radians(75), aspect: float = 16 / 9) -> "Camera":
        """A camera at ``position`` looking at ``target`` with ``up`` towards the top of the image."""
        return cls(tuple(np.asarray(position, dtype=np.float64)), tuple(look_at_wxyz(position, target, up)), fov, aspect)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def quat_to_matrix(wxyz: Any) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion ``(w, x, y, z)`` (normalised here)."""
    w, x, y, z = np.asarray(wxyz, dtype=np.float64) / np.linalg.norm(wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _matrix_to_quat(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0 else -q


def look_at_wxyz(position: Any, target: Any, up: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``R_world_camera`` as ``(w, x, y, z)`` for an OpenCV camera at ``position`` looking at
    ``target``, with ``up`` pointing to the top of the image."""
    p, t, u = (np.asarray(a, dtype=np.float64).reshape(3) for a in (position, target, up))
    fwd = t - p
    if np.linalg.norm(fwd) < 1e-12:
        raise InputError("look_at_wxyz: position and target coincide")
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, u)
    if np.linalg.norm(right) < 1e-9:
        raise InputError("look_at_wxyz: the up direction is parallel to the look direction; pick another up")
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return _matrix_to_quat(np.stack([right, down, fwd], axis=1))


def _project_np(points: np.ndarray, cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    R = quat_to_matrix(cam.wxyz)
    pc = (points.astype(np.float64) - np.asarray(cam.position)) @ R  # = R^T (p - t), row-wise
    depth = pc[:, 2]
    tan_half = math.tan(cam.fov / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = np.where(np.abs(depth) > 1e-12, depth, np.nan)
        u = 0.5 + pc[:, 0] / (safe * 2 * tan_half * cam.aspect)
        v = 0.5 + pc[:, 1] / (safe * 2 * tan_half)
    return np.stack([u, v], axis=1), depth


def project_points(points: Any, camera: Camera) -> tuple[torch.Tensor, torch.Tensor]:
    """Normalised image coordinates ``(N, 2)`` (u right, v down, [0, 1] on screen) and depth
    along the look direction ``(N,)`` of world points ``(N, 3)``.  Points at depth 0 get NaN
    coordinates; points behind the camera get meaningless ones (check ``depth``)."""
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a graspkit.selection.Camera, got {type(camera).__name__}")
    pts = as_tensor(points, "points", (None, 3), dtype=torch.float64)
    uv, depth = _project_np(to_numpy(pts), camera)
    dev = device_of(points)
    return torch.from_numpy(uv).float().to(dev), torch.from_numpy(depth).float().to(dev)


def _normalise_rect(rect_min: Any, rect_max: Any) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(rect_min, dtype=np.float64).reshape(-1)
    b = np.asarray(rect_max, dtype=np.float64).reshape(-1)
    if a.shape != (2,) or b.shape != (2,) or not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise InputError(f"rectangle corners must be two (u, v) pairs, got {rect_min!r}, {rect_max!r}")
    return np.minimum(a, b), np.maximum(a, b)


def _in_rect_np(uv: np.ndarray, depth: np.ndarray, lo: np.ndarray, hi: np.ndarray, near: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return (depth > near) & (uv >= lo).all(axis=1) & (uv <= hi).all(axis=1)


def points_in_rect(points: Any, camera: Camera, rect_min: Any, rect_max: Any) -> torch.Tensor:
    """Bool mask ``(N,)``: the point is in front of the camera and projects inside the
    rectangle (corners in normalised image coordinates, any order)."""
    lo, hi = _normalise_rect(rect_min, rect_max)
    pts = as_tensor(points, "points", (None, 3), dtype=torch.float64)
    uv, depth = _project_np(to_numpy(pts), camera)
    return torch.from_numpy(_in_rect_np(uv, depth, lo, hi, camera.near)).to(device_of(points))


def faces_in_rect(
    vertices: Any,
    triangles: Any,
    camera: Camera,
    rect_min: Any,
    rect_max: Any,
    largest_component: bool = False,
) -> torch.Tensor:
    """Ids ``(K,)`` int64 (sorted) of the faces whose three vertices project inside the
    rectangle (see :func:`points_in_rect`); with ``largest_component`` only the largest set
    of them connected through shared vertices.  Empty when nothing is inside."""
    from .mesh import largest_connected_faces

    lo, hi = _normalise_rect(rect_min, rect_max)
    v = to_numpy(as_tensor(vertices, "vertices", (None, 3), dtype=torch.float64))
    f = to_numpy(as_tensor(triangles, "triangles", (None, 3), dtype=torch.int64))
    if f.size and (f.min() < 0 or f.max() >= v.shape[0]):
        raise InputError(f"triangles index vertices out of range [0, {v.shape[0] - 1}]")
    uv, depth = _project_np(v, camera)
    inside = _in_rect_np(uv, depth, lo, hi, camera.near)
    ids = np.nonzero(inside[f].all(axis=1))[0].astype(np.int64)
    if largest_component and ids.size:
        ids = np.sort(largest_connected_faces(f, ids))
    return torch.from_numpy(ids).to(device_of(vertices))
