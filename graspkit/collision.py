"""Gripper-vs-object collision with the box model of docs/design.md.

In the grasp frame, with ``w = min(open_length + open_check_margin, max_open_length)`` (the
fingers cannot open wider than the gripper, and the simulator does not open them wider): two finger boxes
``(x_thickness, y_thickness, finger_length)`` centred at ``x = ±(w/2 + x_thickness/2)``,
``z = 0``; a palm box ``(max_open_length + 2·x_thickness, y_thickness, root_z_width)`` centred
at ``z = -(finger_length + root_z_width)/2``.  A gripper whose palm is wider than that may
give ``root_x_width`` / ``root_y_thickness`` (refinement of docs/design.md; default: as above).

Each box is tested against each convex hull of the object with the separating-axis test on
the box's 3 face normals and the hull's face normals (a bounding-sphere broad phase first),
and, where those show an overlap shallower than ``edge_refine_depth``, on the edge×edge
axes.  Both shapes are convex, so any overlap — a hull vertex, an edge or a face inside a
box, a box corner inside a hull — is found; leaving edge axes out for deeper overlaps can
only report a near miss as a collision (never a collision as free).  The largest separation over the
tested axes is a signed distance: negative = penetration depth along the best axis.

Speed: the box-axis test (hull vertices in the box frame, one GEMM) runs first; the hull
face test only where it did not separate; a pose found overlapping deeper than
``edge_refine_depth`` skips the remaining hulls, and edge axes are tested last, only for
poses that have no deeper overlap.  So ``min_distance`` decides collisions like the full
test, is a lower bound of the clearance for free poses, and for colliding poses is the
penetration of an overlapping hull found (not necessarily the deepest).

Precision: poses are brought into the object frame in float64 and the boxes are placed
relative to the hulls' local origin, so an object 1 km from the world origin is checked
as exactly as one at the origin (:meth:`GripperCollisionChecker.query_in_object_frame` takes
object-frame poses directly).  Memory: poses are processed in chunks sized by the hull's
vertex and plane counts.
"""
from __future__ import annotations

import logging
import math
from typing import Any, Sequence

import numpy as np
import torch

from .arrays import as_tensor, check_rigid, device_of
from .config import check_int, check_positive, configclass
from .convex import HULL_MAX_VERTICES, ConvexCollisionChecker, HullSet, points_signed_distance
from .errors import ConfigError, InputError

log = logging.getLogger(__name__)

__all__ = [
    "GripperCollisionCfg",
    "GripperCollisionChecker",
    "gripper_boxes",
    "box_hull_separation",
    "gripper_box_points",
    "ground_clearance",
]


