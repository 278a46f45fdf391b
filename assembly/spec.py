"""Assembly specs: a YAML file listing components and sensors, loaded into dataclasses.

Format (paths are relative to the spec file; ``pybullet_data://REL`` names a file of the
installed pybullet package, ``pkg://PACKAGE/REL`` one of an installed Python package, as in a
gripper.yaml)::

    robot_name: floating_franka          # optional, default "assembly_robot"
    output: robot.urdf                   # optional file name in the output folder
    name_case: {joint: upper, link: lower}   # optional
    prefixes: {arm: "mount_"}            # optional, patches the default prefixes
    components:
      - type: arm
        urdf: ../mounts/floating_6dof.urdf
        transform: {xyz: [0, 0, 0], rpy: [0, 0, 0]}   # optional, metres and radians
        params: {attach_link: flange}                  # optional add_component params
      - type: hand
        urdf: pybullet_data://franka_panda/panda.urdf
        params: {root_link: panda_hand}
    sensors:                             # optional
      - name: wrist_cam
        type: camera
        urdf: camera.urdf
        parent_component: hand
        parent_link: panda_hand
        transform: {xyz: [0, 0.05, 0.02], rpy: [0, 0, 0]}
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from assembly.errors import AssemblyError
from assembly.manager import URDFAssemblyManager
from assembly.paths import resolve_input_path
from assembly.transforms import matrix_from_xyz_rpy

__all__ = ["ComponentSpec", "SensorSpec", "AssemblySpec", "load_assembly_spec", "build_manager", "assemble"]

DEFAULT_OUTPUT_NAME = "assembly_robot.urdf"

#: A spec is a few levels deep; deeper nesting (or a YAML alias that contains itself) is refused, and so
#: is a document whose aliases expand to more values than any spec needs.
MAX_YAML_DEPTH = 32
MAX_YAML_VALUES = 1_000_000


@dataclass
class ComponentSpec:
    """One ``add_component`` call."""

    component_type: str
    urdf: Path
    transform: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class SensorSpec:
    """One ``attach_sensor`` call."""

    name: str
    sensor_type: str
    urdf: Path
    parent_component: str
    parent_link: str
    transform: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class AssemblySpec:
    """A whole assembly: components, sensors and naming policy."""

    source: Path
    components: list[ComponentSpec]
    sensors: list[SensorSpec] = field(default_factory=list)
    robot_name: str = "assembly_robot"
    output_name: str = DEFAULT_OUTPUT_NAME
    name_case: dict[str, str] | None = None
    prefixes: dict[str, str | None] = field(default_factory=dict)


def _transform(value: Any, where: str) -> np.ndarray:
    if value is None:
        return np.eye(4)
    if not isinstance(value, Mapping) or set(value) - {"xyz", "rpy"}:
        raise AssemblyError(f"{where}: transform must be a mapping with 'xyz' and/or 'rpy', got {value!r}.")
    return matrix_from_xyz_rpy(value.get("xyz", (0, 0, 0)), value.get("rpy", (0, 0, 0)))


def _path(value: Any, base: Path, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise AssemblyError(f"{where}: 'urdf' must be a path string, got {value!r}.")
    return resolve_input_path(value, base)


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise AssemblyError(f"{where}: expected a mapping, got {value!r}.")
    return dict(value)



class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e308`` and ``7e1`` as numbers: PyYAML follows YAML
    1.1, whose floats need a dot (``1.0e3``), and takes a bare exponent for a string; YAML 1.2
    and every other reader a user checks the file with take it for a number."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))

def _load_yaml(text: str, where: Path) -> Any:
    """``yaml.safe_load(text)`` with every failure an :class:`AssemblyError` naming ``where``:
    YAML syntax, nesting deeper than :data:`MAX_YAML_DEPTH` (the parser recurses per level, so a
    file of thousands of ``[`` would end in a ``RecursionError``), a self-containing alias, or
    aliases expanding to more than :data:`MAX_YAML_VALUES` values.  (``graspkit.gripper`` has
    its own copy: the packages do not import each other.)"""
    too_deep = (f"{where}: the YAML nests too deeply (more than {MAX_YAML_DEPTH} levels of lists/mappings, "
                "or an alias that contains itself); a spec is a few levels deep, check the brackets.")
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader)
    except RecursionError:
        raise AssemblyError(too_deep) from None
    except yaml.YAMLError as exc:
        raise AssemblyError(f"{where}: cannot read the spec ({exc}).") from exc
    stack, count = [(data, 0)], 0
    while stack:  # iterative: the check itself never recurses
        node, depth = stack.pop()
        count += 1
        if count > MAX_YAML_VALUES:
            raise AssemblyError(f"{where}: the YAML expands to more than {MAX_YAML_VALUES} values (aliases "
                                "repeating aliases?); write the spec out.")
        if isinstance(node, (dict, list)):
            if depth >= MAX_YAML_DEPTH:
                raise AssemblyError(too_deep)
            stack.extend((v, depth + 1) for v in (node.values() if isinstance(node, dict) else node))
    return data


def load_assembly_spec(path: str | os.PathLike[str]) -> AssemblySpec:
    """Read an assembly spec YAML; :class:`AssemblyError` naming the file and field if malformed."""
    src = Path(path).expanduser().absolute()
    if not src.is_file():
        raise AssemblyError(f"assembly spec '{src}' not found; pass the path of a spec YAML.")
    try:
        text = src.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise AssemblyError(f"{src}: not a UTF-8 text file, so not an assembly spec (YAML).") from None
    except OSError as exc:
        raise AssemblyError(f"{src}: cannot read the spec ({exc}).") from exc
    data = _load_yaml(text, src)
    if not isinstance(data, Mapping):
        raise AssemblyError(f"{src}: the spec must be a mapping with a 'components' list.")
    known = {"robot_name", "output", "name_case", "prefixes", "components", "sensors"}
    if set(data) - known:
        raise AssemblyError(f"{src}: unknown keys {sorted(set(data) - known)}; known: {sorted(known)}.")
    base = src.parent
    comps_raw = data.get("components")
    if not isinstance(comps_raw, Sequence) or isinstance(comps_raw, str) or not comps_raw:
        raise AssemblyError(f"{src}: 'components' must be a non-empty list.")
    components = []
    for i, item in enumerate(comps_raw):
        where = f"{src}: components[{i}]"
        if not isinstance(item, Mapping) or set(item) - {"type", "urdf", "transform", "params"}:
            raise AssemblyError(f"{where}: expected keys type, urdf, transform, params; got {item!r}.")
        components.append(ComponentSpec(
            component_type=str(item.get("type")), urdf=_path(item.get("urdf"), base, where),
            transform=_transform(item.get("transform"), where),
            params=_mapping(item.get("params"), f"{where}.params"),
        ))
    sensors = []
    for i, item in enumerate(data.get("sensors") or []):
        where = f"{src}: sensors[{i}]"
        allowed = {"name", "type", "urdf", "parent_component", "parent_link", "transform", "params"}
        if not isinstance(item, Mapping) or set(item) - allowed:
            raise AssemblyError(f"{where}: expected keys {sorted(allowed)}; got {item!r}.")
        sensors.append(SensorSpec(
            name=str(item.get("name")), sensor_type=str(item.get("type", "camera")),
            urdf=_path(item.get("urdf"), base, where),
            parent_component=str(item.get("parent_component")),
            parent_link=str(item.get("parent_link")),
            transform=_transform(item.get("transform"), where),
            params=_mapping(item.get("params"), f"{where}.params"),
        ))
    output = data.get("output", DEFAULT_OUTPUT_NAME)
    if not isinstance(output, str) or Path(output).name != output or not output.endswith(".urdf"):
        raise AssemblyError(f"{src}: 'output' must be a plain file name ending in .urdf, got {output!r}.")
    return AssemblySpec(
        source=src, components=components, sensors=sensors,
        robot_name=str(data.get("robot_name", "assembly_robot")), output_name=output,
        name_case=data.get("name_case"), prefixes=_mapping(data.get("prefixes"), f"{src}: prefixes"),
    )


def build_manager(spec: AssemblySpec) -> URDFAssemblyManager:
    """A manager with every component and sensor of ``spec`` added.

    Raises :class:`AssemblyError` if any is rejected (the reason is in the error log).
    """
    mgr = URDFAssemblyManager(robot_name=spec.robot_name)
    try:
        if spec.name_case is not None:
            mgr.name_case = spec.name_case
        if spec.prefixes:
            mgr.component_prefix = spec.prefixes
    except ValueError as exc:
        raise AssemblyError(f"{spec.source}: {exc}") from exc
    for c in spec.components:
        if not mgr.add_component(c.component_type, c.urdf, c.transform, **c.params):
            raise AssemblyError(
                f"{spec.source}: component '{c.component_type}' ({c.urdf}) was rejected; the "
                "reason is logged above."
            )
    for s in spec.sensors:
        if not mgr.attach_sensor(s.name, s.urdf, s.parent_component, s.parent_link, s.transform,
                                 sensor_type=s.sensor_type, **s.params):
            raise AssemblyError(
                f"{spec.source}: sensor '{s.name}' ({s.urdf}) was rejected; the reason is logged above."
            )
    return mgr


def assemble(spec_path: str | os.PathLike[str], out_dir: str | os.PathLike[str],
             use_signature_check: bool = True) -> Path:
    """Load the spec, merge into ``out_dir`` and return the merged URDF's path."""
    spec = load_assembly_spec(spec_path)
    mgr = build_manager(spec)
    out_path = Path(out_dir).expanduser().absolute() / spec.output_name
    mgr.merge_urdfs(out_path, use_signature_check=use_signature_check)
    return out_path
