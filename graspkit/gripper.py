"""Gripper descriptions: ``data/grippers/<name>/gripper.yaml`` loaded into a dataclass.

One file describes a gripper for the generator (its box model), the assembly (URDF and root
link) and the simulator (finger joints, opening map, TCP, actuation). Format::

    name: parallel_jaw
    urdf: parallel_jaw.urdf            # relative to the yaml, absolute, or pybullet_data://REL
    root_link: palm                    # the hand's root link inside the URDF
    fingers:
      joints:                          # opening = opening_offset + sum(gain * q)
        - {name: left_finger_joint, gain: 1.0}
        - {name: right_finger_joint, gain: 1.0}
      opening_offset: 0.0              # m
      opening_range: [0.0, 0.1]        # m, closed .. fully open
    tcp: {xyz: [0, 0, 0.12], rpy: [0, 0, 0]}   # root link -> grasp frame (docs/design.md)
    box_model: {max_open_length: 0.1, ...}     # GripperCollisionCfg fields
    actuation: {max_finger_force: 60.0, speed: 0.1}   # N and m/s, per finger

This module does not import ``assembly`` or ``sim_eval``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from graspkit.errors import GripperError

if TYPE_CHECKING:  # pragma: no cover
    from graspkit.collision import GripperCollisionCfg

__all__ = [
    "GRIPPERS_DIR",
    "FingerJoint",
    "GripperBoxModel",
    "GripperActuation",
    "GripperDescription",
    "load_gripper",
    "gripper_from_copy",
    "list_grippers",
]

#: Where the shipped grippers live (``data/grippers/<name>/gripper.yaml``).
GRIPPERS_DIR = Path(__file__).resolve().parents[1] / "data" / "grippers"

_PYBULLET = "pybullet_data://"


@dataclass(frozen=True)
class FingerJoint:
    """A finger joint and its contribution to the jaw opening: ``gain`` metres per joint unit."""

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


OPTIONAL_BOX_FIELDS = ("root_x_width", "root_y_thickness")


@dataclass(frozen=True)
class GripperActuation:
    """Finger actuation limits: ``max_finger_force`` in N and ``speed`` in m/s, per finger."""

    max_finger_force: float
    speed: float


@dataclass(frozen=True, eq=False)
class GripperDescription:
    """Everything the pipeline needs to know about one gripper (compared by identity)."""

    name: str
    source: Path  # the gripper.yaml
    urdf_path: Path  # absolute
    root_link: str
    finger_joints: tuple[FingerJoint, ...]
    opening_offset: float
    opening_range: tuple[float, float]
    tcp: np.ndarray  # (4, 4) root link -> grasp frame
    box_model: GripperBoxModel
    actuation: GripperActuation
    digest: str = ""  # sha256 of the gripper.yaml and URDF bytes: changes when either changes
    yaml_text: str = ""  # the gripper.yaml as read (results and exports keep a copy)

    def collision_cfg(self) -> "GripperCollisionCfg":
        """The generator's ``GripperCollisionCfg`` for this gripper."""
        from graspkit.collision import GripperCollisionCfg

        return GripperCollisionCfg(**{f.name: getattr(self.box_model, f.name) for f in fields(self.box_model)})

    def opening_from_joints(self, q: Mapping[str, float] | Sequence[float]) -> float:
        """Jaw opening in metres from finger joint values (a name->value map or a sequence in
        ``finger_joints`` order)."""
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
        return self.opening_offset + sum(j.gain * v for j, v in zip(self.finger_joints, values))

    def joint_values(self, opening: float) -> dict[str, float]:
        """Joint values (all fingers moving alike) that give the jaw ``opening`` in metres.

        Raises :class:`GripperError` for an opening outside ``opening_range``.
        """
        lo, hi = self.opening_range
        if not (lo - 1e-9 <= opening <= hi + 1e-9):
            raise GripperError(
                f"gripper '{self.name}': opening {opening:.4f} m is outside its range "
                f"[{lo}, {hi}] m; clamp it or use a gripper that opens wider."
            )
        total_gain = sum(j.gain for j in self.finger_joints)
        q = (opening - self.opening_offset) / total_gain
        return {j.name: q for j in self.finger_joints}

    @property
    def max_opening(self) -> float:
        """Largest jaw opening in metres."""
        return self.opening_range[1]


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