@configclass
class GripperCollisionCfg:
    """Box model of a parallel-jaw gripper (metres), see the module doc."""

    max_open_length: float = 0.1
    finger_length: float = 0.08
    y_thickness: float = 0.03
    x_thickness: float = 0.01
    root_z_width: float = 0.08
    point_sample_dense: float = 0.01
    """Spacing of the surface points of the dense (reference) point check."""
    max_decomposition_hulls: int = 16
    open_check_margin: float = 0.01
    """Added to the contact distance so the open fingers clear the object."""
    root_x_width: float | None = None
    """Palm size along the closing axis; None: ``max_open_length + 2 x_thickness`` (docs/design.md).
    Real palms are often wider (the Franka hand's is 0.204 m)."""
    root_y_thickness: float | None = None
    """Palm size across the closing axis; None: ``y_thickness`` (docs/design.md)."""
    max_hull_vertices: int = HULL_MAX_VERTICES
    """Hulls with more vertices are reduced to this many by an outer approximation
    (``graspkit.convex.simplify_hull``): bounds memory and time for big convex meshes."""
    decomposition_max_faces: int | None = None
    """Pre-simplify what CoACD decomposes to about this many faces (quadric decimation);
    None: as it is.  CoACD takes 30-60 s per 100k faces (2 cores); 20000 is a good value."""
    finger_extension: float = 0.0
    """How much further (m) the finger boxes reach towards the palm than ``finger_length / 2``
    below the grasp frame; the palm box starts below them.  For fingers whose contact pads sit
    near their tips, with bare finger between the pads and the palm (the grasp frame at the pad
    middle, the finger boxes still covering the whole finger).  0: docs/design.md's box model.
    Negative (above ``-finger_length``): the finger boxes stop short of ``-finger_length / 2`` and
    the palm box rises between the fingers to meet them (a rotating jaw narrows toward its hinge
    below the pads: that V is covered by the palm box)."""
    tcp_shift: tuple[tuple[float, float], ...] | None = None
    """``(open_length, dz)`` pairs, open lengths increasing: how far (m, along the approach)
    the pad middle at that opening lies beyond where it is at the widest opening.  Linkage
    grippers (Robotiq 2F-85) move their pads along the approach as they close; the grasp frame
    follows the pads, so the palm box sits ``dz`` further back and the finger boxes reach
    down to it.  None: fingers that translate along the closing axis only (refinement of
    docs/design.md; ``GripperDescription.collision_cfg`` fills it from the kinematics table)."""

    def __post_init__(self):
        check_positive(
            self, "max_open_length", "finger_length", "y_thickness", "x_thickness", "root_z_width", "point_sample_dense"
        )
        check_positive(self, "open_check_margin", allow_zero=True)
        if not (isinstance(self.finger_extension, (int, float)) and not isinstance(self.finger_extension, bool)
                and math.isfinite(self.finger_extension) and self.finger_extension > -self.finger_length):
            raise ConfigError("GripperCollisionCfg.finger_extension must be a finite number > -finger_length "
                              f"({-self.finger_length}): the finger boxes must keep some length, got "
                              f"{self.finger_extension!r}")
        check_int(self, "max_decomposition_hulls", minimum=1)
        check_int(self, "max_hull_vertices", minimum=8)
        if self.decomposition_max_faces is not None:
            check_int(self, "decomposition_max_faces", minimum=100)
        for name in ("root_x_width", "root_y_thickness"):
            if getattr(self, name) is not None:
                check_positive(self, name)
        if self.tcp_shift is not None:
            try:
                table = np.asarray(self.tcp_shift, dtype=np.float64)
            except (TypeError, ValueError):
                table = np.zeros((0,))
            if (table.ndim != 2 or table.shape[1] != 2 or len(table) < 2 or not np.isfinite(table).all()
                    or not np.all(np.diff(table[:, 0]) > 0)):
                raise ConfigError("GripperCollisionCfg.tcp_shift must be >= 2 (open_length, dz) pairs with "
                                  f"increasing open lengths, got {self.tcp_shift!r}")
            self.tcp_shift = tuple((float(a), float(b)) for a, b in table)

    def shift_at(self, open_lengths: torch.Tensor) -> torch.Tensor:
        """``dz (B,)`` of :attr:`tcp_shift` at each open length (linear, clamped at the ends);
        zeros without a table."""
        if self.tcp_shift is None:
            return torch.zeros_like(open_lengths)
        t = torch.as_tensor(self.tcp_shift, dtype=open_lengths.dtype, device=open_lengths.device)
        x, y = t[:, 0].contiguous(), t[:, 1].contiguous()
        w = open_lengths.clamp(x[0], x[-1])
        i = torch.searchsorted(x, w.contiguous()).clamp(1, len(x) - 1)
        x0, x1, y0, y1 = x[i - 1], x[i], y[i - 1], y[i]
        return y0 + (w - x0) * (y1 - y0) / (x1 - x0)

    @property
    def finger_reach(self) -> float:
        """How far (m) the finger boxes extend below ``-finger_length / 2``: the
        ``finger_extension`` plus, when the pads move out along the approach, the largest
        positive ``dz`` (so they meet the palm at every opening)."""
        if self.tcp_shift is None:
            return self.finger_extension
        return self.finger_extension + max(0.0, max(dz for _, dz in self.tcp_shift))

    @property
    def palm_size(self) -> tuple[float, float, float]:
        """Full size (x, y, z) of the palm box."""
        x = self.root_x_width if self.root_x_width is not None else self.max_open_length + 2 * self.x_thickness
        y = self.root_y_thickness if self.root_y_thickness is not None else self.y_thickness
        return x, y, self.root_z_width


