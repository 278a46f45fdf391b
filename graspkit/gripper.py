"""Gripper descriptions: ``data/grippers/<name>/gripper.yaml`` loaded into a dataclass.

One file describes a gripper for the generator (its box model), the assembly (URDF and root
link) and the simulator (drive joints, opening table, TCP, actuation).

**Version 2** (written by ``graspkit gripper init``; any parallel gripper)::

    version: 2
    name: robotiq_2f_85
    urdf: pkg://airo_models/grippers/robotiq_2f_85/urdf/robotiq_2f_85.urdf  # or a path, pybullet_data://REL
    root_link: base_link
    axes: {approach: [0, 0, 1], closing: [1, 0, 0]}   # of the root link (= tcp columns z and x)
    drive:
      joints: [finger_joint]          # driven joints; <mimic> joints follow them (URDF)
      mimics: [left_inner_knuckle_joint, ...]          # informational
      force: 10.6                     # per driven joint, its own units (N or N m)
      speed: 1.9                      # joint units per s
      jaw_force: 100.0                # N, the equivalent squeeze of the pads (reported)
      coupled: true                   # several driven joints move together (default); false: independent jaws
      held: [left_tip_joint, ...]     # optional: joints held at 0 and locked there in the simulation (a
                                      # finger's distal joint whose URDF has no <mimic> for it; init finds them)
    pads: [left_inner_finger_pad, right_inner_finger_pad]   # links that touch the object
    pad_faces:                        # optional: each pad's facing surface (link frame, m; init measures it)
      left_inner_finger_pad: {box: [[-0.011, -0.001, -0.019], [0.011, 0.004, 0.019]], normal: [0, 1, 0]}
    convex_pieces: {gripper_link: [1]}   # optional: pad <collision> elements (by index) the simulation
                                      # collides as convex pieces, not as one hull (init finds them)
    collision_proxies: [hand_sc]      # optional: links whose collision geometry is a planner's
                                      # self-collision envelope; neither simulated nor boxed (init finds them)
    collision_from_visual: [jaw]      # optional: links without <collision> that collide their <visual>
                                      # geometry (fingers drawn but not given collision geometry; init finds them)
    kinematics:                       # forward kinematics, rows from open to closed
      q: [[0.0], [0.04], ...]         # drive joint values (one column per driven joint)
      opening: [0.0857, ...]          # m between the pads' contact surfaces
      tcp: [[0, 0, 0.136], ...]       # pad middle in the root link (m)
    opening_range: [0.0, 0.0857]      # m, within the table's openings
    tcp: {xyz: [...], rpy: [...]}     # root link -> grasp frame at the widest opening
    box_model: {max_open_length: 0.0857, ...}        # GripperCollisionCfg fields
    actuation: ...                    # not in version 2 (see drive)

Joint values for an opening and the pad middle for an opening are interpolated in the table,
so linkages, mimic joints, offsets, opposite-sign jaws and "q = 0 is open" need no formula.
When the pads move along the approach as the jaws close, the grasp frame follows the pad
middle (``tcp_offset``): the simulator places the hand for each open length accordingly and
the generator's palm box moves with it (``GripperCollisionCfg.tcp_shift``).

**Version 1** (no ``version:`` key; still read): ``fingers: {joints: [{name, gain}],
opening_offset, opening_range}`` with ``opening = opening_offset + sum(gain * q)`` for fingers
that move alike, and ``actuation: {max_finger_force: N, speed: m/s}`` per finger.  It is read
into the same table (two rows), so the rest of the pipeline sees one format.

This module does not import ``assembly`` or ``sim_eval``.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from graspkit.errors import GripperError

if TYPE_CHECKING:  # pragma: no cover
    from graspkit.collision import GripperCollisionCfg

logger = logging.getLogger(__name__)

__all__ = [
    "GRIPPERS_DIR",
    "FileFrame",
    "FingerJoint",
    "GripperBoxModel",
    "GripperActuation",
    "GripperDescription",
    "load_gripper",
    "gripper_from_copy",
    "list_grippers",
    "resolve_asset_uri",
    "table_columns",
    "table_openings",
]

#: Where the shipped grippers live (``data/grippers/<name>/gripper.yaml``).
GRIPPERS_DIR = Path(__file__).resolve().parents[1] / "data" / "grippers"

_PYBULLET = "pybullet_data://"
_PKG = "pkg://"

#: Top-level keys a gripper.yaml may have (any version, then per version); others are warned about.
_COMMON_KEYS = ("version", "name", "urdf", "root_link", "tcp", "box_model", "file_frame")
_VERSION_KEYS = {1: ("fingers", "actuation"), 2: ("axes", "drive", "pads", "pad_faces", "convex_pieces", "collision_proxies",
                                                          "collision_from_visual", "kinematics",
                                                          "opening_range")}

#: A gripper.yaml is a few levels deep; deeper nesting (or a YAML alias that contains itself) is refused,
#: and so is a document whose aliases expand to more values than any description needs.
MAX_YAML_DEPTH = 32
MAX_YAML_VALUES = 1_000_000


@dataclass(frozen=True)
class FileFrame:
    """The frame grasp files store a grasp in (``transforms`` of the dataset h5 and JSON, batch
    exports, ``label`` outputs, and of the ACRONYM/GraspGen files ``label`` reads).

    ``pose`` is the root link -> file frame transform.  The shipped Franka's is the hand base
    as ACRONYM, GraspGen and Contact-GraspNet store it (z = approach, x = closing axis,
    fingertips at x = +-0.04, origin at the flange: pybullet's ``panda_hand`` turned 90 deg
    about z), so its files and theirs mean the same pose.  Without a ``file_frame:`` section, a
    gripper's files use its root link's origin with the grasp frame's axes (z = approach,
    x = closing axis): the same convention for a hand the field has no convention for.
    ``gripper_type`` and ``configuration`` are written as ACRONYM's ``gripper/type`` and
    ``gripper/configuration``."""

    convention: str
    pose: np.ndarray  # (4, 4) root link -> file frame
    gripper_type: str
    configuration: tuple[float, ...]
    note: str = ""


@dataclass(frozen=True)
class FingerJoint:
    """A driven joint and its share of the jaw opening: ``gain`` metres of opening per joint
    unit (version 1: exact; version 2: the table's mean slope, signed)."""

    name: str
    gain: float


@dataclass(frozen=True)
class GripperBoxModel:
    """The box model of docs/design.md (metres); the fields of ``GripperCollisionCfg``."""

    max_open_length: float
    finger_length: float
    y_thickness: float
    x_thickness: float
    root_z_width: float
    point_sample_dense: float
    max_decomposition_hulls: int
    open_check_margin: float
    root_x_width: float | None = None  # palm size along the closing axis (None: docs/design.md's)
    root_y_thickness: float | None = None  # palm size across it (None: y_thickness)
    finger_extension: float | None = None  # fingers reach this much below -finger_length/2 (None: 0; < 0: they stop above it)


OPTIONAL_BOX_FIELDS = ("root_x_width", "root_y_thickness", "finger_extension")


@dataclass(frozen=True)
class GripperActuation:
    """Drive limits.  ``force`` and ``speed`` are per driven joint in the joint's own units (N
    and m/s for prismatic, N m and rad/s for revolute joints); ``max_finger_force`` (N) and
    ``jaw_speed`` (m/s per pad) are the equivalent at the pads.  Version 1 files give the
    latter; the former follow from the gains."""

    max_finger_force: float
    speed: float  # per driven joint, joint units per s
    force: float = 0.0  # per driven joint, joint units
    jaw_speed: float = 0.0  # m/s per pad


@dataclass(frozen=True, eq=False)
class GripperDescription:
    """Everything the pipeline needs to know about one gripper (compared by identity)."""

    name: str
    source: Path  # the gripper.yaml
    urdf_path: Path  # absolute
    root_link: str
    finger_joints: tuple[FingerJoint, ...]  # the driven joints
    opening_offset: float  # version 1's offset (0.0 for version 2)
    opening_range: tuple[float, float]
    tcp: np.ndarray  # (4, 4) root link -> grasp frame at the widest opening
    box_model: GripperBoxModel
    actuation: GripperActuation
    digest: str = ""  # sha256 of the gripper.yaml and URDF bytes: changes when either changes
    yaml_text: str = ""  # the gripper.yaml as read (results and exports keep a copy)
    version: int = 1
    table_q: np.ndarray | None = None  # (S, D) drive joint values, openings increasing
    table_opening: np.ndarray | None = None  # (S,) m, strictly increasing
    table_tcp: np.ndarray | None = None  # (S, 3) pad middle in the root link
    pads: tuple[str, ...] = ()  # links that touch the object ((): the driven joints' child links)
    #: pad link -> {"box": (2, 3), "normal": (3,)}: its facing surface, link frame (None: the whole links)
    pad_faces: dict | None = None
    #: pad link -> indices of its <collision> elements the simulation collides as convex pieces
    #: (sim_eval.grippers.pieces), not through one convex hull (None: none)
    convex_pieces: dict | None = None
    #: links whose collision geometry is a motion planner's self-collision envelope of another link
    #: (``*_sc``): the simulation and the box model leave it out (empty: none)
    collision_proxies: tuple[str, ...] = ()
    #: links without <collision> elements whose <visual> geometry the simulation and the box model
    #: collide instead (empty: none)
    collision_from_visual: tuple[str, ...] = ()
    mimics: tuple[str, ...] = ()
    #: joints held at 0 (their URDF pose) and locked there in the simulation: a finger's distal joints
    #: that the URDF gives no <mimic> (empty: none)
    held: tuple[str, ...] = ()
    coupled: bool = False  # several driven joints move together (one motor): the sim couples them
    file_frame: FileFrame | None = None  # the frame grasp files use (None: built from the tcp, see FileFrame)

    def drive_coupling(self) -> list[tuple[str, str, float, float]]:
        """``(follower, leader, c0, c1)`` with ``q_follower = c0 + c1 q_leader``: each driven joint
        after the first as a linear function of the first, fitted to the kinematics table,
        when ``coupled`` (empty otherwise)."""
        if not self.coupled or len(self.finger_joints) < 2:
            return []
        q0 = self.table_q[:, 0]
        out = []
        for k in range(1, len(self.finger_joints)):
            c1, c0 = np.polyfit(q0, self.table_q[:, k], 1)
            out.append((self.finger_joints[k].name, self.finger_joints[0].name, float(c0), float(c1)))
        return out

    def collision_cfg(self) -> "GripperCollisionCfg":
        """The generator's ``GripperCollisionCfg`` for this gripper (with ``tcp_shift`` when
        the pad middle moves along the approach as the jaws close)."""
        from graspkit.collision import GripperCollisionCfg

        kw = {f.name: getattr(self.box_model, f.name) for f in fields(self.box_model)
              if getattr(self.box_model, f.name) is not None}
        shift = self.tcp_offset(self.table_opening)[:, 2]
        if np.abs(shift).max() > 1e-6:
            kw["tcp_shift"] = tuple((float(o), float(s)) for o, s in zip(self.table_opening, shift))
        return GripperCollisionCfg(**kw)

    # --- kinematics -------------------------------------------------------------------------
    @property
    def drive_joints(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.finger_joints)

    @property
    def closing_sign(self) -> np.ndarray:
        """(D,) +1 where a driven joint's value grows as the jaws close, -1 where it falls."""
        return np.sign(self.table_q[0] - self.table_q[-1])

    @property
    def jaw_ratio(self) -> np.ndarray:
        """(D,) metres of opening per joint unit of each driven joint (the mean over the table,
        all joints sharing the motion): the lever between joint and jaw units."""
        dq = np.abs(self.table_q[-1] - self.table_q[0])
        return (self.table_opening[-1] - self.table_opening[0]) / (len(dq) * dq)

    def joint_values(self, opening: float) -> dict[str, float]:
        """Driven joint values that give the jaw ``opening`` in metres (interpolated in the
        kinematics table).  Raises :class:`GripperError` outside ``opening_range``."""
        lo, hi = self.opening_range
        if not (lo - 1e-9 <= opening <= hi + 1e-9):
            raise GripperError(
                f"gripper '{self.name}': opening {opening:.4f} m is outside its range "
                f"[{lo}, {hi}] m; clamp it or use a gripper that opens wider."
            )
        q = table_columns(opening, self.table_opening, self.table_q)
        return {j.name: float(v) for j, v in zip(self.finger_joints, q)}

    def opening_from_joints(self, q: Mapping[str, float] | Sequence[float]) -> float:
        """Jaw opening in metres from driven joint values (a name->value map or a sequence in
        ``finger_joints`` order): each joint's share as in the table, averaged (exact when the
        joints are where the table puts them; for version 1, ``offset + sum(gain * q)``)."""
        if isinstance(q, Mapping):
            missing = [j.name for j in self.finger_joints if j.name not in q]
            if missing:
                raise GripperError(f"gripper '{self.name}': joint values missing for {missing}.")
            values = [float(q[j.name]) for j in self.finger_joints]
        else:
            values = [float(v) for v in q]
            if len(values) != len(self.finger_joints):
                raise GripperError(
                    f"gripper '{self.name}': expected {len(self.finger_joints)} joint values, "
                    f"got {len(values)}."
                )
        if self.version == 1:
            return self.opening_offset + sum(j.gain * v for j, v in zip(self.finger_joints, values))
        return float(np.mean(self.openings_of_joints(np.asarray(values)[None])))

    def openings_of_joints(self, q: np.ndarray) -> np.ndarray:
        """(N,) openings of (N, D) driven joint values (vectorised :meth:`opening_from_joints`,
        extrapolating linearly past the table's ends)."""
        return table_openings(q, self.table_q, self.table_opening)

    def tcp_offset(self, opening: float | np.ndarray) -> np.ndarray:
        """Where the pad middle is at ``opening``, relative to where it is at the widest opening,
        in the grasp frame (m; (3,) or (N, 3)): zero for fingers that translate along the
        closing axis only; a linkage's pads move along the approach (z) as they close."""
        p = table_columns(opening, self.table_opening, self.table_tcp)
        return (p - self.table_tcp[-1]) @ self.tcp[:3, :3]

    def tcp_at(self, opening: float) -> np.ndarray:
        """(4, 4) root link -> grasp frame when the pads are ``opening`` apart."""
        T = np.array(self.tcp, dtype=np.float64)
        T[:3, 3] += T[:3, :3] @ self.tcp_offset(float(opening))
        return T

    def tcps_at(self, openings: np.ndarray) -> np.ndarray:
        """(N, 4, 4) :meth:`tcp_at` of each of ``openings (N,)`` (vectorised)."""
        W = np.asarray(openings, dtype=np.float64).reshape(-1)
        T = np.tile(np.asarray(self.tcp, np.float64), (len(W), 1, 1))
        if len(W):
            T[:, :3, 3] += self.tcp_offset(W) @ T[0, :3, :3].T
        return T

    @property
    def files(self) -> FileFrame:
        """The frame this gripper's grasp files use (:class:`FileFrame`)."""
        if self.file_frame is not None:
            if not self.file_frame.configuration:
                from dataclasses import replace

                return replace(self.file_frame, configuration=(self.max_opening / 2,))
            return self.file_frame
        F = np.eye(4)
        F[:3, :3] = np.asarray(self.tcp, np.float64)[:3, :3]
        return FileFrame("graspkit_root_link", F, self.name, (self.max_opening / 2,),
                         "the gripper's root link origin with the grasp frame's axes (z = approach, x = closing axis)")

    def file_transforms(self, grasp_frames: np.ndarray, open_lengths: np.ndarray) -> np.ndarray:
        """(N, 4, 4) poses of the file frame (:attr:`files`) of grasps given as grasp frames
        (pad middle, x = closing axis, z = approach) at ``open_lengths``: ``G inv(tcp_at(w)) F``."""
        G = np.asarray(grasp_frames, np.float64).reshape(-1, 4, 4)
        return G @ np.linalg.inv(self.tcps_at(open_lengths)) @ self.files.pose

    def grasp_frames_from_file(self, transforms: np.ndarray, open_lengths: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`file_transforms`: grasp frames of poses of the file frame."""
        T = np.asarray(transforms, np.float64).reshape(-1, 4, 4)
        return T @ np.linalg.inv(self.files.pose) @ self.tcps_at(open_lengths)

    @property
    def pad_links(self) -> tuple[str, ...]:
        """The links whose contact with the object counts as a finger touching it."""
        return self.pads

    @property
    def max_opening(self) -> float:
        """Largest jaw opening in metres."""
        return self.opening_range[1]


# ------------------------------------------------------------------------ table interpolation
def table_columns(x: float | np.ndarray, xs: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Each column of ``table (S, C)`` interpolated at ``x`` (a scalar: (C,); (N,): (N, C)) over
    the increasing ``xs (S,)``, clamped at the ends (``np.interp``)."""
    x = np.asarray(x, dtype=np.float64)
    return np.stack([np.interp(x, xs, table[:, k]) for k in range(table.shape[1])], axis=-1)


def table_openings(q: np.ndarray, table_q: np.ndarray, table_opening: np.ndarray) -> np.ndarray:
    """(N,) jaw openings of (N, D) driven joint values: each joint's opening in the kinematics
    table (``table_q (S, D)`` against ``table_opening (S,)``), extrapolated linearly past the
    table's ends, averaged over the joints (exact where the joints are where the table puts them)."""
    q = np.asarray(q, dtype=np.float64)
    out = np.zeros(len(q))
    for k in range(q.shape[1]):
        order = np.argsort(table_q[:, k])
        c, o = table_q[order, k], table_opening[order]
        v = np.interp(q[:, k], c, o)
        v = np.where(q[:, k] < c[0], o[0] + (q[:, k] - c[0]) * (o[1] - o[0]) / (c[1] - c[0]), v)
        v = np.where(q[:, k] > c[-1], o[-1] + (q[:, k] - c[-1]) * (o[-1] - o[-2]) / (c[-1] - c[-2]), v)
        out += v
    return out / q.shape[1]


# ------------------------------------------------------------------------------------ loading
def list_grippers(root: str | os.PathLike[str] | None = None) -> list[str]:
    """Names of the grippers under ``root`` (default :data:`GRIPPERS_DIR`) that have a gripper.yaml."""
    base = Path(root) if root is not None else GRIPPERS_DIR
    if not base.is_dir():
        return []
    return sorted(p.name for p in base.iterdir() if (p / "gripper.yaml").is_file())


def _find_yaml(name_or_path: str | os.PathLike[str]) -> Path:
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    if p.is_dir() and (p / "gripper.yaml").is_file():
        return p / "gripper.yaml"
    text = os.fspath(name_or_path)
    if isinstance(text, str) and "/" not in text and os.sep not in text and not text.endswith(".yaml"):
        cand = GRIPPERS_DIR / text / "gripper.yaml"
        if cand.is_file():
            return cand
        raise GripperError(
            f"unknown gripper '{text}'; shipped grippers are {list_grippers()}, or pass the path "
            "of a gripper.yaml."
        )
    raise GripperError(f"gripper description '{text}' not found; pass a gripper name or a gripper.yaml path.")


def resolve_asset_uri(value: str, base: Path) -> Path:
    """A file named in a gripper.yaml: ``pybullet_data://REL`` (the pybullet package's data),
    ``pkg://PACKAGE/REL`` (an installed Python package's folder), an absolute path, or a path
    relative to ``base``.  Raises :class:`GripperError` when the package is not installed."""
    if value.startswith(_PYBULLET):
        try:
            import pybullet_data
        except ImportError as exc:
            raise GripperError(f"'{value}' needs the pybullet package; `pip install pybullet`.") from exc
        return (Path(pybullet_data.getDataPath()) / value[len(_PYBULLET):]).absolute()
    if value.startswith(_PKG):
        package, _, rel = value[len(_PKG):].partition("/")
        spec = importlib.util.find_spec(package) if package.isidentifier() else None
        if spec is None or not spec.submodule_search_locations:
            raise GripperError(f"'{value}' needs the Python package {package!r}, which is not installed "
                               f"(`pip install {package.replace('_', '-')}`).")
        return (Path(list(spec.submodule_search_locations)[0]) / rel).absolute()
    path = Path(value).expanduser()
    return Path(os.path.normpath((path if path.is_absolute() else base / path).absolute()))


def _resolve_urdf(value: Any, yaml_path: Path, must_exist: bool = True) -> Path:
    if not isinstance(value, str) or not value.strip():
        raise GripperError(f"{yaml_path}: 'urdf' must be a path string.")
    try:
        path = resolve_asset_uri(value, yaml_path.parent)
    except GripperError as exc:
        raise GripperError(f"{yaml_path}: urdf {exc}") from None
    if must_exist and not path.is_file():
        raise GripperError(f"{yaml_path}: urdf '{value}' resolves to '{path}', which does not exist.")
    return path


def _section(data: Mapping[str, Any], key: str, where: Path) -> Mapping[str, Any]:
    value = data.get(key)
    if not isinstance(value, Mapping):
        raise GripperError(f"{where}: section '{key}' is missing or not a mapping.")
    return value


def _number(section: Mapping[str, Any], key: str, where: str, *, positive: bool = False,
            minimum: float | None = None) -> float:
    value = section.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GripperError(f"{where}: '{key}' must be a finite number, got {value!r}.")
    if positive and value <= 0:
        raise GripperError(f"{where}: '{key}' must be > 0, got {value}.")
    if minimum is not None and value < minimum:
        raise GripperError(f"{where}: '{key}' must be >= {minimum}, got {value}.")
    return float(value)


def _vector3(value: Any, key: str, where: str) -> np.ndarray:
    arr = np.asarray(value if value is not None else [0, 0, 0], dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise GripperError(f"{where}: '{key}' must be three finite numbers, got {value!r}.")
    return arr


def _matrix(value: Any, key: str, where: str, cols: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise GripperError(f"{where}: '{key}' must be a list of numbers (rows of {cols or 'equal length'}).") from None
    if arr.ndim == 1 and cols in (None, 1):
        arr = arr[:, None]
    if arr.ndim != 2 or (cols is not None and arr.shape[1] != cols) or not np.isfinite(arr).all():
        raise GripperError(f"{where}: '{key}' must be rows of {cols or 'equal length'} finite numbers, "
                           f"got shape {arr.shape}.")
    return arr


def _pose(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = xyz
    return T


def load_gripper(name_or_path: str | os.PathLike[str]) -> GripperDescription:
    """Load a gripper by shipped name (``"parallel_jaw"``, ``"franka_hand"``, ...), folder or yaml path.

    Raises :class:`~graspkit.errors.GripperError` for a missing file, a missing or malformed
    field, or inconsistent values (e.g. an opening range beyond the kinematics table).
    """
    path = _find_yaml(name_or_path).absolute()
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise GripperError(f"{path}: cannot read the gripper description ({exc}).") from exc
    return _from_bytes(raw, path, require_urdf=True)


def gripper_from_copy(yaml_text: str, source: str | os.PathLike[str]) -> GripperDescription:
    """The gripper described by ``yaml_text``, a copy kept in a batch's results, as if read
    from ``source`` (its ``urdf:`` resolves from there).  The URDF need not exist any more:
    the copy's TCP, kinematics and box model are what the trials used; ``digest`` is then
    empty.  Raises :class:`GripperError` like :func:`load_gripper` for a malformed copy."""
    return _from_bytes(yaml_text.encode("utf-8"), Path(source).absolute(), require_urdf=False)


def _box_model(data: Mapping[str, Any], path: Path) -> GripperBoxModel:
    where = str(path)
    box = _section(data, "box_model", path)
    expected = {f.name for f in fields(GripperBoxModel)}
    unknown = set(box) - expected
    required = expected - set(OPTIONAL_BOX_FIELDS)
    if unknown or required - set(box):
        raise GripperError(
            f"{where}: 'box_model' must have exactly the fields {sorted(expected)}; unknown "
            f"{sorted(unknown)}, missing {sorted(required - set(box))}."
        )
    hulls = box["max_decomposition_hulls"]
    if isinstance(hulls, bool) or not isinstance(hulls, int) or hulls < 1:
        raise GripperError(f"{where}: 'box_model.max_decomposition_hulls' must be an integer >= 1.")
    return GripperBoxModel(
        max_open_length=_number(box, "max_open_length", where, positive=True),
        finger_length=_number(box, "finger_length", where, positive=True),
        y_thickness=_number(box, "y_thickness", where, positive=True),
        x_thickness=_number(box, "x_thickness", where, positive=True),
        root_z_width=_number(box, "root_z_width", where, positive=True),
        point_sample_dense=_number(box, "point_sample_dense", where, positive=True),
        max_decomposition_hulls=hulls,
        open_check_margin=_number(box, "open_check_margin", where, minimum=0.0),
        **{k: _number(box, k, where, positive=True) for k in OPTIONAL_BOX_FIELDS
           if box.get(k) is not None and k != "finger_extension"},
        **({"finger_extension": _finger_extension(box, where)} if box.get("finger_extension") is not None else {}),
    )


def _finger_extension(box: Mapping[str, Any], where: str) -> float:
    """``box_model.finger_extension``: > ``-finger_length`` (negative: the palm box rises between the fingers)."""
    value = _number(box, "finger_extension", where)
    length = float(box["finger_length"])
    if not value > -length:
        raise GripperError(f"{where}: 'finger_extension' must be > -finger_length ({-length}), got {value}: the "
                           "finger boxes must keep some length.")
    return value


def _opening_range(rng: Any, where: str, key: str) -> tuple[float, float]:
    if (not isinstance(rng, Sequence) or isinstance(rng, str) or len(rng) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
            or not 0 <= rng[0] < rng[1]):
        raise GripperError(f"{where}: '{key}' must be [min, max] with 0 <= min < max, got {rng!r}.")
    return float(rng[0]), float(rng[1])


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e308`` and ``7e1`` as numbers: PyYAML follows YAML
    1.1, whose floats need a dot (``1.0e3``), and takes a bare exponent for a string; YAML 1.2
    and every other reader a user checks the file with take it for a number."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


def _load_yaml(text: str, where: str | os.PathLike[str]) -> Any:
    """``yaml.safe_load(text)`` with every failure a :class:`GripperError` naming ``where``:
    YAML syntax, nesting deeper than :data:`MAX_YAML_DEPTH` (the parser recurses per level, so a
    file of thousands of ``[`` would end in a ``RecursionError``), a self-containing alias, or
    aliases expanding to more than :data:`MAX_YAML_VALUES` values."""
    too_deep = (f"{where}: the YAML nests too deeply (more than {MAX_YAML_DEPTH} levels of lists/mappings, "
                "or an alias that contains itself); a gripper description is a few levels deep, check the brackets.")
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader)
    except RecursionError:
        raise GripperError(too_deep) from None
    except yaml.YAMLError as exc:
        raise GripperError(f"{where}: cannot read the gripper description ({exc}).") from exc
    stack, count = [(data, 0)], 0
    while stack:  # iterative: the check itself never recurses
        node, depth = stack.pop()
        count += 1
        if count > MAX_YAML_VALUES:
            raise GripperError(f"{where}: the YAML expands to more than {MAX_YAML_VALUES} values (aliases "
                               "repeating aliases?); write the description out.")
        if isinstance(node, (dict, list)):
            if depth >= MAX_YAML_DEPTH:
                raise GripperError(too_deep)
            stack.extend((v, depth + 1) for v in (node.values() if isinstance(node, dict) else node))
    return data


def _from_bytes(raw: bytes, path: Path, require_urdf: bool) -> GripperDescription:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise GripperError(f"{path}: not a UTF-8 text file, so not a gripper description (YAML).") from None
    data = _load_yaml(text, path)
    if not isinstance(data, Mapping):
        raise GripperError(f"{path}: expected a mapping at the top level.")
    where = str(path)
    version = data.get("version", 1)
    if version not in (1, 2) or isinstance(version, bool):
        raise GripperError(f"{where}: 'version' must be 1 or 2 (this graspkit reads both), got {version!r}.")
    unknown = sorted(str(k) for k in data if k not in _COMMON_KEYS + _VERSION_KEYS[version])
    if unknown:
        logger.warning("%s: top-level key(s) %s are not part of a version-%d gripper description and are "
                       "ignored (known: %s); check their spelling", where, unknown, version,
                       ", ".join(_COMMON_KEYS + _VERSION_KEYS[version]))
    name = data.get("name", path.parent.name)
    if not isinstance(name, str) or not name:
        raise GripperError(f"{where}: 'name' must be a non-empty string.")
    urdf = _resolve_urdf(data.get("urdf"), path, must_exist=require_urdf)
    root_link = data.get("root_link")
    if not isinstance(root_link, str) or not root_link:
        raise GripperError(f"{where}: 'root_link' must name the hand's root link in the URDF.")
    tcp_sec = _section(data, "tcp", path)
    tcp = _pose(_vector3(tcp_sec.get("xyz"), "tcp.xyz", where), _vector3(tcp_sec.get("rpy"), "tcp.rpy", where))
    box_model = _box_model(data, path)
    if version == 1:
        if "drive" in data or "kinematics" in data:
            raise GripperError(f"{where}: 'drive'/'kinematics' are version-2 sections; add 'version: 2' "
                               "(or describe the fingers with version 1's 'fingers' and 'actuation').")
        kw = _parse_v1(data, path, box_model)
    else:
        if "fingers" in data or "actuation" in data:
            raise GripperError(f"{where}: 'fingers'/'actuation' are version-1 sections; a version-2 file "
                               "describes the drive in 'drive' and the kinematics in 'kinematics'.")
        kw = _parse_v2(data, path, box_model, tcp)
    if abs(box_model.max_open_length - kw["opening_range"][1]) > 1e-9:
        raise GripperError(
            f"{where}: box_model.max_open_length ({box_model.max_open_length}) must equal the "
            f"largest opening in the opening range ({kw['opening_range'][1]})."
        )
    for key in ("table_q", "table_opening", "table_tcp"):
        kw[key].setflags(write=False)
    tcp.setflags(write=False)
    return GripperDescription(
        name=name, source=path, urdf_path=urdf, root_link=root_link, tcp=tcp, box_model=box_model,
        digest=_digest(raw, urdf) if urdf.is_file() else "", yaml_text=text, version=int(version),
        file_frame=_file_frame(data, where, name), **kw)


def _file_frame(data: Mapping[str, Any], where: str, name: str) -> FileFrame | None:
    """The optional ``file_frame:`` section: ``convention`` (a name written into files), ``xyz``/
    ``rpy`` (root link -> file frame), ``gripper_type`` and ``configuration`` (ACRONYM's
    ``gripper/type`` and ``gripper/configuration``), ``note``."""
    sec = data.get("file_frame")
    if sec is None:
        return None
    if not isinstance(sec, Mapping):
        raise GripperError(f"{where}: 'file_frame' must be a mapping (convention, xyz, rpy, gripper_type, configuration).")
    unknown = sorted(set(sec) - {"convention", "xyz", "rpy", "gripper_type", "configuration", "note"})
    if unknown:
        raise GripperError(f"{where}: unknown key(s) {unknown} in 'file_frame' (convention, xyz, rpy, gripper_type, "
                           "configuration, note).")
    convention = sec.get("convention")
    if not isinstance(convention, str) or not convention:
        raise GripperError(f"{where}: 'file_frame.convention' must name the convention (e.g. acronym).")
    pose = _pose(_vector3(sec.get("xyz", [0.0, 0.0, 0.0]), "file_frame.xyz", where),
                 _vector3(sec.get("rpy", [0.0, 0.0, 0.0]), "file_frame.rpy", where))
    pose.setflags(write=False)
    gtype = sec.get("gripper_type", name)
    if not isinstance(gtype, str) or not gtype:
        raise GripperError(f"{where}: 'file_frame.gripper_type' must be a non-empty string.")
    conf = sec.get("configuration")
    if conf is None:
        conf_t: tuple[float, ...] = ()
    else:
        if (not isinstance(conf, Sequence) or isinstance(conf, str) or not conf
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in conf)):
            raise GripperError(f"{where}: 'file_frame.configuration' must be a list of finite numbers, got {conf!r}.")
        conf_t = tuple(float(c) for c in conf)
    note = sec.get("note", "")
    return FileFrame(convention, pose, gtype, conf_t, str(note))


def _parse_v1(data: Mapping[str, Any], path: Path, box_model: GripperBoxModel) -> dict:
    where = str(path)
    fingers = _section(data, "fingers", path)
    raw_joints = fingers.get("joints")
    if not isinstance(raw_joints, Sequence) or isinstance(raw_joints, str) or not raw_joints:
        raise GripperError(f"{where}: 'fingers.joints' must be a non-empty list of {{name, gain}}.")
    joints = []
    for item in raw_joints:
        if not isinstance(item, Mapping) or not isinstance(item.get("name"), str):
            raise GripperError(f"{where}: each finger joint needs a 'name' (and a 'gain'), got {item!r}.")
        joints.append(FingerJoint(item["name"], _number(item, "gain", f"{where}: joint {item['name']}")))
    if sum(j.gain for j in joints) == 0:
        raise GripperError(
            f"{where}: the finger joint gains sum to 0, so version 1 (fingers moving alike) cannot "
            "change the opening; jaws whose joints move in opposite senses need version 2 "
            "(`graspkit gripper init URDF` writes one).")
    offset = _number({"opening_offset": fingers.get("opening_offset", 0.0)}, "opening_offset", where)
    lo, hi = _opening_range(fingers.get("opening_range"), where, "fingers.opening_range")
    act = _section(data, "actuation", path)
    force = _number(act, "max_finger_force", where, positive=True)
    speed = _number(act, "speed", where, positive=True)
    total = sum(j.gain for j in joints)
    q = np.array([[(o - offset) / total] * len(joints) for o in (lo, hi)])
    gains = np.array([abs(j.gain) for j in joints])
    return dict(
        finger_joints=tuple(joints), opening_offset=offset, opening_range=(lo, hi),
        actuation=GripperActuation(max_finger_force=force, speed=float(speed / gains.max()),
                                   force=float(force * gains.max()), jaw_speed=speed),
        table_q=q, table_opening=np.array([lo, hi]), table_tcp=np.zeros((2, 3)),
        pads=(), mimics=())


def _names(value: Any, key: str, where: str, count: int | None = None) -> tuple[str, ...]:
    if (not isinstance(value, Sequence) or isinstance(value, str)
            or not all(isinstance(v, str) and v for v in value) or len(set(value)) != len(value)):
        raise GripperError(f"{where}: '{key}' must be a list of distinct link/joint names, got {value!r}.")
    if count is not None and len(value) != count:
        raise GripperError(f"{where}: '{key}' must name exactly {count}, got {len(value)}: {list(value)}.")
    return tuple(value)


def _parse_v2(data: Mapping[str, Any], path: Path, box_model: GripperBoxModel, tcp: np.ndarray) -> dict:
    where = str(path)
    drive = _section(data, "drive", path)
    joints = _names(drive.get("joints"), "drive.joints", where)
    if not joints:
        raise GripperError(f"{where}: 'drive.joints' must name at least one driven joint.")
    mimics = _names(drive.get("mimics", []), "drive.mimics", where)
    held = _names(drive.get("held", []), "drive.held", where)
    if set(held) & set(joints):
        raise GripperError(f"{where}: 'drive.held' names driven joint(s) {sorted(set(held) & set(joints))}: a "
                           "held joint stays at 0, a driven one moves; name each in one list.")
    force = _number(drive, "force", where + ": drive", positive=True)
    speed = _number(drive, "speed", where + ": drive", positive=True)
    pads = _names(data.get("pads"), "pads", where, count=2)
    pad_faces = _pad_faces(data.get("pad_faces"), pads, where)
    convex_pieces = _convex_pieces(data.get("convex_pieces"), pads, where)
    proxies = _names(data.get("collision_proxies", []), "collision_proxies", where)
    if set(proxies) & set(pads):
        raise GripperError(f"{where}: 'collision_proxies' names the pad link(s) {sorted(set(proxies) & set(pads))}: "
                           "a pad's collision geometry is what touches the object.")
    from_visual = _names(data.get("collision_from_visual", []), "collision_from_visual", where)
    if set(proxies) & set(from_visual):
        raise GripperError(f"{where}: 'collision_from_visual' and 'collision_proxies' both name "
                           f"{sorted(set(proxies) & set(from_visual))}: a link's geometry is collided or left out, not both.")
    kin = _section(data, "kinematics", path)
    q = _matrix(kin.get("q"), "kinematics.q", where, cols=len(joints))
    opening = _matrix(kin.get("opening"), "kinematics.opening", where, cols=1)[:, 0]
    ptcp = _matrix(kin.get("tcp"), "kinematics.tcp", where, cols=3)
    if not (len(q) == len(opening) == len(ptcp) >= 2):
        raise GripperError(f"{where}: 'kinematics' q, opening and tcp must have the same number of rows "
                           f"(>= 2), got {len(q)}, {len(opening)}, {len(ptcp)}.")
    step = np.diff(opening)
    if not (np.all(step > 0) or np.all(step < 0)):
        raise GripperError(f"{where}: 'kinematics.opening' must change monotonically along the table "
                           f"(rows from open to closed); it does not: {np.round(opening, 4).tolist()}.")
    if step[0] < 0:  # rows from open to closed: kept with the opening increasing
        q, opening, ptcp = q[::-1], opening[::-1], ptcp[::-1]
    for k, name in enumerate(joints):
        dq = np.diff(q[:, k])
        if not (np.all(dq > 0) or np.all(dq < 0)):
            raise GripperError(f"{where}: joint {name!r} in 'kinematics.q' must move one way from open to closed.")
    lo, hi = _opening_range(data.get("opening_range"), where, "opening_range")
    if lo < opening[0] - 1e-6 or hi > opening[-1] + 1e-6:
        raise GripperError(f"{where}: opening_range [{lo}, {hi}] m is not covered by the kinematics table "
                           f"({opening[0]:.4f} .. {opening[-1]:.4f} m).")
    axes = _section(data, "axes", path)
    approach = _vector3(axes.get("approach"), "axes.approach", where)
    closing = _vector3(axes.get("closing"), "axes.closing", where)
    for key, axis, col in (("approach", approach, 2), ("closing", closing, 0)):
        n = np.linalg.norm(axis)
        if n < 1e-9 or np.linalg.norm(axis / n - tcp[:3, col]) > 1e-4:
            raise GripperError(f"{where}: axes.{key} {axis.tolist()} must be the tcp's "
                               f"{'z' if col == 2 else 'x'} axis {np.round(tcp[:3, col], 6).tolist()}.")
    share = (opening[-1] - opening[0]) / (len(joints) * np.abs(q[-1] - q[0]))  # m per joint unit
    sign = np.sign(q[-1] - q[0])  # opening grows with q: +
    jaw_force = float(drive["jaw_force"]) if isinstance(drive.get("jaw_force"), (int, float)) else float(force / share.max())
    coupled = drive.get("coupled", True)
    if not isinstance(coupled, bool):
        raise GripperError(f"{where}: 'drive.coupled' must be true or false, got {coupled!r}.")
    return dict(
        finger_joints=tuple(FingerJoint(n, float(s * g)) for n, s, g in zip(joints, sign, share)),
        opening_offset=0.0, opening_range=(lo, hi),
        actuation=GripperActuation(max_finger_force=jaw_force, speed=speed, force=force,
                                   jaw_speed=float(speed * share.min())),
        table_q=q, table_opening=opening, table_tcp=ptcp, pads=pads, pad_faces=pad_faces, mimics=mimics, held=held,
        coupled=coupled, convex_pieces=convex_pieces, collision_proxies=tuple(proxies),
        collision_from_visual=tuple(from_visual))


def _convex_pieces(raw, pads: tuple[str, ...], where: str) -> dict | None:
    """``convex_pieces: {LINK: [INDEX, ...]}``: per pad link, the indices (0-based, document
    order) of its ``<collision>`` elements the simulation collides as convex pieces (None when absent)."""
    if raw is None:
        return None
    bad = (not isinstance(raw, Mapping) or set(map(str, raw)) - set(pads)
           or any(not isinstance(v, list) or any(isinstance(i, bool) or not isinstance(i, int) or i < 0 for i in v)
                  for v in raw.values()))
    if bad:
        raise GripperError(f"{where}: 'convex_pieces' must map pad links {list(pads)} to lists of <collision> "
                           f"indices (integers >= 0, in the link's document order), got {raw!r:.200}.")
    return {str(ln): sorted(set(v)) for ln, v in raw.items() if v} or None


def _pad_faces(raw, pads: tuple[str, ...], where: str) -> dict | None:
    """``pad_faces: {LINK: {box: [[lo x, y, z], [hi x, y, z]], normal: [x, y, z]}}`` (m, the pad
    link's frame): each pad's facing surface as ``gripper init`` measured it, the box around it
    and its mean normal (None when absent)."""
    if raw is None:
        return None
    if not isinstance(raw, Mapping) or set(map(str, raw)) - set(pads):
        raise GripperError(f"{where}: 'pad_faces' must map the pad links {list(pads)} to {{box: [[lo x, y, z], "
                           f"[hi x, y, z]], normal: [x, y, z]}} in the link's frame, got {raw!r:.200}.")
    out = {}
    for ln, face in raw.items():
        if not isinstance(face, Mapping) or set(face) != {"box", "normal"}:
            raise GripperError(f"{where}: 'pad_faces.{ln}' must have 'box' and 'normal', got {face!r:.200}.")
        b = _matrix(face["box"], f"pad_faces.{ln}.box", where, cols=3)
        if b.shape != (2, 3) or not np.all(b[0] <= b[1]):
            raise GripperError(f"{where}: 'pad_faces.{ln}.box' must be [[lo x, y, z], [hi x, y, z]] with lo <= hi, "
                               f"got {b.tolist()}.")
        n = _vector3(face["normal"], f"pad_faces.{ln}.normal", where)
        if not abs(np.linalg.norm(n) - 1.0) < 1e-3:
            raise GripperError(f"{where}: 'pad_faces.{ln}.normal' must be a unit vector, got {n.tolist()}.")
        out[str(ln)] = {"box": b, "normal": n / np.linalg.norm(n)}
    return out


def _digest(yaml_bytes: bytes, urdf: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    for part in (yaml_bytes, urdf.read_bytes()):
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()