def _resolve_urdf(value: Any, yaml_path: Path, must_exist: bool = True) -> Path:
    if not isinstance(value, str) or not value.strip():
        raise GripperError(f"{yaml_path}: 'urdf' must be a path string.")
    if value.startswith(_PYBULLET):
        try:
            import pybullet_data
        except ImportError as exc:
            raise GripperError(
                f"{yaml_path}: urdf '{value}' needs the pybullet package; `pip install pybullet`."
            ) from exc
        path = Path(pybullet_data.getDataPath()) / value[len(_PYBULLET):]
    else:
        path = Path(value).expanduser()
        if not path.is_absolute():
            path = yaml_path.parent / path
    if must_exist and not path.is_file():
        raise GripperError(f"{yaml_path}: urdf '{value}' resolves to '{path}', which does not exist.")
    return path.absolute()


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
    """Load a gripper by shipped name (``"parallel_jaw"``, ``"franka_hand"``), folder or yaml path.

    Raises :class:`~graspkit.errors.GripperError` for a missing file, a missing or malformed
    field, or inconsistent values (e.g. an opening range beyond the box model's max opening).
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
    the copy's TCP, opening range and box model are what the trials used; ``digest`` is then
    empty.  Raises :class:`GripperError` like :func:`load_gripper` for a malformed copy."""
    return _from_bytes(yaml_text.encode("utf-8"), Path(source).absolute(), require_urdf=False)


def _from_bytes(raw: bytes, path: Path, require_urdf: bool) -> GripperDescription:
    try:
        text = raw.decode("utf-8")
        data = yaml.safe_load(text)
    except UnicodeDecodeError:
        raise GripperError(f"{path}: not a UTF-8 text file, so not a gripper description (YAML).") from None
    except yaml.YAMLError as exc:
        raise GripperError(f"{path}: cannot read the gripper description ({exc}).") from exc
    if not isinstance(data, Mapping):
        raise GripperError(f"{path}: expected a mapping at the top level.")
    where = str(path)
    name = data.get("name", path.parent.name)
    if not isinstance(name, str) or not name:
        raise GripperError(f"{where}: 'name' must be a non-empty string.")
    urdf = _resolve_urdf(data.get("urdf"), path, must_exist=require_urdf)
    root_link = data.get("root_link")
    if not isinstance(root_link, str) or not root_link:
        raise GripperError(f"{where}: 'root_link' must name the hand's root link in the URDF.")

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
        raise GripperError(f"{where}: the finger joint gains sum to 0; the opening cannot change.")
    offset = _number({"opening_offset": fingers.get("opening_offset", 0.0)}, "opening_offset", where)
    rng = fingers.get("opening_range")
    if (not isinstance(rng, Sequence) or isinstance(rng, str) or len(rng) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
            or not 0 <= rng[0] < rng[1]):
        raise GripperError(f"{where}: 'fingers.opening_range' must be [min, max] with 0 <= min < max, got {rng!r}.")

    tcp_sec = _section(data, "tcp", path)
    tcp = _pose(_vector3(tcp_sec.get("xyz"), "tcp.xyz", where), _vector3(tcp_sec.get("rpy"), "tcp.rpy", where))
    tcp.setflags(write=False)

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
    box_model = GripperBoxModel(
        max_open_length=_number(box, "max_open_length", where, positive=True),
        finger_length=_number(box, "finger_length", where, positive=True),
        y_thickness=_number(box, "y_thickness", where, positive=True),
        x_thickness=_number(box, "x_thickness", where, positive=True),
        root_z_width=_number(box, "root_z_width", where, positive=True),
        point_sample_dense=_number(box, "point_sample_dense", where, positive=True),
        max_decomposition_hulls=hulls,
        open_check_margin=_number(box, "open_check_margin", where, minimum=0.0),
        **{k: _number(box, k, where, positive=True) for k in OPTIONAL_BOX_FIELDS if box.get(k) is not None},
    )
    if abs(box_model.max_open_length - float(rng[1])) > 1e-9:
        raise GripperError(
            f"{where}: box_model.max_open_length ({box_model.max_open_length}) must equal the "
            f"largest opening in fingers.opening_range ({rng[1]})."
        )
    act = _section(data, "actuation", path)
    actuation = GripperActuation(
        max_finger_force=_number(act, "max_finger_force", where, positive=True),
        speed=_number(act, "speed", where, positive=True),
    )
    return GripperDescription(
        name=name, source=path, urdf_path=urdf, root_link=root_link, finger_joints=tuple(joints),
        opening_offset=offset, opening_range=(float(rng[0]), float(rng[1])), tcp=tcp,
        box_model=box_model, actuation=actuation,
        digest=_digest(raw, urdf) if urdf.is_file() else "", yaml_text=text,
    )


def _digest(yaml_bytes: bytes, urdf: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    for part in (yaml_bytes, urdf.read_bytes()):
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()