def gripper_boxes(open_lengths: torch.Tensor, cfg: GripperCollisionCfg) -> tuple[torch.Tensor, torch.Tensor]:
    """Centres ``(B, 3, 3)`` (grasp frame; boxes: left finger, right finger, palm) and
    half-extents ``(3, 3)`` of the box model for each opening ``(B,)``.  With
    ``cfg.finger_extension`` the fingers reach that much further down and the palm starts below
    them; with ``cfg.tcp_shift`` the palm sits ``dz(open_length)`` further back and the finger
    boxes reach down to it (their tips stay at ``finger_length / 2``)."""
    w = (open_lengths + cfg.open_check_margin).clamp(max=max(cfg.max_open_length, 0.0))
    B = w.shape[0]
    c = torch.zeros((B, 3, 3), dtype=w.dtype, device=w.device)
    fx = w / 2 + cfg.x_thickness / 2
    reach = cfg.finger_reach  # 0 unless the pads move along the approach (cfg.tcp_shift)
    c[:, 0, 0] = -fx
    c[:, 1, 0] = fx
    c[:, :2, 2] = -reach / 2
    c[:, 2, 2] = -(cfg.finger_length + cfg.root_z_width) / 2 - cfg.finger_extension
    if cfg.tcp_shift is not None:
        c[:, 2, 2] -= cfg.shift_at(open_lengths)
    half = torch.tensor(
        [
            [cfg.x_thickness / 2, cfg.y_thickness / 2, (cfg.finger_length + reach) / 2],
            [cfg.x_thickness / 2, cfg.y_thickness / 2, (cfg.finger_length + reach) / 2],
            [cfg.palm_size[0] / 2, cfg.palm_size[1] / 2, cfg.root_z_width / 2],
        ],
        dtype=w.dtype,
        device=w.device,
    )
    return c, half


def box_axes_separation(R: torch.Tensor, c: torch.Tensor, half: torch.Tensor, verts: torch.Tensor) -> torch.Tensor:
    """Separation ``(T,)`` of oriented boxes (``R (T, 3, 3)``, centre ``c (T, 3)``, half-extents
    ``half (T, 3)``) from a convex hull with vertices ``verts (V, 3)`` along the 3 box axes:
    the hull's extent in the box frame against the box.  > 0 proves separation."""
    T = R.shape[0]
    R2 = R.permute(1, 0, 2).reshape(3, T * 3)  # one GEMM for all boxes: [j, t*3+k] = R[t, j, k]
    loc = (verts @ R2).view(-1, T, 3)
    cR = torch.einsum("tj,tjk->tk", c, R)
    return torch.maximum(loc.amin(dim=0) - cR - half, -half - loc.amax(dim=0) + cR).amax(dim=1)


def hull_axes_separation(
    R: torch.Tensor, c: torch.Tensor, half: torch.Tensor, normals: torch.Tensor, offsets: torch.Tensor, pmin: torch.Tensor
) -> torch.Tensor:
    """Separation ``(T,)`` of oriented boxes from a convex hull along the hull's face normals
    ``(F, 3)`` (hull extent along ``n``: ``[pmin, offset]``)."""
    T = R.shape[0]
    R2 = R.permute(1, 0, 2).reshape(3, T * 3)
    r = ((normals @ R2).view(-1, T, 3).abs_() * half.unsqueeze(0)).sum(dim=2)  # (F, T) box radius
    s = normals @ c.T  # (F, T) box centre
    return torch.maximum(s - r - offsets[:, None], pmin[:, None] - s - r).amax(dim=0)


