"""``URDFAssemblyManager``: component URDFs in, one merged, self-contained URDF out.

Typical use::

    mgr = URDFAssemblyManager()
    mgr.add_component("arm", "data/mounts/floating_6dof.urdf")
    mgr.add_component("hand", "pybullet_data://franka_panda/panda.urdf", root_link="panda_hand")
    robot = mgr.merge_urdfs("out/robot.urdf")

Each component is validated when it is added (the call returns False and logs the reason at error
level). Merging re-reads every input, renames links/joints (prefix, case, uniqueness), copies the
meshes into ``<output dir>/meshes/``, validates the result and writes it atomically, together
with a signature file that lets an unchanged assembly be reused.
"""

from __future__ import annotations

import copy
import hashlib
import json
import logging
import os
import tempfile
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from lxml import etree

from assembly.errors import AssemblyError, URDFError
from assembly.inertia import complete_inertials, complete_moving_masses, repair_inertias
from assembly.meshes import MUJOCO_UNREADABLE, MeshPlanner, PackageDirs, normalize_package_dirs, resolve_mesh_path
from assembly.naming import NameRegistry, apply_case, normalize_name_case, validate_prefix
from assembly.paths import resolve_input_path
from assembly.transforms import as_rigid_transform, format_floats, xyz_rpy_from_matrix
from assembly.tree import KinematicTree, read_tree, select_subtree, single_leaf, validate_robot
from assembly.xmlio import atomic_write_bytes, parse_xml_bytes, parse_xml_file, to_lxml, xml_bytes

__all__ = ["URDFAssemblyManager", "AssemblyComponent", "AttachedSensor", "signature_path", "output_is_current"]

logger = logging.getLogger(__name__)

#: Bump when the output layout or the signature contents change: old outputs are then rebuilt.
SIGNATURE_VERSION = 4  # 2: mass-only <inertial>s completed, undeclared prefixes dropped; 3: massless moving links;
# 4: inertias that are not positive definite repaired

#: Written as ``<mujoco><compiler .../></mujoco>`` into the merged URDF so that MuJoCo's URDF
#: importer loads it as is: keep mesh sub-folders (``strippath``), skip visual meshes (formats
#: such as .dae that MuJoCo cannot read), keep every link as a body (``fusestatic``) so frames such
#: as a TCP link stay addressable, and tolerate the toy inertias many URDFs ship.
DEFAULT_MUJOCO_COMPILER: dict[str, str] = {
    "strippath": "false",
    "discardvisual": "true",
    "fusestatic": "false",
    "balanceinertia": "true",
}

_SENSOR_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_KNOWN_PARAMS = ("root_link", "attach_link", "tip_link", "package_dirs", "wheel_type")


def signature_path(output_path: str | os.PathLike[str]) -> Path:
    """Where the signature of the assembly written to ``output_path`` is stored (beside it)."""
    p = Path(output_path)
    return p.with_name(p.name + ".signature.json")


@dataclass
class AssemblyComponent:
    """One validated component: where it comes from and which part of its URDF is used."""

    component_type: str
    urdf_path: Path
    transform: np.ndarray  # (4, 4) origin of the fixed joint that attaches it
    params: dict[str, Any] = field(default_factory=dict)
    root_link: str = ""  # root of the used subtree (original name)
    links: list[str] = field(default_factory=list)  # original link names, document order
    joints: list[str] = field(default_factory=list)
    attach_link: str | None = None  # where children attach (original name), None if ambiguous
    package_dirs: PackageDirs = ()


@dataclass
class AttachedSensor:
    """One sensor: its URDF (file or serialised element), type and where it is mounted."""

    sensor_name: str
    sensor_type: str
    parent_component: str
    parent_link: str  # original link name in the parent component
    transform: np.ndarray
    source_path: Path | None = None  # None when given as an element
    source_xml: bytes = b""  # the <robot> as given (element sources)
    params: dict[str, Any] = field(default_factory=dict)
    root_link: str = ""
    links: list[str] = field(default_factory=list)
    joints: list[str] = field(default_factory=list)
    package_dirs: PackageDirs = ()


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