def edge_axes_separation(R: torch.Tensor, c: torch.Tensor, half: torch.Tensor, verts: torch.Tensor, edge_dirs: torch.Tensor) -> torch.Tensor:
    """Separation ``(T,)`` of oriented boxes from a convex hull along the cross products
    ``L = R_k × e`` of the box's axes with the hull's edge directions ``e (E, 3)`` (the
    edge×edge axes of the SAT).  Uses ``L·v = R_k·(e × v)`` so the hull's projections are one
    GEMM, and ``|L·R_i| = |e·R_m|`` for the box's radius (right-handed ``R``)."""
    T, E = R.shape[0], edge_dirs.shape[0]
    if E == 0 or T == 0:
        return torch.full((T,), -float("inf"), dtype=R.dtype, device=R.device)
    V = verts.shape[0]
    ev = torch.linalg.cross(edge_dirs[:, None, :].expand(E, V, 3), verts[None].expand(E, V, 3))  # (E, V, 3)
    proj = (R.transpose(1, 2).reshape(T * 3, 3) @ ev.reshape(E * V, 3).T).view(T, 3, E, V)
    ec = torch.linalg.cross(edge_dirs[None].expand(T, E, 3), c[:, None].expand(T, E, 3))
    s = torch.einsum("tjk,tej->tke", R, ec)  # (T, 3, E) box centre along L
    qe = torch.einsum("tjk,ej->tek", R, edge_dirs)  # (T, E, 3) e in the box frame
    q = qe.abs()
    h0, h1, h2 = half[:, 0:1], half[:, 1:2], half[:, 2:3]
    r = torch.stack(
        [q[..., 2] * h1 + q[..., 1] * h2, q[..., 2] * h0 + q[..., 0] * h2, q[..., 1] * h0 + q[..., 0] * h1], dim=1
    )
    norm = (1 - qe.transpose(1, 2) ** 2).clamp_min(0).sqrt()  # |R_k × e|
    sep = torch.maximum(proj.amin(dim=3) - s - r, s - r - proj.amax(dim=3)) / norm.clamp_min(1e-6)
    sep = torch.where(norm > 1e-4, sep, torch.full_like(sep, -float("inf")))  # parallel: no axis
    return sep.reshape(T, -1).amax(dim=1)


def box_hull_separation(
    R: torch.Tensor, c: torch.Tensor, half: torch.Tensor,
    verts: torch.Tensor, normals: torch.Tensor, offsets: torch.Tensor, pmin: torch.Tensor,
) -> torch.Tensor:
    """Largest separation ``(T,)`` of oriented boxes (rotation ``R (T, 3, 3)``, centre ``c (T, 3)``,
    half-extents ``half (T, 3)``) from one convex hull (vertices ``(V, 3)``, planes ``(F, 3)``,
    ``(F,)``, ``pmin (F,)``) over the box axes and the hull's face normals.  > 0: separated
    (a lower bound of the distance); <= 0: overlapping by at least ``-value`` on every tested axis.
    """
    return torch.maximum(
        box_axes_separation(R, c, half, verts), hull_axes_separation(R, c, half, normals, offsets, pmin)
    )


def ground_clearance(grasp_poses: torch.Tensor, centres: torch.Tensor, half: torch.Tensor, ground_z: float) -> torch.Tensor:
    """Height ``(B,)`` of the lowest box corner above the plane ``z = ground_z`` (world frame).
    Only row 2 (world z) of ``grasp_poses (B, 4, 4)`` is read; heights relative to any
    common reference work (the checker passes them relative to the object's position)."""
    rz = grasp_poses[:, 2, :3]  # (B, 3): world z of the grasp frame's axes
    cz = torch.einsum("bj,bkj->bk", rz, centres) + grasp_poses[:, 2, 3:4]  # (B, 3 boxes)
    extent = torch.einsum("bj,kj->bk", rz.abs(), half)
    return (cz - extent).amin(dim=1) - ground_z


def _chunk(*sizes: int, budget: int = 1 << 24, most: int = 16384) -> int:
    """Poses per chunk so that (poses × the product of ``sizes``) stays under ``budget`` elements."""
    return int(min(most, max(16, budget // max(1, math.prod(sizes)))))


def gripper_box_points(open_lengths: torch.Tensor, cfg: GripperCollisionCfg) -> torch.Tensor:
    """Points ``(B, P, 3)`` (grasp frame) on the surfaces of the three boxes, spaced about
    ``point_sample_dense`` apart (the reference's dense point model)."""
    centres, half = gripper_boxes(open_lengths, cfg)
    parts = []
    for k in range(3):
        h = half[k].cpu().numpy().astype(np.float64)
        axes = [np.linspace(-h[i], h[i], max(2, int(math.ceil(2 * h[i] / cfg.point_sample_dense)) + 1)) for i in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        on_surface = (np.isclose(np.abs(g), h).any(axis=1))
        parts.append((k, torch.as_tensor(g[on_surface], dtype=open_lengths.dtype, device=open_lengths.device)))
    return torch.cat([centres[:, k].unsqueeze(1) + p.unsqueeze(0) for k, p in parts], dim=1)


class GripperCollisionChecker:
    """Collision of the gripper box model, placed at grasp poses, with an object's convex hulls
    (and, optionally, the ground under the object).

    ``hulls`` (list of ``(vertices, faces)``, object frame) skips the decomposition.
    ``edge_refine_depth`` (m): box-hull pairs that the face axes show overlapping by less
    than this are also tested on the edge×edge axes (exact SAT for them); 0 turns it off,
    ``inf`` makes the whole test exact at some cost in speed.
    """

    edge_refine_depth: float = 0.003

    def __init__(
        self,
        object_mesh_verts: Any,
        object_mesh_faces: Any,
        cfg: GripperCollisionCfg | None = None,
        hulls: Sequence[tuple[Any, Any]] | None = None,
        edge_refine_depth: float | None = None,
        **convex_kwargs: Any,
    ):
        if edge_refine_depth is not None:
            if not isinstance(edge_refine_depth, (int, float)) or edge_refine_depth < 0:
                raise InputError(f"edge_refine_depth must be a number >= 0, got {edge_refine_depth!r}")
            self.edge_refine_depth = float(edge_refine_depth)
        self.cfg = GripperCollisionCfg() if cfg is None else cfg
        if not isinstance(self.cfg, GripperCollisionCfg):
            raise TypeError(f"cfg must be a GripperCollisionCfg, got {type(self.cfg).__name__}")
        self.device = device_of(object_mesh_verts)
        convex_kwargs.setdefault("max_hull_vertices", self.cfg.max_hull_vertices)
        convex_kwargs.setdefault("max_coacd_faces", self.cfg.decomposition_max_faces)
        self.convex = ConvexCollisionChecker(
            object_mesh_verts, object_mesh_faces, self.cfg.max_decomposition_hulls, hulls=hulls, **convex_kwargs
        )
        self.vertices = as_tensor(object_mesh_verts, "object_mesh_verts", (None, 3), device=self.device)
        self._vertices64 = self.vertices.double()
        self.hull_set: HullSet = self.convex.hull_set

    @property
    def hulls(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return self.convex.hulls

    def _ground_z(self, R_obj: torch.Tensor) -> float:
        """The ground plane's height relative to the object's position: the lowest point of
        the object rotated by ``R_obj (3, 3)`` (float64)."""
        return float((self._vertices64 @ R_obj[2].to(torch.float64)).min())

    def _prepare(self, obj_pose, grasp_poses, open_lengths):
        """Object pose and grasp poses as float64 (world), openings as float32."""
        T_obj = as_tensor(obj_pose, "obj_pose", (4, 4), dtype=torch.float64, device=self.device)
        check_rigid(T_obj.unsqueeze(0), "obj_pose")
        G = as_tensor(grasp_poses, "grasp_poses", (None, 4, 4), dtype=torch.float64, device=self.device)
        check_rigid(G, "grasp_poses")
        w = as_tensor(open_lengths, "open_lengths", (G.shape[0],), device=self.device)
        if bool((w < 0).any()):
            raise InputError("open_lengths must be >= 0")
        return T_obj, G, w

    @staticmethod
    def _relative(T_obj: torch.Tensor, G: torch.Tensor) -> torch.Tensor:
        """``T_obj⁻¹ · G`` (float64): the grasp poses in the object frame."""
        R, t = T_obj[:3, :3], T_obj[:3, 3]
        rel = torch.zeros_like(G)
        rel[:, :3, :3] = R.T @ G[:, :3, :3]
        rel[:, :3, 3] = (G[:, :3, 3] - t) @ R
        rel[:, 3, 3] = 1.0
        return rel

    def query(
        self,
        obj_pose: Any,
        grasp_poses: Any,
        open_lengths: Any,
        collision_threshold: float = 0.0,
        is_filter_ground_collision: bool = True,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Collision of the box model at ``grasp_poses (B, 4, 4)`` (world) opened to
        ``open_lengths (B,)`` with the object at ``obj_pose (4, 4)``.

        Returns ``(is_colliding (B,) bool, min_distance (B,))``: the smallest signed distance
        over boxes and hulls (negative: penetration), and, when filtering the ground, the
        lowest box corner's height above ``z = lowest point of the object``.  A pose collides
        when ``min_distance < collision_threshold``.  Computed in the object frame (float64
        transforms), so far-away poses lose no precision beyond that of their inputs.
        """
        T_obj, G, w = self._prepare(obj_pose, grasp_poses, open_lengths)
        return self._query_relative(T_obj[:3, :3], self._relative(T_obj, G), w, collision_threshold, is_filter_ground_collision)

    def query_in_object_frame(
        self,
        obj_rotation: Any,
        grasp_poses: Any,
        open_lengths: Any,
        collision_threshold: float = 0.0,
        is_filter_ground_collision: bool = True,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Like :meth:`query` with ``grasp_poses (B, 4, 4)`` given in the object frame (pass
        float64 to keep precision for meshes far from their frame's origin).
        ``obj_rotation (3, 3)``, the object's world rotation, only places the ground (the
        plane through the object's lowest point, normal to world z)."""
        R_obj = as_tensor(obj_rotation, "obj_rotation", (3, 3), dtype=torch.float64, device=self.device)
        G = as_tensor(grasp_poses, "grasp_poses", (None, 4, 4), dtype=torch.float64, device=self.device)
        check_rigid(G, "grasp_poses")
        w = as_tensor(open_lengths, "open_lengths", (G.shape[0],), device=self.device)
        if bool((w < 0).any()):
            raise InputError("open_lengths must be >= 0")
        return self._query_relative(R_obj, G, w, collision_threshold, is_filter_ground_collision)

    def _query_relative(self, R_obj, rel, w, collision_threshold, is_filter_ground_collision):
        B = rel.shape[0]
        centres, half = gripper_boxes(w, self.cfg)
        o = torch.as_tensor(self.hull_set.origin, dtype=torch.float64, device=self.device)
        R64 = rel[:, :3, :3]
        # box centres relative to the hulls' local origin: float64 in, float32 out
        c_local = (torch.einsum("bij,bkj->bki", R64, centres.double()) + (rel[:, :3, 3] - o).unsqueeze(1)).float()
        dist = self._object_distance(R64.float(), c_local, half, collision_threshold)
        if is_filter_ground_collision and B:
            zrow = torch.zeros((B, 4, 4), dtype=torch.float64, device=self.device)
            zrow[:, 2] = R_obj[2] @ rel[:, :3, :]  # world z of the grasp axes and position (minus the object's)
            clear = ground_clearance(zrow, centres.double(), half.double(), self._ground_z(R_obj))
            dist = torch.minimum(dist, clear.to(dist.dtype))
        return dist < collision_threshold, dist

    def _object_distance(self, R, c_obj, half, threshold) -> torch.Tensor:
        """Signed distance ``(B,)`` of the boxes (``R (B, 3, 3)`` grasp axes in the object frame,
        centres ``c_obj (B, 3, 3)`` relative to the hulls' local origin) to the hulls."""
        B = R.shape[0]
        hs = self.hull_set
        # broad phase: distance from each hull's bounding sphere to each box
        rel = torch.einsum("bkhj,bji->bkhi", hs.centres.view(1, 1, -1, 3) - c_obj.unsqueeze(2), R)
        outside = (rel.abs() - half.view(1, 3, 1, 3)).clamp_min(0).norm(dim=3)
        lower = outside - hs.radii.view(1, 1, -1)  # (B, 3, H) lower bound of box-hull distance
        # boxes whose sphere test already shows a clearance above the threshold need no more
        # work: their bound is their distance; the others get the separating-axis value
        active = lower < max(threshold, 0.0) + 1e-6
        bound = torch.where(active, torch.full_like(lower, float("inf")), lower)
        dist = bound.reshape(B, -1).amin(dim=1) if B else torch.zeros(0, device=R.device)
        deep = torch.zeros(B, dtype=torch.bool, device=R.device)  # overlap beyond edge refinement
        pending = []  # shallow overlaps: (poses, boxes, hull, separation so far)
        refine = self.edge_refine_depth
        for h in range(len(hs)):  # loop over hulls (<= max_decomposition_hulls), not poses
            b, k = torch.nonzero(active[:, :, h] & ~deep[:, None], as_tuple=True)
            chunk = _chunk(3, max(hs.verts[h].shape[0], hs.normals[h].shape[0]))
            for i in range(0, b.numel(), chunk):
                bb, kk = b[i: i + chunk], k[i: i + chunk]
                Rb, cb, hb = R[bb], c_obj[bb, kk], half[kk]
                sep = box_axes_separation(Rb, cb, hb, hs.verts[h])
                need = sep < threshold  # the box axes did not separate them: try the hull's faces
                if bool(need.any()):
                    sep[need] = torch.maximum(
                        sep[need], hull_axes_separation(Rb[need], cb[need], hb[need], hs.normals[h], hs.offsets[h], hs.pmin[h])
                    )
                shallow = (sep < threshold) & (sep > threshold - refine) if refine > 0 else torch.zeros_like(need)
                done = ~shallow
                dist.scatter_reduce_(0, bb[done], sep[done], reduce="amin")
                deep[bb[done & (sep < threshold)]] = True
                if bool(shallow.any()):
                    pending.append((bb[shallow], kk[shallow], h, sep[shallow]))
        # shallow overlaps of poses with no deeper one: may be near misses that only an
        # edge×edge axis separates (poses that collide deeply elsewhere skip this)
        for bb, kk, h, sep in pending:
            todo = ~deep[bb]
            if bool(todo.any()):
                bt, kt = bb[todo], kk[todo]
                step = _chunk(3, max(1, hs.edge_dirs[h].shape[0]), hs.verts[h].shape[0], budget=1 << 23, most=4096)
                for i in range(0, bt.numel(), step):
                    s_, k_ = bt[i: i + step], kt[i: i + step]
                    sep_i = sep[todo][i: i + step]
                    sep_i = torch.maximum(sep_i, edge_axes_separation(R[s_], c_obj[s_, k_], half[k_], hs.verts[h], hs.edge_dirs[h]))
                    dist.scatter_reduce_(0, s_, sep_i, reduce="amin")
            if bool((~todo).any()):
                dist.scatter_reduce_(0, bb[~todo], sep[~todo], reduce="amin")
        return dist

    def query_dense(
        self,
        obj_pose: Any,
        grasp_poses: Any,
        open_lengths: Any,
        collision_threshold: float = 0.0,
        is_filter_ground_collision: bool = True,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The reference's method, kept as a baseline: every box surface point (spacing
        ``point_sample_dense``) against every hull plane.  Misses geometry between points."""
        T_obj, G, w = self._prepare(obj_pose, grasp_poses, open_lengths)
        rel = self._relative(T_obj, G)
        pts = gripper_box_points(w, self.cfg).double()  # (B, P, 3) grasp frame
        obj = torch.einsum("bij,bpj->bpi", rel[:, :3, :3], pts) + rel[:, None, :3, 3]  # object frame
        o = torch.as_tensor(self.hull_set.origin, dtype=torch.float64, device=self.device)
        sd = points_signed_distance((obj - o).float(), *self.convex.planes)
        dist = sd.amin(dim=1)
        if is_filter_ground_collision:
            height = (obj @ T_obj[2, :3]).amin(dim=1) - self._ground_z(T_obj[:3, :3])
            dist = torch.minimum(dist, height.to(dist.dtype))
        return dist < collision_threshold, dist