class URDFAssemblyManager:
    """Assemble component URDFs (chassis, torso, arms, hands, ...) and sensors into one URDF.

    Components attach by the connection rules in :attr:`PARENT_RULES`; a component without a
    parent attaches to the assembly root link ``base_link``.
    """

    SUPPORTED_COMPONENTS = [
        "chassis", "legs", "torso", "head", "left_arm", "right_arm", "left_hand", "right_hand",
        "arm", "hand",
    ]
    SUPPORTED_MESH_TYPES = ["stl", "obj", "ply", "dae", "glb"]
    SUPPORTED_SENSORS = ["camera", "lidar", "imu", "gps", "force"]
    SUPPORTED_WHEEL_TYPES = ["omni", "differential", "tracked"]

    #: component -> parent candidates, first present wins; none present -> ``base_link``.
    PARENT_RULES: dict[str, tuple[str, ...]] = {
        "chassis": (),
        "legs": ("chassis",),
        "torso": ("legs", "chassis"),
        "head": ("torso",),
        "left_arm": ("torso", "chassis"),
        "right_arm": ("torso", "chassis"),
        "arm": ("torso", "chassis"),
        "left_hand": ("left_arm",),
        "right_hand": ("right_arm",),
        "hand": ("arm",),
    }
    ROOT_LINK = "base_link"

    def __init__(self, robot_name: str = "assembly_robot") -> None:
        self.robot_name = robot_name
        #: ``<mujoco><compiler/></mujoco>`` attributes for the output; None writes no block.
        self.mujoco_compiler: dict[str, str] | None = dict(DEFAULT_MUJOCO_COMPILER)
        #: write meshes MuJoCo cannot read (COLLADA, PLY, GLB) as STL copies (for a simulation)
        self.mujoco_meshes: bool = False
        #: a ``<visual>`` whose mesh or texture is not found: "error" (AssemblyError, the default)
        #: or "drop" (left out with a warning: a simulation collides the collision geometry only)
        self.missing_visuals: str = "error"
        self._components: dict[str, AssemblyComponent] = {}
        self._sensors: dict[str, AttachedSensor] = {}
        self._prefix: dict[str, str | None] = {
            c: ("left_" if c.startswith("left_") else "right_" if c.startswith("right_") else None)
            for c in self.SUPPORTED_COMPONENTS
        }
        self._name_case: dict[str, str] = {"joint": "upper", "link": "lower"}

    # ------------------------------------------------------------------ naming policy properties
    @property
    def component_order_and_prefix(self) -> list[tuple[str, str | None]]:
        """``[(component, prefix), ...]`` in merge order (the order of SUPPORTED_COMPONENTS)."""
        return [(c, self._prefix[c]) for c in self.SUPPORTED_COMPONENTS]

    @property
    def component_prefix(self) -> list[tuple[str, str | None]]:
        """Same as :attr:`component_order_and_prefix`; assign to patch some prefixes."""
        return self.component_order_and_prefix

    @component_prefix.setter
    def component_prefix(self, value: Mapping[str, str | None] | Iterable[tuple[str, str | None]]) -> None:
        """Patch prefixes: ``{component: prefix}`` or ``[(component, prefix), ...]``.

        Only the listed components change. ``ValueError`` (and no change at all) for an unknown
        component or a malformed value.
        """
        if isinstance(value, Mapping):
            pairs = list(value.items())
        elif isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise ValueError(
                "component_prefix must be a {component: prefix} dict or a list of "
                f"(component, prefix) pairs, got {type(value).__name__}."
            )
        else:
            pairs = []
            for item in value:
                if not isinstance(item, (tuple, list)) or len(item) != 2:
                    raise ValueError(
                        f"component_prefix entries must be (component, prefix) pairs, got {item!r}."
                    )
                pairs.append((item[0], item[1]))
        patch = {}
        for comp, prefix in pairs:
            if comp not in self.SUPPORTED_COMPONENTS:
                raise ValueError(
                    f"component_prefix: unknown component {comp!r}; supported: "
                    f"{', '.join(self.SUPPORTED_COMPONENTS)}."
                )
            patch[comp] = validate_prefix(comp, prefix)
        self._prefix.update(patch)

    @property
    def name_case(self) -> dict[str, str]:
        """``{'joint': mode, 'link': mode}``; modes ``upper``, ``lower``, ``original``."""
        return dict(self._name_case)

    @name_case.setter
    def name_case(self, value: Mapping[str, str]) -> None:
        self._name_case = normalize_name_case(value)

    # ------------------------------------------------------------------------------ components
    def add_component(
        self,
        component_type: str,
        urdf_path: str | os.PathLike[str],
        transform: Any = None,
        **params: Any,
    ) -> bool:
        """Add (or replace) a component; validate it now; False with an error log if invalid.

        ``transform`` (4×4, default identity) is the origin of the fixed joint attaching the
        component's root to its parent. Params: ``root_link`` (use only the subtree under this
        link), ``tip_link`` (drop what lies below this link), ``attach_link`` (where children
        attach; default the end of its single leaf chain), ``package_dirs`` (for ``package://``),
        ``wheel_type`` (chassis only; one of SUPPORTED_WHEEL_TYPES).
        """
        try:
            comp = self._make_component(component_type, urdf_path, transform, params)
        except AssemblyError as exc:
            logger.error("add_component(%r, %r) rejected: %s", component_type, os.fspath(urdf_path)
                         if isinstance(urdf_path, (str, os.PathLike)) else urdf_path, exc)
            return False
        if component_type in self._components:
            logger.warning("add_component: replacing the existing '%s' component", component_type)
        self._components[component_type] = comp
        logger.info("added component '%s' from %s (root link '%s', %d links)", component_type,
                    comp.urdf_path, comp.root_link, len(comp.links))
        return True

    def get_component(self, component_type: str) -> AssemblyComponent | None:
        """The added component of this type, or None."""
        return self._components.get(component_type)

    def _make_component(self, ctype: Any, urdf_path: Any, transform: Any, params: dict[str, Any]) -> AssemblyComponent:
        if ctype not in self.SUPPORTED_COMPONENTS:
            raise AssemblyError(
                f"unknown component type {ctype!r}; use one of {', '.join(self.SUPPORTED_COMPONENTS)}."
            )
        if not isinstance(urdf_path, (str, os.PathLike)):
            raise AssemblyError(f"urdf_path must be a path, got {type(urdf_path).__name__}.")
        for key in params:
            if key not in _KNOWN_PARAMS:
                logger.warning("add_component('%s'): parameter '%s' is not used by the assembly "
                               "(known: %s); it is kept in the signature only", ctype, key,
                               ", ".join(_KNOWN_PARAMS))
        wheel = params.get("wheel_type")
        if wheel is not None:
            if ctype != "chassis":
                raise AssemblyError(f"wheel_type is a chassis parameter, not one of '{ctype}'.")
            if wheel not in self.SUPPORTED_WHEEL_TYPES:
                raise AssemblyError(
                    f"wheel_type {wheel!r} for the chassis is not supported; use one of "
                    f"{', '.join(self.SUPPORTED_WHEEL_TYPES)}."
                )
        T = as_rigid_transform(transform, f"transform of component '{ctype}'")
        for key in ("root_link", "attach_link", "tip_link"):
            if params.get(key) is not None and not isinstance(params[key], str):
                raise AssemblyError(f"{key} of component '{ctype}' must be a link name (str).")
        package_dirs = normalize_package_dirs(params.get("package_dirs"), f"package_dirs of '{ctype}'")
        path = resolve_input_path(urdf_path)
        _, tree, root, links, joints = _load_part(path, params.get("root_link"), params.get("tip_link"))
        attach = params.get("attach_link")
        if attach is not None:
            if attach not in links:
                raise AssemblyError(
                    f"attach_link '{attach}' of component '{ctype}' is not a link of the used part "
                    f"of {path}; links are {links}."
                )
        else:
            attach = params.get("tip_link") or single_leaf(tree, links)
        return AssemblyComponent(
            component_type=ctype, urdf_path=path, transform=T, params=dict(params),
            root_link=root, links=links, joints=joints, attach_link=attach,
            package_dirs=package_dirs,
        )

    # ------------------------------------------------------------------------------ sensors
    def attach_sensor(
        self,
        sensor_name: str,
        sensor_source: str | os.PathLike[str] | ET.Element,
        parent_component: str,
        parent_link: str,
        transform: Any = None,
        **kwargs: Any,
    ) -> bool:
        """Attach a sensor (URDF path or ``<robot>``/``<link>`` element) to a component's link.

        ``sensor_type`` (kwarg, default ``camera``) must be one of SUPPORTED_SENSORS; the parent
        component must already be added and ``parent_link`` must be one of its links (original
        name). ``package_dirs`` works as for components. False with an error log if invalid.
        """
        try:
            sensor = self._make_sensor(sensor_name, sensor_source, parent_component, parent_link,
                                       transform, kwargs)
        except AssemblyError as exc:
            logger.error("attach_sensor(%r) rejected: %s", sensor_name, exc)
            return False
        if sensor_name in self._sensors:
            logger.warning("attach_sensor: replacing the existing sensor '%s'", sensor_name)
        self._sensors[sensor_name] = sensor
        return True

    def get_attached_sensors(self) -> dict[str, AttachedSensor]:
        """``{sensor_name: AttachedSensor}`` for every attached sensor (a new dict)."""
        return dict(self._sensors)

    def _make_sensor(self, name: Any, source: Any, parent_component: Any, parent_link: Any,
                     transform: Any, kwargs: dict[str, Any]) -> AttachedSensor:
        if not isinstance(name, str) or not _SENSOR_NAME.match(name):
            raise AssemblyError(
                f"sensor name {name!r} is invalid; use letters, digits and '_', starting with a letter."
            )
        params = dict(kwargs)
        stype = params.pop("sensor_type", "camera")
        if stype not in self.SUPPORTED_SENSORS:
            raise AssemblyError(
                f"sensor '{name}': sensor_type {stype!r} is not supported; use one of "
                f"{', '.join(self.SUPPORTED_SENSORS)}."
            )
        comp = self._components.get(parent_component)
        if comp is None:
            raise AssemblyError(
                f"sensor '{name}': parent component {parent_component!r} has not been added; "
                f"add it first (added: {sorted(self._components)})."
            )
        if parent_link not in comp.links:
            raise AssemblyError(
                f"sensor '{name}': link {parent_link!r} is not a link of component "
                f"'{parent_component}' ({comp.urdf_path}); links are {comp.links}."
            )
        T = as_rigid_transform(transform, f"transform of sensor '{name}'")
        package_dirs = normalize_package_dirs(params.get("package_dirs"), f"package_dirs of sensor '{name}'")
        if isinstance(source, (ET.Element, etree._Element)):
            robot = _as_robot(to_lxml(source, f"sensor '{name}' element"), name)
            xml = etree.tostring(robot)
            path = None
            tree = read_tree(robot, f"sensor '{name}'")
            root, links, joints = select_subtree(tree, f"sensor '{name}'", params.get("root_link"))
        elif isinstance(source, (str, os.PathLike)):
            path = resolve_input_path(source)
            xml = b""
            _, tree, root, links, joints = _load_part(path, params.get("root_link"), None)
        else:
            raise AssemblyError(
                f"sensor '{name}': sensor_source must be a URDF path or an "
                f"xml.etree.ElementTree.Element, got {type(source).__name__}."
            )
        return AttachedSensor(
            sensor_name=name, sensor_type=stype, parent_component=parent_component,
            parent_link=parent_link, transform=T, source_path=path, source_xml=xml, params=params,
            root_link=root, links=links, joints=joints, package_dirs=package_dirs,
        )

    # ------------------------------------------------------------------------------ merging
    def merge_urdfs(self, output_path: str | os.PathLike[str] = "./assembly_robot.urdf",
                    use_signature_check: bool = True) -> etree._Element:
        """Build, validate and write the merged URDF; return its ``<robot>`` element (lxml).

        Meshes are copied to ``<output dir>/meshes/<component>/{visual,collision}/``. With
        ``use_signature_check`` an output whose signature (inputs, meshes, transforms, params,
        prefixes, name case, output name) is unchanged is reused, not rewritten. Raises
        :class:`AssemblyError` for anything that cannot be assembled; nothing is written then.
        """
        if not self._components:
            raise AssemblyError("merge_urdfs: no components were added; call add_component first.")
        out_path = Path(output_path).expanduser().absolute()
        if out_path.suffix.lower() != ".urdf":
            raise AssemblyError(f"output_path '{out_path}' must end in .urdf.")
        out_dir = out_path.parent
        if out_dir.exists() and not out_dir.is_dir():
            raise AssemblyError(f"output folder '{out_dir}' exists and is not a folder.")
        robot, planner, inputs = self._build(out_dir)
        mesh_files = {p.relative_to(planner.out_dir).as_posix() for p in planner.files}

        def mesh_source(filename: str) -> Path | None:
            planned = planner.files.get(planner.out_dir / filename)
            return None if planned is None else Path(planned.source)

        complete_inertials(robot, mesh_source, str(out_path))
        complete_moving_masses(robot, mesh_source, str(out_path))
        repair_inertias(robot, str(out_path))
        validate_robot(robot, str(out_path), mesh_exists=lambda f: f in mesh_files)

        signature = self._signature(out_path, inputs, planner)
        sig_file = signature_path(out_path)
        if use_signature_check and _signature_matches(sig_file, out_path, signature):
            logger.info("merge_urdfs: %s is up to date (signature %s); reusing it", out_path,
                        signature[:12])
            return parse_xml_file(out_path)

        out_dir.mkdir(parents=True, exist_ok=True)
        planner.write_all()
        data = xml_bytes(robot)
        atomic_write_bytes(out_path, data)
        record = {
            "version": SIGNATURE_VERSION,
            "signature": signature,
            "urdf_sha256": hashlib.sha256(data).hexdigest(),
            "files": sorted(mesh_files),
        }
        atomic_write_bytes(sig_file, (json.dumps(record, indent=1) + "\n").encode())
        logger.info("merge_urdfs: wrote %s (%d links, %d joints, %d mesh files)", out_path,
                    len(robot.findall("link")), len(robot.findall("joint")), len(mesh_files))
        return robot

    def signature(self, output_name: str = "robot.urdf") -> str:
        """The sha256 that :meth:`merge_urdfs` would record for an output file called
        ``output_name`` (the folder does not enter it): a content key of the assembly, the
        same for the same inputs, meshes, transforms and settings.  Writes nothing."""
        if not self._components:
            raise AssemblyError("signature: no components were added; call add_component first.")
        probe = Path(tempfile.gettempdir()) / "graspkit-assembly-signature" / Path(output_name).name
        _, planner, inputs = self._build(probe.parent, quiet=True)
        return self._signature(probe, inputs, planner)

    def _parent_of(self, ctype: str) -> str | None:
        for cand in self.PARENT_RULES[ctype]:
            if cand in self._components:
                return cand
        return None

    def _build(self, out_dir: Path, quiet: bool = False) -> tuple[etree._Element, MeshPlanner, list[dict[str, Any]]]:
        case = self._name_case
        planner = MeshPlanner(out_dir, convert=MUJOCO_UNREADABLE if self.mujoco_meshes else ())
        links_reg, joints_reg, misc_reg = NameRegistry(), NameRegistry(), NameRegistry()
        materials: set[str] = set()
        robot = etree.Element("robot", name=self.robot_name)
        if self.mujoco_compiler:
            mj = etree.SubElement(robot, "mujoco")
            etree.SubElement(mj, "compiler", {k: str(v) for k, v in self.mujoco_compiler.items()})
        base = links_reg.claim(apply_case(self.ROOT_LINK, case["link"]), "", case["link"])
        etree.SubElement(robot, "link", name=base)
        maps: dict[str, dict[str, str]] = {}
        inputs: list[dict[str, Any]] = []
        if self.missing_visuals not in ("error", "drop"):
            raise AssemblyError(f"missing_visuals must be 'error' or 'drop', got {self.missing_visuals!r}.")
        ctx = _MergeContext(robot, planner, links_reg, joints_reg, misc_reg, materials, case, quiet,
                            drop_missing_visuals=self.missing_visuals == "drop")

        for ctype in self.SUPPORTED_COMPONENTS:
            comp = self._components.get(ctype)
            if comp is None:
                continue
            src, tree, root, links, joints = _load_part(
                comp.urdf_path, comp.params.get("root_link"), comp.params.get("tip_link"))
            parent = self._parent_of(ctype)
            if parent is None:
                parent_link = base
            else:
                pcomp = self._components[parent]
                if pcomp.attach_link is None:
                    raise AssemblyError(
                        f"component '{parent}' ({pcomp.urdf_path}) has several leaf links, so it is "
                        f"not clear where '{ctype}' attaches; pass attach_link= when adding "
                        f"'{parent}' (links: {pcomp.links})."
                    )
                parent_link = maps[parent][pcomp.attach_link]
            link_map = ctx.insert(src, tree, links, joints, tag=ctype, prefix=self._prefix[ctype],
                                  folder=f"meshes/{ctype}", urdf_dir=comp.urdf_path.parent,
                                  package_dirs=comp.package_dirs, source=str(comp.urdf_path))
            ctx.attach_joint(f"{ctype}_attach_joint", parent_link, link_map[root], comp.transform)
            maps[ctype] = link_map
            inputs.append({
                "component": ctype, "urdf_sha256": _sha256_file(comp.urdf_path),
                "transform": comp.transform, "params": comp.params, "prefix": self._prefix[ctype],
            })

        for name, sensor in self._sensors.items():
            if sensor.parent_component not in maps:
                raise AssemblyError(
                    f"sensor '{name}': parent component '{sensor.parent_component}' is no longer "
                    "part of the assembly."
                )
            if sensor.source_path is not None:
                src, tree, root, links, joints = _load_part(
                    sensor.source_path, sensor.params.get("root_link"), None)
                where = str(sensor.source_path)
                digest = _sha256_file(sensor.source_path)
                urdf_dir = sensor.source_path.parent
            else:
                src = _as_robot(parse_xml_bytes(sensor.source_xml, f"sensor '{name}'"), name)
                tree = read_tree(src, f"sensor '{name}'")
                root, links, joints = select_subtree(tree, f"sensor '{name}'",
                                                     sensor.params.get("root_link"))
                where = f"sensor '{name}' element"
                digest = hashlib.sha256(sensor.source_xml).hexdigest()
                urdf_dir = Path.cwd()
            link_map = ctx.insert(src, tree, links, joints, tag=name, prefix=f"{name}_",
                                  folder=f"meshes/sensors/{name}", urdf_dir=urdf_dir,
                                  package_dirs=sensor.package_dirs, source=where)
            parent_map = maps[sensor.parent_component]
            if sensor.parent_link not in parent_map:
                raise AssemblyError(
                    f"sensor '{name}': link '{sensor.parent_link}' is no longer part of component "
                    f"'{sensor.parent_component}' (was it replaced?); attach the sensor again."
                )
            parent_link = parent_map[sensor.parent_link]
            ctx.attach_joint(f"{name}_attach_joint", parent_link, link_map[root], sensor.transform)
            inputs.append({
                "sensor": name, "type": sensor.sensor_type, "source_sha256": digest,
                "parent": [sensor.parent_component, sensor.parent_link],
                "transform": sensor.transform, "params": sensor.params,
            })
        return robot, planner, inputs

    def _signature(self, out_path: Path, inputs: list[dict[str, Any]], planner: MeshPlanner) -> str:
        files = sorted(
            (p.relative_to(planner.out_dir).as_posix(), f.digest()) for p, f in planner.files.items()
        )
        payload = {
            "version": SIGNATURE_VERSION,
            "output_name": out_path.name,
            "robot_name": self.robot_name,
            "name_case": self._name_case,
            "mujoco_compiler": self.mujoco_compiler,
            "mujoco_meshes": self.mujoco_meshes,
            **({"missing_visuals": self.missing_visuals} if self.missing_visuals != "error" else {}),
            "inputs": inputs,
            "files": files,
        }
        blob = json.dumps(_jsonable(payload), sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()


# ---------------------------------------------------------------------------------- helpers
def _load_part(path: Path, root_link: str | None, tip_link: str | None
               ) -> tuple[etree._Element, KinematicTree, str, list[str], list[str]]:
    """Parse ``path`` and select the used subtree: ``(robot, tree, root, links, joints)``."""
    robot = parse_xml_file(path)
    tree = read_tree(robot, str(path), require_single_root=root_link is None)
    root, links, joints = select_subtree(tree, str(path), root_link, tip_link)
    return robot, tree, root, links, joints


def _as_robot(element: etree._Element, sensor_name: str) -> etree._Element:
    """A sensor element as a ``<robot>``: a bare ``<link>`` is wrapped, a ``<robot>`` kept."""
    tag = etree.QName(element).localname if isinstance(element.tag, str) else ""
    if tag == "robot":
        return element
    if tag == "link":
        robot = etree.Element("robot", name=sensor_name)
        robot.append(element)
        return robot
    raise URDFError(
        f"sensor '{sensor_name}': the element is <{element.tag}>; pass a <robot> or a <link>."
    )


def output_is_current(output_path: str | os.PathLike[str], signature: str) -> bool:
    """Whether ``output_path`` was written by an assembly with ``signature`` (see
    :meth:`URDFAssemblyManager.signature`) and is unchanged since: its signature file matches,
    the URDF's sha256 is the recorded one, and every mesh it names is there."""
    out = Path(output_path).expanduser().absolute()
    return _signature_matches(signature_path(out), out, signature)


def _signature_matches(sig_file: Path, out_path: Path, signature: str) -> bool:
    if not sig_file.is_file() or not out_path.is_file():
        return False
    try:
        record = json.loads(sig_file.read_text())
    except (OSError, ValueError, RecursionError) as exc:  # RecursionError: nested thousands deep
        logger.warning("signature file %s is unreadable (%s); rebuilding", sig_file, exc)
        return False
    if not isinstance(record, dict) or record.get("signature") != signature:
        return False
    if record.get("urdf_sha256") != _sha256_file(out_path):
        logger.info("%s was modified after it was written; rebuilding", out_path)
        return False
    files = record.get("files", [])
    return all((out_path.parent / f).is_file() for f in files)


class _MergeContext:
    """Mutable state of one merge: the output robot, name registries, planned meshes."""

    def __init__(self, robot: etree._Element, planner: MeshPlanner, links: NameRegistry,
                 joints: NameRegistry, misc: NameRegistry, materials: set[str],
                 case: dict[str, str], quiet: bool = False, drop_missing_visuals: bool = False) -> None:
        self.robot, self.planner = robot, planner
        self.drop_missing_visuals = drop_missing_visuals
        self.note = logger.debug if quiet else logger.warning  # a signature-only build stays quiet
        self.links, self.joints, self.misc = links, joints, misc
        self.materials, self.case = materials, case

    def attach_joint(self, name: str, parent: str, child: str, T: np.ndarray) -> None:
        jname = self.joints.claim(apply_case(name, self.case["joint"]), "assembly_", self.case["joint"])
        joint = etree.SubElement(self.robot, "joint", name=jname, type="fixed")
        xyz, rpy = xyz_rpy_from_matrix(T)
        etree.SubElement(joint, "origin", xyz=format_floats(xyz), rpy=format_floats(rpy))
        etree.SubElement(joint, "parent", link=parent)
        etree.SubElement(joint, "child", link=child)

    def _claim(self, reg: NameRegistry, name: str, prefix: str | None, tag: str, kind: str,
               source: str) -> str:
        mode = self.case[kind]
        wanted = apply_case(f"{prefix or ''}{name}", mode)
        final = reg.claim(wanted, f"{tag}_", mode)
        if final != wanted:
            self.note("%s name '%s' from %s collides with an earlier one; renamed to '%s'",
                           kind, wanted, source, final)
        return final

    def insert(self, src: etree._Element, tree: KinematicTree, links: list[str], joints: list[str],
               *, tag: str, prefix: str | None, folder: str, urdf_dir: Path,
               package_dirs: PackageDirs, source: str) -> dict[str, str]:
        """Copy the selected links/joints of ``src`` into the output; return old -> new link names."""
        link_set, joint_set = set(links), set(joints)
        link_map = {n: self._claim(self.links, n, prefix, tag, "link", source) for n in links}
        joint_map = {n: self._claim(self.joints, n, prefix, tag, "joint", source) for n in joints}

        link_els = [el for el in src.findall("link") if el.get("name") in link_set]
        joint_els = [el for el in src.findall("joint") if el.get("name") in joint_set]

        # Materials: names are global in URDF; a name an earlier part already used is prefixed.
        used_mats: list[str] = []
        for el in link_els:
            for mat in el.iterfind("./visual/material"):
                if mat.get("name") and mat.get("name") not in used_mats:
                    used_mats.append(mat.get("name"))
        mat_map: dict[str, str] = {}
        for mname in used_mats:
            final = mname
            if mname in self.materials:
                final = f"{prefix or tag + '_'}{mname}"
                n = 1
                while final in self.materials:
                    n += 1
                    final = f"{prefix or tag + '_'}{mname}_{n}"
                logger.info("material '%s' from %s renamed to '%s' (name already used)",
                            mname, source, final)
            mat_map[mname] = final
        global_mats = [m for m in src.findall("material") if m.get("name") in mat_map]
        for mat in global_mats:
            out = copy.deepcopy(mat)
            out.set("name", mat_map[mat.get("name")])
            self._rewrite_textures(out, folder, urdf_dir, package_dirs, source, "material")
            self.robot.append(out)
        self.materials.update(mat_map.values())

        for el in link_els:
            out = copy.deepcopy(el)
            old = el.get("name")
            out.set("name", link_map[old])
            for kind in ("visual", "collision"):
                for geom_owner in out.findall(kind):
                    mesh = geom_owner.find("geometry/mesh")
                    if kind == "visual" and self.drop_missing_visuals and not self._visual_found(
                            geom_owner, urdf_dir, package_dirs, old, source):
                        out.remove(geom_owner)
                        continue
                    if mesh is not None:
                        self._rewrite_mesh(mesh, old, kind, folder, urdf_dir, package_dirs, source)
                    for mat in geom_owner.findall("material"):
                        if mat.get("name") in mat_map:
                            mat.set("name", mat_map[mat.get("name")])
                        self._rewrite_textures(mat, folder, urdf_dir, package_dirs, source, old)
            self.robot.append(out)

        for el in joint_els:
            out = copy.deepcopy(el)
            out.set("name", joint_map[el.get("name")])
            out.find("parent").set("link", link_map[el.find("parent").get("link")])
            out.find("child").set("link", link_map[el.find("child").get("link")])
            mimic = out.find("mimic")
            if mimic is not None:
                target = mimic.get("joint")
                if target not in joint_map:
                    raise AssemblyError(
                        f"{source}: joint '{el.get('name')}' mimics '{target}', which is outside the "
                        "selected subtree; widen root_link/tip_link or drop the mimic."
                    )
                mimic.set("joint", joint_map[target])
            self.robot.append(out)

        for tr in src.findall("transmission"):
            refs = [j.get("name") for j in tr.findall("joint")]
            if not refs or not all(r in joint_set for r in refs):
                continue
            out = copy.deepcopy(tr)
            if out.get("name"):
                out.set("name", self.misc.claim(f"{prefix or ''}{tr.get('name')}", f"{tag}_", "original"))
            for j in out.findall("joint"):
                j.set("name", joint_map[j.get("name")])
            for act in out.findall("actuator"):
                if act.get("name"):
                    act.set("name", self.misc.claim(f"{prefix or ''}{act.get('name')}", f"{tag}_", "original"))
            self.robot.append(out)

        for gz in src.findall("gazebo"):
            ref = gz.get("reference")
            out = copy.deepcopy(gz)
            if ref is None:
                self.robot.append(out)
            elif ref in link_map:
                out.set("reference", link_map[ref])
                self.robot.append(out)
            elif ref in joint_map:
                out.set("reference", joint_map[ref])
                self.robot.append(out)

        handled = {"link", "joint", "material", "transmission", "gazebo"}
        dropped = sorted({etree.QName(c).localname for c in src if isinstance(c.tag, str)} - handled)
        if dropped:
            self.note("%s: top-level elements %s are not carried into the assembly", source,
                           dropped)
        return link_map

    def _visual_found(self, visual: etree._Element, urdf_dir: Path, package_dirs: PackageDirs,
                      link: str, source: str) -> bool:
        """Whether ``visual``'s mesh (if any) is found; where not, says so (a warning naming the
        link and the file)."""
        mesh = visual.find("geometry/mesh")
        if mesh is None or resolve_mesh_path(mesh.get("filename", ""), urdf_dir, package_dirs) is not None:
            return True
        self.note("%s: link '%s': visual mesh '%s' not found; that <visual> is left out (the simulation "
                  "collides the collision geometry; a recording shows no visual there)",
                  source, link, mesh.get("filename", ""))
        return False

    def _rewrite_mesh(self, mesh: etree._Element, link: str, kind: str, folder: str,
                      urdf_dir: Path, package_dirs: PackageDirs, source: str) -> None:
        filename = mesh.get("filename", "")
        if not filename.strip():
            raise URDFError(f"{source}: link '{link}' has a {kind} <mesh> without a filename.")
        resolved = resolve_mesh_path(filename, urdf_dir, package_dirs)
        if resolved is None:
            raise AssemblyError(
                f"{source}: link '{link}' ({kind}) uses mesh '{filename}', which was not found "
                f"(relative paths are taken from {urdf_dir}; package:// is searched in "
                "package_dirs, ROS_PACKAGE_PATH and the folders above the URDF); fix the path or "
                "pass package_dirs=."
            )
        ext = resolved.suffix.lower().lstrip(".")
        if ext not in URDFAssemblyManager.SUPPORTED_MESH_TYPES:
            raise AssemblyError(
                f"{source}: link '{link}' ({kind}) uses mesh '{filename}' of type '.{ext}'; "
                f"supported: {', '.join(URDFAssemblyManager.SUPPORTED_MESH_TYPES)}. Convert it."
            )
        mesh.set("filename", self.planner.add_mesh(resolved, f"{folder}/{kind}"))

    def _rewrite_textures(self, material: etree._Element, folder: str, urdf_dir: Path,
                          package_dirs: PackageDirs, source: str, where: str) -> None:
        for tex in material.findall("texture"):
            filename = tex.get("filename", "")
            resolved = resolve_mesh_path(filename, urdf_dir, package_dirs) if filename else None
            if resolved is None and self.drop_missing_visuals:
                self.note("%s: %s: texture '%s' not found; left out (the material keeps its colour)",
                          source, where, filename)
                material.remove(tex)
                continue
            if resolved is None:
                raise AssemblyError(
                    f"{source}: {where}: texture '{filename}' was not found; fix the path."
                )
            tex.set("filename", self.planner.add_file(resolved, f"{folder}/visual"))
